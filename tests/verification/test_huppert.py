"""Rung huppert at quick resolution: the metrics the report shows, asserted."""

from pathlib import Path

from pysph2d.verification import huppert


def test_huppert_quick(tmp_path: Path):
    res = huppert.run(quick=True, out_dir=tmp_path)
    m = res.metrics
    # t^(1/5) spreading; over the short quick window (10..16 s) the finite initial length still
    # lowers the fitted exponent (the full rung, 10..30 s at 2 mm, asserts 0.2 +- 0.02)
    assert 0.15 < m["front_exponent"] < 0.22
    assert m["prefactor_rel_error"] < 0.05
    assert m["front_final_m"] > 2 * huppert.HALF_M  # it spread well beyond the release
    assert (tmp_path / res.figures[0]).is_file()


def test_huppert_quick_limits_are_the_full_ones_carried_at_first_order(tmp_path: Path):
    res = huppert.run(quick=True, out_dir=tmp_path)
    assert huppert.QUICK_FACTOR == 2.5
    assert res.tolerances == {"front_exponent_error": {"max": 0.05}, "prefactor_rel_error": {"max": 0.125}}
    assert res.passed, res.summary_line()
