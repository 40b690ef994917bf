# modsoccer: `make run` and `make test` set up on first use, so each is one command on a fresh
# machine. Rendering is off-screen through EGL (Mesa's llvmpipe on a CPU-only machine) or OSMesa;
# the tests render through both.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
OUT ?= out

.PHONY: setup lock baselines lock-baselines run test bench lint clean

LOCK := requirements.lock

# The exact versions of everything installed come from $(LOCK) (hashes checked): episodes are
# chaotic, so the same seed gives the same figures only under the same mujoco and dm_control.
# pyproject.toml keeps its ranges for people who install the package into their own environment.
$(STAMP): pyproject.toml $(LOCK)
	@if [ -n "$$CI" ] || [ "$$(id -u)" = 0 ]; then ./.ci/system-deps; fi
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	@# ray: modsoccer sweep's cluster backend, tested here (an 81 MB wheel, ~290 MB installed)
	$(BIN)/pip install -q --require-hashes -r $(LOCK)
	$(BIN)/pip install -q --no-deps --no-build-isolation -e .
	@# the numba kernels' cache, made once here rather than by every first process that needs it
	$(BIN)/python scripts/compile_kernels.py
	@touch $(STAMP)

setup: $(STAMP)

# The deep RL baselines (issue 23, modsoccer[baselines]: Stable-Baselines3, torch's CPU build,
# rliable), on top of setup: 122 s and 0.88 GB more on a fresh venv here, past the ~2 minutes
# the issue allows setup, and it moves pandas below 3: a target of its own (CI runs it).
# Their lock is the main one's superset (the same pins, pandas below 3: pyproject.toml says
# why); torch's CPU wheel comes from pip's find-links or PyTorch's CPU index.
BASELINES_LOCK := requirements-baselines.lock
BASELINES_STAMP := $(VENV)/.baselines
TORCH_INDEX ?= https://download.pytorch.org/whl/cpu
TORCH_WHEELS ?= /opt/wheels
# A folder of wheels holding torch's, else PyTorch's index (asked only then: pip retries an
# unreachable index for every package of the lock).
TORCH_SOURCE := $(if $(wildcard $(TORCH_WHEELS)/torch-*.whl),--find-links $(TORCH_WHEELS),--extra-index-url $(TORCH_INDEX))
$(BASELINES_STAMP): $(STAMP) $(BASELINES_LOCK)
	$(BIN)/pip install -q --require-hashes $(TORCH_SOURCE) -r $(BASELINES_LOCK)
	@touch $(BASELINES_STAMP)

baselines: $(BASELINES_STAMP)

# The baselines' lock, from the main lock's pins (uv keeps what the output file pins; no
# --upgrade), with the baselines extra and torch's CPU build.
lock-baselines:
	$(PY) -m venv .lockenv
	.lockenv/bin/pip install -q uv
	cp $(LOCK) $(BASELINES_LOCK)
	echo "torch==2.13.0+cpu" > .lockenv/torch-cpu.txt
	.lockenv/bin/uv pip compile pyproject.toml --extra dev --extra gym --extra ray \
		--extra baselines -c .lockenv/torch-cpu.txt --find-links $(TORCH_WHEELS) \
		--no-emit-find-links --universal --python-version 3.11 --generate-hashes --quiet -o $(BASELINES_LOCK)

# Refresh the lock to the newest releases that pyproject.toml's ranges admit (uv's resolver, in a
# tool environment of its own). To add a package without moving the others, run the same
# command without --upgrade: uv keeps the pins the lock already has. After it: rerun `make test` (the shipped modules' exact checks
# were recorded under the old lock and fail until they are re-made, see modsoccer/data/modules)
# and the README's tables.
lock:
	$(PY) -m venv .lockenv
	.lockenv/bin/pip install -q uv
	.lockenv/bin/uv pip compile pyproject.toml --upgrade --extra dev --extra gym --extra ray \
		--universal --python-version 3.11 --generate-hashes --quiet -o $(LOCK)

# The main job on its small default: the quick preset of the paper's reproduction (the shipped
# module runs, the six coordinators, Tables 1 and 2), then a video of its modular learner.
run: $(STAMP)
	@mkdir -p $(OUT)
	$(BIN)/modsoccer reproduce --preset quick --out $(OUT)/quick
	$(BIN)/modsoccer video --run $(OUT)/quick/seed0 --method modular --task shoot_avoid --seed 0 --episodes 1 --out $(OUT)/modular.mp4
	@echo "report: $(OUT)/quick/report.md (tables: $(OUT)/quick/table1.csv, table2.csv); video: $(OUT)/modular.mp4"

# One worker a core (pytest-xdist), each test file on one worker so that its fixtures are made
# once; files in tests/conftest.py's order (the slowest first), not xdist's (most tests first).
test: $(STAMP)
	$(BIN)/python -m pytest -n auto --dist loadfile --no-loadscope-reorder

bench: $(STAMP)
	$(BIN)/modsoccer bench --json

lint: $(STAMP)
	$(BIN)/ruff check modsoccer tasks tests
	$(BIN)/ruff format --check modsoccer tasks tests

clean:
	rm -rf $(VENV) .lockenv build dist *.egg-info $(OUT)
