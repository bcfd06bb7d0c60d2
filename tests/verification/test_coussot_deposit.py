"""Rung coussot_deposit at quick resolution: the metrics the report shows, asserted."""

from pathlib import Path

from pysph2d.verification import coussot_deposit


def test_coussot_deposit_quick(tmp_path: Path):
    res = coussot_deposit.run(quick=True, out_dir=tmp_path)
    m = res.metrics
    assert m["L1_thickness_finest"] < 0.05
    assert m["L1_thickness_10mm_k2.40"] > m["L1_thickness_finest"]  # refinement helps
    assert m["crest_rel_error_finest"] < 0.05 and m["front_error_over_R_finest"] < 1.0
    assert m["L1_thickness_fast_mu2"] > 2 * m["L1_thickness_finest"]  # inertia overshoots the yield shape
    assert res.passed and (tmp_path / res.figures[0]).is_file()
