# dlonid: `make all` reproduces the study on a fresh clone; `make test` runs the tests.
# STUDY selects configs/study/$(STUDY).yaml (default: paper); outputs go to data/$(STUDY)/.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STUDY ?= paper
WORK := data/$(STUDY)
INSTALLED := $(VENV)/.installed
JOBS ?=
JOBS_OPT := $(if $(JOBS),--jobs $(JOBS),)

.PHONY: all smoke install test test-slow lint bench clean collect show eval-composite fit-maps fit-sindy
.DELETE_ON_ERROR:

all: $(WORK)/dataset.h5 $(WORK)/sindy/metrics.json $(WORK)/composite/metrics.json \
	$(WORK)/maps/metrics.json

smoke:
	$(MAKE) all STUDY=smoke

# The virtual environment. torch is pinned: on these machines 2.13.0 is a CPU wheel on disk,
# while an unpinned torch would pull a CUDA build of several GB.
$(INSTALLED): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q torch==2.13.0
	$(BIN)/python -m pip install -q -e '.[models,dev]'
	touch $@

install: $(INSTALLED)

# Stage 1: simulation -> dataset. Re-runs when the study, a DLON or the simulator changes.
$(WORK)/dataset.h5: $(INSTALLED) configs/study/$(STUDY).yaml $(wildcard configs/dlon/*.yaml) \
		$(wildcard dlonid/sim/*.py) dlonid/collect.py
	$(BIN)/dlonid collect --study $(STUDY) $(JOBS_OPT)

collect: $(WORK)/dataset.h5

# Stage: output map ĥ and its inverse Ĥ (MLPs tuned by Optuna) -> Table I rows 1-3. The Optuna
# storage in maps/ makes an interrupted run resume.
$(WORK)/maps/metrics.json: $(WORK)/dataset.h5 configs/study/$(STUDY).yaml \
		$(wildcard dlonid/maps/*.py)
	$(BIN)/dlonid fit-maps --study $(STUDY) $(JOBS_OPT)

fit-maps: $(WORK)/maps/metrics.json

# Stage: sparse polynomial output dynamics (SINDy) and the rigid-body term -> Table I row 4.
# The Optuna storage in sindy/ makes an interrupted run resume.
$(WORK)/sindy/metrics.json: $(WORK)/dataset.h5 configs/study/$(STUDY).yaml \
		$(wildcard dlonid/sindy/*.py)
	$(BIN)/dlonid fit-sindy --study $(STUDY)

fit-sindy: $(WORK)/sindy/metrics.json

# Stage: rigid / least-squares / composite output models open loop -> Table II. The SINDy row
# is added when sindy/ exists (a wildcard, evaluated when make starts).
$(WORK)/composite/metrics.json: $(WORK)/dataset.h5 configs/study/$(STUDY).yaml dlonid/config.py \
		$(wildcard dlonid/models/*.py) $(wildcard dlonid/evaluate/*.py) \
		$(wildcard $(WORK)/sindy/metrics.json)
	$(BIN)/dlonid eval-composite --study $(STUDY)

eval-composite: $(WORK)/composite/metrics.json

show: $(INSTALLED)
	$(BIN)/dlonid show --study $(STUDY)

test: $(INSTALLED)
	OPENBLAS_NUM_THREADS=1 $(BIN)/python -m pytest -q -m "not slow"

test-slow: $(INSTALLED)
	OPENBLAS_NUM_THREADS=1 $(BIN)/python -m pytest -q -m slow

lint: $(INSTALLED)
	$(BIN)/ruff check .

bench: $(INSTALLED)
	OPENBLAS_NUM_THREADS=1 $(BIN)/python bench/bench_sim.py
	OPENBLAS_NUM_THREADS=1 $(BIN)/python bench/bench_collect.py
	OPENBLAS_NUM_THREADS=1 $(BIN)/python bench/bench_maps.py
	OPENBLAS_NUM_THREADS=1 $(BIN)/python bench/bench_sindy.py

clean:
	rm -rf $(WORK) reports/$(STUDY)
