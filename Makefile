# impactbench: `make test` and `make bench` work on a fresh machine with Python 3.11+.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
OUT    ?= results

.PHONY: install test lint bench bench-speed clean

install: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

test: $(STAMP)
	$(BIN)/python -m pytest

bench: $(STAMP)
	$(BIN)/impactbench bench --quick --out $(OUT)

bench-speed: $(STAMP)
	$(BIN)/python benchmarks/bench_solver.py
	$(BIN)/python benchmarks/bench_engines.py
	$(BIN)/python benchmarks/bench_pymunk.py
	$(BIN)/python benchmarks/bench_pybullet.py
	$(BIN)/python benchmarks/bench_mujoco.py

lint: $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[test,lint]'
	$(BIN)/ruff check src engines service tests benchmarks
	$(BIN)/ruff format --check src engines service tests benchmarks
	$(BIN)/mypy

clean:
	rm -rf $(VENV) $(OUT) build *.egg-info src/*.egg-info
