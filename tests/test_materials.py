"""Paper eqs (1)-(3): values the paper and theory.md quote."""

import pytest

from pysph2d.materials import mud, solid_fraction, viscosity_pa_s, yield_stress_pa


def test_sample_a_w67():
    m = mud(0.67)
    assert m.solid_fraction == pytest.approx(1 / (1 + 2.70 * 0.67))
    assert m.yield_stress_pa == pytest.approx(136, abs=1)  # issue 4: tau_c ~ 136 Pa
    assert m.viscosity_pa_s == pytest.approx(0.05, abs=0.003)  # mu_b ~ 0.05 Pa s
    assert m.density_kg_m3 == pytest.approx(1605, abs=1)  # rho ~ 1600 kg/m3


def test_paper_range_of_fig_3():
    # "rising from 10 to 140 Pa and from 0.002 to 0.08 Pa s" over c_v = 0.20 ... 0.35 (Fig. 3)
    assert yield_stress_pa(0.20) == pytest.approx(8.9, abs=0.1)
    assert viscosity_pa_s(0.35) == pytest.approx(0.0477, abs=1e-3)
    with pytest.raises(ValueError):
        solid_fraction(-1.0)
