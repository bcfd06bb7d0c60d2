"""pysph2d.ensembles.calibrate: a sweep against a measurement set. The set's checks against the case, the
region of runs the data cannot tell from the best (on hand-made rows), and a small sweep whose chi2 per run
is the one `compare` gives for the same run."""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from typing import Any

import pytest
from scipy.stats import chi2 as chi2_dist

from pysph2d.cli import main
from pysph2d.compare import compare_run, run_model
from pysph2d.ensembles.calibrate import calibration, calibration_lines, near_edge, region_threshold
from pysph2d.ensembles.sweep import apply_values, load_sweep
from pysph2d.errors import CaseError
from pysph2d.measurements import PAPER_SET, load_measurements
from tests.ensembles.test_sweep import EXAMPLES, SMALL, write

MEASURED = f'measurements = "{PAPER_SET.parent.as_posix()}"\n'


@dataclass
class Row:
    """The part of a RunRow calibration reads."""

    index: int
    inputs: dict[str, Any]
    chi2: float
    status: str = "ok"


def test_the_region_is_the_runs_within_the_chi2_quantile_of_the_best():
    """Wilks: with d inputs the 95 % region is chi2 <= best + the 0.95 quantile of chi2 with d dof."""
    assert region_threshold(1) == pytest.approx(3.841458820694124)  # the textbook value
    assert region_threshold(2) == pytest.approx(chi2_dist.ppf(0.95, 2))
    rows = [Row(k, {"a": float(k)}, c) for k, c in enumerate([30.0, 12.0, 10.0, 13.8, 14.0, math.nan])]
    rows.append(Row(6, {"a": 6.0}, 5.0, status="failed"))  # a failed run's chi2 is not scored
    cal = calibration_of(rows, ["a"])
    assert cal["best_run"] == 2 and cal["best_chi2"] == 10.0 and cal["runs_scored"] == 5
    assert cal["runs_within"] == [2, 1, 3]  # 10, 12, 13.8 <= 10 + 3.84; 14 is not
    assert cal["input_ranges_within"] == {"a": [1.0, 3.0]}


def calibration_of(rows: list[Row], keys: list[str]) -> dict[str, Any]:
    from pysph2d.ensembles.calibrate import Misfit

    cal = calibration(Misfit("set.toml", 6, False), keys, rows)
    assert cal is not None
    return cal


def test_a_best_run_at_the_edge_of_the_sampled_range_is_said_to_be():
    """The optimum beyond the swept range shows as a best run at its end: the user is told to widen it."""
    rows = [Row(k, {"a": float(k), "b": float(7 * k % 10)}, 100.0 - k) for k in range(10)]
    assert near_edge(rows[9], rows, ["a", "b"]) == {"a": "high"}  # its b = 3 lies inside b's values 0-9
    assert near_edge(rows[5], rows, ["a"]) == {}
    lines = calibration_lines(calibration_of(rows, ["a"]))
    assert any("near the edge of the swept range of a (high end)" in line for line in lines)


@pytest.mark.parametrize(
    "extra, words",
    [
        ('measurements = "nope"\n', "sweep.measurements: nope: "),
        ('measurements = ""\n', "must name a measurement set"),
    ],
)
def test_a_bad_measurements_key_is_named(tmp_path, extra, words):
    with pytest.raises(CaseError) as err:
        load_sweep(write(tmp_path, extra + SMALL))
    assert err.value.field == "sweep.measurements" and words in str(err.value)


def test_a_case_that_stops_before_the_measured_times_is_refused(tmp_path):
    """The paper set's tip is read at 2.5 s; SMALL runs to 1 s, so its runs would be compared on nothing."""
    with pytest.raises(CaseError, match=r"reach 2.55 s .* the case runs to 1 s; set numerics.end_time_s >= 2.55"):
        load_sweep(write(tmp_path, MEASURED + SMALL))


def test_a_flume_set_on_a_dem_case_is_refused(tmp_path):
    valley = (EXAMPLES / "valley.toml").as_posix()
    text = (
        f'{MEASURED}case = "{valley}"\n[[parameters]]\nkey = "material.yield_stress_pa"\ndistribution = "uniform"\n'
        "low = 1000.0\nhigh = 2000.0\n"
    )
    with pytest.raises(CaseError, match="has no \\[\\[map\\]\\] observables; a DEM case is compared on maps"):
        load_sweep(write(tmp_path, text))


