"""pysph2d.sweep_cli: the `sweep` command's arguments, its one-line refusals before any run (exit 2,
nothing written), what it writes into --out, --overwrite, the scheduler taken from the environment, and
the exit 3 of a sweep whose every run failed (the sweep file's own checks, the design and the interrupt:
tests/ensembles/test_sweep.py; the per-cell maps: tests/ensembles/test_sweep_maps.py)."""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import pytest

from pysph2d import sweep_cli
from pysph2d.cli import build_parser, main
from tests.ensembles.test_sweep import SMALL

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

# three runs of the paper's flume at i = 2 cm (about 50 particles) for 1 s: a few tens of ms each; the
# ensembles tests' small sweep (yield stress 40-140 Pa, Coulomb angle 0, 5 or 10 deg) sampled by a Latin hypercube
LHS = SMALL.replace('method = "saltelli"\nsamples = 2\nseed = 4', 'method = "lhs"\nsamples = 3\nseed = 7')
assert LHS != SMALL

# the columns of runs.csv for a flume case, as the README lists them (Sweeps and ensembles)
FLUME_COLUMNS = ["status", "final_tip_m", "final_width_m", "stop_time_s", "steps", "wall_time_s", "reason"]
SITE_COLUMNS = ["runout_m", "travel_angle_deg", "affected_area_m2", "deposit_volume_m3"]


@pytest.fixture(scope="module", autouse=True)
def _one_thread(one_thread):
    """Many tiny runs: OpenMP threads only cost time here (conftest.one_thread)."""


def write(tmp_path: Path, text: str = LHS) -> Path:
    path = tmp_path / "sweep.toml"
    path.write_text(text)
    return path


def read_rows(out: Path) -> list[dict[str, str]]:
    with (out / "runs.csv").open() as fh:
        return list(csv.DictReader(fh))


def test_parser_defaults_and_values(monkeypatch):
    """README: `--workers N` local processes, default 2; --scheduler, when not given, is resolved when the
    command runs (the environment's PYSPH2D_SCHEDULER, else local processes), so it parses to None."""
    monkeypatch.delenv("PYSPH2D_SCHEDULER", raising=False)
    args = build_parser().parse_args(["sweep", "s.toml", "--out", "o"])
    assert (args.sweep, args.out, args.overwrite, args.workers, args.scheduler) == ("s.toml", "o", False, 2, None)
    assert args.func is sweep_cli._cmd_sweep
    args = build_parser().parse_args(
        ["sweep", "s.toml", "--out", "o", "--overwrite", "--workers", "3", "--scheduler", "tcp://h:8786"]
    )
    assert (args.overwrite, args.workers, args.scheduler) == (True, 3, "tcp://h:8786")


def test_scheduler_options_on_any_parser():
    """add_scheduler_options: --workers an int defaulting to 2 with the caller's help, --scheduler ADDRESS."""
    parser = argparse.ArgumentParser(prog="x")
    sweep_cli.add_scheduler_options(parser, "processes that fit candidates")
    args = parser.parse_args([])
    assert (args.workers, args.scheduler) == (2, None)
    args = parser.parse_args(["--workers", "4", "--scheduler", "local"])
    assert (args.workers, args.scheduler) == (4, "local")
    text = " ".join(parser.format_help().split())
    assert "processes that fit candidates" in text and "--scheduler ADDRESS" in text and "PYSPH2D_SCHEDULER" in text


def test_help_is_complete_sentences_naming_the_outputs(capsys):
    """`pysph2d sweep --help` (not in tests/test_cli.py's list of commands): the description names what is
    written (README, Sweeps and ensembles: runs.csv, sweep.json, with saltelli the Sobol indices, for a DEM
    case the maps) and is whole sentences (issue 17: a help cut after its docstring's first line)."""
    with pytest.raises(SystemExit) as stop:
        main(["sweep", "--help"])
    text = capsys.readouterr().out
    assert stop.value.code == 0
    description = " ".join(text.split("\n\n")[1].split())
    assert "runs.csv" in description and "sweep.json" in description and "README" in description
    assert "Sobol" in description and "DEM" in description  # saltelli's indices, a DEM case's maps (README)
    assert description.endswith((".", ")")) and description.count("(") == description.count(")"), description
    assert all(opt in text for opt in ("--out", "--overwrite", "--workers", "--scheduler"))


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["sweep", "--out", "o"], "the following arguments are required: sweep"),
        (["sweep", "s.toml", "--out", "o", "--workers", "two"], "argument --workers: invalid int value: 'two'"),
    ],
)
def test_argument_errors_are_one_line_with_status_2(capsys, argv, words):
    with pytest.raises(SystemExit) as stop:
        main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert stop.value.code == 2 and len(err) == 1 and words in err[0], err


