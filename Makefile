# Two commands set everything up on a fresh clone: `make case1` and `make test`.
# The environment is installed from uv.lock (exact versions of every package, direct and transitive);
# `make lock` re-resolves it to the newest versions pyproject.toml allows, `make test-latest` tries them.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
UV_VERSION := 0.13.15
UV := $(BIN)/uv
STAMP := $(VENV)/.installed
export UV_PROJECT_ENVIRONMENT := $(abspath $(VENV))
export MUJOCO_GL ?= egl

.PHONY: install test test-portable test-latest lock case1 case2 lint bench clean

# Bootstrap from a bare python3: a venv holding the pinned uv, then uv installs the locked set into it
# (--inexact keeps pip and uv themselves). Bytecode is compiled at install, for the libraries and vsrun's
# own (editable) sources: where Python may not write __pycache__ (PYTHONDONTWRITEBYTECODE, a read-only
# tree) every process, each sweep or campaign worker included, would otherwise recompile numba, pandas,
# matplotlib... from source (docs/performance.md measures it).
$(STAMP): pyproject.toml setup.py uv.lock Makefile
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check uv==$(UV_VERSION)
	$(UV) sync --frozen --inexact --extra dev --quiet --compile-bytecode
	$(BIN)/python -m compileall -q vsrun > /dev/null
	$(BIN)/python -m vsrun.jit --warm
	touch $(STAMP)

install: $(STAMP)

# The suite is spread over the machine's cores (pytest-xdist; a file marked xdist_group stays on one worker);
# `PYTEST_WORKERS=0` runs it in one process.
PYTEST_WORKERS ?= auto
test: $(STAMP)
	$(BIN)/python -m pytest -q -n $(PYTEST_WORKERS) --dist loadgroup

# Other CPUs, emulated: numpy's SIMD kernels limited as on a CPU without AVX-512, then without AVX2/FMA3
# either (docs/portability.md). The golden values hold within their stated tolerances, reruns stay
# bit-identical. OpenBLAS's own environment variables are left as the machine sets them. Called by .ci/run.
PORTABLE_TESTS := tests/test_golden.py tests/test_determinism.py tests/test_distance.py
test-portable: $(STAMP)
	NPY_DISABLE_CPU_FEATURES="X86_V4" $(BIN)/python -m pytest -q -n $(PYTEST_WORKERS) --dist loadgroup $(PORTABLE_TESTS)
	NPY_DISABLE_CPU_FEATURES="X86_V3 X86_V4" $(BIN)/python -m pytest -q -n $(PYTEST_WORKERS) --dist loadgroup $(PORTABLE_TESTS)

case1: $(STAMP)
	$(BIN)/vsrun case1

case2: $(STAMP)
	$(BIN)/vsrun case2

# Re-resolve to the newest versions allowed by pyproject.toml and rewrite uv.lock (commit it after `make test`).
lock: $(STAMP)
	$(UV) lock --upgrade

# Not in CI: the suite against what the registry serves today, in a throw-away environment, lock ignored.
test-latest: $(STAMP)
	rm -rf .venv-latest
	$(UV) venv --quiet --seed --python $(BIN)/python .venv-latest
	VIRTUAL_ENV=.venv-latest $(UV) pip install --quiet --upgrade -e '.[dev]'
	.venv-latest/bin/python -m pytest -q; rc=$$?; rm -rf .venv-latest; exit $$rc

# ruff, then the layering contracts of pyproject.toml ([tool.importlinter]).
lint: $(STAMP)
	$(BIN)/ruff check vsrun tests
	$(BIN)/lint-imports --no-cache

bench: $(STAMP)
	$(BIN)/vsrun bench

clean:
	rm -rf $(VENV) .venv-latest build *.egg-info
