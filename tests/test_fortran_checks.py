"""What the checking build of the Fortran core found (docs/fortran_checks.md, make check-fortran).

Each test reaches a path that was wrong; the first fails on the old code in any build, the others only
in the checking build (there an out-of-bounds read or a floating-point trap stops the run; the
optimised build read garbage it did not use, or made an inf/NaN it threw away).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pysph2d import core

ROOT = Path(__file__).resolve().parents[1]


def test_a_column_at_rest_in_a_zero_step_holds_zero_stress():
    """gain = dt/(rho h) = 0 (the depth-only step of prepare) at rest: friction_update returned
    tau_b = 0/0 = NaN (solver.prepare replaced it by 0 afterwards); it is 0, and a moving column or a
    column at rest with dt > 0 keeps its stress (s*/gain, the holding stress)."""
    one, zero = np.ones(3), np.zeros(3)
    res = core.friction_step(
        speed_star=np.array([0.0, 0.0, 0.02]),
        h=0.01 * one,
        gain=np.array([0.0, 1.0e-3, 1.0e-3]),
        tau_y=40.0 * one,
        consistency=0.5 * one,
        hb_n=one,
        tau_c=zero,
        c_t=zero,
    )
    assert np.all(np.isfinite(res.tau_b))
    assert res.tau_b[0] == 0.0 and res.speed[0] == 0.0
    assert res.tau_b[1] == 0.0  # at rest, dt > 0: s*/gain = 0
    assert res.tau_b[2] == 0.02 / 1.0e-3 and res.speed[2] == 0.0  # held: gain tau_y >= s*


@pytest.mark.parametrize("empty", ["x", "y"])
def test_the_thickness_routines_on_a_grid_without_points_read_nothing(empty):
    """gx or gy empty: thickness_on_grid, map_fields_on_grid, thickness_on_rows and thickness_wet_extent read
    gx(1), gy(1) out of bounds (the checking build stops: 'Index 1 ... above upper bound of 0'); now an empty field,
    zero rows and nothing wet."""
    raw = core._core
    p, axis = np.array([0.5]), np.linspace(0.0, 1.0, 5)
    gx, gy = (np.zeros(0), axis) if empty == "x" else (axis, np.zeros(0))
    z = np.zeros(9)
    args = (p, p, 1e-3 * p / p, 0.3 * p / p, 1, gx, gy, 0.25, 0.25)
    dem = (3, 3, 0.0, 0.0, 0.5, 0.5, z, z)
    assert raw.thickness_on_grid(*args, *dem).size == 0
    p_args = (p, p, 1e-3 * p / p, p / p, 0.3 * p / p, 1, gx, gy, 0.25, 0.25)  # map_fields_on_grid: the weights too
    assert all(f.size == 0 for f in raw.map_fields_on_grid(*p_args, *dem))
    assert raw.thickness_wet_extent(*args, *dem, 1e-6) == (0, 0, 0)
    if empty == "y":  # rows 1..1 of a grid without rows: zeros
        assert np.all(raw.thickness_on_rows(*args, 1, 1, *dem) == 0.0)


_STEPS = """
import numpy as np
from pysph2d import core, prepare
from pysph2d.case import load_case
from pysph2d.measurements import DEFAULT_CASE
assert core.FPE_TRAPPED
sim = prepare(load_case(DEFAULT_CASE))          # the zero step: gain = 0 at rest
for _ in range(20):                             # Bingham columns moving and at rest, walls, variable R
    sim.step(2.0e-3)
one, zero = np.ones(20), np.zeros(20)           # 20 columns: a full chunk of 16 lanes, then 4 and 12 idle
core.friction_step(speed_star=one, h=0.01 * one, gain=1e-3 * one, tau_y=zero, consistency=zero, hb_n=one,
                   tau_c=zero, c_t=zero)        # no viscosity: every lane not Bingham
print("no trap", sim.n)
"""


@pytest.mark.skipif(not core.FPE_TRAPPED, reason="floating-point traps: the checking build only (make check-fortran)")
def test_steps_raise_no_floating_point_exception_with_the_traps_on():
    """With the invalid, divide-by-zero and overflow traps on, prepare and steps of the sets' flume and a
    friction update of columns that are not Bingham run through. friction_update_many set up its
    non-Bingham lanes on their own values (kc = 0: h/(6 kc) = inf, then inf * 0 = NaN) before replacing
    them, and friction_update's holding stress was 0/0 in the zero step: both trapped on every step.
    Only meaningful at -O0 (the optimised build evaluates masked lanes speculatively)."""
    env = dict(os.environ, PYSPH2D_FPE_TRAP="1", OMP_NUM_THREADS="1")
    proc = subprocess.run(
        [sys.executable, "-c", _STEPS], cwd=ROOT, env=env, capture_output=True, text=True, check=False
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "no trap" in proc.stdout
