# Two set-up commands for a fresh machine with only python3:
#   make run    install, then serve the simulated robot (dashboard + REST)
#   make test   install, lint, then run the whole test suite (what CI runs)
#   make lint   ruff (lint + format check) and mypy only
#   make results  rerun every figure of the README's measured section and rewrite it (~3 h 40 min)
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
export MUJOCO_GL ?= egl

.PHONY: install run lint test system-deps results

$(BIN)/python:
	$(PY) -m venv $(VENV)

install: $(BIN)/python
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -r requirements.lock
	$(BIN)/python -m pip install -q --no-deps -e .

# Mesa EGL for MuJoCo's offscreen renderer and Chromium for the browser tests (Debian).
system-deps:
	@./.ci/system-deps

run: system-deps install
	$(BIN)/hexroad serve

lint: install
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

# Both cores; --dist loadgroup hands tests out one by one (the closed-loop simulator tests take
# minutes each, so file-level scheduling would leave a core idle) and keeps each xdist_group on one
# worker; tests/conftest.py puts the slow modules first so the long runs start at once.
test: system-deps install lint
	$(BIN)/python -m pytest -q -n 2 --dist loadgroup

# Every recipe of `hexroad bench all` (server/results/recipes.py) in turn, each as the command the
# README names; results/<recipe>.json keeps each output, then the README's table is rewritten.
# ONLY=walk,vision (or SKIP=roads,...) to rerun some; `$(BIN)/hexroad bench all --list` lists them.
results: system-deps install
	$(BIN)/hexroad bench all $(if $(ONLY),--only $(ONLY)) $(if $(SKIP),--skip $(SKIP))
