# qd-grasp: every target runs inside .venv/, created by `make setup`.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

ROBOT ?= kuka_wsg50
OBJECT ?= power_drill
METHOD ?= me_scs
# Evaluations; empty: the robot YAML's default_budget (5000 where it has none).
BUDGET ?=
WORKERS ?= 2
SEED ?= 0
RUN_DIR ?= runs/$(ROBOT)/$(notdir $(basename $(OBJECT)))
# More `pipeline dataset` flags, e.g. ARGS=--extend to grow a finished run to a larger BUDGET.
ARGS ?=
# `make sweep`: OBJECTS is comma-separated catalogue names, all, a folder or glob of meshes, or a
# YAML list; the sweep folder is SWEEP_OUT.
OBJECTS ?=
SWEEP_OUT ?= runs/sweep/$(ROBOT)
# Offline asset mirror: the developers' and CI's ../shared/assets when present; otherwise the
# official YCB archives are downloaded (checksum-pinned) into the cache.
ifneq ($(wildcard ../shared/assets),)
export QDGRASP_ASSETS ?= $(abspath ../shared/assets)
endif

.PHONY: setup test test-fast lint dataset sweep robot-check nightly nightly-tiny bench difficulty-sanity clean

setup: $(STAMP)

# Reinstall only when the dependency lists changed (the stamp is newer than them otherwise).
$(STAMP): pyproject.toml requirements-nodeps.txt
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[dev]"
	$(PY) -m pip install --quiet --no-deps -r requirements-nodeps.txt
	touch $(STAMP)

# Two pytest workers (pytest-xdist), one test file each at a time: the machine's 2 cores.
TEST_WORKERS ?= 2
test: $(STAMP)
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile --durations=15

# The inner loop: everything but the real-physics end-to-end tests (marked slow), about a minute.
test-fast: $(STAMP)
	$(PY) -m pytest -q -m "not slow" -n $(TEST_WORKERS) --dist loadfile

lint: $(STAMP)
	$(VENV)/bin/ruff check .

dataset: $(STAMP)
	$(PY) -m pipeline dataset --robot $(ROBOT) --object $(OBJECT) --method $(METHOD) \
		$(if $(BUDGET),--budget $(BUDGET)) --workers $(WORKERS) --seed $(SEED) --run-dir $(RUN_DIR) \
		$(ARGS)

# The dataset path over many objects, WORKERS objects at a time on a local Dask cluster;
# resumable (rerun it: finished objects are not run again). Index: $(SWEEP_OUT)/README.md.
sweep: $(STAMP)
	$(if $(OBJECTS),,$(error give OBJECTS=, e.g. make sweep OBJECTS=mug,banana or OBJECTS=all))
	$(PY) -m pipeline sweep --robot $(ROBOT) --objects '$(OBJECTS)' --out $(SWEEP_OUT) \
		--method $(METHOD) $(if $(BUDGET),--budget $(BUDGET)) --workers $(WORKERS) --seed $(SEED) \
		$(ARGS)

# A robot description measured in simulation before a search (ROBOT: a name or a .yaml path);
# exits 1 when a check fails. Writes runs/robot-check/<robot>/robot_check.png and .json
# (ARGS="--out DIR" elsewhere).
robot-check: $(STAMP)
	$(PY) -m pipeline robot-check $(ROBOT) $(ARGS)

# Small-budget regeneration of every domain; fails on a regression (configs/nightly.yaml).
nightly: $(STAMP)
	$(PY) scripts/nightly.py --workers $(WORKERS)

# The whole path on one domain in a few minutes (CI): proves every stage and format runs.
nightly-tiny: $(STAMP)
	$(PY) scripts/nightly.py --only kuka_wsg50:power_drill --budget 40 --n-ed 20 \
		--min-validated-grasps 0 --executor processes --workers $(WORKERS) \
		--out runs/nightly-tiny \
		--datasets datasets/nightly-tiny

bench: $(STAMP)
	$(PY) -m benchmarks.bench_eval

difficulty-sanity: $(STAMP)
	$(PY) -m benchmarks.difficulty_sanity

clean:
	rm -rf runs .pytest_cache
