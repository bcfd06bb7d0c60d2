"""pysph2d.verification.trials: the expected verdict, the table, and bad input (the runs themselves take
minutes per set, so they are exercised by running the module, not here)."""

from __future__ import annotations

from pysph2d.verification.trials import expected_verdict, main, table


def test_expected_verdict_names_only_library_effects():
    assert expected_verdict({"hidden_effect": "bed_slip", "in_library": True}) == "bed_slip"
    assert expected_verdict({"hidden_effect": "entrainment", "in_library": False}) is None
    assert expected_verdict({"hidden_effect": None, "in_library": False}) is None


def test_table_counts_right_verdicts():
    row = {
        "set": "s_trial1",
        "seed": 1,
        "expected": None,
        "verdict": None,
        "right": True,
        "best_candidate": "x",
        "misfit_before": 100.0,
        "misfit_after": 99.0,
        "runner_up": "y",
        "runner_up_misfit": 99.5,
        "flagged_tie": [],
        "drop_effective": 0.5,
        "roughness_allowance": 3.0,
        "wall_time_s": 1.0,
    }
    text = table([row, {**row, "verdict": "x", "right": False}])
    assert text.startswith("1 of 2 trial verdicts right.")
    assert "| s_trial1 | 1 | none | x | x | 100.0 | 99.0 | y (99.5) | - |" in text


def test_bad_input_is_refused_and_nothing_written(tmp_path, capsys):
    out = tmp_path / "t"
    assert main(["--sets", "nope", "--out", str(out)]) == 2
    assert "--sets" in capsys.readouterr().err
    assert main(["--sets", "control_none", "--trials", "0", "--out", str(out)]) == 2
    assert "--trials" in capsys.readouterr().err
    assert not out.exists()
