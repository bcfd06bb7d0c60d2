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

bench: $(STAMP)
	$(PY) -m pytest tests/benchmarks -m benchmark --benchmark-enable -q

setup: $(STAMP)

$(STAMP): pyproject.toml meson.build scripts/setup.sh
	PYTHON=$(PYTHON) sh scripts/setup.sh
	touch $(STAMP)

clean:
	rm -rf $(VENV) build report
