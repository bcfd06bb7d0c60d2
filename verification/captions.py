"""The report's figure captions: what each figure shows and what to look for, keyed by file name.

One table for every figure the rungs and sections write (tests/verification/test_report.py checks
that each file name a verification module saves has one, so a new figure without a caption fails).
A caption is also the image's alt text, so it is written as sentences, never as a file name.
"""

from __future__ import annotations

import html
import re

CAPTIONS: dict[str, str] = {
    # the example site (site_maps)
    "site_quicklook.png": (
        "Quick-look of the example site's run: hillshade of the DEM, the deposit thickness (colour), the "
        "affected area (red), the release areas (orange) and the thalweg along which the run-out is measured "
        "(dashed). Look for the deposit stopping on the fan inside the DEM."
    ),
    "site_site.png": (
        "Top: the measured deposit outline (black) against the model's without (blue) and with the hidden "
        "effect (orange). Bottom: model minus measured deposit thickness of the run without it. Look for the "
        "base model's deposit running past the measured front and the effect closing the gap."
    ),
    # rungs
    "ritter.png": "Ritter's dry-bed dam break at the finest spacing: SPH depth (top, solid) and particle velocities "
    "(bottom, dots) against the exact fan (dashed, same colour) at each time. Look for the SPH front "
    "lagging the exact dry front 2 c0 t and the rounding at the fan's corners; the depth error inside "
    "the window is the rung's L1 metric.",
    "stoker.png": "Stoker's wet-bed dam break (h1/h0 = 0.1) at the finest spacing: SPH depth (solid) against the "
    "exact solution (dashed, same colour) at each time. Look for the plateau height behind the shock, "
    "the shock's position, and any spike at the contact between reservoir and tailwater particles.",
    "bingham_uniform_profiles.png": "Uniform Bingham flow on 30°, one panel per layer thickness (in units of the "
    "arrest thickness h_c): the exact velocity profile (line) against the profile "
    "reconstructed from the model's basal stress (circles), with the plug base "
    "(dotted) and the SPH mean speed (dashed). Look for the circles on the line and "
    "the plug base where the exact profile turns vertical.",
    "bingham_uniform_approach.png": "Uniform Bingham layers: mean speed over the exact terminal speed against time "
    "in units of the viscous time ρh²/(3μ), one curve per thickness. Look for every "
    "curve settling on 1 (the black line).",
    "cfl_boundary.png": "Growth of a small perturbation of a still periodic layer against the time step in units of "
    "the code's stability limit: (A) fixed kernel radius without artificial viscosity, (B) the "
    "default variable radius with it. Look for growth below the dotted 'unstable above' line up "
    "to the limit (grey line at 1), and where each curve crosses it against the linear theory "
    "(red dashed).",
    "coussot_deposit.png": "Bingham slump on a horizontal plane: the deposit of slow SPH runs (large viscosity, one "
    "curve per spacing) and of a fast run (dotted, coarsest spacing) against the exact "
    "yield-limit shape (black, Coussot et al. 1996). Look for the slow runs approaching the "
    "black curve as the spacing falls, and the fast run's flatter, longer deposit (inertia).",
    "mangeney_slope.png": "Dam break on a 30° incline with Coulomb friction (δ = 20°): SPH bed-normal thickness "
    "(solid) against the exact solution of Mangeney et al. 2000 (dashed, same colour) at each "
    "time, along the bed from the dam. Look for the profiles moving with the exact ones: a "
    "wrong slope factor shows as a drift growing with t².",
    "lake_at_rest.png": "Lake at rest over a bumpy DEM: the largest particle speed over the wave speed √(gH) "
    "against time, one curve per spacing (dashed: the finest with a fixed kernel radius). Look "
    "for every curve staying below the tolerance (dotted) and falling as the spacing falls.",
    "conservation.png": "Radial dam break. Left: the front radius by direction at the end and at t = 0. Right: the "
    "total energy over its initial value. Look for a flat curve on the left (a round front; the "
    "release is on concentric rings, and a square lattice would print ripples repeating every 90°) and an "
    "energy that falls but for the integrator's small first-order rise, which the rung measures.",
    "thacker.png": "Thacker's planar lens oscillating in a paraboloidal bowl, one period. Left: the SPH centroid "
    "(dots) against the exact circular orbit. Right: the depth along y = 0 after one period, SPH "
    "against exact. Look for the centroid staying on the circle (a phase error shows as points "
    "falling behind) and the wet margin at its exact place.",
    "huppert.png": "Planar viscous gravity current, log-log: the SPH front (1 mm contour, dots) against Huppert's "
    "similarity solution x_N ∝ t^(1/5) (line); grey: the fit window. Look for the dots parallel to "
    "the line in the window (the exponent) and on it (the prefactor).",
    "flume_convergence_levels.png": "The Cola flume, one column per material: tip (top) and width (bottom) against "
    "time at each particle spacing, with the Richardson limit (dashed) and its "
    "± GCI band (grey). Look for the levels closing in on the limit as the spacing "
    "falls, and a band narrow against the differences a diagnosis must see.",
    "flume_convergence_finals.png": "How much the final tip and width change under each halving of the spacing, "
    "|f(i) − f(i/2)| against i (log-log), with a first-order slope (dotted). Look for lines falling about "
    "parallel to the dotted one; a flat or rising line means the levels are not converging (this does not "
    "use the limit, which is extrapolated from the same levels).",
    "code_to_code_deposit.png": "Centre-line deposit thickness, one panel per material: the continuum limit of the "
    "SPH levels (solid) against that of the independent finite-volume grid method "
    "(dashed). Look for the two curves on top of each other; the rung's tolerance is "
    "their difference against the two grid-convergence indices combined.",
    # the paper section
    "paper_fig3_rheology.png": "Paper Fig. 3 redrawn from its eqs (1)–(2): yield stress (left) and viscosity "
    "(right) against solid concentration, with the ranges the paper states (shaded) and "
    "the two simulated samples for G_s = 2.65–2.75 (dots). Look for where A-W57 and "
    "A-W67 sit on the laws, and how far the unknown G_s moves them.",
    "paper_fig9_mesh.png": "Paper Fig. 9: the flume's terrain mesh in plan (every 5th grid line), the slope break "
    "(dashed), the release particles at the paper's spacing i = 5 mm whatever the resolution run (the legend "
    "gives their number) and the box walls (left); the box's triangular side "
    "with each particle column's initial depth (right). Look for the particles filling the "
    "box exactly and none beyond the gate.",
    "paper_fig6_tip_width.png": "Paper Fig. 6-like, A-W = 67 %: tip displacement (left) and tongue width (right) "
    "against time for this code's runs, against the values the paper's text states "
    "(dashed: the maximum tip, 77.2 cm; grey band: the stop 'in about 1 s' to "
    "'about 2 s'; dotted and shaded: the width growing from 15 to 24–25 cm). Look for "
    "how far each run stops from the 77.2 cm line, and whether it stops in the grey "
    "band.",
    "paper_fig10_k_effect.png": "Paper Fig. 10: tip displacement against time for k = 0.5, 2 and 10, with the "
    "kernel radius fixed at R = k i (left) and the code's variable radius (right); a "
    "cross marks where a run failed. Star: the paper's SPH value at k = 2; dashed: the "
    "experiment's 77.2 cm. Look for the strong dependence on k with a fixed radius "
    "(numerical decoupling of the particles) and its near absence with a variable one.",
    "paper_fig11_outlines.png": "Paper Fig. 11: the tongue's outline (1 mm thickness contour) in plan at several "
    "times, one row per sample (A-W = 57 % and 67 %), one column per kernel radius "
    "(variable, fixed); the dashed line is the slope break between the incline and "
    "the horizontal plane. Look for where each tongue stops relative to the slope "
    "break, its lateral spreading, and isolated particle columns ahead of the front "
    "(fixed radius).",
}

