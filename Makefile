# modsoccer: `make run` and `make test` set up on first use, so each is one command on a fresh
# machine. Rendering is off-screen through EGL (Mesa's llvmpipe on a CPU-only machine) or OSMesa;
# the tests render through both.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
OUT ?= out

.PHONY: setup lock run test bench lint clean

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
	@touch $(STAMP)

setup: $(STAMP)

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

# One worker a core (pytest-xdist), each test file on one worker so that its fixtures are made once.
test: $(STAMP)
	$(BIN)/python -m pytest -n auto --dist loadfile

bench: $(STAMP)
	$(BIN)/modsoccer bench --json

lint: $(STAMP)
	$(BIN)/ruff check modsoccer tasks tests
	$(BIN)/ruff format --check modsoccer tasks tests

clean:
	rm -rf $(VENV) .lockenv build dist *.egg-info $(OUT)