def _bad(tmp_path: Path, case: str) -> tuple[list[str], str, list[str]]:
    """(argv, the field the one line must start with, words it must hold) of one bad input."""
    out = str(tmp_path / "out")
    if case == "workers 0":
        return ["sweep", str(write(tmp_path)), "--out", out, "--workers", "0"], "--workers", [">= 1", "0"]
    if case == "workers -3":
        return ["sweep", str(write(tmp_path)), "--out", out, "--workers", "-3"], "--workers", [">= 1", "-3"]
    if case == "no such file":
        return ["sweep", str(tmp_path / "none.toml"), "--out", out], "sweep", ["none.toml"]
    if case == "not TOML":
        return ["sweep", str(write(tmp_path, "case = [\n")), "--out", out], "sweep", ["TOML"]
    if case == "out is a file":
        (tmp_path / "out").write_text("x\n")
        return ["sweep", str(write(tmp_path)), "--out", out], "--out", ["is a file"]
    if case == "out not empty":
        (tmp_path / "out").mkdir()
        (tmp_path / "out" / "notes.txt").write_text("mine\n")
        return ["sweep", str(write(tmp_path)), "--out", out], "--out", ["not empty", "--overwrite"]
    if case == "out holds the sweep file":  # refused even with --overwrite: it would mix with the inputs
        return ["sweep", str(write(tmp_path)), "--out", str(tmp_path), "--overwrite"], "--out", ["sweep.toml"]
    if case == "out holds the case file":  # the case's folder, not the sweep file's: refused with --overwrite
        site, sw = tmp_path / "site", tmp_path / "sw"
        site.mkdir()
        sw.mkdir()
        (site / "my_case.toml").write_text((EXAMPLES / "cola_A_W67.toml").read_text())
        text = LHS.replace(f'case = "{(EXAMPLES / "cola_A_W67.toml").as_posix()}"', 'case = "../site/my_case.toml"')
        (sw / "sweep.toml").write_text(text)
        return ["sweep", str(sw / "sweep.toml"), "--out", str(site), "--overwrite"], "--out", ["my_case.toml"]
    if case == "out holds the DEM in maps/":  # a DEM case's maps/ is replaced whole: its inputs there are refused
        site, sw = tmp_path / "site", tmp_path / "sw"
        (site / "maps").mkdir(parents=True)
        for name in ("valley_dem.tif", "release.geojson", "thalweg.geojson"):
            (site / "maps" / name).write_bytes((EXAMPLES / "valley" / name).read_bytes())
        # the case file itself outside --out, its DEM, release and path in --out's maps/
        (tmp_path / "valley.toml").write_text((EXAMPLES / "valley.toml").read_text().replace("valley/", "site/maps/"))
        sw.mkdir()
        (sw / "sweep.toml").write_text(
            'case = "../valley.toml"\n[[parameters]]\nkey = "material.yield_stress_pa"\n'
            'distribution = "uniform"\nlow = 200.0\nhigh = 3000.0\n'
        )
        return ["sweep", str(sw / "sweep.toml"), "--out", str(site), "--overwrite"], "--out", ["maps/valley_dem.tif"]
    if case == "above the memory limit":  # pysph2d.preflight's estimate, by hand, at i = 2 cm, k = 2, 1 s:
        # terrain (1.866 / 0.01 + 2) (0.5 / 0.01 + 2) = 9807 nodes x 80 B = 0.78 MB, the largest part; output
        # grid at i / 2 over the bed plus 2 supports: 204.6 x 68 cells x 40 B = 0.56 MB; 52.5 particles x
        # (400 + 80 x 22 outputs) B = 0.11 MB; 1.46 MB in all, above a 1 MB limit: refused on the terrain's key
        text = LHS.replace('"numerics.end_time_s" = 1.0', '"numerics.end_time_s" = 1.0\n"numerics.memory_limit_mb" = 1')
        return ["sweep", str(write(tmp_path, text)), "--out", out], "terrain.grid_spacing_m", ["memory_limit_mb"]
    raise AssertionError(case)


