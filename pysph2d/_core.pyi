# The f2py extension built from fortran/sph2d_api.f90. Its routines are typed where they are used,
# in pysph2d/core.py (the only module that imports this one), so here every name is Any.
from typing import Any

def __getattr__(name: str) -> Any: ...
