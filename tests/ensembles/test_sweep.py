"""pysph2d sweep: the file's checks, the design, the values put into the case, failed runs kept as rows,
and the written files (the per-cell exceedance reduction: tests/ensembles/test_maps.py)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from pysph2d.cli import main
from pysph2d.ensembles import open_ensemble
from pysph2d.ensembles.sweep import apply_values, load_sweep, run_sweep
from pysph2d.errors import CaseError

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"

SMALL = f"""
case = "{(EXAMPLES / "cola_A_W67.toml").as_posix()}"
[sampling]
method = "saltelli"
samples = 2
seed = 4
[fixed]
"numerics.particle_spacing_m" = 0.02
"numerics.end_time_s" = 1.0
[[parameters]]
key = "material.yield_stress_pa"
distribution = "uniform"
low = 40.0
high = 140.0
[[parameters]]
key = "effects.coulomb_friction.phi_deg"
distribution = "list"
values = [0.0, 5.0, 10.0]
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "sweep.toml"
    path.write_text(text)
    return path


def test_example_sweep_file_loads():
    sweep = load_sweep(EXAMPLES / "sweep_cola.toml")
    assert sweep.method == "saltelli" and sweep.runs == 64 * 5
    assert sweep.case.numerics.particle_spacing_m == 0.01
    vals = sweep.design()
    assert all(40.0 <= v["material.yield_stress_pa"] <= 140.0 for v in vals)
    assert all(v["material.viscosity_pa_s"] > 0 for v in vals)


def test_design_is_the_seeds(tmp_path):
    a = load_sweep(write(tmp_path, SMALL)).design()
    assert a == load_sweep(write(tmp_path, SMALL)).design()
    assert a != load_sweep(write(tmp_path, SMALL.replace("seed = 4", "seed = 5"))).design()
    assert {v["effects.coulomb_friction.phi_deg"] for v in a} <= {0.0, 5.0, 10.0}


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (("samples = 2", "samples = 3"), "sweep.sampling.samples"),  # not a power of 2 for saltelli
        (('method = "saltelli"', 'method = "grid"'), "sweep.sampling.method"),
        (("material.yield_stress_pa", "material.yield_pa"), "sweep.parameters[0].key"),
        (("effects.coulomb_friction.phi_deg", "effects.coulomb_friction.psi"), "sweep.parameters[1].key"),
        (("high = 140.0", "high = 20.0"), "sweep.parameters[0].high"),
        (('"numerics.end_time_s" = 1.0', '"numerics.end_time_s" = -1.0'), "numerics.end_time_s"),
        (("seed = 4", "seed = 4\nsamples_x = 1"), "sweep.sampling.samples_x"),
        (("effects.coulomb_friction.phi_deg", "material.yield_stress_pa"), "sweep.parameters[1].key"),  # twice
        (
            ('"numerics.end_time_s" = 1.0', '"numerics.end_time_s" = 1.0\n"material.yield_stress_pa" = 50.0'),
            "sweep.parameters[0].key",
        ),  # also fixed: which value would run?
    ],
)
def test_bad_sweep_files_exit_2_with_one_line_naming_the_field(tmp_path, capsys, edit, field):
    path = write(tmp_path, SMALL.replace(*edit))
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and field in err[0], err
    assert not (tmp_path / "out").exists()


def test_values_go_into_the_case(tmp_path):
    case = load_sweep(write(tmp_path, SMALL)).case
    new = apply_values(
        case,
        {"material.yield_stress_pa": 50.0, "numerics.smoothing_ratio": 3.0, "effects.coulomb_friction.phi_deg": 4.0},
    )
    assert new.material.yield_stress_pa == 50.0 and new.numerics.smoothing_ratio == 3.0
    assert [(e.name, dict(e.values)) for e in new.effects] == [("coulomb_friction", {"phi_deg": 4.0})]
    again = apply_values(new, {"effects.coulomb_friction.phi_deg": 6.0})  # an effect present: its value changed
    assert [dict(e.values) for e in again.effects] == [{"phi_deg": 6.0}]


def test_a_failed_run_is_a_row_and_the_sweep_goes_on(tmp_path, capsys):
    text = SMALL.replace('key = "material.yield_stress_pa"\ndistribution = "uniform"\nlow = 40.0\nhigh = 140.0',
                         'key = "material.viscosity_pa_s"\ndistribution = "list"\nvalues = [0.05, -1.0]')  # fmt: skip
    path = write(tmp_path, text)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "2"]) == 0
    rows = list(csv.DictReader((out / "runs.csv").open()))
    assert len(rows) == 8
    bad = [r for r in rows if r["material.viscosity_pa_s"] == "-1.0"]
    good = [r for r in rows if r["material.viscosity_pa_s"] == "0.05"]
    assert bad and good
    assert all(r["status"] == "bad input" and "viscosity_pa_s" in r["reason"] for r in bad)
    assert all(r["status"] == "ok" and float(r["final_tip_m"]) > 0 for r in good)
    summary = json.loads((out / "sweep.json").read_text())
    assert summary["status"] == {"ok": len(good), "bad input": len(bad)}
    assert (out / "sobol_indices.csv").exists()
    assert f"{len(good)} of 8 runs done, {len(bad)} failed" in capsys.readouterr().out


