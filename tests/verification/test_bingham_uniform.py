"""Rung bingham_uniform at quick resolution: the metrics the report shows, asserted."""

from pathlib import Path

import pytest

from pysph2d.verification import bingham_uniform


def test_bingham_uniform_quick(tmp_path: Path):
    res = bingham_uniform.run(quick=True, out_dir=tmp_path)
    m = res.metrics
    assert m["rest_max_speed_m_s"] == 0.0  # 0.8 h_c never moves
    assert m["max_tau_b_balance_error"] < 1e-6  # drive is g sin(theta), not g tan(theta)/cos(theta)
    assert m["max_closure_rel_error"] < 1e-5  # exact Bingham root
    assert m["max_U_rel_error"] < 0.01
    # the discrete arrest thickness is h_c divided by the lattice depth-sum ratio
    assert m["arrest_thickness_ratio"] == pytest.approx(1 / m["depth_sum_ratio"], abs=2e-5)
    assert m["U_10hc_m_s"] == pytest.approx(m["U_exact_10hc_m_s"], rel=0.01)
    assert res.passed and all((tmp_path / f).is_file() for f in res.figures)
