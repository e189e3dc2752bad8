# tether-mc: two commands on a fresh machine --  `make dispersion`  and  `make test`.
PY      ?= python3
VENV    ?= .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
N       ?= 500
PIPELINE ?= pipelines/dispersion.toml
SPEC    ?=
JOBS    ?= 2
NAME    ?=
SEED    ?=
BASE    ?=
PYTEST_ARGS ?=

.PHONY: venv lint test test-all nominal simulate dispersion ci-dispersion sensitivity clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[test]'
	@echo "warming the numba cache: compiling the simulator's kernels once (86 s of CPU measured, one core)"
	$(BIN)/mc -q simulate --case nominal --set t_end_s=60 --set t_e_s=30 > /dev/null
	touch $(STAMP)

venv: $(STAMP)

# Ruff (pyproject.toml [tool.ruff]): the whole tree is linted and held to `ruff format`.
lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

test: $(STAMP)
	$(BIN)/python -m pytest -q $(PYTEST_ARGS)

test-all: $(STAMP)
	$(BIN)/python -m pytest -q -m '' $(PYTEST_ARGS)

nominal: $(STAMP)
	$(BIN)/mc nominal --case paper_table --out runs/nominal_program.parquet

simulate: $(STAMP)
	$(BIN)/mc simulate --case nominal --out runs/simulate_nominal.parquet

# make turns any failing recipe into its own exit status 2, so a FAIL (1) could not be told from broken
# input (2) by make's status.  The pipeline's own code is therefore printed as the recipe's last line
# ("mc pipeline exited N: ..."); scripts that gate on it call `$(BIN)/mc pipeline ...` directly, as
# .ci/run does (README, "Exit codes").
VERDICT = case $$rc in 0) echo PASS;; 1) echo "not a PASS (FAIL or INCONCLUSIVE)";; \
          2) echo "broken input";; *) echo "interrupted or crashed";; esac

# The main job: run -> report -> check (pipelines/dispersion.toml).  The default spec flies the shipped
# `deployable` design; BASE=nominal flies the same scatter around the paper's unclamped reel (4.5).
# Your own mission: `mc init DIR`, then `make dispersion PIPELINE=DIR/pipeline.toml`.  SPEC, SEED, NAME and
# BASE override the pipeline's own only when given (the shipped one: dispersions/default.toml, 20230501,
# default); paths given here are relative to the current folder, those in the pipeline to its file.
# FIDELITY=1 enables the [fidelity] stage: the failing runs and 200 passing ones re-flown with tether mass.
dispersion: $(STAMP)
	@$(BIN)/mc pipeline $(PIPELINE) --set run.n=$(N) --set run.jobs=$(JOBS) \
	    $(if $(SPEC),--set run.spec=$(SPEC)) $(if $(SEED),--set run.seed=$(SEED)) \
	    $(if $(NAME),--set name=$(NAME)) $(if $(BASE),--set run.base=$(BASE)) \
	    $(if $(FIDELITY),--set fidelity.enabled=true); rc=$$?; \
	echo "mc pipeline exited $$rc: $$($(VERDICT))"; exit $$rc

# CI's regression gate on the default design (pipelines/ci.toml).
ci-dispersion: $(STAMP)
	@$(BIN)/mc pipeline pipelines/ci.toml --set run.jobs=$(JOBS); rc=$$?; \
	echo "mc pipeline exited $$rc: $$($(VERDICT))"; exit $$rc

# A Saltelli campaign and its variance-based sensitivity: SCREENING ONLY.  64 base samples = 2048 runs
# (847 s with --jobs 2 on 2 shared cores); +-0.1 on the top Sobol indices would need far more, and on
# dispersions/default.toml no N fixes it (a rare stick-slip regime owns the variance: docs/STATISTICS.md,
# "Sensitivity analysis").  mc sensitivity prints each output's status and flags.
sensitivity: $(STAMP)
	@echo "make sensitivity: screening only (64 base samples, 2048 runs); see the status line of each Sobol table"
	$(BIN)/mc run $(or $(SPEC),dispersions/default.toml) -n 64 --design saltelli --out runs/sensitivity --jobs $(JOBS) --resume
	$(BIN)/mc sensitivity runs/sensitivity
	$(BIN)/mc report runs/sensitivity --out reports/sensitivity

clean:
	rm -rf runs reports/*/ .pytest_cache
