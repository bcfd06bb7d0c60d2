"""The command line: a shipped case runs; each bad input exits 2 naming the field, writing nothing."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pysph2d import cli
from pysph2d.case import case_from_dict, to_toml
from tests.helpers import incline_layer

ROOT = Path(__file__).resolve().parent.parent


def _toml(data: dict) -> str:
    """TOML text of a (possibly invalid) case mapping, written without validation."""
    lines = []
    for key in ("name", "description"):
        if key in data:
            lines.append(f'{key} = "{data[key]}"')
    for section, values in data.items():
        if isinstance(values, dict):
            lines.append(f"[{section}]")
            for k, v in values.items():
                lines.append(
                    f"{k} = "
                    + (
                        f'"{v}"'
                        if isinstance(v, str)
                        else ("true" if v is True else "false" if v is False else repr(v))
                    )
                )
    return "\n".join(lines) + "\n"


def _run_cli(tmp_path: Path, data: dict, capsys) -> tuple[int, str, Path]:
    case = tmp_path / "case.toml"
    case.write_text(_toml(data))
    out = tmp_path / "out"
    code = cli.main(["run", str(case), "--out", str(out)])
    return code, capsys.readouterr().err, out


BAD = [
    ("material", "density_kg_m3", None, "material.density_kg_m3"),
    ("material", "density_kg_m3", -5.0, "material.density_kg_m3"),
    ("material", "viscosity_pa_s", 0.0, "material.viscosity_pa_s"),
    ("material", "yield_stress_pa", -1.0, "material.yield_stress_pa"),
    ("numerics", "smoothing_ratio", 0.0, "numerics.smoothing_ratio"),
    ("numerics", "smoothing_ratio", -2.0, "numerics.smoothing_ratio"),
    ("numerics", "time_step_s", 0.5, "numerics.time_step_s"),
    ("release", "x_max_m", 0.9, "release"),
    ("numerics", "colour", 3.0, "numerics.colour"),
]


@pytest.mark.parametrize("section,key,value,field", BAD)
def test_bad_input_exits_2_names_the_field_and_writes_nothing(tmp_path, capsys, section, key, value, field):
    data = incline_layer()
    data["numerics"].update({"periodic_x_m": 0.0, "periodic_y_m": 0.0})
    if value is None:
        del data[section][key]
    else:
        data[section][key] = value
    code, err, out = _run_cli(tmp_path, data, capsys)
    assert code == 2
    assert field in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_unstable_time_step_is_accepted_only_when_asked(tmp_path, capsys):
    data = incline_layer()
    data["numerics"].update({"time_step_s": 0.5})
    code, err, _ = _run_cli(tmp_path, data, capsys)
    assert code == 2 and "stability limit" in err
    data["numerics"]["allow_unstable_time_step"] = True
    data["numerics"]["end_time_s"] = 0.5
    data["output"]["interval_s"] = 0.5
    code, err, _ = _run_cli(tmp_path, data, capsys)
    assert code in (0, 3)  # it runs; if it blows up it says so (tested in test_solver)


def test_a_run_that_ends_moving_says_so(tmp_path, capsys):
    """The periodic incline layer keeps flowing: its final tip and width are a snapshot, and run says so."""
    data = incline_layer()
    data["numerics"].update({"end_time_s": 0.2})
    data["output"]["interval_s"] = 0.1
    case = tmp_path / "case.toml"
    case.write_text(_toml(data))
    assert cli.main(["run", str(case), "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert "note: the flow is still moving at the end (t = 0.2 s, fastest particle" in out
    assert "the final tip and width are those of a moving flow" in out


def test_fixed_step_that_the_flow_makes_unstable_stops_the_run(tmp_path, capsys):
    data = incline_layer(material={"rheology": "frictionless"})
    data["numerics"].update({"time_step_s": 0.008, "end_time_s": 1.0})
    data["output"]["interval_s"] = 0.5
    code, err, out = _run_cli(tmp_path, data, capsys)
    # the layer accelerates at g sin(theta); the limit (R/2)/(c + |v|) falls below 8 ms
    assert code == 3 and "exceeds the stability limit" in err and "t = " in err
    # what was computed up to the failure is kept, marked by FAILED (issue 13)
    assert "exceeds the stability limit" in (out / "FAILED").read_text()
    assert np.loadtxt(out / "series.csv", delimiter=",", skiprows=1, ndmin=2).shape[0] >= 1


def test_nan_in_dem_is_rejected(tmp_path, capsys):
    x, y = np.linspace(0, 1, 11), np.linspace(-0.5, 0.5, 11)
    z = np.zeros((11, 11))
    z[3, 4] = np.nan
    np.savez(tmp_path / "dem.npz", x_m=x, y_m=y, z_m=z)
    data = incline_layer()
    data["terrain"] = {"kind": "dem_file", "file": "dem.npz"}
    data["numerics"].update({"periodic_x_m": 0.0, "periodic_y_m": 0.0})
    code, err, out = _run_cli(tmp_path, data, capsys)
    assert code == 2 and "terrain.file" in err and "NaN" in err and not out.exists()


def test_unknown_section_key_is_rejected(tmp_path, capsys):
    data = incline_layer()
    data["materiel"] = {"density_kg_m3": 1.0}
    code, err, out = _run_cli(tmp_path, data, capsys)
    assert code == 2 and "materiel" in err and not out.exists()


def test_shipped_example_runs_and_writes_outputs(tmp_path):
    out = tmp_path / "run"
    case = case_from_dict(
        {
            **__import__("tomllib").loads((ROOT / "examples/cola_A_W67.toml").read_text()),
            "numerics": {"particle_spacing_m": 0.01, "smoothing_ratio": 2.0, "end_time_s": 0.3},
            "output": {"interval_s": 0.1},
        }
    )
    path = tmp_path / "small.toml"
    path.write_text(to_toml(case))
    proc = subprocess.run(
        [sys.executable, "-m", "pysph2d", "run", str(path), "--out", str(out)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    header = (out / "series.csv").read_text().splitlines()[0]
    assert header == "time_s,tip_m,width_m,max_speed_m_s,volume_m3,kinetic_energy_J"
    rows = np.loadtxt(out / "series.csv", delimiter=",", skiprows=1)
    assert rows.shape == (4, 6) and np.all(np.diff(rows[:, 1]) > 0)  # the tip advances
    snaps = np.load(out / "particles.npz")
    for key in ("time_s", "x_m", "y_m", "z_m", "h_m", "u_m_s", "v_m_s", "volume_m3"):
        assert key in snaps
    assert snaps["x_m"].shape == (4, snaps["volume_m3"].shape[1])
    again = case_from_dict(__import__("tomllib").loads((out / "case.toml").read_text()))
    assert again.numerics == case.numerics


def test_version_prints_the_package_version_and_the_commit_in_a_checkout(capsys):
    import pysph2d

    with pytest.raises(SystemExit) as stop:
        cli.build_parser().parse_args(["--version"])
    out = capsys.readouterr().out
    assert stop.value.code == 0 and out.startswith(f"pysph2d {pysph2d.__version__}")
    if (ROOT / ".git").exists() and cli._git_commit(ROOT):
        assert "(git " in out


def _help(*argv: str, capsys) -> str:
    with pytest.raises(SystemExit):
        cli.build_parser().parse_args([*argv, "--help"])
    return capsys.readouterr().out


@pytest.mark.parametrize("command", [[], ["run"], ["verify"], ["report"], ["compare"], ["diagnose"]])
def test_every_help_text_is_complete_sentences(command, capsys):
    """Issue 17: `pysph2d --help` showed the docstring cut after its first line ("... `pysph2d report`,")."""
    text = _help(*command, capsys=capsys)
    lines = [line for line in text.split("\n\n")[1].splitlines()]  # the description paragraph
    assert lines and lines[-1].rstrip().endswith((".", ")")), text
    assert not text.rstrip().endswith(",")


def test_verify_help_lists_every_rung_and_what_quick_means(capsys):
    from pysph2d.verification.registry import RUNGS

    text = " ".join(_help("verify", capsys=capsys).split())
    assert all(name in text for name in RUNGS)
    assert "--quick: each rung runs at its own coarse spacings" in text and "tolerances" in text


def test_cache_shows_its_folder_and_clears_it(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PYSPH2D_CACHE", "1")
    monkeypatch.setenv("PYSPH2D_CACHE_DIR", str(tmp_path))
    (tmp_path / "0123.npz").write_bytes(b"x" * 1000)
    assert cli.main(["cache"]) == 0
    assert f"run cache on: {tmp_path}, 1 runs" in capsys.readouterr().out
    assert cli.main(["cache", "--clear"]) == 0
    assert "removed 1 cached runs" in capsys.readouterr().out
    assert not list(tmp_path.iterdir())


def test_showing_the_cache_does_not_make_its_folder(tmp_path, monkeypatch, capsys):
    """`pysph2d cache` made the folder it shows (with HOME empty: /.cache/pysph2d/runs)."""
    monkeypatch.setenv("PYSPH2D_CACHE", "1")
    monkeypatch.setenv("PYSPH2D_CACHE_DIR", str(tmp_path / "not" / "yet"))
    assert cli.main(["cache"]) == 0
    out = capsys.readouterr().out
    assert "(not made yet: the first run kept makes it), 0 runs" in out and "cannot be written" not in out
    assert not (tmp_path / "not").exists()
    (tmp_path / "file").write_text("")
    monkeypatch.setenv("PYSPH2D_CACHE_DIR", str(tmp_path / "file" / "runs"))
    assert cli.main(["cache"]) == 0
    assert "cannot be written" in capsys.readouterr().out


def test_a_cache_folder_that_is_a_file_is_said_not_writable(tmp_path, monkeypatch, capsys):
    """PYSPH2D_CACHE_DIR naming a file was shown as "not made yet: the first run kept makes it"."""
    monkeypatch.setenv("PYSPH2D_CACHE", "1")
    (tmp_path / "file").write_text("")
    monkeypatch.setenv("PYSPH2D_CACHE_DIR", str(tmp_path / "file"))
    assert cli.main(["cache"]) == 0
    out = capsys.readouterr().out
    assert f"it cannot be written ({tmp_path / 'file'} is a file)" in out and "not made yet" not in out


@pytest.mark.parametrize(
    "argv, words",
    [
        (["run", "examples/cola_A_W67.toml"], "pysph2d run: error: the following arguments are required: --out"),
        (["compare", "x.toml", "--particle-spacing", "0"], "argument --particle-spacing: must be a spacing > 0 m"),
        (["diagnose", "x.toml", "--particle-spacing", "1cm"], "argument --particle-spacing: must be a spacing in m"),
        (["bogus"], "argument COMMAND: invalid choice: 'bogus'"),
    ],
)
def test_argument_errors_are_one_line_with_status_2(capsys, argv, words):
    """argparse's own errors keep the house's rule: one line (no usage block above it), status 2."""
    with pytest.raises(SystemExit) as stop:
        cli.main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert stop.value.code == 2 and len(err) == 1 and words in err[0], err


@pytest.mark.parametrize(
    "module",
    [
        "pysph2d.synthetic",
        "pysph2d.verification.grid_sets",
        "pysph2d.verification.front_check",
        "pysph2d.verification.detectability",
        "pysph2d.verification.gridflow",
        "pysph2d.verification.trials",
    ],
)
def test_every_module_command_describes_itself_in_a_whole_sentence(module):
    """`python -m MODULE --help` shows its docstring's first line: the trials' ended mid-sentence."""
    import importlib

    first = importlib.import_module(module).__doc__.split("\n")[0]
    assert first.rstrip().endswith("."), first
