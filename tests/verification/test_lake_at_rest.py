"""Rung lake_at_rest at quick resolution: the still lake's balance converges to the model's."""

from pathlib import Path

import pytest

from pysph2d.verification import lake_at_rest


def test_lake_at_rest_quick(tmp_path: Path):
    res = lake_at_rest.run(quick=True, out_dir=tmp_path)
    m = res.metrics
    # the code's acceleration of the still lake converges (second order) to the model's continuum balance
    assert m["order_balance_residual"] > 1.5
    assert m["balance_residual_10mm"] < 0.25 * m["balance_residual_20mm"]
    # that continuum balance is not zero: the Savage-Hutter normal-stress pressure on a curved bed
    assert 0.05 < m["model_imbalance_over_drive"] < 0.2
    assert m["max_speed_over_c0_10mm"] < 0.01 and m["max_speed_over_c0_finest_fixed_smoothing"] < 0.01
    assert (tmp_path / res.figures[0]).is_file()
    # judged by its stated quick tolerances: the full 1 % residual at 2.5 mm carried to 10 mm at order 1.5
    assert res.tolerances == lake_at_rest.QUICK_TOLERANCES and res.passed
    assert lake_at_rest.QUICK_TOLERANCES["balance_residual_finest"]["max"] == pytest.approx(0.08)
    assert {k: v for k, v in lake_at_rest.QUICK_TOLERANCES.items() if k != "balance_residual_finest"} == {
        k: v for k, v in lake_at_rest.TOLERANCES.items() if k != "balance_residual_finest"
    }
