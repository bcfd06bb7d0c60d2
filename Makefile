# The README's two commands: `make report` (main job) and `make test`.
# Each does the whole set-up on a fresh Debian machine (gfortran, venv, build).
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.pysph2d-installed

.PHONY: report test bench setup clean

report: $(STAMP)
	$(PY) -m pysph2d report --out report

test: $(STAMP)
	$(PY) -m pytest -q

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

setup: $(STAMP)

$(STAMP): pyproject.toml meson.build scripts/setup.sh scripts/need.sh
	PYTHON=$(PYTHON) sh scripts/setup.sh
	touch $(STAMP)

clean:
	rm -rf $(VENV) build report