@pytest.mark.parametrize(
    "case",
    [
        "workers 0",
        "workers -3",
        "no such file",
        "not TOML",
        "out is a file",
        "out not empty",
        "out holds the sweep file",
        "out holds the case file",
        "out holds the DEM in maps/",
        "above the memory limit",
    ],
)
def test_bad_input_is_one_line_exit_2_before_any_run_nothing_written(tmp_path, capsys, case):
    """Module docstring and README: everything is checked before the first run; bad input is exit 2 with
    one line naming the field and what is allowed, no traceback, nothing written."""
    argv, field, words = _bad(tmp_path, case)
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    assert main(argv) == 2
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"pysph2d: error: {field}: "), err
    assert all(w in err[0] for w in words), err
    assert "Traceback" not in captured.err and "runs done" not in captured.out + captured.err
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before  # nothing written


@pytest.mark.parametrize(("workers", "where"), [(1, "this process"), (2, "2 local processes")])
def test_an_lhs_sweep_writes_runs_csv_and_sweep_json(tmp_path, capsys, workers, where):
    """lhs: runs.csv (README's columns) and sweep.json, no Sobol indices (those are saltelli's). The design
    is a Latin hypercube of 3 points: each third of [40, 140] Pa holds one yield stress and each of the
    three listed angles comes once (a list's entries are equally likely: one per third of [0, 1))."""
    path = write(tmp_path)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--workers", str(workers)]) == 0
    assert {p.name for p in out.iterdir()} == {"runs.csv", "sweep.json"}
    header = (out / "runs.csv").read_text().splitlines()[0].split(",")
    assert header == ["run", "material.yield_stress_pa", "effects.coulomb_friction.phi_deg", *FLUME_COLUMNS]
    rows = read_rows(out)
    assert [r["run"] for r in rows] == ["0", "1", "2"]
    assert all(r["status"] == "ok" and r["reason"] == "" for r in rows)
    assert all(float(r["final_tip_m"]) > 0 and int(r["steps"]) > 0 for r in rows)
    assert sorted(float(r["effects.coulomb_friction.phi_deg"]) for r in rows) == [0.0, 5.0, 10.0]
    yields = [float(r["material.yield_stress_pa"]) for r in rows]
    assert sorted(int((y - 40.0) / (100.0 / 3.0)) for y in yields) == [0, 1, 2]
    summary = json.loads((out / "sweep.json").read_text())
    assert (summary["method"], summary["samples"], summary["seed"], summary["runs"]) == ("lhs", 3, 7, 3)
    assert summary["status"] == {"ok": 3} and summary["sobol_indices"] == [] and summary["ran_on"] == where
    assert summary["sweep"] == str(path) and summary["case"] == "cola_A_W67"
    assert [p["key"] for p in summary["parameters"]] == ["material.yield_stress_pa", "effects.coulomb_friction.phi_deg"]
    lines = capsys.readouterr().out.strip().splitlines()
    assert all(w in lines[0] for w in ("3 runs", "cola_A_W67", "lhs", where)), lines
    assert all(w in lines[-1] for w in ("3 of 3 runs done", "runs.csv", "sweep.json", str(out))), lines
    assert "sobol_indices.csv" not in lines[-1] and "rasters" not in lines[-1]


