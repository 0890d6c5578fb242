# Two commands set everything up on a fresh clone: `make case1` and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install test case1 case2 lint bench clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	MUJOCO_GL=egl $(BIN)/python -m pytest -q

case1: $(STAMP)
	MUJOCO_GL=egl $(BIN)/vsrun case1

case2: $(STAMP)
	MUJOCO_GL=egl $(BIN)/vsrun case2

lint: $(STAMP)
	$(BIN)/ruff check vsrun tests

bench: $(STAMP)
	$(BIN)/vsrun bench

clean:
	rm -rf $(VENV) build *.egg-info
