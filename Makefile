# modsoccer: `make run` and `make test` set up on first use, so each is one command on a fresh
# machine. Rendering is off-screen through EGL (Mesa's llvmpipe on a CPU-only machine) or OSMesa;
# the tests render through both.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
OUT ?= out

.PHONY: setup run test bench lint clean

$(STAMP): pyproject.toml
	@if [ -n "$$CI" ] || [ "$$(id -u)" = 0 ]; then ./.ci/system-deps; fi
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	@# ray: modsoccer sweep's cluster backend, tested here (an 81 MB wheel, ~290 MB installed)
	$(BIN)/pip install -q -e '.[dev,gym,ray]'
	@touch $(STAMP)

setup: $(STAMP)

# The main job on its small default: the quick preset of the paper's reproduction (the shipped
# module runs, the six coordinators, Tables 1 and 2), then a video of its modular learner.
run: $(STAMP)
	@mkdir -p $(OUT)
	$(BIN)/modsoccer reproduce --preset quick --out $(OUT)/quick
	$(BIN)/modsoccer video --run $(OUT)/quick/seed0 --method modular --task shoot_avoid --seed 0 --episodes 1 --out $(OUT)/modular.mp4
	@echo "report: $(OUT)/quick/report.md (tables: $(OUT)/quick/table1.csv, table2.csv); video: $(OUT)/modular.mp4"

test: $(STAMP)
	$(BIN)/python -m pytest

bench: $(STAMP)
	$(BIN)/modsoccer bench --json

lint: $(STAMP)
	$(BIN)/ruff check modsoccer tasks tests
	$(BIN)/ruff format --check modsoccer tasks tests

clean:
	rm -rf $(VENV) build dist *.egg-info $(OUT)