def test_each_runs_chi2_is_the_one_compare_gives_and_the_best_is_named(tmp_path, capsys):
    """The sweep's chi2 of a run equals compare_run's of the same case run alone (the same material, the
    time origin fitted the same way), sweep.json holds the calibration, and the command prints it."""
    text = MEASURED + SMALL.replace('"numerics.end_time_s" = 1.0', '"numerics.end_time_s" = 2.6')
    path = write(tmp_path, text)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 0
    captured = capsys.readouterr()
    printed = captured.out
    rows = list(csv.DictReader((out / "runs.csv").open()))
    assert "chi2" in rows[0] and "t0_s" in rows[0]
    sweep = load_sweep(path)
    mset = load_measurements(PAPER_SET)
    design = sweep.design()
    for k in (0, 3):
        alone = compare_run(mset, run_model(apply_values(sweep.case, design[k])))
        assert float(rows[k]["chi2"]) == pytest.approx(alone.chi2, rel=1e-12)
        assert float(rows[k]["t0_s"]) == pytest.approx(alone.t0_s, abs=1e-12)
    cal = json.loads((out / "sweep.json").read_text())["calibration"]
    best = min(range(len(rows)), key=lambda k: float(rows[k]["chi2"]))
    assert cal["best_run"] == best and cal["n"] == mset.n_points
    assert f"calibration: best run {best}, chi2 = " in printed and "runs within chi2 + " in printed
    # the case runs k = 2: compare says its front converges short, and so does the sweep against the set
    assert "note: the sweep's case runs k = 2 (numerics.smoothing_ratio)" in captured.err


def test_a_dem_sweep_against_a_site_set_scores_each_run_by_its_map_terms(tmp_path):
    """A site set's misfit is the sum of its map terms' z^2 (site_compare), the same as compare_site's."""
    from pysph2d.site_compare import chi2_of, misfit_terms, run_site

    site = EXAMPLES / "valley" / "measurements" / "measurements.toml"
    text = (
        f'case = "{(EXAMPLES / "valley.toml").as_posix()}"\nmeasurements = "{site.as_posix()}"\n'
        '[sampling]\nmethod = "lhs"\nsamples = 2\nseed = 3\n[fixed]\n"numerics.particle_spacing_m" = 5.0\n'
        '[[parameters]]\nkey = "material.yield_stress_pa"\ndistribution = "uniform"\nlow = 1000.0\nhigh = 2000.0\n'
    )
    path = write(tmp_path, text)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 0
    rows = list(csv.DictReader((out / "runs.csv").open()))
    assert "chi2" in rows[0] and "t0_s" not in rows[0]
    sweep = load_sweep(path)
    mset = load_measurements(site)
    alone = chi2_of(misfit_terms(run_site(apply_values(sweep.case, sweep.design()[1])), mset))
    assert float(rows[1]["chi2"]) == pytest.approx(alone, rel=1e-12)
    cal = json.loads((out / "sweep.json").read_text())["calibration"]
    assert cal["n"] == len(mset.maps) and cal["set"] == mset.name == "valley"  # not its folder's name


def _case_copy(tmp_path, old: str, new: str):
    """The example case with one line replaced, beside the sweep file."""
    text = (EXAMPLES / "cola_A_W67.toml").read_text()
    assert old in text
    case = tmp_path / "case.toml"
    case.write_text(text.replace(old, new))
    return case


@pytest.mark.parametrize(
    "old, new, words",
    [
        # compare runs the model at 0.05 s outputs: at 0.5 s the tip between outputs is a chord, another chi2
        ("interval_s = 0.05", "interval_s = 0.5", r"output.interval_s = 0.5 s is coarser than the 0.05 s"),
        # the set was measured on the 30 deg flume (its case, cola_flume.toml): a 25 deg one is another model
        ("incline_deg = 30.0", "incline_deg = 25.0", r"measured with terrain.incline_deg = 30.0 .* case has 25.0"),
        ("gate_height_m = 0.07", "gate_height_m = 0.05", r"release.gate_height_m = 0.07 .* case has 0.05"),
    ],
)
def test_a_case_that_is_not_the_one_compare_runs_is_refused(tmp_path, old, new, words):
    """A sweep's chi2 must be compare's: its case on the set's flume and release, at compare's output interval."""
    case = _case_copy(tmp_path, old, new)
    text = MEASURED + SMALL.replace('"numerics.end_time_s" = 1.0', '"numerics.end_time_s" = 2.6')
    text = text.replace((EXAMPLES / "cola_A_W67.toml").as_posix(), case.as_posix())
    with pytest.raises(CaseError, match=words) as err:
        load_sweep(write(tmp_path, text))
    assert err.value.field == "sweep.measurements"


def test_a_worker_loads_the_set_again_once_its_files_changed(tmp_path):
    """A Dask worker outlives a sweep: the set it loaded (cached per process) must not serve the next sweep
    after the set's CSV was edited."""
    import shutil

    from pysph2d.ensembles.calibrate import _set, load_misfit

    folder = tmp_path / "set"
    shutil.copytree(PAPER_SET.parent, folder)
    case = load_sweep(write(tmp_path, MEASURED + SMALL.replace("= 1.0\n", "= 2.6\n", 1))).case
    first = load_misfit(str(folder), tmp_path, case)
    assert _set(first.path, first.digest).observable("tip").value_m[-1] == pytest.approx(0.772)
    tip = folder / "tip.csv"
    tip.write_text(tip.read_text().replace("0.772", "0.700"))
    again = load_misfit(str(folder), tmp_path, case)
    assert _set(again.path, again.digest).observable("tip").value_m[-1] == pytest.approx(0.700)


