# dlonid: `make all` reproduces the study on a fresh clone; `make test` runs the tests.
# STUDY selects the study NAME (dlonid/configs/study/$(STUDY).yaml, or a path) (default: paper); outputs go to data/$(STUDY)/.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STUDY ?= paper
WORK := data/$(STUDY)
INSTALLED := $(VENV)/.installed
# JOBS=n: worker processes of collect, fit-maps and run-install (default: each study's own
# `jobs`); their outputs do not depend on it. fit-maps takes at most 2 (one per network: with
# more, trials of one study run at once and the result depends on timing).
JOBS ?=
JOBS_OPT := $(if $(JOBS),--jobs $(JOBS),)
MAPS_JOBS_OPT := $(if $(JOBS),--jobs $(shell j=$(JOBS); echo $$(( j > 2 ? 2 : j ))),)

.PHONY: all smoke install test test-slow lint bench clean collect show eval-composite fit-maps fit-sindy \
	run-install report stamps FORCE
.DELETE_ON_ERROR:

# The pipeline: collect -> fit-maps -> fit-sindy -> eval-composite -> run-install -> report, as
# file targets (each stage's last-written file). A stage re-runs when an upstream artifact, its
# code, or the part of the config it reads changes: that part's SHA-256 is kept in
# $(STAMPS)/<stage>.sha256, rewritten only when it changes (`dlonid config-hash`), so an edit
# to the study file re-runs exactly the stages whose settings changed. Safe with `make -j`.
STAMPS := $(WORK)/.stamps
STAGE_STAMPS := $(addprefix $(STAMPS)/,collect.sha256 fit-maps.sha256 fit-sindy.sha256 \
	eval-composite.sha256 run-install.sha256)
REPORT := reports/$(STUDY)/index.html

all: $(REPORT)

smoke:
	$(MAKE) all STUDY=smoke

# The virtual environment. torch is pinned: on these machines 2.13.0 is a CPU wheel on disk,
# while an unpinned torch would pull a CUDA build of several GB. --no-compile: pip would
# byte-compile all ~13 000 modules (~25 s CPU); Python compiles the ~2 300 a run imports on first
# use instead (~5 s, once; docs/notes/2026-12-24-speed.md).
$(INSTALLED): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q --no-compile torch==2.13.0
	$(BIN)/python -m pip install -q --no-compile -e '.[models,dev]'
	touch $@

install: $(INSTALLED)

# The stage stamps: one run of `dlonid config-hash` (every make) rewrites a stamp only when its
# hash changed; a new stamp whose stage output already records that config is dated to the
# epoch, so existing outputs are adopted rather than re-made.
# It also writes $(STAMPS)/needs.mk, the edges that depend on the study: run-install follows
# the stages that make its models' artifacts (fit-sindy when install.models has sindy; the
# registry's ModelSpec.stage). Make remakes an included file before anything else, and
# restarts only when its text changed, so these edges hold from a fresh clone and under -j.
# Goals that run no stage do not include it (`make clean` builds no venv to compute it).
NEEDS := $(STAMPS)/needs.mk
$(STAGE_STAMPS) $(NEEDS) &: $(INSTALLED) FORCE
	@$(BIN)/dlonid -q config-hash --study $(STUDY) --workdir $(WORK) --write-stamps

ifneq ($(filter-out install test test-slow lint bench clean show smoke,$(or $(MAKECMDGOALS),all)),)
include $(NEEDS)
endif

stamps: $(STAGE_STAMPS)

