"""pysph2d.verification.trials: the expected verdict, the table, bad input, and the trials as ensemble tasks
(with a stand-in generator: the real truth runs take minutes per set and are exercised by running the module)."""

from __future__ import annotations

import json

import pytest

from pysph2d.synthetic import Lab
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
    for lab, allowed in (("1.2,1,0", "[0.9, 1.1]"), ("1,1,0.08", "[-0.05, 0.05] s"), ("1,1", "YIELD,VISCOSITY,T0_S")):
        assert main(["--sets", "control_none", "--lab", lab, "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--lab" in err[0] and allowed in err[0]
    assert not out.exists()


SHIPPED = __import__("pathlib").Path(__file__).resolve().parents[2] / "pysph2d" / "data" / "synthetic"


def _copies(out, names, trials, lab):
    """A stand-in generator (the truth runs take minutes): the shipped set copied once per trial with the
    lab it was asked for in its truth.json, and for the name "broken" a copy whose measurement file cannot
    be read (a diagnosis that fails)."""
    import shutil

    paths = []
    for t in trials:
        p = out / f"{names[0]}_trial{t}"
        shutil.copytree(SHIPPED / "hidden_coulomb_friction", p)
        truth = json.loads((p / "truth.json").read_text())
        (p / "truth.json").write_text(json.dumps({**truth, **lab.record()}))
        if names[0] == "broken":
            (p / "measurements.toml").write_text("not = [toml")
        paths.append(p)
    return paths


TINY = dict(
    particle_spacing_m=0.02, base_evals=2, candidate_evals=2, probes=2, workers=2, continuum_levels=2,
    ensemble=1, refine_top=0, refine_evals=2, iterate_top=0,
)  # fmt: skip


def test_trials_run_as_ensemble_tasks_with_a_failed_diagnosis_kept(monkeypatch, capsys):
    from pysph2d.diagnose import FitSettings
    from pysph2d.verification import trials

    monkeypatch.setattr(trials, "GENERATORS", {"hidden_coulomb_friction": _copies, "broken": _copies})
    st = FitSettings(**TINY)
    lab = Lab(0.93, 1.07, -0.02)
    rows = trials.run_trials(["broken", "hidden_coulomb_friction"], 1, st, lab=lab)  # two fork-started workers
    assert [r["set"] for r in rows] == ["broken_trial1", "hidden_coulomb_friction_trial1"]
    assert rows[1]["lab"] == {"material_factors": {"yield_stress": 0.93, "viscosity": 1.07}, "t0_s": -0.02}
    assert "error" in rows[0] and "measurements" in rows[0]["error"] and not rows[0]["right"]
    assert rows[1]["expected"] == "coulomb_friction" and rows[1]["misfit_before"] > 0
    # the per-observable record comes along, its chi2 terms summing to the base's misfit
    record = rows[1]["per_observable"]
    assert record["chi2_base_sum"] == pytest.approx(rows[1]["misfit_before"], rel=1e-9)
    assert set(record["observables"]) == {"tip", "width", "deposit"}
    # and each candidate's verdict-relevant fields and rise per observable (docs/continuum.md 19)
    assert rows[1]["candidates"][0]["effect"] == rows[1]["best_candidate"] and rows[1]["reason"]
    rises = rows[1]["worsens_effective"]
    assert set(rises) <= {c["effect"] for c in rows[1]["candidates"]} and rises
    assert all(set(r) == {"tip", "width", "deposit"} for r in rises.values())
    text = trials.table(rows)
    assert "| broken_trial1 | | | error: " in text and text.count("\n|") == 1 + 1 + 2


def test_fewer_copies_than_workers_diagnose_in_turn_on_all_workers(monkeypatch):
    from pysph2d.diagnose import FitSettings
    from pysph2d.verification import trials

    seen = []
    real = trials.diagnose
    monkeypatch.setattr(trials, "GENERATORS", {"hidden_coulomb_friction": _copies})
    monkeypatch.setattr(
        trials, "diagnose", lambda path, settings: seen.append(settings.workers) or real(path, settings=settings)
    )
    rows = trials.run_trials(["hidden_coulomb_friction"], 1, FitSettings(**TINY))
    assert seen == [2] and [r["set"] for r in rows] == ["hidden_coulomb_friction_trial1"]  # here, on both workers
    assert rows[0]["expected"] == "coulomb_friction"


def test_a_diagnosis_record_holds_what_the_vetos_verdict_is_read_from():
    """diagnosis_record keeps, of a `diagnose --json` output, the candidates best first with whether each
    explains, their rises per observable and the drop's threshold: verdict_without_trades reads the veto's
    verdict from that record alone (the best explains only by a width rise above the threshold, so the
    next explaining candidate is the veto's verdict), and the best two candidates' misfits come through."""
    from pysph2d.verification.trials import diagnosis_record, verdict_without_trades

    out = {
        "candidates": [
            {"effect": "bed_slip", "misfit": 150.0, "explains": True, "significant": True},
            {"effect": "herschel_bulkley", "misfit": 151.0, "explains": True, "significant": True},
        ],
        "verdict": {"misfit_before": 300.0, "indistinguishable_from": ["herschel_bulkley"], "reason": "r"},
        "thresholds": {"noise_q1": 200.0, "lrt_q1": 9.5},
        "info": {"worsens_effective": {"bed_slip": {"width": 12.0}, "herschel_bulkley": {"width": 9.0}}},
        "wall_time_s": 5.0,
    }
    rec = diagnosis_record(out)
    assert (rec["best_candidate"], rec["misfit_after"], rec["runner_up_misfit"]) == ("bed_slip", 150.0, 151.0)
    assert verdict_without_trades(rec) == "herschel_bulkley"
    out["info"]["worsens_effective"]["herschel_bulkley"]["width"] = 9.6
    assert verdict_without_trades(diagnosis_record(out)) is None


class _Interrupted:
    """A stand-in ensemble: the truth tasks run here, and the diagnoses are interrupted (Ctrl-C) after the
    first copy, as Ensemble.outcomes reports an interrupt (the finished outcomes on the exception)."""

    workers, address = 2, None

    def map(self, calls, label=None):
        return [fn(arg) for fn, arg in calls]

    def outcomes(self, calls, label=None):
        from pysph2d.ensembles import Outcome

        exc = KeyboardInterrupt()
        first = {"set": calls[0][1][0], "seed": 1, "expected": "coulomb_friction", "verdict": "coulomb_friction",
                 "right": True, "best_candidate": "coulomb_friction", "misfit_before": 900.0, "misfit_after": 150.0,
                 "drop_effective": 300.0, "roughness_allowance": 3.0, "wall_time_s": 1.0}  # fmt: skip
        exc.outcomes = [Outcome(0, first)] + [Outcome(k, None, "interrupted") for k in range(1, len(calls))]
        raise exc

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return None


def test_an_interrupt_keeps_the_copies_diagnosed_and_stores_nothing(monkeypatch, tmp_path, capsys):
    """Ctrl-C during the diagnoses: run_trials passes the finished copies' rows on the interrupt, and main
    writes them (the others marked interrupted) to --out, exits 130, and leaves the stored table alone."""
    from pysph2d.diagnose import FitSettings
    from pysph2d.verification import trials

    monkeypatch.setattr(trials, "GENERATORS", {"hidden_coulomb_friction": _copies})
    with pytest.raises(KeyboardInterrupt) as info:
        trials.run_trials(["hidden_coulomb_friction"], 2, FitSettings(**TINY), ens=_Interrupted())
    rows = info.value.rows
    assert [r["set"] for r in rows] == ["hidden_coulomb_friction_trial1", "hidden_coulomb_friction_trial2"]
    assert rows[0]["right"] and rows[1] == {"set": "hidden_coulomb_friction_trial2", "right": False,
                                            "error": "interrupted"}  # fmt: skip

    stored = tmp_path / "stored.json"
    monkeypatch.setattr(trials, "STORED", stored)
    monkeypatch.setattr(trials, "open_ensemble", lambda workers, scheduler=None: _Interrupted())
    out = tmp_path / "t"
    code = main(["--sets", "hidden_coulomb_friction", "--trials", "2", "--out", str(out), "--store"])
    err = capsys.readouterr().err
    assert code == 130 and "interrupted after 1 of 2 copies" in err and "stored table is unchanged" in err
    assert [r["set"] for r in json.loads((out / "trials.json").read_text())] == [r["set"] for r in rows]
    assert (out / "trials.md").read_text().startswith("1 of 2 trial verdicts right.") and not stored.exists()
