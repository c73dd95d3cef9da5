# `make test`: create the virtual environment (Python 3.12 from .python-version) and run the test suite.
# `make demo`: create it and run the main job (MetaWorld demos -> lerobot-train -> lerobot-eval), CPU-sized.
PYTHON ?= python
VENV ?= .venv
BIN := $(VENV)/bin

$(BIN)/activate: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet --no-cache-dir -e '.[test]'
	touch $(BIN)/activate

.PHONY: setup test demo
setup: $(BIN)/activate

test: setup
	HF_HUB_OFFLINE=1 MUJOCO_GL=egl $(BIN)/python -m pytest -q --durations=10 tests

demo: setup
	PATH=$(abspath $(BIN)):$$PATH HF_HUB_OFFLINE=1 MUJOCO_GL=egl bash examples/main_job.sh
