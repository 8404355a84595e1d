# impactbench: `make test` and `make bench` work on a fresh machine with Python 3.11+.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
OUT    ?= results

.PHONY: install test lint bench bench-speed clean chromium

install: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

test: $(STAMP) chromium
	$(BIN)/python -m pytest

# Headless Chromium for the dashboard's browser test: installed with apt-get when run as root,
# else left alone (the test then skips and says why).
chromium:
	@command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1 || \
		{ [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1 && \
		  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium) >/dev/null 2>&1; } || \
		echo "chromium not installed: the dashboard's browser test will skip"

bench: $(STAMP)
	$(BIN)/impactbench bench --quick --out $(OUT)

bench-speed: $(STAMP)
	$(BIN)/python benchmarks/bench_solver.py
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
