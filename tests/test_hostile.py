"""Issue 13, one test per defect: hostile input and faults give exit 2/3/130, one line, no traceback,
no silent wrong answer and no lost work (pysph2d.guard, pysph2d.preflight)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from pysph2d import cli
from pysph2d.case import case_from_dict, load_case, to_toml
from pysph2d.effects import Effect, ParticleState
from pysph2d.errors import CaseError, SimulationError
from pysph2d.solver import simulate
from tests.helpers import incline_layer

ROOT = Path(__file__).resolve().parent.parent
TIP = "time_s,value_m,sigma_m\n0.0,0.0,0.01\n0.2,0.1,0.01\n0.4,0.2,0.01\n"


def _layer(**over: Any) -> dict[str, Any]:
    """The small periodic layer, short (0.1 s), as plain data."""
    data = incline_layer(**over)
    data["numerics"]["end_time_s"] = over.get("numerics", {}).get("end_time_s", 0.1)
    return data


def _open_layer(**over: Any) -> dict[str, Any]:
    """A non-periodic layer in the middle of a plane (free to leave it)."""
    data = _layer(**over)
    for key in ("periodic_x_m", "periodic_x0_m", "periodic_y_m", "periodic_y0_m"):
        data["numerics"].pop(key)
    return data


def _write_case(tmp: Path, data: dict[str, Any], name: str = "case.toml") -> Path:
    """A case file from valid data (the canonical TOML, so descriptions may hold anything)."""
    path = tmp / name
    path.write_text(to_toml(case_from_dict(data, base_dir=tmp)))
    return path


def _cli(capsys, *argv: str) -> tuple[int, str]:
    """cli.main in-process: (exit status, stderr)."""
    code = cli.main(list(argv))
    err = capsys.readouterr().err
    return code, err


def _one_line(err: str) -> bool:
    return "Traceback" not in err and len(err.strip().splitlines()) == 1


def _raw_case(tmp: Path, text: str) -> Path:
    path = tmp / "case.toml"
    path.write_text(text)
    return path


def _with(data: dict[str, Any], section: str, key: str, value: Any) -> dict[str, Any]:
    data[section][key] = value
    return data


def _run_raw(tmp: Path, capsys, data: dict[str, Any], extra: str = "") -> tuple[int, str, Path]:
    """Run a (possibly invalid) case written without validation."""
    from tests.test_cli import _toml

    case = _raw_case(tmp, _toml(data) + extra)
    out = tmp / "out"
    code, err = _cli(capsys, "run", str(case), "--out", str(out))
    return code, err, out


# ---- silent wrong results ---------------------------------------------------------------------


def test_last_output_lands_at_end_time():
    res = simulate(case_from_dict(_layer(numerics={"end_time_s": 0.5}, output={"interval_s": 0.3})))
    np.testing.assert_allclose(res.series["time_s"], [0.0, 0.3, 0.5])


class _NanYield(Effect):
    name = "nan_yield"

    def before_step(self, sim: ParticleState, t_s: float, dt_s: float) -> None:
        sim.tau_y_added[:] = np.nan


class _NegativeVisc(Effect):
    name = "neg_visc"

    def after_step(self, sim: ParticleState, t_s: float, dt_s: float) -> None:
        sim.consistency_factor[:] = -1.0


class _WrongSize(Effect):
    name = "wrong_size"

    def before_step(self, sim: ParticleState, t_s: float, dt_s: float) -> None:
        sim.ax_extra = np.zeros(sim.n + 3)


class _WritesMaterial(Effect):
    name = "writes_material"

    def before_step(self, sim: ParticleState, t_s: float, dt_s: float) -> None:
        sim.tau_y[:] = 0.0


class _Raises(Effect):
    name = "raiser"

    def setup(self, sim: ParticleState) -> None:
        raise ZeroDivisionError("boom")


class _Exits(Effect):
    name = "exiter"

    def before_step(self, sim: ParticleState, t_s: float, dt_s: float) -> None:
        sys.exit(0)


@pytest.mark.parametrize(
    "effect, words",
    [
        (_NanYield(), "sim.tau_y_added holds NaN"),
        (_NegativeVisc(), "after after_step, sim.consistency_factor must be >= 0"),
        (_WrongSize(), "AttributeError: sim.ax_extra cannot be rebound"),
        (_WritesMaterial(), "read-only (sim.tau_y, consistency and flow_index"),
        (_Raises(), "setup raised ZeroDivisionError: boom"),
        (_Exits(), "before_step raised SystemExit"),
    ],
)
def test_plugin_bad_state_or_raise_is_an_error_naming_it(effect, words):
    """In setup it is bad input (CaseError, nothing run); in a step's hook the run failed at that time
    (SimulationError, whose partial result the CLI keeps)."""
    kind = CaseError if isinstance(effect, _Raises) else SimulationError
    with pytest.raises(kind, match=f"^plug-in {effect.name}: ") as info:
        simulate(case_from_dict(_layer()), effects=[effect])
    assert words in str(info.value)
    assert kind is CaseError or "(at t = " in str(info.value)


def test_a_plugin_failing_mid_run_fails_the_run_and_keeps_what_was_computed(tmp_path, capsys):
    """Exit 3 with the outputs up to the failure and a FAILED file, as for any failed run (not exit 2:
    the input was accepted and the run had started)."""
    plugin = tmp_path / "late.py"
    plugin.write_text(
        "from pysph2d.effects import Effect, Param\n"
        "class FailsLate(Effect):\n"
        "    name = 'fails_late'\n"
        "    params = (Param('after_s', 's', 0.0, 1.0, 0.05, 'when it fails'),)\n"
        "    def before_step(self, sim, t_s, dt_s):\n"
        "        if t_s > self['after_s']:\n"
        "            raise ZeroDivisionError('late')\n"
    )
    data = _layer(numerics={"end_time_s": 0.2}, output={"interval_s": 0.02})
    data["effects"] = [{"name": "fails_late", "plugin": "late.py"}]
    out = tmp_path / "o"
    code, err = _cli(capsys, "run", str(_write_case(tmp_path, data)), "--out", str(out))
    assert code == 3 and "plug-in fails_late: before_step raised ZeroDivisionError: late (at t = " in err
    assert (out / "FAILED").exists() and (out / "series.csv").exists()


def test_tau_b_at_t0_is_not_nan(tmp_path, capsys):
    code, _ = _cli(capsys, "run", str(_write_case(tmp_path, _layer())), "--out", str(tmp_path / "o"))
    assert code == 0
    tau = np.load(tmp_path / "o" / "particles.npz")["tau_b_pa"]
    assert np.all(np.isfinite(tau)) and np.all(tau[0] == 0.0)


def _asc(path: Path, nx: int, ny: int, header_nx: int, header_ny: int, cellsize: str = "0.05") -> Path:
    z = np.linspace(1.0, 0.0, nx)[None, :].repeat(ny, 0)
    rows = "\n".join(" ".join(f"{v:.4f}" for v in row) for row in z)
    path.write_text(f"ncols {header_nx}\nnrows {header_ny}\nxllcorner 0\nyllcorner 0\ncellsize {cellsize}\n{rows}\n")
    return path


def _dem_case(tmp: Path, dem: str) -> dict[str, Any]:
    data = _open_layer(release={"x_min_m": 0.1, "x_max_m": 0.2, "y_min_m": 0.1, "y_max_m": 0.2})
    data["terrain"] = {"kind": "dem_file", "file": dem}
    return data


def test_asc_with_swapped_ncols_nrows_is_refused(tmp_path, capsys):
    _asc(tmp_path / "dem.asc", 12, 8, 8, 12)
    code, err, out = _run_raw(tmp_path, capsys, _dem_case(tmp_path, "dem.asc"))
    assert code == 2 and "swapped" in err and _one_line(err) and not out.exists()


def test_wall_with_nan_coordinate_is_refused(tmp_path, capsys):
    code, err, out = _run_raw(
        tmp_path, capsys, _layer(), "\n[[walls]]\nx1_m = 0.0\ny1_m = nan\nx2_m = 0.4\ny2_m = 0.0\n"
    )
    assert code == 2 and "walls[0].y1_m" in err and _one_line(err) and not out.exists()


@pytest.mark.parametrize("value", [1e308, 1e6, 0.5])
def test_absurd_thickness_threshold_is_refused(tmp_path, capsys, value):
    code, err, out = _run_raw(tmp_path, capsys, _with(_layer(), "output", "thickness_threshold_m", value))
    assert code == 2 and "output.thickness_threshold_m" in err and _one_line(err) and not out.exists()


@pytest.mark.parametrize("spacing_m", [0.2, 5.0])  # cm or mm meant: the Cola box as one particle
def test_a_spacing_coarser_than_the_release_is_refused(tmp_path, capsys, spacing_m):
    """Fewer than release.MIN_PARTICLES particles is no SPH flow: the spacing is named (not the detection
    threshold, which such a release's depth also fails), with the largest spacing that would do."""
    data = tomllib.loads(Path("examples/cola_A_W67.toml").read_text())
    data["numerics"]["particle_spacing_m"] = spacing_m
    code, err, out = _run_raw(tmp_path, capsys, data)
    assert code == 2 and _one_line(err) and not out.exists()
    assert "numerics.particle_spacing_m: must give the release at least 10 particles, got" in err and " m gives " in err


def test_a_density_in_g_per_cm3_is_refused(tmp_path, capsys):
    code, err, out = _run_raw(tmp_path, capsys, _with(_layer(), "material", "density_kg_m3", 1.6))
    assert code == 2 and "material.density_kg_m3: must lie in [100.0, 10000.0] kg/m3" in err and _one_line(err)
    assert not out.exists()


def _leaving_set(tmp: Path) -> Path:
    """A measurement set whose model leaves the (very short) DEM."""
    case = load_case(ROOT / "pysph2d" / "data" / "cola_flume.toml")
    case = case.replace(terrain={"runout_length_m": 0.05}, numerics={"particle_spacing_m": 0.02})
    (tmp / "short.toml").write_text(to_toml(case))
    (tmp / "tip.csv").write_text(TIP)
    path = tmp / "m.toml"
    path.write_text(
        'name = "short"\ncase = "short.toml"\n[material]\ndensity = 1600.0\nyield_stress = 1.0\n'
        'viscosity = 0.01\n[[observable]]\nkind = "tip"\nfile = "tip.csv"\n'
    )
    return path


def test_compare_model_leaving_the_dem_exits_3(tmp_path, capsys):
    out = tmp_path / "cmp"
    code, err = _cli(capsys, "compare", str(_leaving_set(tmp_path)), "--out", str(out))
    assert code == 3 and "left the terrain" in err and " m/s (DEM x in " in err and _one_line(err)
    assert not (out / "metrics.json").exists()


def test_existing_out_is_refused_unless_overwrite(tmp_path, capsys):
    case = _write_case(tmp_path, _layer())
    out = tmp_path / "o"
    out.mkdir()
    (out / "mine.txt").write_text("keep")
    code, err = _cli(capsys, "run", str(case), "--out", str(out))
    assert code == 2 and "--overwrite" in err and _one_line(err) and not (out / "series.csv").exists()
    code, err = _cli(capsys, "run", str(case), "--out", str(out), "--overwrite")
    assert code == 0 and (out / "series.csv").exists()


def test_out_equal_to_the_case_folder_is_refused(tmp_path, capsys):
    case = _write_case(tmp_path, _layer())
    before = case.read_text()
    for extra in ([], ["--overwrite"]):
        code, err = _cli(capsys, "run", str(case), "--out", str(tmp_path), *extra)
        assert code == 2 and "input" in err and _one_line(err)
    assert case.read_text() == before and not (tmp_path / "series.csv").exists()


def test_description_with_newline_writes_a_valid_resolved_case(tmp_path, capsys):
    data = _layer()
    data["description"] = 'two\nlines, a "quote", a tab\t and a \\ backslash \x01'
    code, _ = _cli(capsys, "run", str(_write_case(tmp_path, data)), "--out", str(tmp_path / "o"))
    assert code == 0
    again = tomllib.loads((tmp_path / "o" / "case.toml").read_text())
    assert again["description"] == data["description"]


def test_resolved_dem_case_reruns_from_elsewhere(tmp_path, capsys):
    x, y = np.linspace(0, 0.5, 11), np.linspace(0, 0.3, 7)
    np.savez(tmp_path / "dem.npz", x_m=x, y_m=y, z_m=np.zeros((7, 11)))
    data = _dem_case(tmp_path, "dem.npz")
    code, _ = _cli(capsys, "run", str(_write_case(tmp_path, data)), "--out", str(tmp_path / "a" / "o"))
    assert code == 0
    resolved = tmp_path / "a" / "o" / "case.toml"
    code, err = _cli(capsys, "run", str(resolved), "--out", str(tmp_path / "b"))
    assert code == 0, err


@pytest.mark.parametrize(
    "section, key, value", [("numerics", "periodic_x_m", float("inf")), ("material", "viscosity_pa_s", 1e308)]
)
def test_infinite_or_huge_values_are_refused(tmp_path, capsys, section, key, value):
    code, err, out = _run_raw(tmp_path, capsys, _with(_layer(), section, key, value))
    assert code == 2 and f"{section}.{key}" in err and _one_line(err) and not out.exists()


# ---- tracebacks --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "section, key, value, field",
    [
        ("numerics", "particle_spacing_m", 1e-5, "numerics.particle_spacing_m"),
        ("terrain", "grid_spacing_m", 1e-6, "terrain.grid_spacing_m"),
        ("output", "grid_spacing_m", 1e-7, "output.grid_spacing_m"),
        ("output", "interval_s", 1e-9, "output.interval_s"),
    ],
)
def test_sizes_nobody_can_hold_are_refused_at_once(tmp_path, capsys, section, key, value, field):
    started = time.perf_counter()
    code, err, out = _run_raw(tmp_path, capsys, _with(_layer(), section, key, value))
    assert code == 2 and field in err and _one_line(err) and not out.exists()
    assert time.perf_counter() - started < 5.0


