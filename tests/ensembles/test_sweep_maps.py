"""pysph2d sweep on a DEM case: the per-cell exceedance and quantile rasters, georeferenced to the DEM,
checked against the fraction counted by hand from the runs' own peak-thickness arrays."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import rasterio

from pysph2d.cli import main
from pysph2d.ensembles import open_ensemble
from pysph2d.ensembles.sweep import load_sweep, run_sweep

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"

TINY = f"""
case = "{(EXAMPLES / "valley.toml").as_posix()}"
[sampling]
method = "lhs"
samples = 4
seed = 3
[fixed]
"numerics.particle_spacing_m" = 5.0
"numerics.end_time_s" = 8.0
[[parameters]]
key = "material.yield_stress_pa"
distribution = "uniform"
low = 200.0
high = 3000.0
[[parameters]]
key = "effects.coulomb_friction.phi_deg"
distribution = "uniform"
low = 0.0
high = 20.0
[maps]
thresholds_m = [1.0, 0.1, 0.5]
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "sweep.toml"
    path.write_text(text)
    return path


def test_example_valley_sweep_loads():
    sweep = load_sweep(EXAMPLES / "sweep_valley.toml")
    assert sweep.has_maps and sweep.runs == 8 and sweep.thresholds_m == (0.1, 0.5, 1.0)
    assert sweep.case.numerics.particle_spacing_m == 2.5


