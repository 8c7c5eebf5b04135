# The console's everyday commands. `make run` and `make test` work on a fresh machine:
# they create the virtual environment and install what they need first.

PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
SCENE ?= A
PYTEST_ARGS ?=

.PHONY: run demo test lint format bench chromium clean help
.DEFAULT_GOAL := help

help:
	@echo "make run    create .venv, install, start the console on the simulator (scene $(SCENE))"
	@echo "make demo   tour scene $(SCENE) in the simulator, PNGs of every sensor in demo-output/"
	@echo "make test   create .venv with the test extra, install chromium if missing (root), run pytest"
	@echo "make lint   ruff (lint + format check) and mypy"
	@echo "make bench  run every benchmark; JSON results in bench-results/"

$(BIN)/python:
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "Python 3.11 or newer is needed: run make with PYTHON=python3.11")'
	$(PYTHON) -m venv $(VENV)

$(VENV)/.installed-run: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e .
	@touch $@

$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[test,dev]'
	@touch $@ $(VENV)/.installed-run

run: $(VENV)/.installed-run
	$(BIN)/hri-console serve --scene $(SCENE)

demo: $(VENV)/.installed-run
	$(BIN)/hri-console sim demo --scene $(SCENE)

# Browser tests drive Debian's chromium; install it when it is missing and we may (root).
chromium:
	@command -v chromium >/dev/null 2>&1 || { \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	    echo "installing Debian's chromium for the browser tests"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; \
	  else \
	    echo "chromium is missing and this user cannot install it: sudo apt-get install chromium"; \
	  fi; }

test: $(VENV)/.installed-test chromium
	$(BIN)/python -m pytest $(PYTEST_ARGS)

lint: $(VENV)/.installed-test
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

format: $(VENV)/.installed-test
	$(BIN)/ruff check --fix .
	$(BIN)/ruff format .

bench: $(VENV)/.installed-test
	@mkdir -p bench-results
	@for b in benchmarks/*.py; do \
	  name=$$(basename $$b .py); echo "== $$name"; \
	  $(BIN)/python $$b --json bench-results/$$name.json || exit 1; \
	done

clean:
	rm -rf $(VENV) demo-output test-artifacts bench-results .pytest_cache .ruff_cache .mypy_cache
