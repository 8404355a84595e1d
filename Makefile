# impactbench: `make test` and `make bench` work on a fresh machine with Python 3.11+.
# The environment is installed from requirements.lock (exact versions); pyproject.toml
# keeps the tested lower bounds. After changing a dependency in pyproject.toml, run
# `make lock` and commit requirements.lock with it.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
LOCK   := requirements.lock
OUT    ?= results
UV_ARGS ?=

.PHONY: install lock test lint figures spreads bench bench-speed clean chromium

install: $(STAMP)

$(STAMP): pyproject.toml $(LOCK)
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -r $(LOCK)
	$(BIN)/python -m pip install --quiet --no-deps -e .
	$(BIN)/python -m pip check
	touch $(STAMP)

# Resolve every dependency and extra of pyproject.toml for Python >= 3.11 on every
# platform, keeping the versions already locked where they still fit
# (`make lock UV_ARGS=--upgrade` moves everything to the newest).
lock:
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet uv
	$(BIN)/uv pip compile pyproject.toml --all-extras --universal --python-version 3.11 \
		--quiet $(UV_ARGS) -o $(LOCK)

test: $(STAMP) chromium
	$(BIN)/python -m pytest

lint: $(STAMP)
	$(BIN)/ruff check src engines service tests benchmarks docs
	$(BIN)/ruff format --check src engines service tests benchmarks docs
	$(BIN)/mypy

# Redraw the impulse diagrams of docs/equations.md (docs/figures/*.svg).
figures: $(STAMP)
	$(BIN)/python docs/figures/draw.py

# Measure the rotation probe's spreads into docs/spatial-engines.md.
spreads: $(STAMP)
	$(BIN)/python docs/spatial/spreads.py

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
	$(BIN)/python benchmarks/bench_engines.py
	$(BIN)/python benchmarks/bench_pymunk.py
	$(BIN)/python benchmarks/bench_pybullet.py
	$(BIN)/python benchmarks/bench_mujoco.py

clean:
	rm -rf $(VENV) $(OUT) build *.egg-info src/*.egg-info