def test_memory_limit_key_raises_the_limit(tmp_path, capsys):
    data = _with(_layer(), "output", "interval_s", 1e-6)
    data["numerics"]["memory_limit_mb"] = 1e-3
    code, err, _ = _run_raw(tmp_path, capsys, data)
    assert code == 2 and "above the limit 1e-06 GB (numerics.memory_limit_mb)" in err


@pytest.mark.parametrize(
    "section, key, value",
    [
        ("numerics", "particle_spacing_m", 1e308),
        ("numerics", "smoothing_ratio", 1e308),
        ("numerics", "end_time_s", 1e308),
        ("terrain", "width_m", 1e308),
        ("output", "grid_spacing_m", float("inf")),
    ],
)
def test_1e308_and_inf_are_refused(tmp_path, capsys, section, key, value):
    code, err, out = _run_raw(tmp_path, capsys, _with(_layer(), section, key, value))
    assert code == 2 and f"{section}.{key}" in err and _one_line(err) and not out.exists()


def test_disc_smaller_than_the_spacing_is_a_case_error(tmp_path, capsys):
    data = _open_layer()
    data["release"] = {"kind": "disc", "centre_x_m": 0.2, "centre_y_m": 0.1, "radius_m": 0.001, "thickness_m": 0.02}
    code, err, out = _run_raw(tmp_path, capsys, data)
    assert code == 2 and err.startswith("pysph2d: error: release") and _one_line(err) and not out.exists()


