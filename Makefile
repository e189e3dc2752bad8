# tether-mc: two commands on a fresh machine --  `make dispersion`  and  `make test`.
PY      ?= python3
VENV    ?= .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
N       ?= 500
SPEC    ?= dispersions/default.toml
JOBS    ?= 2
NAME    ?= default
PYTEST_ARGS ?=

.PHONY: venv test test-all nominal simulate dispersion ci-dispersion clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[test]'
	touch $(STAMP)

venv: $(STAMP)

test: $(STAMP)
	$(BIN)/python -m pytest -q $(PYTEST_ARGS)

test-all: $(STAMP)
	$(BIN)/python -m pytest -q -m '' $(PYTEST_ARGS)

nominal: $(STAMP)
	$(BIN)/mc nominal --case paper_table --out runs/nominal_program.parquet

simulate: $(STAMP)
	$(BIN)/mc simulate --case nominal --out runs/simulate_nominal.parquet

dispersion: $(STAMP)
	$(BIN)/mc run $(SPEC) -n $(N) --out runs/$(NAME) --jobs $(JOBS) --resume

clean:
	rm -rf runs reports/*/ .pytest_cache