def test_overwrite_writes_into_a_non_empty_out_and_keeps_the_rest(tmp_path):
    """--overwrite (help: write into an existing non-empty --out): an old runs.csv is replaced whole, a file
    of the user's is left alone."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine\n")
    (out / "runs.csv").write_text("stale\n")
    assert main(["sweep", str(write(tmp_path)), "--out", str(out), "--overwrite", "--workers", "1"]) == 0
    assert (out / "notes.txt").read_text() == "mine\n"
    assert len(read_rows(out)) == 3 and "stale" not in (out / "runs.csv").read_text()
    assert {p.name for p in out.iterdir()} == {"notes.txt", "runs.csv", "sweep.json"}


def test_the_scheduler_comes_from_the_environment_unless_the_option_is_empty(tmp_path, monkeypatch, capsys):
    """--scheduler's help and the README: the default is the environment's PYSPH2D_SCHEDULER ("local": a
    Dask LocalCluster, which needs Dask: made missing here, so a refusal on --scheduler shows it was
    asked for); an empty --scheduler means the local processes even then."""
    monkeypatch.setenv("PYSPH2D_SCHEDULER", "local")
    monkeypatch.setitem(sys.modules, "distributed", None)  # as if not installed: its import fails
    path = write(tmp_path)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("pysph2d: error: --scheduler: "), err
    assert not out.exists()
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1", "--scheduler", ""]) == 0
    assert json.loads((out / "sweep.json").read_text())["ran_on"] == "this process"


def test_every_run_failed_is_exit_3_with_one_line_and_the_rows_kept(tmp_path, capsys):
    """Module docstring: a run that fails is a row with its reason; the command fails (exit 3) only when
    every run failed. Two viscosities the case refuses (both < 0): two rows of status `bad input`, and one
    line on stderr with the first run's reason (it names the field), no traceback."""
    text = LHS.replace('key = "material.yield_stress_pa"\ndistribution = "uniform"\nlow = 40.0\nhigh = 140.0',
                       'key = "material.viscosity_pa_s"\ndistribution = "list"\nvalues = [-1.0, -2.0]')  # fmt: skip
    text = text.replace("samples = 3", "samples = 2").replace("values = [0.0, 5.0, 10.0]", "values = [0.0, 5.0]")
    out = tmp_path / "out"
    assert main(["sweep", str(write(tmp_path, text)), "--out", str(out), "--workers", "1"]) == 3
    captured = capsys.readouterr()
    err = [line for line in captured.err.splitlines() if not line.startswith("sweep: ")]  # not the progress
    assert len(err) == 1 and err[0].startswith("pysph2d: run failed: ") and "viscosity_pa_s" in err[0], err
    assert "Traceback" not in captured.err
    rows = read_rows(out)
    assert sorted(float(r["material.viscosity_pa_s"]) for r in rows) == [-2.0, -1.0]
    assert all(r["status"] == "bad input" and "viscosity_pa_s" in r["reason"] for r in rows)
    assert json.loads((out / "sweep.json").read_text())["status"] == {"bad input": 2}
    assert "0 of 2 runs done, 2 failed" in captured.out


def test_a_dem_sweep_says_how_many_rasters_it_wrote(tmp_path, capsys):
    """A DEM case (module docstring of pysph2d.ensembles.sweep): maps/ holds P(peak > t) for each threshold
    and the mean, 5 and 95 % of peak thickness, speed and pressure, each as GeoTIFF and ESRI ASCII: one threshold
    of each gives 3 x (1 + 3) x 2 = 24 rasters, which the closing line counts; runs.csv ends with the site
    observables."""
    text = f"""
case = "{(EXAMPLES / "valley.toml").as_posix()}"
[sampling]
method = "lhs"
samples = 2
seed = 3
[fixed]
"numerics.particle_spacing_m" = 5.0
"numerics.end_time_s" = 4.0
[[parameters]]
key = "material.yield_stress_pa"
distribution = "uniform"
low = 200.0
high = 3000.0
[maps]
thresholds_m = [0.5]
speed_thresholds_m_s = [2.0]
pressure_thresholds_pa = [5000.0]
"""
    out = tmp_path / "out"
    assert main(["sweep", str(write(tmp_path, text)), "--out", str(out), "--workers", "1"]) == 0
    stats = {
        f"peak_{q}_{s}_{u}"
        for q, u in (("thickness", "m"), ("speed", "m_s"), ("pressure", "pa"))
        for s in ("mean", "p05", "p95")
    }
    layers = {"p_exceed_0.5m", "p_exceed_speed_2m_s", "p_exceed_pressure_5000pa"} | stats
    maps = [p for p in (out / "maps").iterdir() if p.suffix in (".tif", ".asc")]
    assert sorted(p.name for p in maps) == sorted(f"{n}{s}" for n in layers for s in (".tif", ".asc"))
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert "24 rasters in maps/" in last and "runs.csv" in last and "sweep.json" in last, last
    header = (out / "runs.csv").read_text().splitlines()[0].split(",")
    assert header == ["run", "material.yield_stress_pa", *FLUME_COLUMNS, *SITE_COLUMNS]