def test_non_utf8_case_file_is_refused(tmp_path, capsys):
    case = tmp_path / "case.toml"
    case.write_bytes(_write_case(tmp_path, _layer(), "ok.toml").read_bytes().replace(b"layer", b"l\xe4yer"))
    code, err = _cli(capsys, "run", str(case), "--out", str(tmp_path / "o"))
    assert code == 2 and "UTF-8" in err and _one_line(err)


@pytest.mark.parametrize(
    "text, words",
    [
        # read by GDAL (pysph2d.georaster): its refusal, or pysph2d's own check of the geotransform
        ("ncols abc\nnrows 3\ncellsize 0.1\n1 2 3\n", "not a raster GDAL can read"),
        ("ncols 3\nnrows 3\ncellsize nan\n1 2 3\n1 2 3\n1 2 3\n", "non-finite geotransform"),
        ("ncols 3\nnrows 3\ncellsize 0.1\n1 2 \xe4\n", "not a raster GDAL can read"),
    ],
)
def test_bad_asc_is_refused_naming_the_problem(tmp_path, capsys, text, words):
    (tmp_path / "dem.asc").write_bytes(text.encode("latin-1"))
    code, err, _ = _run_raw(tmp_path, capsys, _dem_case(tmp_path, "dem.asc"))
    assert code == 2 and "terrain.file" in err and words in err and _one_line(err)


