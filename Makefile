# sonine: `make paper` reproduces the paper's figures, `make test` runs the tests.
# Each target sets up what it needs itself (a virtual environment in .venv).

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-test
SCALE  ?= quick
OUT    ?= paper-output

.PHONY: all test paper bench validate clean venv docs

all: test

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --upgrade --quiet pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

venv: $(STAMP)

test: $(STAMP)
	$(BIN)/python -m pytest

validate: $(STAMP)
	$(BIN)/python -m pytest -m validate

paper: $(STAMP)
	$(BIN)/sonine paper --scale $(SCALE) --out $(OUT)

# The documentation site into site/, warnings as errors (the test suite builds it too).
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --site-dir site

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_dsmc.py

clean:
	rm -rf $(VENV) build *.egg-info src/*.egg-info .pytest_cache site