def test_a_rerun_sweep_drops_the_stale_failed_and_indices(tmp_path):
    """A completed sweep (--overwrite) drops an earlier interrupted one's FAILED and another design's
    Sobol indices, and keeps the user's own files."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "FAILED").write_text("interrupted after 1 of 3 runs\n")
    (out / "sobol_indices.csv").write_text("observable,input\n")
    (out / "notes.txt").write_text("mine\n")
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(LHS)
    assert main(["sweep", str(sweep), "--out", str(out), "--overwrite", "--workers", "1"]) == 0
    assert {p.name for p in out.iterdir()} == {"notes.txt", "runs.csv", "sweep.json"}


def test_a_list_entry_of_the_wrong_type_is_a_bad_sweep_file(tmp_path, capsys):
    """A string in a list of numbers is a bad sweep file (exit 2, one line, nothing written), not a run
    that fails."""
    out = tmp_path / "out"
    text = LHS.replace("values = [0.0, 5.0, 10.0]", 'values = [0.0, "5"]')
    assert main(["sweep", str(write(tmp_path, text)), "--out", str(out), "--workers", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("pysph2d: error: sweep.parameters[1].values[1]: "), err
    assert not out.exists()


def test_a_swept_spacing_too_fine_to_hold_is_a_bad_input_row_not_an_error(tmp_path):
    """Each run gets `run`'s pre-flight: a swept spacing too fine to hold is a bad-input row, not a
    MemoryError."""
    text = LHS.replace('"numerics.particle_spacing_m" = 0.02\n', "").replace(
        'key = "material.yield_stress_pa"\ndistribution = "uniform"\nlow = 40.0\nhigh = 140.0',
        'key = "numerics.particle_spacing_m"\ndistribution = "list"\nvalues = [0.02, 1e-6]',
    )
    out = tmp_path / "out"
    assert main(["sweep", str(write(tmp_path, text)), "--out", str(out), "--workers", "1"]) == 0
    with (out / "runs.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    fine = [r for r in rows if float(r["numerics.particle_spacing_m"]) < 1e-3]
    assert fine and all(r["status"] == "bad input" and "particle_spacing_m" in r["reason"] for r in fine), fine


def test_a_flume_sweep_over_a_dem_sweep_drops_its_stale_maps(tmp_path):
    """--overwrite with a flume sweep into the --out of an earlier DEM sweep: the old maps/ are not this
    sweep's (they were kept, beside a runs.csv of another case, for a GIS user to open)."""
    out = tmp_path / "out"
    (out / "maps").mkdir(parents=True)
    (out / "maps" / "p_exceed_0.1m.tif").write_bytes(b"stale")
    assert main(["sweep", str(write(tmp_path)), "--out", str(out), "--overwrite", "--workers", "1"]) == 0
    assert {p.name for p in out.iterdir()} == {"runs.csv", "sweep.json"}


def test_a_second_interrupt_while_the_runs_done_are_written_waits_for_them(tmp_path, monkeypatch):
    """Ctrl-C twice (or `timeout -s INT`, which signals the command and then its whole group): the second
    SIGINT came while the interrupted sweep wrote its outputs and left runs.csv alone (a DEM sweep: no
    maps, no sweep.json, no FAILED: an unfinished sweep that looked finished). Now the files are written
    first, then the command ends with 130."""
    import os
    import signal

    from pysph2d.ensembles import sweep as sweep_module

    real_run, real_csv = sweep_module.run_one, sweep_module.rows_csv

    def stop_at_run_2(arg):
        if arg.index == 2:
            raise KeyboardInterrupt
        return real_run(arg)

    def second_signal(*args):
        os.kill(os.getpid(), signal.SIGINT)  # delivered at once, in the middle of the writing
        return real_csv(*args)

    monkeypatch.setattr(sweep_module, "run_one", stop_at_run_2)
    monkeypatch.setattr(sweep_module, "rows_csv", second_signal)
    out = tmp_path / "out"
    assert main(["sweep", str(write(tmp_path)), "--out", str(out), "--workers", "1"]) == 130
    assert {p.name for p in out.iterdir()} == {"FAILED", "runs.csv", "sweep.json"}
    assert [r["status"] for r in read_rows(out)] == ["ok", "ok", "interrupted"]
    assert (out / "FAILED").read_text().startswith("interrupted after 2 of 3 runs")


