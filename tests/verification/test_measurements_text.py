"""The measurement section's text: the correction's levels are those the settings run (quick: two), and
each set's row says who made it (the code checked, another method) or where measured values come from."""

from __future__ import annotations

from pysph2d.diagnose import QUICK_SETTINGS, FitSettings
from pysph2d.measurements import shipped_sets
from pysph2d.verification import against_measurements as am


def test_the_correction_names_the_levels_the_settings_run():
    quick = am.correction_text(QUICK_SETTINGS)  # continuum_levels = 2: the limit of i/2 and i/4
    assert "runs at i/2, i/4 (two levels" in quick and "i/16" not in quick
    assert "own run at i/2 " in quick  # the probe level falls back to i/2 with two levels
    full = am.correction_text(FitSettings())
    assert "runs at i/2, i/4, i/8, i/16 (pysph2d" in full and "own run at i/4 " in full


def test_each_row_says_who_made_the_set():
    sets = shipped_sets()

    def cell(name: str) -> str:
        return am.hidden_text(sets[name], am._truth(sets[name]))

    assert cell("cola_A_W67").startswith("measured, no hidden truth: Cola et al.")
    assert cell("control_none").endswith("(made by pysph2d itself, the code checked)")
    assert cell("grid_control_18Pa").endswith("(made by gridflow, another method)")