_MEASUREMENT = re.compile(r"measurements_(?P<set>.+)_(?P<kind>tip|width|deposit)\.png")
_KIND_TEXT = {
    "tip": "tip displacement against time",
    "width": "tongue width against time",
    "deposit": "deposit thickness along the bed",
}


def caption(file_name: str) -> str:
    """The caption of a figure file; the measurement figures' captions are built from their names."""
    if file_name in CAPTIONS:
        return CAPTIONS[file_name]
    m = _MEASUREMENT.fullmatch(file_name)
    if m:
        return (
            f"Measurement set {m['set']}, {_KIND_TEXT[m['kind']]}: the measured values (dots, bars: their σ) "
            f"against the base fit and the best candidate effect added (lines; where the base fails, also a "
            f"free yield stress outside its uncertainty; the legend gives each one's χ²/n over all "
            f"observables); below, model − measured with the ±σ band (measurement and numerical "
            f"σ in quadrature). Look for residuals inside the band without a trend: a trend the base fit "
            f"leaves and the candidate removes is what names an effect."
        )
    return ""


def figure_html(file_name: str, text: str | None = None) -> str:
    """An image with its caption below and as its alt text (a figure without one says so, visibly)."""
    text = text or caption(file_name) or f"No caption written for {file_name} (a report bug: add it to CAPTIONS)."
    esc = html.escape(text, quote=True)
    return (
        f"<figure><img src='{html.escape(file_name, quote=True)}' alt='{esc}'><figcaption>{esc}</figcaption></figure>"
    )