def _interrupt_at(monkeypatch, stop_at: int, ran: list[int]) -> None:
    """run_one that records the runs it is given and raises KeyboardInterrupt (Ctrl-C) at run stop_at."""
    from pysph2d.ensembles import sweep as sweep_module

    monkeypatch.undo()  # the real run_one, not an earlier call's wrapper
    real = sweep_module.run_one

    def counted(arg):
        if arg.index == stop_at:
            raise KeyboardInterrupt
        ran.append(arg.index)
        return real(arg)

    monkeypatch.setattr(sweep_module, "run_one", counted)


def test_resume_runs_only_the_runs_an_interrupt_left_and_equals_an_uninterrupted_sweep(tmp_path, monkeypatch, capsys):
    """An interrupted sweep's runs were kept but never reused: the same --out was refused (not empty) and
    --overwrite ran every run again. --resume keeps the rows done (read back bit for bit) and runs the
    others; the result is the uninterrupted sweep's, wall times aside."""
    path, out, whole = write(tmp_path), tmp_path / "out", tmp_path / "whole"
    ran: list[int] = []
    _interrupt_at(monkeypatch, 2, ran)
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 130
    assert ran == [0, 1] and "--resume" in (out / "FAILED").read_text()
    ran.clear()
    _interrupt_at(monkeypatch, -1, ran)
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1", "--resume"]) == 0
    assert ran == [2] and "resuming: 2 runs kept" in capsys.readouterr().out
    assert main(["sweep", str(path), "--out", str(whole), "--workers", "1"]) == 0
    a, b = read_rows(out), read_rows(whole)
    for r in (*a, *b):
        r.pop("wall_time_s")
    assert a == b and {p.name for p in out.iterdir()} == {"runs.csv", "sweep.json"}
    ran.clear()  # a finished sweep resumed: nothing to run
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1", "--resume"]) == 0 and ran == []


def test_resume_refuses_the_results_of_a_changed_sweep(tmp_path, monkeypatch, capsys):
    """The sweep file changed between the interrupted run and --resume (another end time): its rows are not
    this sweep's; exit 2 on --resume, nothing run, the earlier files untouched. --resume with --overwrite
    is refused too."""
    path, out = write(tmp_path), tmp_path / "out"
    ran: list[int] = []
    _interrupt_at(monkeypatch, 2, ran)
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 130
    before = (out / "runs.csv").read_text()
    capsys.readouterr()
    ran.clear()
    path.write_text(LHS.replace('"numerics.end_time_s" = 1.0', '"numerics.end_time_s" = 0.8'))
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1", "--resume"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("pysph2d: error: --resume: ") and "another sweep" in err[0], err
    assert ran == [] and (out / "runs.csv").read_text() == before
    assert main(["sweep", str(path), "--out", str(out), "--resume", "--overwrite"]) == 2
    assert "--resume" in capsys.readouterr().err


def test_dry_run_prints_the_design_and_the_estimate_and_writes_nothing(tmp_path, capsys):
    """--dry-run (help): everything checked, the design and the cost estimate printed, nothing run, nothing
    written, exit 0; a normal sweep prints the estimate before its runs."""
    path, out = write(tmp_path), tmp_path / "out"
    before = sorted(tmp_path.rglob("*"))
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1", "--dry-run"]) == 0
    assert sorted(tmp_path.rglob("*")) == before and not out.exists()
    text = capsys.readouterr().out
    assert "design: lhs, 3 samples = 3 runs, seed 7" in text
    assert "material.yield_stress_pa: uniform (low = 40, high = 140); the runs take" in text
    assert "effects.coulomb_friction.phi_deg: list (values = [0.0, 5.0, 10.0]); the runs take 0.0, 5.0, 10.0" in text
    assert "fixed: numerics.particle_spacing_m = 0.02, numerics.end_time_s = 1.0" in text
    assert (
        "estimate: " in text and "3 runs: " in text and "basis: run 0 timed" in text and "dry run: nothing run" in text
    )
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].startswith("  estimate: ") and lines[2].startswith("  basis: ")


