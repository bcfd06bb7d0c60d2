"""A plug-in effect: the flume tilted sideways by a small angle (a levelling error).

Tilting the flume about its long axis by an angle beta adds the body force g sin(beta)
across the slope (toward -y for beta > 0). It is an extra acceleration, computed here in
NumPy before every step; the solver adds sim.ax_extra / sim.ay_extra to the momentum
equation. Use it with

    pysph2d compare MEAS.toml --plugin examples/plugins/cross_slope_tilt.py --effect cross_slope_tilt=1.0
    pysph2d diagnose MEAS.toml --plugin examples/plugins/cross_slope_tilt.py --effects all
"""

from __future__ import annotations

import math

from pysph2d.effects import Effect, Param, ParticleState


class CrossSlopeTilt(Effect):
    """Cross-slope tilt beta: a_y = -g sin(beta) on every particle."""

    name = "cross_slope_tilt"
    doc = "flume tilted sideways by beta degrees (levelling error)"
    params = (Param("beta_deg", "deg", -5.0, 5.0, 0.0, "tilt about the flume's long axis", probe=1.0),)
    steady = True  # depends on the state only: a deposit at rest stays at rest

    def setup(self, sim: ParticleState) -> None:
        """Once per run: the acceleration is the same everywhere, so compute it here."""
        self._ay_m_s2 = -sim.case.numerics.gravity_m_s2 * math.sin(math.radians(self["beta_deg"]))

    def before_step(self, sim: ParticleState, t_s: float, dt_s: float) -> None:
        """Every step (after the solver zeroed the extra accelerations): add the tilt."""
        sim.ay_extra += self._ay_m_s2
