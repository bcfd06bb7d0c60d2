"""The reference cases whose results are pinned as regression baselines.

Regression, not verification: the stored numbers are this code's own earlier
output (with provenance in baselines.json), so a drift means "the results
changed", whatever the reason; whether they are right is the verification
ladder's business (verification/). Each function returns {metric: value}.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pysph2d import load_case, simulate
from pysph2d.case import case_from_dict
from pysph2d.verification import ritter
from tests.helpers import incline_layer

ROOT = Path(__file__).resolve().parents[2]


def ritter_small() -> dict[str, float]:
    """Ritter dam break at i = 8 mm, k = 2.4: mean L1 depth and velocity errors over 0.1-0.3 s."""
    spacing = 0.008
    err = ritter.errors_at(simulate(ritter.case(spacing)), spacing)
    return {"L1_depth": float(err["eh"].mean()), "L1_velocity": float(err["eu"].mean())}


def flume_coarse() -> dict[str, float]:
    """The paper's flume case (k = 2, dt = 0.006 s) at i = 1 cm: run-out tip, width, final max speed."""
    case = load_case(ROOT / "examples" / "cola_A_W67.toml").replace(numerics={"particle_spacing_m": 0.01})
    r = simulate(case)
    return {
        "final_tip_m": r.final_tip_m,
        "final_width_m": r.final_width_m,
        "final_max_speed_m_s": float(r.series["max_speed_m_s"][-1]),
        "n_particles": float(r.info["n_particles"]),
    }


def bingham_uniform() -> dict[str, float]:
    """Uniform Bingham layer (h = 3 cm, tau_y = 100 Pa, mu = 2 Pa s) on the periodic 30 deg incline,
    1.5 s: the mean and max speed (the exact terminal speed is 0.471 m/s, tests/test_solver.py)."""
    r = simulate(case_from_dict(incline_layer(material={"viscosity_pa_s": 2.0}, numerics={"end_time_s": 1.5})))
    u = r.snapshots["u_m_s"][-1]
    return {"mean_u_m_s": float(np.mean(u)), "max_speed_m_s": float(r.series["max_speed_m_s"][-1])}


CASES = {"ritter_small": ritter_small, "flume_coarse": flume_coarse, "bingham_uniform": bingham_uniform}