# Stage 1: simulation -> dataset. Re-runs when the seed, the DLON (its contents), sim or collect
# settings (not collect.jobs) or the simulator change.
$(WORK)/dataset.h5: $(STAMPS)/collect.sha256 $(wildcard dlonid/sim/*.py) dlonid/collect.py
	$(BIN)/dlonid collect --study $(STUDY) $(JOBS_OPT)

collect: $(WORK)/dataset.h5

# Stage: output map ĥ and its inverse Ĥ (MLPs tuned by Optuna) -> Table I rows 1-3. The Optuna
# storage in maps/ makes an interrupted run resume.
$(WORK)/maps/metrics.json: $(WORK)/dataset.h5 $(STAMPS)/fit-maps.sha256 \
		$(wildcard dlonid/maps/*.py)
	$(BIN)/dlonid fit-maps --study $(STUDY) $(MAPS_JOBS_OPT)

fit-maps: $(WORK)/maps/metrics.json

# Stage: sparse polynomial output dynamics (SINDy) and the rigid-body term -> Table I row 4.
# The Optuna storage in sindy/ makes an interrupted run resume.
$(WORK)/sindy/metrics.json: $(WORK)/dataset.h5 $(STAMPS)/fit-sindy.sha256 \
		$(wildcard dlonid/sindy/*.py)
	$(BIN)/dlonid fit-sindy --study $(STUDY)

fit-sindy: $(WORK)/sindy/metrics.json

# Stage: rigid / least-squares / composite output models open loop -> Table II, with the
# fitted SINDy model's row (so it follows fit-sindy).
$(WORK)/composite/metrics.json: $(WORK)/dataset.h5 $(WORK)/sindy/metrics.json \
		$(STAMPS)/eval-composite.sha256 $(wildcard dlonid/models/*.py) \
		$(wildcard dlonid/evaluate/*.py)
	$(BIN)/dlonid eval-composite --study $(STUDY)

eval-composite: $(WORK)/composite/metrics.json

# Stage: Install-DLON with the TM-MPC on every problem x model -> Table III. Needs no dataset
# (the controller learns online); re-runs when the seed, sim, install settings or a problem
# file (or its DLON) change, and, with a model that reads an artifact (the offline SINDy
# model), after the stage that makes it (needs.mk, above).
$(WORK)/install/metrics.json: $(STAMPS)/run-install.sha256 $(wildcard dlonid/control/*.py) \
		$(wildcard dlonid/models/*.py) $(wildcard dlonid/sim/*.py)
	$(BIN)/dlonid run-install --study $(STUDY) $(JOBS_OPT)

run-install: $(WORK)/install/metrics.json

# The report: one self-contained page from every stage's artifacts (+ one CSV per table).
$(REPORT): $(WORK)/dataset.h5 $(WORK)/maps/metrics.json $(WORK)/sindy/metrics.json \
		$(WORK)/composite/metrics.json $(WORK)/install/metrics.json \
		$(wildcard dlonid/report/*.py) $(wildcard dlonid/report/templates/*) \
		$(wildcard bench/results/*.json)
	$(BIN)/dlonid report --study $(STUDY) --workdir $(WORK) --out $@

report: $(REPORT)

show: $(INSTALLED)
	$(BIN)/dlonid show --study $(STUDY)

# Several stage tests read the smoke study's dataset: the test session makes it once in a
# temporary folder (tests/conftest.py), so the tests never depend on what data/ holds.
test: $(INSTALLED)
	OPENBLAS_NUM_THREADS=1 $(BIN)/python -m pytest -q -m "not slow"

test-slow: $(INSTALLED)
	OPENBLAS_NUM_THREADS=1 $(BIN)/python -m pytest -q -m slow

# ruff, then mypy on dlonid/ ([tool.mypy] in pyproject.toml: the pydantic plugin, stubs for
# pandas, scipy and PyYAML); either failing fails the target, and so CI (.ci/run).
lint: $(INSTALLED)
	$(BIN)/ruff check .
	$(BIN)/mypy dlonid

# The benchmarks. Those that write results (bench/results/<name>.json, docs/formats.md#bench)
# are gathered into one page of ratios, reports/bench/index.html; `dlonid report` adds the
# same section to a study's report when results exist.
bench: $(INSTALLED)
	OPENBLAS_NUM_THREADS=1 $(BIN)/python bench/bench_sim.py
	OPENBLAS_NUM_THREADS=1 $(BIN)/python bench/bench_collect.py
	OPENBLAS_NUM_THREADS=1 $(BIN)/python bench/bench_maps.py
	OPENBLAS_NUM_THREADS=1 $(BIN)/python bench/bench_sindy.py
	OPENBLAS_NUM_THREADS=1 $(BIN)/python bench/bench_models.py
	OPENBLAS_NUM_THREADS=1 $(BIN)/python bench/bench_mpc.py
	OPENBLAS_NUM_THREADS=1 $(BIN)/python bench/bench_mpc_scaling.py
	$(BIN)/python bench/page.py --results bench/results --out reports/bench/index.html

clean:
	rm -rf $(WORK) reports/$(STUDY)