def test_every_run_failed_is_exit_3(tmp_path):
    text = SMALL.replace(
        'distribution = "uniform"\nlow = 40.0\nhigh = 140.0', 'distribution = "list"\nvalues = [-20.0]'
    )
    assert main(["sweep", str(write(tmp_path, text)), "--out", str(tmp_path / "out")]) == 3


def test_one_worker_and_two_give_the_same_rows(tmp_path):
    sweep = load_sweep(write(tmp_path, SMALL.replace('"saltelli"', '"lhs"').replace("samples = 2", "samples = 3")))
    with open_ensemble(1) as one, open_ensemble(2) as two:
        a, b = run_sweep(sweep, one), run_sweep(sweep, two)
    # repr: a tip still moving at the end has no stop time (NaN), and NaN != NaN
    key = lambda r: (r.index, r.inputs, r.status, r.final_tip_m, r.final_width_m, repr(r.stop_time_s), r.steps)  # noqa: E731
    assert [key(r) for r in a] == [key(r) for r in b]
    assert len({r.final_tip_m for r in a}) == 3  # three different runs, not one repeated


def test_an_interrupted_sweep_keeps_the_runs_done(tmp_path, monkeypatch):
    from pysph2d.ensembles import sweep as sweep_module

    real = sweep_module.run_one

    def stop_at_run_3(arg):
        if arg.index == 3:
            raise KeyboardInterrupt
        return real(arg)

    monkeypatch.setattr(sweep_module, "run_one", stop_at_run_3)
    out = tmp_path / "out"
    assert main(["sweep", str(write(tmp_path, SMALL)), "--out", str(out), "--workers", "1"]) == 130
    rows = list(csv.DictReader((out / "runs.csv").open()))
    assert [r["status"] for r in rows] == ["ok"] * 3 + ["interrupted"] * 5
    assert (out / "FAILED").read_text() == "interrupted after 3 of 8 runs; --resume runs the others\n"


def test_a_fixed_value_the_case_refuses_names_sweep_fixed(tmp_path):
    """A [fixed] value the case refuses is reported under sweep.fixed, where the user wrote it."""
    text = SMALL.replace("[fixed]\n", '[fixed]\n"material.density_kg_m3" = -5.0\n')
    with pytest.raises(CaseError) as err:
        load_sweep(write(tmp_path, text))
    assert err.value.field == "sweep.fixed" and "density_kg_m3" in str(err.value)


def test_thresholds_that_share_a_file_name_are_refused(tmp_path):
    """Two thresholds whose map files would have one name (%g) are refused."""
    valley = (EXAMPLES / "valley.toml").as_posix()
    text = (
        f'case = "{valley}"\n[[parameters]]\nkey = "material.yield_stress_pa"\ndistribution = "uniform"\n'
        "low = 1000.0\nhigh = 2000.0\n[maps]\nthresholds_m = [0.1, 0.1000001]\n"
    )
    with pytest.raises(CaseError, match="p_exceed_0.1m") as err:
        load_sweep(write(tmp_path, text))
    assert err.value.field == "sweep.maps.thresholds_m"


def test_a_sweep_file_given_through_a_symlink_reads_its_case_beside_the_file(tmp_path):
    """As a case file (load_case) and a measurement set do, a sweep file named through a symlink resolves
    `case` and `plugins` beside the file itself: `pysph2d sweep LINK.toml` said "cannot read the case file
    LINKDIR/cola_A_W67.toml"."""
    link = tmp_path / "my_sweep.toml"
    link.symlink_to(EXAMPLES / "sweep_cola.toml")
    assert load_sweep(link).case.name == load_sweep(EXAMPLES / "sweep_cola.toml").case.name


