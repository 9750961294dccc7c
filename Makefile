# sonine: `make paper` reproduces the paper's figures, `make test` runs the tests.
# Each target sets up what it needs itself (a virtual environment in .venv).

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-test
DOCS_STAMP := $(VENV)/.installed-docs
SCALE  ?= quick
OUT    ?= paper-output
# The test suite runs on every core (pytest-xdist); TEST_WORKERS=0 runs it in one process.
TEST_WORKERS ?= auto

.PHONY: all test paper bench validate clean venv docs docs-serve

all: test

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --upgrade --quiet pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

venv: $(STAMP)

test: $(STAMP)
	$(BIN)/python -m pytest -n $(TEST_WORKERS) --dist loadgroup

validate: $(STAMP)
	$(BIN)/python -m pytest -m validate

paper: $(STAMP)
	$(BIN)/sonine paper --scale $(SCALE) --out $(OUT)

# The documentation site into site/, warnings as errors (the test suite builds it too).
# It installs only the docs extra, under a stamp of its own (the test extra includes the docs extra).
$(DOCS_STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[docs]'
	touch $(DOCS_STAMP)

docs: $(DOCS_STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --site-dir site

# The site over http://127.0.0.1:8000, with its search (a file:// page cannot run it).
docs-serve: $(DOCS_STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs serve

# BASE=REV also times the engine against the commit REV (a git worktree), side by side; BIG=1 adds the
# parallel backend's table at N = 1e7, 2e7 and the peak memory of a parallel run at N = 2e7.
bench: $(STAMP)
	$(BIN)/python benchmarks/bench_dsmc.py $(if $(BASE),--base $(BASE)) $(if $(BIG),--big)

clean:
	rm -rf $(VENV) build *.egg-info src/*.egg-info .pytest_cache site
