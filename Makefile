# rtcore: two commands on a fresh machine: `make run` and `make test`.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
TSTAMP  := $(VENV)/.installed-test
# numba's on-disk cache: rtcore/contracts/kernels.py puts it in $NUMBA_CACHE_DIR (else <venv>/numba-cache);
# set here so make targets and CI share one cache.
export NUMBA_CACHE_DIR ?= $(CURDIR)/.venv/numba-cache

.PHONY: run test lint bench figures venv clean mutation

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -q -e .
	touch $@

$(TSTAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -q -e ".[test]"
	touch $(STAMP) $@

venv: $(STAMP)

run: $(STAMP)
	$(BIN)/rtcore run $(ARGS)

lint: $(TSTAMP)
	$(BIN)/ruff check .

test: $(TSTAMP) lint
	$(BIN)/python -m pytest -n 2 -q $(PYTEST_ARGS)

# mutation testing (tools/mutation.py, cosmic-ray): each module against its own tests, cheapest
# first, in copies of the tree under .mutation/; results and survivors in docs/mutation.md.
# MUTATION_ARGS: e.g. --only rtcore/commands.py --budget-min 60 --no-jit-modules
mutation: $(TSTAMP)
	$(BIN)/python tools/mutation.py $(MUTATION_ARGS)

bench: $(TSTAMP)
	$(BIN)/python benchmarks/filter_bench.py

figures: $(STAMP)  ## the seed's chapter-1 figures into runs/filter_demo/
	$(BIN)/rtcore filter-demo

clean:
	rm -rf $(VENV) runs .pytest_cache .mutation
