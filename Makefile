# Quick start: `make demo` runs the main job, `make test` runs the tests.
PY ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
# the test suite runs in this many processes (pytest-xdist); 2 is the CI machine's cores
TEST_WORKERS ?= 2

.PHONY: demo test lint format clean

$(VENV)/.base: pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e .
	touch $@

$(VENV)/.test: $(VENV)/.base
	$(BIN)/python -m pip install -q -e '.[test]'
	$(BIN)/python -m pip install -q -e '.[cholmod]' || echo "CHOLMOD not installed (scikit-sparse needs libsuitesparse-dev): deformation transfer uses scipy's sparse LU, and its CHOLMOD tests are skipped"
	touch $@

demo: $(VENV)/.base
	$(BIN)/gem3d demo

test: $(VENV)/.test
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS)

lint: $(VENV)/.test
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/lint-imports

format: $(VENV)/.test
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

clean:
	rm -rf $(VENV) build *.egg-info demo-output
