"""A plug-in that changes the mass: bed entrainment (Hungr's erosion law, E_s > 0).

A flow running over a loose bed picks bed material up as it moves:

    dV/dt = E |v| V            (E, 1/m: the fraction of a particle's volume gained per metre travelled)

The material picked up was at rest, so the particle's momentum V v is kept while its volume grows:
d(V v)/dt = 0 gives dv/dt = -E |v| v, a resisting basal stress rho h E |v|^2 (h the bed-normal
thickness). A hook may not change sim.u, sim.v after setup, and resistance belongs in a stress term
anyway (it then enters the implicit friction solve: the column slows, never reverses), so the
momentum cost is written as a Voellmy drag coefficient, rho g |v|^2 xi_inv with xi_inv = E h / g.
Without it the entrained mass would arrive at the column's speed for free and the run-out would be
far too long.

On a frictionless incline the layer's speed then follows dv/dt = g sin(theta) - E v^2 and its volume
grows by exp(E s) over a distance s (tests/test_case_effects.py checks both). Use it with

    pysph2d compare MEAS.toml --plugin examples/plugins/entrainment.py --effect entrainment=0.8
    pysph2d diagnose MEAS.toml --plugin examples/plugins/entrainment.py --effects all
"""

from __future__ import annotations

import numpy as np

from pysph2d.effects import Effect, Param, ParticleState


class Entrainment(Effect):
    """Volume growth dV/dt = E |v| V with the drag of accelerating the entrained mass, E h |v|^2."""

    name = "entrainment"
    doc = "bed material entrained at rate E per metre travelled (Hungr E_s > 0), with its momentum cost"
    params = (Param("rate_per_m", "1/m", 0.0, 2.0, 0.0, "E_s, fraction of volume gained per metre", probe=0.4),)
    steady = True  # depends on the state only: a column at rest entrains nothing
    cacheable = True  # this file and E are all it is: its runs may be kept in the run cache

    def setup(self, sim: ParticleState) -> None:
        """Gravity, for the drag coefficient."""
        self._g_m_s2 = sim.case.numerics.gravity_m_s2

    def before_step(self, sim: ParticleState, t_s: float, dt_s: float) -> None:
        """Grow each volume by exp(E |v| dt) (this step's depth sum sees it) and add the drag E h / g."""
        rate = self["rate_per_m"]
        if rate <= 0.0:
            return
        sim.volume *= np.exp(rate * sim.speed_along_bed() * dt_s)
        h_m = sim.depth * sim.terrain.cos_theta(sim.x, sim.y)  # last step's bed-normal thickness
        sim.xi_inv += rate * h_m / self._g_m_s2
