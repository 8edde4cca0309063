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

.PHONY: all smoke install test test-slow lint bench clean collect show
.DELETE_ON_ERROR:

all: $(WORK)/dataset.h5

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

clean:
	rm -rf $(WORK) reports/$(STUDY)