def _npz(path: Path, kind: str) -> None:
    x, y, z = np.linspace(0, 0.5, 6), np.linspace(0, 0.3, 4), np.zeros((4, 6))
    if kind == "empty":
        path.write_bytes(b"")
    elif kind == "garbage":
        path.write_bytes(os.urandom(300))
    elif kind == "object":
        np.savez(path, x_m=np.array([None, 1], dtype=object), y_m=y, z_m=z)
    elif kind == "string":
        np.savez(path, x_m=np.array(["a", "b"]), y_m=y, z_m=z)
    elif kind == "nan_x":
        np.savez(path, x_m=np.r_[x[:-1], np.nan], y_m=y, z_m=z)


@pytest.mark.parametrize(
    "kind, words",
    [
        ("empty", "not a readable"),
        ("garbage", "not a readable"),
        ("object", "not a readable"),
        ("string", "must hold numbers"),
        ("nan_x", "x_m must be finite"),
    ],
)
def test_bad_npz_is_refused(tmp_path, capsys, kind, words):
    _npz(tmp_path / "dem.npz", kind)
    code, err, _ = _run_raw(tmp_path, capsys, _dem_case(tmp_path, "dem.npz"))
    assert code == 2 and "terrain.file" in err and words in err and _one_line(err)


def _no_simulation(monkeypatch) -> None:
    """Make any simulation fail loudly: the refusal must come before it."""
    import pysph2d.solver

    monkeypatch.setattr(pysph2d.solver, "prepare", lambda *a, **k: pytest.fail("simulated before refusing"))


@pytest.mark.parametrize("where", ["file", "below_file", "proc"])
def test_unwritable_out_is_refused_before_the_run(tmp_path, capsys, monkeypatch, where):
    case = _write_case(tmp_path, _layer())
    (tmp_path / "afile").write_text("x")
    out = {"file": tmp_path / "afile", "below_file": tmp_path / "afile" / "sub", "proc": Path("/proc/pysph2d-out")}
    _no_simulation(monkeypatch)
    code, err = _cli(capsys, "run", str(case), "--out", str(out[where]))
    assert code == 2 and err.startswith("pysph2d: error: --out") and _one_line(err)


