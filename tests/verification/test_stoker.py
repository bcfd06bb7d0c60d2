"""Rung stoker at quick resolution: the metrics the report shows, asserted."""

from pathlib import Path

from pysph2d.verification import stoker


def test_stoker_quick(tmp_path: Path):
    res = stoker.run(quick=True, out_dir=tmp_path)
    m = res.metrics
    assert m["h_m_over_h0_exact"] > 0.396 and m["h_m_over_h0_exact"] < 0.3963
    assert m["L1_depth_finest"] < 0.05 and m["order_depth"] > 0.5
    assert abs(m["plateau_rel_error_last_4mm_k3.02"]) < 0.03  # the plateau at the latest time (0.2 s)
    assert m["shock_max_error_over_R_finest"] < 2.0
    assert (tmp_path / res.figures[0]).is_file()
