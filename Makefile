# rtcore: two commands on a fresh machine: `make run` and `make test`.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
TSTAMP  := $(VENV)/.installed-test
# numba's on-disk cache: rtcore/contracts/kernels.py puts it in <venv>/numba-cache (or $NUMBA_CACHE_DIR),
# the same for make, the installed rtcore, the tests and the benchmarks. `rtcore warm` fills it once
# per source version (a marker in the cache), so the first command after set-up is warm.

.PHONY: run test lint bench figures experiments venv clean warm mutation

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

warm: $(STAMP)  ## compile every kernel of the shipped configs into the cache (once per source version)
	$(BIN)/rtcore warm

run: warm
	$(BIN)/rtcore run $(ARGS)

lint: $(TSTAMP)
	$(BIN)/ruff check .

test: $(TSTAMP) lint
	$(BIN)/rtcore warm
	$(BIN)/python -m pytest -n 2 -q $(PYTEST_ARGS)

# mutation testing (tests/mutation_run.py, cosmic-ray): each module against its own tests, cheapest
# first, in copies of the tree under .mutation/; results and survivors in docs/mutation.md.
# MUTATION_ARGS: e.g. --only rtcore/commands.py --budget-min 60 --no-jit-modules
mutation: $(TSTAMP)
	$(BIN)/python tests/mutation_run.py $(MUTATION_ARGS)

bench: $(TSTAMP)
	$(BIN)/python benchmarks/filter_bench.py

# every results table under docs/ from the scripts that make it (tens of minutes on 2 cores); each
# table sits between BEGIN/END markers, stamped with its command (benchmarks/docs_block.py), and
# tests/test_docs_tables.py re-runs the cheap ones and fails when a table disagrees with the code
experiments: $(TSTAMP)  ## regenerate every results table under docs/
	$(BIN)/python benchmarks/quanser_experiments.py --docs
	$(BIN)/python benchmarks/toppra_compare.py --docs
	$(BIN)/python benchmarks/comau_experiments.py --out runs/comau --docs --elastic
	$(BIN)/python benchmarks/sas_experiments.py --out runs/sas --docs
	$(BIN)/python benchmarks/hybrid_robustness.py --docs
	$(BIN)/python benchmarks/future_work.py --section all --docs

figures: $(STAMP)  ## the seed's chapter-1 figures into runs/filter_demo/
	$(BIN)/rtcore filter-demo

clean:
	rm -rf $(VENV) runs .pytest_cache .mutation