def test_diagnose_json_unwritable_is_refused_before_the_diagnosis(tmp_path, capsys, monkeypatch):
    import pysph2d.diagnose

    monkeypatch.setattr(pysph2d.diagnose, "diagnose", lambda *a, **k: pytest.fail("diagnosed before refusing"))
    (tmp_path / "afile").write_text("x")
    mset = ROOT / "pysph2d" / "data" / "cola_A_W67" / "measurements.toml"
    code, err = _cli(capsys, "diagnose", str(mset), "--json", str(tmp_path / "afile" / "d.json"))
    assert code == 2 and err.startswith("pysph2d: error: --json") and _one_line(err)


def test_measurement_time_1e308_is_refused(tmp_path, capsys):
    (tmp_path / "tip.csv").write_text("time_s,value_m,sigma_m\n0,0,0.01\n1e308,0.5,0.01\n")
    path = tmp_path / "m.toml"
    path.write_text(
        'name = "t"\n[material]\ndensity = 1600.0\nyield_stress = 30.0\nviscosity = 0.05\n'
        '[[observable]]\nkind = "tip"\nfile = "tip.csv"\n'
    )
    code, err = _cli(capsys, "compare", str(path), "--out", str(tmp_path / "c"))
    assert code == 2 and "line 3, column time_s" in err and _one_line(err)


# ---- other -------------------------------------------------------------------------------------


def _tip_set(tmp: Path, raw: bytes, extra: str = "") -> Path:
    (tmp / "tip.csv").write_bytes(raw)
    path = tmp / "m.toml"
    path.write_text(
        f'name = "t"\n{extra}[material]\ndensity = 1600.0\nyield_stress = 30.0\nviscosity = 0.05\n'
        '[[observable]]\nkind = "tip"\nfile = "tip.csv"\n'
    )
    return path


@pytest.mark.parametrize(
    "raw",
    [
        b"\xef\xbb\xbf" + TIP.encode(),
        TIP.replace("\n", "\r\n").encode(),
        b"\xef\xbb\xbf" + TIP.replace("\n", "\r\n").encode(),
    ],
)
def test_csv_with_utf8_bom_or_crlf_works(tmp_path, raw):
    from pysph2d.measurements import load_measurements

    mset = load_measurements(_tip_set(tmp_path, raw))
    np.testing.assert_allclose(mset.observable("tip").axis, [0.0, 0.2, 0.4])


def test_csv_blank_lines_give_the_right_line_number(tmp_path):
    from pysph2d.measurements import load_measurements

    raw = b"time_s,value_m,sigma_m\n\n0.0,0.0,0.01\n\n\n0.2,x,0.01\n"
    with pytest.raises(CaseError, match="tip.csv line 6, column value_m"):
        load_measurements(_tip_set(tmp_path, raw))
    with pytest.raises(CaseError, match="line 6: sigma_m must be > 0"):
        load_measurements(_tip_set(tmp_path, b"time_s,value_m,sigma_m\n\n0.0,0.0,0.01\n\n\n0.2,0.1,0\n"))


def test_non_utf8_csv_is_refused(tmp_path):
    from pysph2d.measurements import load_measurements

    with pytest.raises(CaseError, match="not UTF-8"):
        load_measurements(_tip_set(tmp_path, TIP.encode() + b"0.6,\xe4,0.01\n"))


@pytest.mark.parametrize(
    "extra, raw", [("time_origin_uncertainty_s = 1e4\n", TIP.encode()), ("", (TIP + "1e6,0.3,0.01\n").encode())]
)
def test_huge_time_origin_or_times_are_refused(tmp_path, extra, raw):
    from pysph2d.measurements import load_measurements

    with pytest.raises(CaseError, match="time_origin_uncertainty_s|column time_s"):
        load_measurements(_tip_set(tmp_path, raw, extra))


def test_plugin_calling_sys_exit_at_import_is_a_case_error(tmp_path, capsys):
    plugin = tmp_path / "bye.py"
    plugin.write_text("import sys\nsys.exit(0)\n")
    mset = ROOT / "pysph2d" / "data" / "cola_A_W67" / "measurements.toml"
    code, err = _cli(capsys, "compare", str(mset), "--plugin", str(plugin), "--out", str(tmp_path / "c"))
    assert code == 2 and "bye.py" in err and "SystemExit" in err and _one_line(err)


