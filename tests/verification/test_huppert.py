"""Rung huppert at quick resolution: the metrics the report shows, asserted."""
from pathlib import Path

from verification import huppert


def test_huppert_quick(tmp_path: Path):
    res = huppert.run(quick=True, out_dir=tmp_path)
    m = res.metrics
    assert abs(m["front_exponent"] - 0.2) < 0.025          # t^(1/5) spreading (10..20 s at quick size)
    assert m["prefactor_rel_error"] < 0.05
    assert m["front_final_m"] > 2 * huppert.HALF_M          # it spread well beyond the release
    assert (tmp_path / res.figures[0]).is_file()
