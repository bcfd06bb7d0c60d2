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


def test_the_refusal_text_gives_the_codes_own_limit_and_escapes_the_message():
    # (C)'s formula at k = 0.5 is 1.51 ms; the code's limit 0.559 ms (its depth is the lone particle's 7.28 H)
    m = {"smoothing_limit_k0.5_s": 0.001508, "paper_dt_over_code_limit_k0.5": 10.73}
    text = cfl._refusal_text(m, "0.006 s exceeds 0.0005592 s; use a time step <= 0.0005592 s")
    assert "0.559 ms, not the 1.51 ms" in text and "7.27 times h_max" in text
    assert "&lt;= 0.0005592 s" in text and "<=" not in text


def test_the_small_courant_growth_says_when_it_was_not_run():
    assert "run at full resolution only" in cfl._small_courant_text({})
    m = {"B_no_AV_growth_C0.05": 1.0, "B_no_AV_growth_C0.1": 1.1, "B_no_AV_growth_C0.2": 1.2}
    assert "by 1, 1.1, 1.2 at C = 0.05, 0.1, 0.2" in cfl._small_courant_text(m)
