# `make test`: create the virtual environment (Python 3.12 from .python-version) and run the test suite.
# `make demo`: create it and run the main job (MetaWorld demos -> lerobot-train -> lerobot-eval), CPU-sized.
PYTHON ?= python
VENV ?= .venv
BIN := $(VENV)/bin
# Test workers (pytest-xdist), one torch thread each: most of the suite's time is single-threaded process start-up of
# the CLI end-to-end tests, so two workers on CI's two cores roughly halve it.
TEST_WORKERS ?= 2

$(BIN)/activate: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet --no-cache-dir -e '.[test]'
	touch $(BIN)/activate

.PHONY: setup test demo
setup: $(BIN)/activate

test: setup
	HF_HUB_OFFLINE=1 MUJOCO_GL=egl OMP_NUM_THREADS=1 $(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist worksteal \
		--durations=10 tests

demo: setup
	PATH=$(abspath $(BIN)):$$PATH HF_HUB_OFFLINE=1 MUJOCO_GL=egl bash examples/main_job.sh
