# vsmpc: `make run` sets up .venv and runs the paper's scenario; `make test` runs ruff, mypy, pytest.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP_RUN := $(VENV)/.stamp-run
STAMP_DEV := $(VENV)/.stamp-dev
STAMP_DOCS := $(VENV)/.stamp-docs

.PHONY: run test test-slow bench figures lint clean docs test-lowest

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP_RUN): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	touch $@

$(STAMP_DEV): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[dev,dask]'
	touch $@ $(STAMP_RUN)

run: $(STAMP_RUN)
	$(BIN)/vsmpc run --out runs/paper --force

# the team's inner loop (under 4 minutes): every test but the long ones, which CI runs too (make test-slow),
# on two processes (pytest-xdist; the machines here have two cores)
test: $(STAMP_DEV)
	$(BIN)/ruff check src tests benchmarks studies examples docs
	$(BIN)/mypy
	$(BIN)/python -m pytest -q -m "not slow" -n 2

# the long tests (the wheel in a fresh venv, COBYLA at N = 22, the large property profile, ...): CI runs them
test-slow: $(STAMP_DEV)
	$(BIN)/python -m pytest -q -m slow

$(STAMP_DOCS): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[dev,dask,docs]'
	touch $@ $(STAMP_DEV) $(STAMP_RUN)

# the documentation site: API reference from the docstrings, tutorials executed (docs/_build/html)
docs: $(STAMP_DOCS)
	$(BIN)/python -m sphinx -b html -q docs docs/_build/html

# the tests against the lowest declared versions (constraints-lowest.txt), in a venv of their own
LOWEST := .venv-lowest
test-lowest:
	$(PYTHON) -m venv $(LOWEST)
	$(LOWEST)/bin/python -m pip install --quiet --upgrade pip
	$(LOWEST)/bin/python -m pip install --quiet -c constraints-lowest.txt -e '.[dev,dask]'
	$(LOWEST)/bin/python -m pytest -q -p no:cacheprovider

bench: $(STAMP_DEV)
	$(BIN)/python benchmarks/run_all.py

lint: $(STAMP_DEV)
	$(BIN)/ruff check src tests benchmarks studies examples docs
	$(BIN)/mypy

clean:
	rm -rf $(VENV) .venv-lowest runs .pytest_cache .mypy_cache .ruff_cache docs/_build docs/generated docs/sg_execution_times.rst
