"""pysph2d: verification-first depth-integrated SPH for mudflow run-out.

>>> import pysph2d
>>> case = pysph2d.load_case("examples/cola_A_W67.toml")
>>> result = pysph2d.simulate(case)
>>> result.final_tip_m
>>> pysph2d.write_result(result, "runs/w67")  # series, particles, case; for a DEM case also maps, site.json, VTU
"""

# Thread control (the OpenMP wait policy, set before the core loads) is in pysph2d.core.
from .case import Case, case_from_dict, load_case, to_toml
from .errors import CaseError, SimulationError
from .maps import HazardMaps, hazard_maps, write_maps
from .output import write_result
from .solver import Result, Simulation, prepare, simulate, stability_limit_s

__all__ = [
    "Case",
    "CaseError",
    "HazardMaps",
    "Result",
    "Simulation",
    "SimulationError",
    "case_from_dict",
    "hazard_maps",
    "load_case",
    "prepare",
    "simulate",
    "stability_limit_s",
    "to_toml",
    "write_maps",
    "write_result",
]
__version__ = "0.1.0"
