# Everything runs from a virtual environment that the first target creates (.venv).
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
export MUJOCO_GL ?= egl

.PHONY: setup demo test regress bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

setup: $(STAMP)

## The main job: rehearse a competition event (pick n' stack) in the twin, scored.
demo: setup
	$(BIN)/rexarm rehearse tasks/pick_n_stack.toml --seeds 3

## The test suite (what CI runs).
test: setup
	$(BIN)/python -m pytest -q

## The five events with the built-in controllers, 4 seeds each, on every core.
regress: setup
	$(BIN)/rexarm regress suites/competition.toml --json regress.json --junit regress.xml --markdown regress.md

## Speed and accuracy figures (not tests: they print, they do not assert).
bench: setup
	$(BIN)/python bench/bench_arm.py
	$(BIN)/python bench/model_checks.py
	$(BIN)/python bench/table2_ik.py
	$(BIN)/python bench/bench_bus.py
	$(BIN)/python bench/bench_camera.py
	$(BIN)/python bench/bench_rehearse.py
	$(BIN)/python bench/bench_planning.py
	$(BIN)/python bench/bench_regress.py
	$(BIN)/rexarm calibrate --eval --out /tmp/rexarm_twin_calibration.toml

clean:
	rm -rf $(VENV) build *.egg-info
