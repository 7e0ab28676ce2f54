# Two commands for a newcomer: `make run` and `make test`. Both create .venv if absent and install.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.sensorbot-installed

RAY_VENV := .venv-ray
RAY_STAMP := $(RAY_VENV)/.sensorbot-installed

.PHONY: setup setup-ray system-deps run test lint ui

# Services the test suite starts (PostgreSQL for the tracking-server and library tests, Chromium for the
# MLflow UI test). Installed from Debian's packages when missing and we are root; otherwise those tests skip.
system-deps:
	@missing=""; \
	ls /usr/lib/postgresql/*/bin/initdb >/dev/null 2>&1 || missing="$$missing postgresql"; \
	command -v chromium >/dev/null 2>&1 || missing="$$missing chromium"; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	    echo "installing Debian packages:$$missing"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $$missing >/dev/null; \
	  else echo "note: not root, not installing$$missing; the tests that need them will skip"; fi; \
	fi

# uv installs the environments (.venv in 70 s where pip took 188 s). It reads no pip configuration, so pip's
# find-links (where this machine's CPU wheel of torch lies) is passed on. It writes no bytecode: compiling
# every module of both environments took most of their install (36 s without, 161-190 s with). Python
# writes the bytecode of what it imports instead, once: PYTHONDONTWRITEBYTECODE (set on some machines) is
# cleared for these recipes, or every process would compile its imports again (25 s against 12 s to import
# the app's libraries).
export PYTHONDONTWRITEBYTECODE :=
FIND_LINKS := $(shell $(PYTHON) -m pip config get global.find-links 2>/dev/null)
uv_install = $(1)/bin/uv pip install -q --python $(1)/bin/python \
  $(addprefix --find-links ,$(FIND_LINKS)) --upgrade-package pip

$(STAMP): pyproject.toml constraints.txt
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q uv
	# constraints.txt pins torch==2.13.0, the CPU wheel; anything else downloads a multi-GB CUDA build
	$(call uv_install,$(VENV)) -c constraints.txt pip -e ".[test]"
	touch $(STAMP)

setup: $(STAMP)

# The Ray launcher lives in its own environment: it pins cloudpickle<3, which joblib>=1.6 refuses.
$(RAY_STAMP): pyproject.toml constraints.txt constraints-ray.txt
	test -x $(RAY_VENV)/bin/python || $(PYTHON) -m venv $(RAY_VENV)
	$(RAY_VENV)/bin/python -m pip install -q uv
	# only what the Ray launcher test runs there: the app and the launcher (the test tools stay in .venv)
	$(call uv_install,$(RAY_VENV)) -c constraints-ray.txt pip -e ".[ray]"
	touch $(RAY_STAMP)

setup-ray: $(RAY_STAMP)

run: setup
	$(BIN)/sensorbot

# The two environments and the Debian packages install side by side.
test:
	$(MAKE) --no-print-directory -j3 setup setup-ray system-deps
	$(BIN)/ruff check src tests benchmarks
	# one pytest worker per core (pytest-xdist), a test file per worker (its module fixtures are built once),
	# the longest files first (tests/conftest.py LONG_FILES)
	$(BIN)/pytest -q -p no:cacheprovider -n auto --dist loadfile --no-loadscope-reorder --durations=15

lint: setup
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks

ui: setup
	$(BIN)/mlflow ui --backend-store-uri sqlite:///$(CURDIR)/runs/mlflow.db --port 5000