def test_a_dry_run_needs_no_out_and_a_sweep_does(tmp_path, capsys):
    """--dry-run only prints: it runs without --out (it asked for one and checked it); a sweep without --out, or
    --resume without the earlier run's --out, is refused with one line naming the option."""
    path = write(tmp_path)
    before = sorted(tmp_path.rglob("*"))
    assert main(["sweep", str(path), "--workers", "1", "--dry-run"]) == 0
    assert "dry run: nothing run, nothing written" in capsys.readouterr().out
    assert sorted(tmp_path.rglob("*")) == before
    assert main(["sweep", str(path), "--workers", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("pysph2d: error: --out: is required"), err
    assert main(["sweep", str(path), "--workers", "1", "--dry-run", "--resume"]) == 2
    assert "--resume: needs the --out" in capsys.readouterr().err


def test_a_finished_sweep_resumed_has_no_estimate(tmp_path, capsys):
    """--resume with nothing left to run: no pilot, no estimate line."""
    path, out = write(tmp_path), tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 0
    capsys.readouterr()
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1", "--resume", "--dry-run"]) == 0
    text = capsys.readouterr().out
    assert "0 to run" in text and "estimate" not in text


def test_a_pilot_that_fails_leaves_the_sweep_to_run(tmp_path, capsys, monkeypatch):
    """The cost pilot caught only CaseError and SimulationError: anything else it raised stopped the sweep
    before any run. The estimate is then said to be missing and the runs go on."""
    from pysph2d.ensembles import cost

    def broken(*args, **kwargs):
        raise RuntimeError("a worker lost")

    monkeypatch.setattr(cost, "run_pilot", broken)
    path = tmp_path / "sweep.toml"
    path.write_text(SMALL)
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--workers", "1"]) == 0
    out = capsys.readouterr().out
    assert "estimate: none, the pilot failed (RuntimeError: a worker lost)" in out and "runs done" in out


def test_a_sweep_into_a_new_out_that_another_sweep_took_meanwhile_is_refused(tmp_path, monkeypatch, capsys):
    """A sweep writes into --out itself: two sweeps given the same new folder both found it missing and both
    wrote their rows there. A sweep now makes and holds --out after its checks and looks again: while the
    other (here a process holding the folder's lock) runs, or once it has filled the folder, this one is
    refused (exit 2, one line on --out) and writes nothing."""
    import subprocess

    holder = "import fcntl, os, sys, time\nos.makedirs(sys.argv[1])\nfd = os.open(sys.argv[1], os.O_RDONLY)\n"
    holder += "fcntl.flock(fd, fcntl.LOCK_EX)\nprint('held', flush=True)\ntime.sleep(120)\n"
    others: list[subprocess.Popen[str]] = []

    def the_other_sweep_starts(sweep, done, ens):  # while this one estimates its cost
        others.append(subprocess.Popen([sys.executable, "-c", holder, str(out)], stdout=subprocess.PIPE, text=True))
        assert others[0].stdout is not None and others[0].stdout.readline() == "held\n"

    out = tmp_path / "new"
    monkeypatch.setattr(sweep_cli, "_print_estimate", the_other_sweep_starts)
    try:
        assert main(["sweep", str(write(tmp_path)), "--out", str(out), "--workers", "1"]) == 2
    finally:
        for p in others:
            p.kill()
            p.wait()
    err = capsys.readouterr().err
    assert "--out" in err and "is being written by another pysph2d command" in err and len(err.splitlines()) == 1
    assert not any(out.iterdir())

    def the_other_sweep_finished(sweep, done, ens):
        filled.mkdir()
        (filled / "runs.csv").write_text("the other sweep's\n")

    filled = tmp_path / "filled"
    monkeypatch.setattr(sweep_cli, "_print_estimate", the_other_sweep_finished)
    assert main(["sweep", str(write(tmp_path)), "--out", str(filled), "--workers", "1"]) == 2
    assert "is not empty" in capsys.readouterr().err and (filled / "runs.csv").read_text() == "the other sweep's\n"
