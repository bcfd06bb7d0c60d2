#!/bin/sh
# Set-up of make check-fortran: a second virtual environment, .venv-check, with .venv's packages and an
# editable build of pysph2d whose Fortran core is the checking build (meson option checks: -O0 -g
# -fcheck=all, signalling-NaN reals, -999999 integers; docs/fortran_checks.md) in build/check.
# .venv keeps the optimised build; meson-python rebuilds either on import when a source changes.
set -eu
if [ ! -x .venv-check/bin/python ]; then
  "${PYTHON:-python3}" -m venv .venv-check
fi
.venv/bin/python -m pip freeze --exclude-editable | grep -v '^pysph2d' > .venv-check/requirements.txt
.venv-check/bin/python -m pip install -q --upgrade pip
.venv-check/bin/python -m pip install -q -r .venv-check/requirements.txt
.venv-check/bin/python -m pip install -q --no-build-isolation -e . -Cbuild-dir=build/check -Csetup-args=-Dchecks=true
echo "check_setup: the checking build of pysph2d installed in .venv-check (build/check)"