def test_a_best_run_that_does_not_fit_within_sigma_is_said_to():
    """The region assumes a model that fits: a best chi2 above the 95 % quantile of chi2 with n - d = 5 degrees
    of freedom (11.07, the textbook value) is said to, the region being then too narrow."""
    rows = [Row(k, {"a": float(k)}, c) for k, c in enumerate([40.0, 30.0, 35.0, 50.0])]
    cal = calibration_of(rows, ["a"])
    assert cal["best_fit_level"] == pytest.approx(11.0705, abs=1e-4)
    assert any("does not fit the set within its sigma (chi2 30 > 11.1" in line for line in calibration_lines(cal))
    fits = calibration_of([Row(k, {"a": float(k)}, c) for k, c in enumerate([9.0, 10.0, 12.0])], ["a"])
    assert not any("does not fit" in line for line in calibration_lines(fits))


def test_the_fit_level_counts_the_fitted_time_origin(tmp_path):
    """A flume set's chi2 per run has the time origin fitted too (compare_run), so the best run's misfit has
    n - d - 1 degrees of freedom: the paper's set (6 points, a tip series, t0 within 0.05 s) swept over one input
    fits below the 95 % quantile of chi2 with 4 (9.49, the textbook value), not with 5 (11.07). A site's map terms
    fit no time origin: n - d."""
    from pysph2d.ensembles.calibrate import Misfit, load_misfit

    case = load_sweep(write(tmp_path, MEASURED + SMALL.replace("= 1.0\n", "= 2.6\n", 1))).case
    misfit = load_misfit(str(PAPER_SET.parent), tmp_path, case)
    assert misfit.n == 6
    rows = [Row(k, {"a": float(k)}, c) for k, c in enumerate([10.0, 12.0])]
    cal = calibration(misfit, ["a"], rows)
    assert cal is not None and cal["best_fit_level"] == pytest.approx(9.4877, abs=1e-4)
    assert misfit.nuisance == 1
    assert any("does not fit the set within its sigma (chi2 10 > 9.49" in line for line in calibration_lines(cal))
    site = calibration(Misfit("site.toml", 4, True), ["a"], rows)
    assert site is not None and site["best_fit_level"] == pytest.approx(chi2_dist.ppf(0.95, 3))


def test_a_sweep_does_not_write_into_its_measurement_sets_folder(tmp_path, capsys):
    """--out holding the set's files is refused, as compare refuses it (the set is one of the sweep's inputs)."""
    import shutil

    folder = tmp_path / "set"
    shutil.copytree(PAPER_SET.parent, folder)
    text = f'measurements = "{folder.as_posix()}"\n' + SMALL.replace("= 1.0\n", "= 2.6\n", 1)
    path = write(tmp_path, text)
    assert main(["sweep", str(path), "--out", str(folder), "--overwrite", "--dry-run"]) == 2
    assert "holds the input measurements.toml" in capsys.readouterr().err


def test_a_calibration_draws_its_dotty_plot_and_a_sweep_without_one_drops_it(tmp_path):
    """calibration.png (chi2 of each run against each input) beside sweep.json; the same --out run again
    without measurements (--overwrite) does not keep the earlier sweep's figure."""
    text = MEASURED + SMALL.replace('"numerics.end_time_s" = 1.0', '"numerics.end_time_s" = 2.6')
    out = tmp_path / "out"
    assert main(["sweep", str(write(tmp_path, text)), "--out", str(out), "--workers", "1"]) == 0
    figure = out / "calibration.png"
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and figure.stat().st_size > 10_000
    assert main(["sweep", str(write(tmp_path, SMALL)), "--out", str(out), "--workers", "1", "--overwrite"]) == 0
    assert not figure.exists() and "calibration" not in json.loads((out / "sweep.json").read_text())


def test_resume_refuses_a_sweep_whose_measurement_set_changed(tmp_path):
    """The set's files are in the sweep's fingerprint (by their hash): rows scored against other data are
    not kept by --resume."""
    import shutil

    shutil.copytree(PAPER_SET.parent, tmp_path / "set")
    text = f'measurements = "{(tmp_path / "set").as_posix()}"\n' + SMALL.replace(
        '"numerics.end_time_s" = 1.0', '"numerics.end_time_s" = 2.6'
    )
    path, out = write(tmp_path, text), tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 0
    tip = tmp_path / "set" / "tip.csv"
    tip.write_text(tip.read_text().replace("0.772", "0.700"))
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1", "--resume"]) == 2
