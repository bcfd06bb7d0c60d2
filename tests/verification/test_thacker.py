"""Rung thacker at quick resolution: the metrics the report shows, asserted."""

from pathlib import Path

from pysph2d.verification import thacker


def test_thacker_quick(tmp_path: Path):
    res = thacker.run(quick=True, out_dir=tmp_path)
    m = res.metrics
    assert m["centroid_error_over_eta0_one_period"] < 0.1
    assert m["mean_velocity_max_rel_error"] < 0.1
    assert m["L1_depth_20mm"] < m["L1_depth_40mm"] and m["L1_depth_finest"] < 0.1
    assert res.passed and (tmp_path / res.figures[0]).is_file()
