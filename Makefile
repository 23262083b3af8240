# Two commands (README quickstart): `make demo` and `make test`. Both set up .venv first.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup lock demo test lint clean

LOCK := requirements.lock
# pip-compile's options for `make lock`: the hashes of every file, pip and setuptools pinned too, no index or
# find-links of the machine that ran it. Add e.g. LOCK_ARGS='--upgrade-package mujoco' to move one pin.
LOCK_ARGS ?=
PIP_COMPILE := $(BIN)/pip-compile --generate-hashes --allow-unsafe --extra dev --strip-extras \
	--no-emit-index-url --no-emit-find-links --no-emit-trusted-host

$(STAMP): pyproject.toml $(LOCK)
	$(PY) -m venv $(VENV)
	# Exactly the locked versions, each file checked against its hash; torch is the CPU wheel 2.13.0+cpu.
	$(BIN)/pip install --require-hashes -r $(LOCK)
	$(BIN)/pip install --no-deps --no-build-isolation -e .
	$(BIN)/pip check
	touch $(STAMP)

setup: $(STAMP)

# Rewrites requirements.lock from pyproject.toml, keeping every pin that still fits (README "Locked install").
lock:
	test -x $(BIN)/pip-compile || { $(PY) -m venv $(VENV) && $(BIN)/pip install 'pip-tools>=7.7,<8'; }
	$(PIP_COMPILE) $(LOCK_ARGS) --output-file=$(LOCK) pyproject.toml

# The whole stack on the bus (README "Demo"): the depth-image student crosses alley level 5, recorded; the recording
# rendered to runs/demo.mp4 (third-person view, the depth image inset); the summary. The CPG-only walk: cns walk.
demo: $(STAMP)
	@echo "demo: the student crosses alley level 5 on the bus (about 1 min), then runs/demo.mp4 renders (a few min on a CPU)"
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/cns demo

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/lint-imports
	$(BIN)/mypy
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) build *.egg-info
