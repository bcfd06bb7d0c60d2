"""A plug-in effect: the flume tilted sideways by a small angle (a levelling error).

Tilting the flume about its long axis by an angle beta turns the cross-slope direction e_y
into cos(beta) e_y + sin(beta) n, n the bed normal (n . e_z = cos(theta)), so gravity gains the
component g sin(beta) cos(theta) across the bed (toward -y for beta > 0): g sin(beta) on the
horizontal plane, g sin(beta) cos(30 deg) on the incline. It is an extra acceleration, computed here
in NumPy before every step; the solver adds sim.ax_extra / sim.ay_extra to the momentum
equation. Use it with

    pysph2d compare MEAS.toml --plugin examples/plugins/cross_slope_tilt.py --effect cross_slope_tilt=1.0
    pysph2d diagnose MEAS.toml --plugin examples/plugins/cross_slope_tilt.py --effects all
"""

from __future__ import annotations

import math

from pysph2d.effects import Effect, Param, ParticleState


class CrossSlopeTilt(Effect):
    """Cross-slope tilt beta: a_y = -g sin(beta) cos(theta), theta the bed angle at the particle."""

    name = "cross_slope_tilt"
    doc = "flume tilted sideways by beta degrees (levelling error)"
    params = (Param("beta_deg", "deg", -5.0, 5.0, 0.0, "tilt about the flume's long axis", probe=1.0),)
    steady = True  # depends on the state only: a deposit at rest stays at rest

    def setup(self, sim: ParticleState) -> None:
        """Once per run: g sin(beta), the same everywhere, so compute it here."""
        self._g_sin_beta = sim.case.numerics.gravity_m_s2 * math.sin(math.radians(self["beta_deg"]))

    def before_step(self, sim: ParticleState, t_s: float, dt_s: float) -> None:
        """Every step (after the solver zeroed the extra accelerations): add the tilt at each particle's bed angle."""
        sim.ay_extra -= self._g_sin_beta * sim.terrain.cos_theta(sim.x, sim.y)
