#!/bin/sh
# Set-up for a fresh Debian machine with Python 3.11: gfortran, a virtual
# environment in .venv, the dependencies, and an editable build of pysph2d
# (meson-python rebuilds the Fortran on import when a source changes).
set -eu
PYTHON=${PYTHON:-python3}
. "$(dirname "$0")/need.sh"
need gfortran gfortran setup
if [ ! -x .venv/bin/python ]; then
  "$PYTHON" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q "numpy>=2.0" "scipy>=1.11" "matplotlib>=3.7" \
  "meson-python>=0.15" meson ninja "pytest>=7" "pytest-benchmark>=4" "hypothesis>=6" \
  "ruff==0.17.7" "mypy==2.4.1" "tqdm>=4.60" "dask[distributed]>=2024.1"
# real terrain (issue 14): rasterio (GeoTIFF/ESRI ASCII with CRS), pyogrio + shapely (release and
# outline polygons), meshio (particles to VTU for ParaView); each ships wheels with its own GDAL/GEOS
.venv/bin/python -m pip install -q "rasterio>=1.3" "pyogrio>=0.7" "shapely>=2.0" "meshio>=5.3"
.venv/bin/python -m pip install -q --no-build-isolation -e .
echo "setup: pysph2d installed in .venv"