def _leaving_case(tmp: Path, x0: float = 0.0) -> Path:
    """A frictionless layer on a short plane (UTM-like x0) that runs off its end after a few outputs."""
    data = _open_layer(material={"rheology": "frictionless"}, numerics={"end_time_s": 2.0}, output={"interval_s": 0.05})
    data["terrain"]["x0_m"] = x0
    data["release"].update({"x_min_m": x0 + 0.1, "x_max_m": x0 + 0.3})
    return _write_case(tmp, data)


def test_failed_run_keeps_its_outputs_marked_failed_with_utm_digits(tmp_path, capsys):
    out = tmp_path / "o"
    code, err = _cli(capsys, "run", str(_leaving_case(tmp_path, 652400.0)), "--out", str(out))
    assert code == 3 and "left the terrain" in err and _one_line(err)
    assert "652400.400 m" in err or "652400.4" in err  # the DEM's end, to the mm
    assert "e+05" not in err
    failed = (out / "FAILED").read_text()
    assert "left the terrain" in failed
    rows = np.loadtxt(out / "series.csv", delimiter=",", skiprows=1, ndmin=2)
    assert rows.shape[0] >= 2 and np.all(np.diff(rows[:, 0]) > 0)
    assert np.load(out / "particles.npz")["x_m"].shape[0] == rows.shape[0]
    assert not list(tmp_path.glob(".pysph2d-*"))


def test_debug_shows_the_traceback(tmp_path, capsys, monkeypatch):
    case = _raw_case(tmp_path, "[numerics]\ncolour = 1\n")
    code, err = _cli(capsys, "--debug", "run", str(case), "--out", str(tmp_path / "o"))
    assert code == 2 and "Traceback" in err and err.strip().splitlines()[-1].startswith("pysph2d: error:")
    monkeypatch.setenv("PYSPH2D_DEBUG", "1")
    code, err = _cli(capsys, "run", str(case), "--out", str(tmp_path / "o"))
    assert code == 2 and "Traceback" in err


def test_internal_error_is_one_line(tmp_path, capsys, monkeypatch):
    import pysph2d.case

    monkeypatch.setattr(pysph2d.case, "load_case", lambda p: {}["boom"])
    code, err = _cli(capsys, "run", str(tmp_path / "c.toml"), "--out", str(tmp_path / "o"))
    assert code == 70 and "internal error" in err and "KeyError" in err and _one_line(err)


def _long_run(tmp: Path) -> Path:
    """A case that runs for many seconds (fine spacing, long end time)."""
    data = _layer(numerics={"end_time_s": 30.0, "particle_spacing_m": 0.004}, output={"interval_s": 0.01})
    data["numerics"]["stop_at_rest"] = False
    return _write_case(tmp, data)


def _wait_until_caught(pid: int, sig: int, timeout_s: float = 120.0) -> None:
    """Until the process catches `sig` (the SigCgt mask in /proc/PID/status); 4 s where there is no /proc."""
    status = Path(f"/proc/{pid}/status")
    if not status.exists():
        time.sleep(4.0)
        return
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = next((ln for ln in status.read_text().splitlines() if ln.startswith("SigCgt:")), "SigCgt: 0")
        if int(line.split()[1], 16) >> (sig - 1) & 1:
            return
        time.sleep(0.05)
    raise AssertionError(f"process {pid} did not take over signal {sig} within {timeout_s:g} s")


