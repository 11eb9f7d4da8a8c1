# Two set-up commands for a fresh machine with only python3:
#   make run    install, then serve the simulated robot (dashboard + REST)
#   make test   install, then run the whole test suite
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
export MUJOCO_GL ?= egl

.PHONY: install run test system-deps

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

test: system-deps install
	$(BIN)/python -m pytest -q
