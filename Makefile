# The README's two commands: `make report` (main job) and `make test`.
# Each does the whole set-up on a fresh Debian machine (gfortran, venv, build).
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.pysph2d-installed

.PHONY: report test test-all lint format bench check-fortran setup clean

# The main job first runs the long tests (marker `slow`, out of `make test`), then writes report/.
report: $(STAMP)
	$(PY) -m pytest -q -m slow
	$(PY) -m pysph2d report --out report

# Everything but the long tests and the benchmarks (pyproject's addopts): under three minutes here.
test: $(STAMP)
	$(PY) -m pytest -q

# Every test but the benchmarks, the long ones included.
test-all: $(STAMP)
	$(PY) -m pytest -q -m "not benchmark"

# Lint, formatting and types, as .ci/run checks them (configuration in pyproject.toml).
lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/mypy pysph2d

# What the formatting commit is made of: import order, then ruff format (re-run it after a merge).
format: $(STAMP)
	$(VENV)/bin/ruff check --select I --fix .
	$(VENV)/bin/ruff format .

# Speed benchmarks (tests/benchmarks, marker `benchmark`, out of `make test`): prints the
# table and writes report/bench.json and report/bench.md. A few minutes; a quiet machine helps.
# The instruction counts (callgrind, valgrind installed by scripts/bench_setup.sh) are the
# deterministic regression check: +10 % over tests/benchmarks/callgrind_baseline.json fails.
# make bench BENCH_ARGS=--bench-save-baseline stores the run as the new regression baselines.
BENCH_ARGS ?=
bench: $(STAMP)
	sh scripts/bench_setup.sh
	$(PY) -m pytest tests/benchmarks -m benchmark --benchmark-enable -q \
	  --benchmark-columns=min,median,rounds $(BENCH_ARGS)

# The test suite against the checking build of the Fortran core (docs/fortran_checks.md): bounds,
# array temporaries, pointers and loop overflow checked, locals start as signalling NaNs, and the
# invalid, divide-by-zero and overflow traps on in every call of the core (PYSPH2D_FPE_TRAP). A runtime
# error or a trap stops the run at its source line. Its own venv, .venv-check (scripts/check_setup.sh);
# about 10 minutes. make check-fortran CHECK_ARGS=tests/test_solver.py runs a subset.
CHECK_ARGS ?=
check-fortran: $(STAMP)
	sh scripts/check_setup.sh
	PYSPH2D_FPE_TRAP=1 .venv-check/bin/python -m pytest -q -p no:cacheprovider $(CHECK_ARGS)

setup: $(STAMP)

$(STAMP): pyproject.toml meson.build scripts/setup.sh scripts/need.sh
	PYTHON=$(PYTHON) sh scripts/setup.sh
	touch $(STAMP)

clean:
	rm -rf $(VENV) .venv-check build report
