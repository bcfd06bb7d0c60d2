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


def test_the_stored_repeat_trials_are_shown_with_their_provenance(tmp_path, monkeypatch):
    """trials_html reads the stored table (trials --store): the count of right copies, the commit, a row per
    copy (an error row with its reason); without a stored table it says how to make one."""
    import json

    from pysph2d.diagnose import FitSettings
    from pysph2d.verification import trials

    monkeypatch.setattr(trials, "STORED", tmp_path / "trials.json")
    text, data = am.trials_html()
    assert data is None and "--store" in text
    rows = [
        {"set": "grid_bed_slip_trial1", "seed": 1, "expected": "bed_slip", "verdict": "bed_slip", "right": True,
         "misfit_before": 340.0, "misfit_after": 160.0},
        {"set": "control_none_trial1", "seed": 1, "expected": None, "verdict": "gate_release", "right": False,
         "misfit_before": 150.0, "misfit_after": 140.0},
        {"set": "broken_trial1", "right": False, "error": "measurements: no tip.csv"},
    ]  # fmt: skip
    table = trials.stored_table(rows, FitSettings(), "0123456789abcdef", "a note")
    (tmp_path / "trials.json").write_text(json.dumps(table))
    text, data = am.trials_html()
    assert "<b>1 of 3</b> right" in text and "0123456789" in text and "a note" in text
    assert "error: measurements: no tip.csv" in text and "340.0 → 160.0" in text
    assert data["right"] == 1 and data["trials"] == 3 and data["rows"][1]["verdict"] == "gate_release"
    # counted per maker of the truth: the grid method's sets by name, the others pysph2d's
    assert "right as diagnosed (grid-made 1 of 1, SPH-made 0 of 2)" in text
    assert data["by_maker"] == {"grid": {"right": 1, "trials": 1}, "sph": {"right": 0, "trials": 2}}


def test_repeat_trials_diagnosed_with_the_trade_a_caution_show_the_vetos_verdict(tmp_path, monkeypatch):
    """Rows diagnosed with settings.trades = "caution" carry their candidates and rises; the report reads the
    veto's verdict from them (trials.verdict_without_trades): a best candidate that raised the width by more
    than the threshold gives way to the next that explains without a trade, or to none."""
    import json

    from pysph2d.diagnose import FitSettings
    from pysph2d.verification import trials

    monkeypatch.setattr(trials, "STORED", tmp_path / "trials.json")
    cands = [{"effect": "bed_slip", "explains": True}, {"effect": "herschel_bulkley", "explains": True}]
    common = {"seed": 1, "misfit_before": 200.0, "misfit_after": 150.0, "lrt_threshold": 9.5, "candidates": cands}
    rows = [
        {"set": "a", "expected": "herschel_bulkley", "verdict": "bed_slip", "right": False, **common,
         "worsens_effective": {"bed_slip": {"width": 40.0}, "herschel_bulkley": {"width": 2.0}}},
        {"set": "b", "expected": None, "verdict": "bed_slip", "right": False, **common,
         "worsens_effective": {"bed_slip": {"width": 40.0}, "herschel_bulkley": {"width": 12.0}}},
        {"set": "c", "expected": "bed_slip", "verdict": "bed_slip", "right": True, **common,
         "worsens_effective": {"bed_slip": {"width": -3.0}, "herschel_bulkley": {"width": 12.0}}},
    ]  # fmt: skip
    assert [trials.verdict_without_trades(r) for r in rows] == ["herschel_bulkley", None, "bed_slip"]
    table = trials.stored_table(rows, FitSettings(trades="caution"), "0123456789abcdef")
    (tmp_path / "trials.json").write_text(json.dumps(table))
    text, data = am.trials_html()
    assert "<b>1 of 3</b> right as diagnosed" in text and "record: <b>3 of 3</b>" in text
    assert data["right_with_trades_vetoed"] == 3 and "trade a veto" in text


def test_trials_of_another_lab_are_stored_apart_and_shown_with_their_offsets(tmp_path, monkeypatch):
    """--store with another lab writes trials_other_lab.json (the repeat trials' table is left alone); the
    report shows it under its own heading with that lab's offsets beside the shipped sets' (synthetic.LAB),
    and shows nothing when none is stored."""
    import json

    from pysph2d.synthetic import LAB, Lab
    from pysph2d.verification import trials

    monkeypatch.setattr(trials, "OTHER_LAB_STORED", tmp_path / "trials_other_lab.json")
    assert am.trials_html(other_lab=True) == ("", None)
    lab = Lab(0.93, 1.07, -0.02)
    assert trials.stored_path(lab) == trials.OTHER_LAB_STORED and trials.stored_path(LAB) == trials.STORED
    rows = [{"set": "grid_control_18Pa_trial1", "seed": 1, "expected": None, "verdict": None, "right": True,
             "misfit_before": 200.0, "misfit_after": 199.0}]  # fmt: skip
    table = trials.stored_table(rows, FitSettings(), "0123456789abcdef", lab=lab)
    (tmp_path / "trials_other_lab.json").write_text(json.dumps(table))
    text, data = am.trials_html(other_lab=True)
    assert "<h3>Another lab</h3>" in text and "<b>1 of 1</b> right" in text
    assert "yield stress × 0.93, viscosity × 1.07 and the clock -0.02 s" in text
    assert f"yield stress × {LAB.yield_factor:g}, viscosity × {LAB.viscosity_factor:g}" in text
    assert data["right"] == 1 and data["rows"][0]["set"] == "grid_control_18Pa_trial1"
    # rows added later from other code say so (the table's own commit alone would claim them all)
    table["row_commits"] = {"0123456789abcdef": 1, "fedcba9876543210": 1}
    (tmp_path / "trials_other_lab.json").write_text(json.dumps(table))
    assert "rows: 1 at <code>0123456789</code>, 1 at <code>fedcba9876</code>" in am.trials_html(other_lab=True)[0]


def test_the_detectability_table_says_which_rule_decided_its_rows():
    """Rows of one rule get it named once; a table of rows under both (rows without the field predate the
    veto, a caution) says how many each."""
    assert am.trade_rules([{"trades": "veto"}, {"trades": "veto"}]) == "; the trade a veto"
    assert am.trade_rules([{}, {"trades": "veto"}, {}]) == "; the trade a veto in 1 row, a caution in 2 rows"
    assert am.trade_rules([]) == ""


def test_the_guide_rules_count_the_rows_right_per_guide_shape():
    """Rows without a guide shape predate the probes' shape (flat); one shape alone says nothing."""
    rows = [{"right": True}, {"right": False}, {"guide_shape": "probes", "right": True}]
    assert am.guide_rules(rows).endswith(": probes 1 of 1, flat 1 of 2.")
    assert am.guide_rules(rows[:2]) == "" and am.guide_rules([]) == ""
    seen = [{"detected": False}, {"guide_shape": "probes", "detected": True}]
    assert am.guide_rules(seen, "detected").endswith(": probes 1 of 1, flat 0 of 1.")