@pytest.mark.parametrize(
    ("key", "kind"),
    [("numerics.max_steps", "an integer"), ("material.rheology", "a string"), ("numerics.stop_at_rest", "true or")],
)
def test_a_continuous_distribution_of_a_key_that_takes_no_real_number_is_refused(tmp_path, capsys, key, kind):
    """A uniform over an integer, string or true/false key made every run a `bad input` row (exit 3 after
    the whole sweep had run); it is a bad sweep file: exit 2, one line naming the distribution, no run."""
    path = write(tmp_path, SMALL.replace('key = "material.yield_stress_pa"', f'key = "{key}"'))
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--workers", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("pysph2d: error: sweep.parameters[0].distribution: "), err
    assert kind in err[0] and "list" in err[0], err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (("low = 40.0", "low = -40.0"), "sweep.parameters[0].low"),  # a yield stress below 0 Pa
        (("low = 0.0\nhigh = 10.0", "low = 0.0\nhigh = 40.0"), "sweep.parameters[1].high"),  # phi in [0, 25] deg
        (
            ('distribution = "uniform"\nlow = 40.0', 'distribution = "normal"\nmean = 50.0\nstd = 20.0\nlow = -10.0'),
            "sweep.parameters[0].low",
        ),
    ],
)
def test_a_range_reaching_outside_the_keys_allowed_values_is_refused(tmp_path, capsys, edit, field):
    """A uniform range (or a normal's truncation bound) partly outside what the key takes made a share of
    the runs `bad input` rows, found only after the sweep; it is a bad sweep file: exit 2 naming the bound."""
    text = SMALL.replace("values = [0.0, 5.0, 10.0]", "low = 0.0\nhigh = 10.0").replace(
        'key = "effects.coulomb_friction.phi_deg"\ndistribution = "list"',
        'key = "effects.coulomb_friction.phi_deg"\ndistribution = "uniform"',
    )
    path = write(tmp_path, text.replace(*edit))
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--workers", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"pysph2d: error: {field}: "), err
    assert not (tmp_path / "out").exists()
    assert load_sweep(write(tmp_path, text)).runs == 8  # the same file with its ranges inside: accepted


def test_a_failed_runs_row_keeps_the_steps_it_took(monkeypatch):
    """A run that fails part-way (left the DEM, went unstable) records the steps it took before failing, from
    the partial result the solver attaches; the row said 0 steps."""
    from types import SimpleNamespace

    from pysph2d import solver
    from pysph2d.case import load_case
    from pysph2d.ensembles.sweep import RunTask, run_one
    from pysph2d.errors import SimulationError

    def fails_at_step_17(case, **kwargs):
        exc = SimulationError("a particle left the terrain", 0.34)
        exc.partial = SimpleNamespace(info={"steps": 17})  # type: ignore[attr-defined]
        raise exc

    monkeypatch.setattr(solver, "simulate", fails_at_step_17)
    case = load_case(EXAMPLES / "cola_A_W67.toml")
    row = run_one(RunTask(case=case, values={}, index=0))
    assert row.status == "failed" and row.steps == 17 and "at t = 0.34 s" in row.reason


@pytest.mark.parametrize("name, words", [("nope.toml", "does not exist"), ("cases", "is a folder")])
def test_a_missing_case_file_names_sweep_case(tmp_path, name, words):
    """A case file that is not there was reported as `case: cannot read ...`, a field of no file the user
    wrote; it is the sweep file's key sweep.case."""
    (tmp_path / "cases").mkdir()
    text = SMALL.replace(f'case = "{(EXAMPLES / "cola_A_W67.toml").as_posix()}"', f'case = "{name}"')
    with pytest.raises(CaseError) as err:
        load_sweep(write(tmp_path, text))
    assert err.value.field == "sweep.case" and words in str(err.value) and name in str(err.value)


def test_a_sweeps_tasks_are_named_fields_that_pickle_and_the_benchmark_builds_them_so(tmp_path):
    """run_one took a positional tuple: a field added to it (the calibration's misfit) broke the ensemble
    benchmark, which built the tuple by hand. A task is now a RunTask, made by sweep_tasks for a sweep and by
    name elsewhere; it travels to a worker pickled, and the benchmark's tasks are RunTasks run_one runs."""
    import pickle

    from pysph2d.ensembles.sweep import RunTask, run_one, sweep_tasks
    from tests.benchmarks.test_ensemble import _calls

    sweep = load_sweep(write(tmp_path, SMALL))
    tasks = sweep_tasks(sweep, [5, 2], None)
    assert [t.index for t in tasks] == [5, 2] and [t.values for t in tasks] == [sweep.design()[5], sweep.design()[2]]
    assert all(pickle.loads(pickle.dumps(t)) == t for t in tasks)
    with pytest.raises(TypeError):  # by name only: a positional task is refused where it is made
        RunTask(sweep.case, {}, 0)  # type: ignore[misc]
    calls = _calls(0)
    assert all(fn is run_one and isinstance(task, RunTask) for fn, task in calls)
    assert run_one(calls[0][1]).status == "ok"
