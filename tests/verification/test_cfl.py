"""Rung cfl at quick resolution: the measured stability boundary and the refusal, asserted."""

from pathlib import Path

import pytest

from pysph2d.verification import cfl


def test_cfl_quick(tmp_path: Path):
    res = cfl.run(quick=True, out_dir=tmp_path)
    m = res.metrics
    # (A) fixed smoothing, no AV: stable up to the code's limit, unstable well above it, threshold as theory
    assert m["A_unstable_runs_at_C_le_1"] == 0 and m["A_stable_runs_at_C_ge_1.5"] == 0
    assert m["A_threshold_over_theory"] == pytest.approx(1.0, abs=0.1)
    assert m["A_growth_C4"] > 1e3
    # (C) the paper's dt is half its own eq. 12 bound and the k = 2 smoothing-length limit itself
    assert m["paper_dt_over_eq12"] == pytest.approx(0.006 * (9.81 * 0.07) ** 0.5 / 0.01)
    assert m["paper_dt_over_smoothing_limit_k2"] == pytest.approx(0.994, abs=1e-3)
    # (D) an unstable fixed dt is refused unless explicitly allowed
    assert m["unstable_dt_refused"] == 1 and m["unstable_dt_allowed_with_flag"] == 1
    assert (tmp_path / res.figures[0]).is_file()
