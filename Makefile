# Two commands (README quickstart): `make demo` and `make test`. Both set up .venv first.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup demo test lint clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --upgrade pip
	# CPU torch first: the range in pyproject.toml accepts it, so no CUDA build is pulled.
	$(BIN)/pip install torch==2.13.0
	$(BIN)/pip install -e '.[dev]'
	touch $(STAMP)

setup: $(STAMP)

demo: $(STAMP)
	@echo "demo: 20 s of CPG walking, then runs/walk.mp4 (600 frames, a few minutes on a CPU; progress below)"
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/cns walk --seconds 20 --video runs/walk.mp4 --gait-plot runs/walk_gait.png

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/lint-imports
	$(BIN)/mypy
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) build *.egg-info
