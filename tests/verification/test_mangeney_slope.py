"""Rung mangeney_slope at quick resolution: the metrics the report shows, asserted."""

from pathlib import Path

from pysph2d.verification import mangeney_slope


def test_mangeney_slope_quick(tmp_path: Path):
    res = mangeney_slope.run(quick=True, out_dir=tmp_path)
    m = res.metrics
    assert m["reservoir_speed_max_rel_error"] < 1e-6  # the uniform layer slides at g (sin - cos tan delta) t
    assert m["L1_thickness_finest"] < 0.05 and m["order_thickness"] > 0.6
    assert m["order_speed"] > 0.6
    assert res.passed and (tmp_path / res.figures[0]).is_file()