@pytest.mark.parametrize("sig, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_interrupt_exits_with_its_status_keeps_outputs_and_no_staging(tmp_path, sig, status):
    out = tmp_path / "o"
    proc = subprocess.Popen(
        [sys.executable, "-m", "pysph2d", "run", str(_long_run(tmp_path)), "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    # the signal goes once pysph2d has taken the signals over (Linux: SIGTERM in the caught-signal mask of the
    # process; Python itself catches SIGINT from its start), then two seconds into the run, not after a fixed
    # time: on a loaded machine the start alone takes seconds
    _wait_until_caught(proc.pid, signal.SIGTERM)
    time.sleep(2.0)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == status, err
    assert "Traceback" not in err and "interrupted" in err
    assert "interrupted" in (out / "FAILED").read_text()
    assert (out / "series.csv").exists() and not list(tmp_path.glob(".pysph2d-*"))


def _wait_until_held(pid: int, folder: Path, timeout_s: float = 120.0) -> None:
    """Until process pid holds a flock on folder (Linux: /proc/locks names the holder's pid and the inode)."""
    locks = Path("/proc/locks")
    if not locks.exists():
        pytest.skip("no /proc/locks to see the lock taken")
    inode = str(folder.stat().st_ino)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for line in locks.read_text().splitlines():
            parts = line.split()
            if "FLOCK" in parts and str(pid) in parts and any(p.split(":")[-1] == inode for p in parts):
                return
        time.sleep(0.05)
    raise AssertionError(f"process {pid} did not hold {folder} within {timeout_s:g} s")


def _pysph2d(*argv: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "pysph2d", *argv], capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT], ids=["kill-9", "ctrl-c"])
def test_a_second_run_into_the_out_a_first_is_writing_is_refused_and_an_ended_one_leaves_no_lock(tmp_path, sig):
    """Two `pysph2d run` into one empty folder the user made: both found it empty, both ran, and the files
    of the one that finished second were moved in over the first's, file by file. The first now holds the
    folder (a flock on it) while it runs: the second is refused at once, exit 2, one line on --out. The lock
    dies with the process: after kill -9 (no clean-up ran) or Ctrl-C the folder is free again."""
    out, short = tmp_path / "made", _write_case(tmp_path, _layer(), "short.toml")
    out.mkdir()
    first = subprocess.Popen(
        [sys.executable, "-m", "pysph2d", "run", str(_long_run(tmp_path)), "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        _wait_until_held(first.pid, out)
        second = _pysph2d("run", str(short), "--out", str(out))
        assert second.returncode == 2, second.stderr
        assert second.stderr.startswith(f"pysph2d: error: --out: {out} is being written by another pysph2d command")
        assert _one_line(second.stderr) and not any(out.iterdir())
        sweep = tmp_path / "sweep.toml"  # a sweep is refused the same way
        sweep.write_text(
            'case = "short.toml"\n[sampling]\nsamples = 2\n[[parameters]]\nkey = "material.yield_stress_pa"\n'
            'distribution = "uniform"\nlow = 10.0\nhigh = 20.0\n'
        )
        third = _pysph2d("sweep", str(sweep), "--out", str(out), "--workers", "1")
        assert third.returncode == 2 and "is being written by another pysph2d command" in third.stderr, third.stderr
    finally:
        first.send_signal(sig)
        first.communicate(timeout=60)
    assert first.returncode == (-9 if sig == signal.SIGKILL else 130)
    again = _pysph2d("run", str(short), "--out", str(out), "--overwrite")
    assert again.returncode == 0, again.stderr
    assert (out / "series.csv").exists() and not (out / "FAILED").exists()


def test_summary_json_of_compare_is_complete(tmp_path, capsys):
    (tmp_path / "tip.csv").write_text(TIP)
    path = tmp_path / "m.toml"
    path.write_text(
        'name = "t"\n[material]\ndensity = 1600.0\nyield_stress = 60.0\nviscosity = 0.05\n'
        '[[observable]]\nkind = "tip"\nfile = "tip.csv"\n'
    )
    code, err = _cli(capsys, "compare", str(path), "--particle-spacing", "0.02", "--out", str(tmp_path / "c"))
    assert code == 0, err
    assert json.loads((tmp_path / "c" / "metrics.json").read_text())["runs"]
    assert not list((tmp_path / "c").glob(".metrics.json.*"))


def test_compare_and_diagnose_refuse_a_non_empty_out_without_overwrite(tmp_path, capsys):
    """As `run`: an existing non-empty --out is refused before any model run unless --overwrite."""
    from pysph2d.measurements import PAPER_SET

    out = tmp_path / "used"
    out.mkdir()
    (out / "old.txt").write_text("keep me")
    for cmd in ("compare", "diagnose"):
        code, err = _cli(capsys, cmd, str(PAPER_SET), "--out", str(out))
        assert code == 2 and "--overwrite" in err and "Traceback" not in err
    assert (out / "old.txt").read_text() == "keep me" and len(list(out.iterdir())) == 1


def _no_rung_or_report(monkeypatch) -> None:
    """Make running a rung or building the report fail loudly: the refusal must come before it."""
    from pysph2d.verification import registry, report

    monkeypatch.setattr(registry, "run_rungs", lambda *a, **k: pytest.fail("ran rungs before refusing"))
    monkeypatch.setattr(report, "build_report", lambda *a, **k: pytest.fail("built the report before refusing"))


@pytest.mark.parametrize("cmd", ["verify", "report"])
@pytest.mark.parametrize("where", ["file", "below_file", "proc"])
def test_verify_and_report_refuse_an_unwritable_out_before_any_work(tmp_path, capsys, monkeypatch, cmd, where):
    """Issue 17/13: a file, a path below a file or under /proc as --out was an internal error (exit 70)."""
    (tmp_path / "afile").write_text("x")
    out = {"file": tmp_path / "afile", "below_file": tmp_path / "afile" / "x", "proc": Path("/proc/pysph2d-nope")}
    _no_rung_or_report(monkeypatch)
    before = sorted(tmp_path.rglob("*"))
    code, err = _cli(capsys, cmd, "--out", str(out[where]), *(["--rung", "ritter"] if cmd == "verify" else []))
    assert code == 2 and err.startswith("pysph2d: error: --out") and _one_line(err)
    assert "allowed: a" in err and "folder" in err
    assert sorted(tmp_path.rglob("*")) == before and (tmp_path / "afile").read_text() == "x"


def test_verify_and_report_accept_an_existing_output_folder(tmp_path, capsys, monkeypatch):
    """`make report` reruns into its own report/ (which holds bench.json): not refused as non-empty."""
    from pysph2d.verification import registry, report

    (tmp_path / "bench.json").write_text("[]")
    seen: list[Path] = []
    monkeypatch.setattr(registry, "run_rungs", lambda names, quick, out_dir: seen.append(out_dir) or [])
    monkeypatch.setattr(report, "build_report", lambda out_dir, quick: seen.append(out_dir) or {})
    assert _cli(capsys, "verify", "--out", str(tmp_path))[0] == 0
    assert _cli(capsys, "report", "--out", str(tmp_path))[0] == 0
    assert seen == [tmp_path, tmp_path]


def test_verify_refuses_an_unknown_rung_before_running_any(tmp_path, capsys, monkeypatch):
    _no_rung_or_report(monkeypatch)
    code, err = _cli(capsys, "verify", "--rung", "ritter", "--rung", "nope", "--out", str(tmp_path / "v"))
    assert code == 2 and err.startswith("pysph2d: error: --rung") and "stoker" in err and _one_line(err)
    assert not (tmp_path / "v").exists()


def test_compare_into_a_new_out_that_another_run_filled_meanwhile(tmp_path, capsys, monkeypatch):
    """Two compares started together into one new --out: the one that finishes second keeps its files in
    out-2 and says so (exit 2); the first one's files stay as they were (they used to be replaced file by file)."""
    from pysph2d import compare as compare_mod

    (tmp_path / "tip.csv").write_text(TIP)
    path = tmp_path / "m.toml"
    path.write_text(
        'name = "t"\n[material]\ndensity = 1600.0\nyield_stress = 60.0\nviscosity = 0.05\n'
        '[[observable]]\nkind = "tip"\nfile = "tip.csv"\n'
    )
    out = tmp_path / "c"
    real = compare_mod.compare

    def other_run_finishes_first(*args, **kwargs):
        out.mkdir(exist_ok=True)
        (out / "metrics.json").write_text('{"the": "other run"}')
        return real(*args, **kwargs)

    monkeypatch.setattr(compare_mod, "compare", other_run_finishes_first)
    code, err = _cli(capsys, "compare", str(path), "--particle-spacing", "0.02", "--out", str(out))
    assert code == 2 and _one_line(err) and "another run" in err and str(tmp_path / "c-2") in err
    assert json.loads((out / "metrics.json").read_text()) == {"the": "other run"}
    assert json.loads((tmp_path / "c-2" / "metrics.json").read_text())["runs"]


def test_diagnose_with_its_json_inside_a_new_out_writes_both_there(tmp_path, capsys, monkeypatch):
    """`diagnose --json out/d.json --out out` into a new out: both land in out (exit 0). The --json file
    was written first, so the fresh --out was no longer empty when claimed: its files went to out-2 with
    "filled by another run" (exit 2). The diagnosis itself is faked: this is the order of the writes."""
    from types import SimpleNamespace

    import pysph2d.compare as compare_mod
    import pysph2d.diagnose as diagnose_mod
    from pysph2d import measure_cli

    (tmp_path / "tip.csv").write_text(TIP)
    path = tmp_path / "m.toml"
    path.write_text(
        'name = "t"\n[material]\ndensity = 1600.0\nyield_stress = 60.0\nviscosity = 0.05\n'
        '[[observable]]\nkind = "tip"\nfile = "tip.csv"\n'
    )

    def fake_json(diag, to):
        Path(to).parent.mkdir(parents=True, exist_ok=True)
        Path(to).write_text("{}")
        return Path(to)

    diag = SimpleNamespace(mset=SimpleNamespace(name="t"), sigma_num={})
    monkeypatch.setattr(diagnose_mod, "diagnose", lambda *a, **k: diag)
    monkeypatch.setattr(diagnose_mod, "summary_lines", lambda d: [])
    monkeypatch.setattr(diagnose_mod, "ladder_comparisons", lambda d: [])
    monkeypatch.setattr(diagnose_mod, "write_json", fake_json)
    monkeypatch.setattr(compare_mod, "plot_comparison", lambda *a, **k: [])
    monkeypatch.setattr(measure_cli, "check_spacings", lambda *a, **k: None)
    out = tmp_path / "o"
    code, err = _cli(
        capsys, "diagnose", str(path), "--quick", "--effects", "coulomb_friction", "--json", str(out / "d.json"),
        "--out", str(out),
    )  # fmt: skip
    assert code == 0, err
    assert sorted(p.name for p in out.iterdir()) == ["d.json", "diagnosis.json"]
    assert not (tmp_path / "o-2").exists()
