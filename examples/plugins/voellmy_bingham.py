"""A new basal law in one file: a Voellmy-Bingham mix.

The basal shear stress is a share f of the mud's own Bingham stress plus the two terms of
Voellmy's avalanche law, Coulomb friction on the normal stress and a turbulent drag:

    tau_b = f tau_Bingham(v, h) + mu rho g cos(theta) h + rho g |v|^2 / xi

(on a plane; on a general bed the normal stress is rho N H, docs/theory.md section 1.4). Every
term resists the motion, so the law is written with the contribution arrays of ParticleState and
the solver applies it inside its exact implicit friction solve: neither the Fortran core nor any
other file changes. Use it from a case file:

    [[effects]]
    name = "voellmy_bingham"
    plugin = "voellmy_bingham.py"      # this file, relative to the case file
    mu = 0.2
    inv_xi_s2_m = 0.02
    bingham_share = 0.5

or on the command line: pysph2d compare MEAS.toml --plugin voellmy_bingham.py --effect voellmy_bingham.mu=0.2
"""

from __future__ import annotations

from pysph2d.effects import Effect, Param, ParticleState


class VoellmyBingham(Effect):
    """tau_b = f tau_Bingham + mu rho N H + rho g |v|^2 xi_inv: a share of the Bingham law plus Voellmy."""

    name = "voellmy_bingham"
    doc = "Voellmy friction mu and drag 1/xi added to a share f of the mud's Bingham stress"
    params = (
        Param("mu", "", 0.0, 1.0, 0.0, "Voellmy friction coefficient (tan of the friction angle)", probe=0.1),
        Param("inv_xi_s2_m", "s2/m", 0.0, 0.05, 0.0, "1/xi, the inverse Voellmy turbulence coefficient", probe=0.005),
        Param("bingham_share", "", 0.0, 1.0, 1.0, "f, the share of the Bingham stress kept", probe=0.5),
    )
    steady = True  # depends on the particle state only, not on the time

    def before_step(self, sim: ParticleState, t_s: float, dt_s: float) -> None:
        """Scale the Bingham law (yield stress and viscosity: its stress is linear in both) by f,
        add the Coulomb coefficient and the drag coefficient."""
        sim.tau_y_factor[:] *= self["bingham_share"]
        sim.consistency_factor[:] *= self["bingham_share"]
        sim.tan_phi[:] += self["mu"]
        sim.xi_inv[:] += self["inv_xi_s2_m"]
