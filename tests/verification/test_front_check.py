"""The radial Bingham slump of verification/front_check.py: pysph2d against the axisymmetric reference.

A 2-D divergent frictional front with a cheap converged answer (docs/front_check.md, "radial slump").
The reference at 2 mm is within 1.5 % of its 0.25 mm value (r50/r90/r99 11.67/15.32/16.31 cm against
11.85/15.42/16.41 cm); pysph2d at i = 2.5 mm lands within 2 % of it. The tolerance (4 %) is below the
error of the non-conservative momentum advection (12 % on r50), which the second assertion checks:
the comparison can tell a scheme that gets the frictional front's jump condition wrong."""

from __future__ import annotations

import numpy as np

from pysph2d.verification import front_check as fc

TOL = 0.04


def test_radial_slump_sph_matches_reference() -> None:
    ref = np.array(fc.reference_quantiles(0.002))
    sph = np.array(fc.sph_quantiles(0.0025))
    assert np.all(np.abs(sph / ref - 1.0) < TOL), (sph, ref)
    wrong = np.array(fc.reference_quantiles(0.002, conservative=False))
    assert np.max(np.abs(wrong / ref - 1.0)) > 2 * TOL, (wrong, ref)
