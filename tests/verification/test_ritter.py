"""Rung ritter at quick resolution: the metrics the report shows, asserted."""

from pathlib import Path

from pysph2d.verification import ritter


def test_ritter_quick_converges(tmp_path: Path):
    res = ritter.run(quick=True, out_dir=tmp_path)
    assert res.metrics["L1_depth_finest"] < 0.05
    assert res.metrics["order_depth"] > 0.6
    assert res.metrics["order_velocity"] > 0.5
    assert res.passed and (tmp_path / res.figures[0]).is_file()
