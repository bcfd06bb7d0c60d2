"""Rung stoker at quick resolution: the metrics the report shows, asserted."""

from pathlib import Path

import pytest

from pysph2d import simulate
from pysph2d.verification import stoker


def test_stoker_quick(tmp_path: Path):
    res = stoker.run(quick=True, out_dir=tmp_path)
    m = res.metrics
    assert m["h_m_over_h0_exact"] > 0.396 and m["h_m_over_h0_exact"] < 0.3963
    assert res.tolerances == stoker.QUICK_TOLERANCES and res.passed
    assert m["L1_depth_finest"] < 0.05 and m["order_depth"] > 0.5
    assert abs(m["plateau_rel_error_last_4mm_k3.02"]) < 0.02  # the plateau at the latest time (0.2 s)
    assert m["shock_max_error_over_R_finest"] < 1.0
    assert m["post_shock_overshoot_max_finest"] < 0.25  # the contact spike: +29 % before issue 17
    assert (tmp_path / res.figures[0]).is_file()


def test_stoker_quick_tolerances_derived():
    """Quick L1: the full 5 % at 1 mm carried to 4 mm at order 0.5; the other limits not widened."""
    assert stoker.QUICK_TOLERANCES["L1_depth_finest"]["max"] == pytest.approx(0.10)
    for key in ("order_depth", "plateau_max_rel_error_finest", "shock_max_error_over_R_finest"):
        assert stoker.QUICK_TOLERANCES[key] == stoker.TOLERANCES[key]


def test_stoker_tailwater_relaid():
    """The effect lays the still water h1 on columns stretch(k) i apart with R = k sqrt(V/h1), at rest."""
    d, k = 0.008, 2.4
    snaps = simulate(stoker.case(d, k, 0.1), effects=[stoker.Tailwater(d, k)]).snapshots
    x, vol, rad = snaps["x_m"][0], snaps["volume_m3"][0], snaps["radius_m"][0]
    down = x > 0
    cols = sorted(set(round(v, 9) for v in x[down]))
    assert cols[1] - cols[0] == pytest.approx(stoker.stretch(k) * d)
    assert vol[down] == pytest.approx(stoker.RATIO * stoker.H0_M * stoker.stretch(k) * d * d)
    assert rad[down] == pytest.approx(k * stoker.stretch(k) ** 0.5 * d, rel=1e-6)
    assert snaps["h_m"][0][down & (x > 0.1) & (x < cols[-1] - 0.05)] == pytest.approx(
        stoker.RATIO * stoker.H0_M, rel=0.005
    )


def test_stoker_default_beta_fails_at_4mm():
    """Without the quadratic AV term (the code's default beta = 0) the shock is not captured within the
    rung's limits at 4 mm: the tailwater particles interpenetrate at the shock (module docstring)."""
    d, k, times = 0.004, 3.0238, (0.1, 0.2)
    snaps = simulate(stoker.case(d, k, times[-1], beta=0.0), effects=[stoker.Tailwater(d, k)]).snapshots
    m = stoker.measure(snaps, d, k, times)
    assert max(abs(p) for p in m["plateau"]) > 0.02 or max(abs(x) for x in m["shock_over_R"]) > 1.0
