"""pysph2d: verification-first depth-integrated SPH for mudflow run-out.

    >>> import pysph2d
    >>> case = pysph2d.load_case("examples/cola_A_W67.toml")
    >>> result = pysph2d.simulate(case)
    >>> result.final_tip_m
"""
import os as _os

# OpenMP threads that spin while waiting make the core 25-40 times slower on a shared,
# loaded machine (measured by the cfl rung's author: 6.0 s against 0.056 s for one run);
# sleeping waiters cost nothing measurable when the machine is idle. Set before the core
# (and so libgomp) loads; a user's own OMP_WAIT_POLICY wins.
_os.environ.setdefault("OMP_WAIT_POLICY", "passive")

from .case import Case, case_from_dict, load_case, to_toml
from .errors import CaseError, SimulationError
from .solver import Result, Simulation, prepare, simulate, stability_limit_s

__all__ = ["Case", "CaseError", "Result", "Simulation", "SimulationError", "case_from_dict",
           "load_case", "prepare", "simulate", "stability_limit_s", "to_toml"]
__version__ = "0.1.0"