def test_dem_sweep_writes_georeferenced_probability_maps(tmp_path):
    path = write(tmp_path, TINY)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "2"]) == 0
    sweep = load_sweep(path)
    with open_ensemble(1) as one:  # the same runs in one process: the per-run arrays to count by hand
        rows = run_sweep(sweep, one, sweep.reducer())
    with open_ensemble(2) as two:  # and bit for bit what two workers computed
        again = run_sweep(sweep, two, sweep.reducer())
    assert all(np.array_equal(r.map.full(), q.map.full()) for r, q in zip(rows, again))
    stacks = np.stack([r.map.full() for r in rows if r.status == "ok"]).astype(float)  # (runs, 3, ny, nx)
    # each run keeps the box of nodes it reached, a part of the DEM (all four here are smaller than it)
    assert all(0 < r.map.values[0].size < r.map.shape[0] * r.map.shape[1] for r in rows)
    peaks, speeds, pressures = stacks[:, 0], stacks[:, 1], stacks[:, 2]
    assert len(peaks) == 4 and peaks.dtype == float and len({float(p.max()) for p in peaks}) == 4
    with rasterio.open(EXAMPLES / "valley" / "valley_dem.tif") as dem:
        crs, transform, shape = dem.crs, dem.transform, dem.shape

    def read(name: str) -> np.ndarray:
        with rasterio.open(out / "maps" / f"{name}.tif") as src:
            assert src.crs == crs and src.transform.almost_equals(transform) and src.shape == shape
            return src.read(1, masked=True).filled(np.nan)[::-1]  # north-up file -> rows south to north

    probs = [read(f"p_exceed_{t:g}m") for t in (0.1, 0.5, 1.0)]
    for t, p in zip((0.1, 0.5, 1.0), probs):
        assert np.nanmin(p) >= 0.0 and np.nanmax(p) <= 1.0
        np.testing.assert_array_equal(p, np.mean(peaks > t, axis=0))  # counted by hand, exact (k / 4)
    assert np.all(probs[0] >= probs[1]) and np.all(probs[1] >= probs[2])
    assert probs[0].max() == 1.0 and 0.0 < probs[2].max()  # the flow reached cells past each threshold
    # peak speed and pressure (rho v^2, AvaFrame's ppr) the same way, at the sweep's default thresholds
    assert sweep.speed_thresholds_m_s == (1.0,) and sweep.pressure_thresholds_pa == (1000.0, 30000.0)
    np.testing.assert_array_equal(read("p_exceed_speed_1m_s"), np.mean(speeds > 1.0, axis=0))
    for t in (1000.0, 30000.0):
        np.testing.assert_array_equal(read(f"p_exceed_pressure_{t:g}pa"), np.mean(pressures > t, axis=0))
    low, high = read("p_exceed_pressure_1000pa"), read("p_exceed_pressure_30000pa")
    assert np.all(high <= low) and 0.0 < np.nansum(high) < np.nansum(low)  # fewer nodes pass the higher pressure
    np.testing.assert_allclose(read("peak_pressure_p95_pa"), np.percentile(pressures, 95.0, axis=0), rtol=1e-6)
    np.testing.assert_allclose(read("peak_speed_mean_m_s"), speeds.mean(axis=0), rtol=1e-6)
    density = sweep.case.material.density_kg_m3
    assert np.all(pressures <= density * speeds**2 * (1 + 1e-5) + 1e-3)  # the maps' own rho v^2, in float32
    mean, p05, p95 = (read(f"peak_thickness_{k}_m") for k in ("mean", "p05", "p95"))
    assert np.all(p05 <= mean + 1e-12) and np.all(mean <= p95 + 1e-12) and np.any(p05 < p95)
    np.testing.assert_allclose(mean, peaks.mean(axis=0), rtol=1e-12)
    assert {f.name for f in (out / "maps").iterdir()} >= {"p_exceed_0.1m.asc", "peak_thickness_p95_m.asc"}
    summary = json.loads((out / "sweep.json").read_text())
    assert summary["maps"]["thresholds_m"] == [0.1, 0.5, 1.0] and summary["maps"]["runs_used"] == 4
    # sweep.json lists every file of maps/, the ESRI grids' .prj included (they were left out)
    assert summary["maps"]["files"] == sorted(f.name for f in (out / "maps").iterdir())
    assert "p_exceed_0.1m.prj" in summary["maps"]["files"]
    # a DEM sweep's rows carry the site observables (pysph2d.site): the affected area is the area of the
    # nodes whose peak went above the case's threshold, counted here from the run's own peak array
    table = np.genfromtxt(out / "runs.csv", delimiter=",", names=True, dtype=None, encoding="utf-8")
    threshold = sweep.case.output.thickness_threshold_m
    cell = abs(transform.a * transform.e)
    for r, row in zip(rows, table):
        assert row["runout_m"] > 0.0 and 0.0 < row["travel_angle_deg"] < 90.0 and row["deposit_volume_m3"] > 0.0
        assert row["affected_area_m2"] == pytest.approx(cell * np.count_nonzero(r.map.values[0] > threshold), rel=0.02)


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (("thresholds_m = [1.0, 0.1, 0.5]", "thresholds_m = [0.0, 0.5]"), "sweep.maps.thresholds_m"),
        (("thresholds_m = [1.0, 0.1, 0.5]", "thresholds = [0.5]"), "sweep.maps.thresholds"),
        (("thresholds_m = [1.0, 0.1, 0.5]", "pressure_thresholds_pa = [-1.0]"), "sweep.maps.pressure_thresholds_pa"),
        (("thresholds_m = [1.0, 0.1, 0.5]", "speed_thresholds_m_s = []"), "sweep.maps.speed_thresholds_m_s"),
        (("valley.toml", "cola_A_W67.toml"), "sweep.maps"),  # a flume case has no DEM to map on
    ],
)
def test_bad_maps_table_exit_2_naming_the_field(tmp_path, capsys, edit, field):
    text = TINY.replace(*edit)
    if "cola" in edit[1]:
        text = text.replace('"numerics.particle_spacing_m" = 5.0', '"numerics.particle_spacing_m" = 0.02')
    assert main(["sweep", str(write(tmp_path, text)), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and field in err[0], err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("whole_stacks", [False, True])
def test_a_resumed_dem_sweep_has_the_maps_of_an_uninterrupted_one(tmp_path, monkeypatch, whole_stacks):
    """--resume of a DEM sweep: the runs done before the interrupt keep their peak-thickness maps (in
    .maps_of_runs_done.npz, dropped once the sweep is whole), so the probability maps equal those of the
    sweep run in one go, bit for bit; also from a file of before 2026-12-18, which held each run's whole
    stack instead of its box (whole_stacks)."""
    from pysph2d.ensembles import sweep as sweep_module
    from pysph2d.ensembles.maps import RunMap

    real = sweep_module.run_one

    def stop_at_run_2(arg):
        if arg.index == 2:
            raise KeyboardInterrupt
        return real(arg)

    path, out, whole = write(tmp_path, TINY), tmp_path / "out", tmp_path / "whole"
    monkeypatch.setattr(sweep_module, "run_one", stop_at_run_2)
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 130
    assert (out / ".maps_of_runs_done.npz").is_file()
    if whole_stacks:
        with np.load(out / ".maps_of_runs_done.npz") as npz:
            old = {k: RunMap.from_arrays(npz, k).full() for k in npz.files if not k.endswith("_box")}
        np.savez(out / ".maps_of_runs_done.npz", **old)
    monkeypatch.setattr(sweep_module, "run_one", real)
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1", "--resume"]) == 0
    assert main(["sweep", str(path), "--out", str(whole), "--workers", "1"]) == 0
    assert not (out / ".maps_of_runs_done.npz").exists()
    assert json.loads((out / "sweep.json").read_text())["maps"]["runs_used"] == 4
    for tif in sorted((whole / "maps").glob("*.tif")):
        with rasterio.open(tif) as a, rasterio.open(out / "maps" / tif.name) as b:
            assert np.array_equal(a.read(1), b.read(1)), tif.name


def test_a_dem_sweep_with_failed_runs_says_its_maps_leave_them_out(tmp_path, capsys, monkeypatch):
    """A run that fails (left the DEM: the farthest-reaching) is not in the exceedance maps; the command says
    the probabilities are then lower bounds where it would have reached, and sweep.json counts it. Before,
    only "1 failed" was printed, beside maps a hazard study would read as complete."""
    from pysph2d.ensembles import sweep as sweep_module

    real = sweep_module.run_one

    def run_2_leaves_the_dem(arg):
        row = real(arg)
        if arg.index == 2:
            row.status, row.reason, row.map = "failed", "a particle left the terrain (test)", None
        return row

    monkeypatch.setattr(sweep_module, "run_one", run_2_leaves_the_dem)
    out = tmp_path / "out"
    assert main(["sweep", str(write(tmp_path, TINY)), "--out", str(out), "--workers", "1"]) == 0
    said = capsys.readouterr().out
    assert "the maps are over the 3 runs that finished; the 1 that failed are not in them" in said
    assert "lower bounds" in said and 'on_leave = "remove"' in said
    maps = json.loads((out / "sweep.json").read_text())["maps"]
    assert maps["runs_used"] == 3 and maps["runs_failed_not_used"] == 1


def test_a_dem_sweeps_sobol_indices_are_of_the_site_observables(tmp_path):
    """A saltelli sweep of a DEM case gave indices of the flume's final tip (along +x) and width (in y) only, which
    say nothing of a valley's flow; they are of the site observables, each the estimator on its runs.csv column."""
    from pysph2d.ensembles.sobol import sobol_indices

    path = write(tmp_path, TINY.replace('method = "lhs"\nsamples = 4', 'method = "saltelli"\nsamples = 2'))
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "2"]) == 0
    table = np.genfromtxt(out / "runs.csv", delimiter=",", names=True, dtype=None, encoding="utf-8")
    assert table.size == 8 and set(table["status"]) == {"ok"}
    sobol = np.genfromtxt(out / "sobol_indices.csv", delimiter=",", names=True, dtype=None, encoding="utf-8")
    names = ["runout_m", "travel_angle_deg", "affected_area_m2", "deposit_volume_m3"]
    assert [str(o) for o in sobol["observable"][::2]] == names
    for name in names:
        idx = sobol_indices(table[name].astype(float), 2, seed=3)
        rows = sobol[sobol["observable"] == name]
        assert [str(r) for r in rows["input"]] == ["material.yield_stress_pa", "effects.coulomb_friction.phi_deg"]
        np.testing.assert_allclose(rows["first_order"], idx.first, atol=5e-5)  # the csv's 4 decimals
        np.testing.assert_allclose(rows["total"], idx.total, atol=5e-5)
