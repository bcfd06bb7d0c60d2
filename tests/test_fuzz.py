"""Property-based fuzzing (issue 13): case files, DEMs and measurement sets mutated from valid ones.

Whatever the input, the command line ends with status 0, 2 or 3, prints no traceback, says one
line when it fails and leaves nothing half-written: no staging folder, outputs that load, a
FAILED marker only beside a failed run. Runs are kept tiny by a harness budget the mutations never
touch (numerics.max_steps, numerics.memory_limit_mb), so hundreds of inputs take seconds.
"""

from __future__ import annotations

import contextlib
import io
import math
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pysph2d import cli
from pysph2d.guard import run_guarded
from pysph2d.measurements import load_measurements
from tests.helpers import incline_layer

FUZZ = settings(
    max_examples=120,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
BUDGET = {"max_steps": 40, "memory_limit_mb": 5.0}  # the harness's, never mutated
HOSTILE = [
    0,
    -1,
    1e308,
    -1e308,
    math.inf,
    -math.inf,
    math.nan,
    1e-300,
    1e-9,
    1e9,
    10**30,
    True,
    "abc",
    "",
    [],
    [1.0],
    {"a": 1},
    0.5,
    3,
    -0.0,
]
TIP = "time_s,value_m,sigma_m\n0.0,0.0,0.01\n0.2,0.1,0.01\n0.4,0.2,0.01\n"


def base_case() -> dict[str, Any]:
    """A valid case of a few dozen particles and two output times."""
    data = incline_layer(numerics={"particle_spacing_m": 0.02, "end_time_s": 0.02}, output={"interval_s": 0.01})
    return data


def _value(v: Any) -> str:
    """TOML text of a value (nan and inf included; nothing validated)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else "-inf" if v == -math.inf else repr(v))
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return "{" + ", ".join(f"{k} = {_value(x)}" for k, x in v.items()) + "}"


def to_toml_text(data: dict[str, Any]) -> str:
    """TOML text of a case mapping (top-level scalars, tables, [[walls]])."""
    lines = [f"{k} = {_value(v)}" for k, v in data.items() if not isinstance(v, (dict, list))]
    for k, v in data.items():
        if isinstance(v, dict):
            lines.append(f"[{k}]")
            lines += [f"{kk} = {_value(vv)}" for kk, vv in v.items()]
    for wall in data.get("walls", []):
        lines.append("[[walls]]")
        lines += [f"{kk} = {_value(vv)}" for kk, vv in wall.items()]
    return "\n".join(lines) + "\n"


@st.composite
def mutated_cases(draw: st.DrawFn) -> dict[str, Any]:
    """The base case with one to three keys replaced, removed or added."""
    data = base_case()
    if draw(st.booleans()):
        data["walls"] = [{"x1_m": 0.0, "y1_m": 0.0, "x2_m": 0.4, "y2_m": 0.0}]
    for _ in range(draw(st.integers(1, 3))):
        section = draw(st.sampled_from(sorted(k for k, v in data.items() if isinstance(v, (dict, list)))))
        table = data[section][0] if section == "walls" else data[section]
        key = draw(st.sampled_from(sorted(table) + ["unknown_key"]))
        action = draw(st.sampled_from(["hostile", "scale", "delete"]))
        if action == "delete":
            table.pop(key, None)
        elif action == "scale" and isinstance(table.get(key), float):
            table[key] *= draw(st.sampled_from([-1.0, 0.0, 1e-6, 0.01, 0.5, 2.0, 100.0, 1e6]))
        else:
            table[key] = draw(st.sampled_from(HOSTILE))
    if draw(st.booleans()):
        data["description"] = draw(st.text(max_size=20))
    data["numerics"].update(BUDGET)
    return data


def run_cli(argv: list[str]) -> tuple[int, str]:
    """cli.main in-process: (status, stderr); argparse's own exits count as their status."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = cli.main(argv)
        except SystemExit as exc:  # argparse
            code = int(exc.code or 0)
    return code, err.getvalue()


def check_outcome(code: int, err: str, out: Path) -> None:
    """The properties every run must have."""
    assert code in (0, 2, 3), (code, err)
    assert "Traceback" not in err, err
    if code:
        assert len(err.strip().splitlines()) == 1, err
    assert not list(out.parent.glob(".pysph2d-*")), "stray staging folder"
    if code == 2:
        assert not out.exists() or not any(out.iterdir()), "bad input wrote something"
    if out.is_dir() and any(out.iterdir()):
        assert (out / "FAILED").exists() == (code == 3)
        np.loadtxt(out / "series.csv", delimiter=",", skiprows=1, ndmin=2)
        with np.load(out / "particles.npz") as snaps:
            assert snaps["x_m"].shape[0] == snaps["time_s"].shape[0]
        tomllib.loads((out / "case.toml").read_text(encoding="utf-8"))


def run_case_text(text: str | bytes, files: dict[str, bytes] | None = None) -> tuple[int, str]:
    """Write a case (and extra files) in a fresh folder, run it, check the outcome."""
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        case = root / "case.toml"
        case.write_bytes(text.encode() if isinstance(text, str) else text)
        for name, raw in (files or {}).items():
            (root / name).write_bytes(raw)
        out = root / "runs" / "out"
        code, err = run_cli(["run", str(case), "--out", str(out)])
        check_outcome(code, err, out)
        return code, err


@FUZZ
@given(mutated_cases())
def test_mutated_case_files(data):
    run_case_text(to_toml_text(data))


@FUZZ
@given(st.binary(max_size=64), st.integers(0, 2000))
def test_case_file_bytes_spliced(junk, at):
    text = to_toml_text({**base_case(), "numerics": {**base_case()["numerics"], **BUDGET}}).encode()
    run_case_text(text[:at] + junk + text[at:])


def dem_case() -> dict[str, Any]:
    """The base case on a DEM file, not periodic."""
    data = base_case()
    data["terrain"] = {"kind": "dem_file", "file": "dem.asc"}
    for key in ("periodic_x_m", "periodic_x0_m", "periodic_y_m", "periodic_y0_m"):
        data["numerics"].pop(key)
    data["numerics"].update(BUDGET)
    return data


def asc_text(nx: int = 21, ny: int = 11) -> str:
    """A valid ESRI ASCII plane dipping in +x, covering the base case's release."""
    z = np.tile(np.linspace(0.25, 0.0, nx), (ny, 1))
    rows = "\n".join(" ".join(f"{v:.4f}" for v in row) for row in z)
    return f"ncols {nx}\nnrows {ny}\nxllcenter 0.0\nyllcenter 0.0\ncellsize 0.02\nNODATA_value -9999\n{rows}\n"


@st.composite
def mutated_asc(draw: st.DrawFn) -> bytes:
    """The valid DEM with header values, tokens or lines replaced, removed, swapped or corrupted."""
    lines = asc_text().split("\n")
    for _ in range(draw(st.integers(1, 3))):
        k = draw(st.integers(0, len(lines) - 1))
        action = draw(st.sampled_from(["token", "drop", "swap", "dup", "crlf"]))
        if action == "token":
            parts = lines[k].split() or [""]
            parts[draw(st.integers(0, len(parts) - 1))] = draw(
                st.sampled_from(["abc", "nan", "inf", "-9999", "0", "-1", "1e308", "2.5", "11", "21", ""])
            )
            lines[k] = " ".join(parts)
        elif action == "drop":
            lines.pop(k)
        elif action == "swap":
            j = draw(st.integers(0, len(lines) - 1))
            lines[k], lines[j] = lines[j], lines[k]
        elif action == "dup":
            lines.insert(k, lines[k])
        else:
            lines[k] += "\r"
    raw = "\n".join(lines).encode()
    if draw(st.booleans()):
        at = draw(st.integers(0, len(raw)))
        raw = raw[:at] + draw(st.binary(max_size=8)) + raw[at:]
    return raw


@FUZZ
@given(mutated_asc())
def test_mutated_asc_dems(raw):
    run_case_text(to_toml_text(dem_case()), {"dem.asc": raw})


@st.composite
def npz_bytes(draw: st.DrawFn) -> bytes:
    """An .npz whose arrays have hostile shapes, values or dtypes, or raw bytes."""
    if draw(st.integers(0, 4)) == 0:
        return draw(st.binary(max_size=200))
    nx, ny = draw(st.integers(0, 12)), draw(st.integers(0, 8))
    arrays: dict[str, Any] = {"x_m": 0.05 * np.arange(nx), "y_m": 0.05 * np.arange(ny), "z_m": np.zeros((ny, nx))}
    key = draw(st.sampled_from(["x_m", "y_m", "z_m", "none"]))
    if key != "none":
        arrays[key] = draw(
            st.sampled_from(
                [
                    np.array([np.nan, 1.0]),
                    np.array(["a", "b"]),
                    np.zeros((2, 2, 2)),
                    np.array(7.0),
                    np.full_like(arrays[key], np.inf),
                    np.array([], float),
                ]
            )
        )
    if draw(st.booleans()):
        arrays.pop(draw(st.sampled_from(sorted(arrays))))
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    raw = buf.getvalue()
    return raw[: draw(st.integers(0, len(raw)))] if draw(st.booleans()) else raw


@FUZZ
@given(npz_bytes())
def test_mutated_npz_dems(raw):
    data = dem_case()
    data["terrain"]["file"] = "dem.npz"
    run_case_text(to_toml_text(data), {"dem.npz": raw})


SET_TOML = (
    'name = "fuzz"\ntime_origin_uncertainty_s = 0.05\n[material]\ndensity = 1600.0\nyield_stress = 30.0\n'
    'viscosity = 0.05\n[uncertainty]\nyield_stress = 0.2\n[[observable]]\nkind = "tip"\nfile = "tip.csv"\n'
)


@st.composite
def mutated_sets(draw: st.DrawFn) -> tuple[bytes, bytes]:
    """A measurement set (TOML, tip CSV) with values, cells or bytes replaced."""
    toml_lines, csv_lines = SET_TOML.split("\n"), TIP.split("\n")
    for _ in range(draw(st.integers(1, 3))):
        lines = draw(st.sampled_from([toml_lines, csv_lines]))
        k = draw(st.integers(0, len(lines) - 1))
        token = (
            _value(draw(st.sampled_from(HOSTILE)))
            if lines is toml_lines
            else draw(st.sampled_from(["abc", "nan", "inf", "1e308", "-1", "0", "", "1e6", "0.1"]))
        )
        if lines is toml_lines and "=" in lines[k]:
            lines[k] = lines[k].split("=")[0] + "= " + token
        elif lines is csv_lines and lines[k]:
            cells = lines[k].split(",")
            cells[draw(st.integers(0, len(cells) - 1))] = token
            lines[k] = ",".join(cells)
        else:
            lines.insert(k, draw(st.sampled_from(["", "\r", ",,", "time_s,value_m,sigma_m"])))
    csv_raw = "\n".join(csv_lines).encode()
    if draw(st.booleans()):
        csv_raw = b"\xef\xbb\xbf" + csv_raw.replace(b"\n", b"\r\n")
    if draw(st.integers(0, 5)) == 0:
        csv_raw += draw(st.binary(max_size=6))
    return "\n".join(toml_lines).encode(), csv_raw


@FUZZ
@given(mutated_sets())
def test_mutated_measurement_sets(files):
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        (root / "m.toml").write_bytes(files[0])
        (root / "tip.csv").write_bytes(files[1])
        err = io.StringIO()
        with contextlib.redirect_stderr(err):
            code = run_guarded(lambda: load_measurements(root / "m.toml") and 0)
        assert code in (0, 2), err.getvalue()
        assert "Traceback" not in err.getvalue()


def test_a_few_hostile_cases_in_a_subprocess(tmp_path):
    """The installed entry point too: no traceback, the status of the in-process run."""
    for data in (base_case(), {**base_case(), "numerics": {"particle_spacing_m": math.inf}}):
        data.setdefault("numerics", {}).update(BUDGET)
        case = tmp_path / "case.toml"
        case.write_text(to_toml_text(data))
        out = tmp_path / f"out{data['numerics']['particle_spacing_m']}"
        proc = subprocess.run(
            [sys.executable, "-m", "pysph2d", "run", str(case), "--out", str(out)],
            capture_output=True,
            text=True,
            check=False,
        )
        assert proc.returncode in (0, 2, 3) and "Traceback" not in proc.stderr
        check_outcome(proc.returncode, proc.stderr, out)
