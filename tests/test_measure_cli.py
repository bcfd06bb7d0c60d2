"""pysph2d.measure_cli: the `compare` and `diagnose` command lines (outputs, one-line errors on bad input)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from pysph2d.case import load_case
from pysph2d.cli import main
from pysph2d.measurements import PAPER_SET
from tests.test_measurements import HAND_TIP, _hand_set


@pytest.fixture(scope="module", autouse=True)
def _one_thread(one_thread):
    """Many tiny runs: OpenMP threads only cost time here (conftest.one_thread)."""


def test_compare_cli_writes_figures_and_metrics(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert (
        main(
            [
                "compare",
                str(PAPER_SET),
                "--particle-spacing",
                "0.02",
                "--effect",
                "coulomb_friction=3",
                "--out",
                str(out),
                "--json",
                str(tmp_path / "m.json"),
            ]
        )
        == 0
    )
    assert {p.name for p in out.iterdir()} == {
        "cola_A_W67_tip.png",
        "cola_A_W67_width.png",
        "metrics.json",
        "case.toml",
    }
    assert load_case(out / "case.toml").numerics.particle_spacing_m == 0.02  # the model as run, rerunnable
    metrics = json.loads((out / "metrics.json").read_text())
    assert [r["label"] for r in metrics["runs"]][1].startswith("model + coulomb_friction")
    assert "final tip" in capsys.readouterr().out
    assert (tmp_path / "m.json").read_text() == (out / "metrics.json").read_text()  # --json: the same metrics


@pytest.mark.parametrize(
    "argv, field",
    [
        (["compare", "missing.toml"], "measurements"),
        (["compare", str(PAPER_SET), "--effect", "warp=1"], "--effect"),
        (["diagnose", str(PAPER_SET), "--effects", "warp"], "--effects"),
        (["compare", str(PAPER_SET), "--plugin", "nope.py"], "--plugin"),
        (["diagnose", str(PAPER_SET), "--workers", "0"], "--workers: must be >= 1, got 0"),
    ],
)
def test_cli_bad_input_exits_2_with_one_line(tmp_path, capsys, argv, field):
    assert main(argv + ["--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"pysph2d: error: {field}")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("quick", [True, False])
def test_a_quick_diagnosis_says_it_is_a_preview(monkeypatch, capsys, quick):
    """--quick verdicts can be wrong where the full diagnosis is right (grid_coulomb_friction: none), so
    its output says so; the full one does not (the diagnosis itself is stubbed: this is the CLI's part)."""
    from pysph2d import diagnose as diagnose_pkg
    from pysph2d.measurements import PAPER_SET

    seen = {}

    def fake_diagnose(path, names, settings, plugins=()):
        seen["settings"] = settings
        return None

    monkeypatch.setattr(diagnose_pkg, "diagnose", fake_diagnose)  # measure_cli imports them when it runs
    monkeypatch.setattr(diagnose_pkg, "summary_lines", lambda diag: ["verdict: none"])
    assert main(["diagnose", str(PAPER_SET), *(["--quick"] if quick else [])]) == 0
    out = capsys.readouterr().out
    assert ("is a preview" in out) is quick
    assert (seen["settings"].iterate_top == 0) == quick  # the quick settings judge nothing at a fitted point


def test_diagnose_refuses_a_spacing_the_fits_cannot_use_at_once(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """A spacing whose release cannot tile the box is refused before any run, under --particle-spacing."""
    rc = main(["diagnose", str(_hand_set(tmp_path)), "--quick", "--particle-spacing", "5"])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "--particle-spacing: 5 m" in err and "runs done" not in err


@pytest.mark.parametrize("command", [["diagnose", "--quick"], ["compare"]])
def test_json_never_replaces_an_input(command: list[str], tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """--json naming one of the set's files is refused (diagnose replaced tip.csv with the JSON)."""
    folder = _hand_set(tmp_path)
    rc = main([command[0], str(folder), *command[1:], "--json", str(folder / "tip.csv")])
    assert rc == 2 and "--json" in capsys.readouterr().err
    assert (folder / "tip.csv").read_text() == HAND_TIP


@pytest.mark.parametrize("command", [["diagnose", "--quick"], ["compare"]])
def test_out_never_replaces_the_sets_case(command: list[str], tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """--out at the folder of the set's own case file (case = "cases/case.toml") with --overwrite: compare
    wrote its resolved case.toml over the user's case file (the set's case was not among its inputs)."""
    from pysph2d.measurements import DEFAULT_CASE

    folder = _hand_set(tmp_path)
    (folder / "cases").mkdir()
    own = folder / "cases" / "case.toml"
    own.write_text(DEFAULT_CASE.read_text())
    toml = folder / "measurements.toml"
    toml.write_text('case = "cases/case.toml"\n' + toml.read_text())
    rc = main([command[0], str(folder), *command[1:], "--particle-spacing", "0.02",
               "--out", str(folder / "cases"), "--overwrite"])  # fmt: skip
    assert rc == 2 and "--out" in capsys.readouterr().err
    assert own.read_text() == DEFAULT_CASE.read_text()


@pytest.mark.parametrize("text", ["", ",", " , "])
def test_an_empty_effects_list_is_refused(text, capsys):
    """--effects "" started a diagnosis with no candidates; now one line, before any run."""
    assert main(["diagnose", str(PAPER_SET), "--quick", "--effects", text]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("pysph2d: error: --effects: give at least one effect name")


def test_an_effect_given_twice_is_tried_once():
    """A repeated name was a second candidate row and raised the Sidak threshold (7.9 instead of 6.6)."""
    from pysph2d.effects import REGISTRY
    from pysph2d.measure_cli import effect_names

    assert effect_names("coulomb_friction, bed_slip,coulomb_friction", REGISTRY) == ["coulomb_friction", "bed_slip"]


def test_a_spacing_too_fine_for_the_finest_level_is_refused_at_once(capsys):
    """--particle-spacing 1e-9 let a worker grow to 12 GB until the kernel killed it: the finest level's
    runs (i/4 x 0.9 in --quick) are checked against memory before any run, under --particle-spacing."""
    assert main(["diagnose", str(PAPER_SET), "--quick", "--particle-spacing", "1e-4"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("pysph2d: error: --particle-spacing: 0.0001 m: the diagnosis runs")
    assert "2.25e-05 m" in err[0]


@pytest.mark.parametrize("command", ["compare", "diagnose"])
def test_the_help_lists_every_effect_with_its_unit_and_bounds(command, capsys):
    """compare/diagnose --help named no effect, parameter or unit: the epilog lists the library."""
    from pysph2d.effects import BUILT_IN, REGISTRY

    with pytest.raises(SystemExit):
        main([command, "--help"])
    text = capsys.readouterr().out
    for name in BUILT_IN:
        p = REGISTRY[name].params[0]
        assert f"{name}: {p.name} {p.unit or '(no unit)'} [{p.lower:g}, {p.upper:g}]" in text
    assert "--effects all tries every one but deposition" in text


def test_compare_notes_a_case_whose_k_leaves_the_front_short(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """A user's own flume case written from scratch ran at the default k = 2 without a word."""
    from pysph2d.measurements import DEFAULT_CASE

    (tmp_path / "set").mkdir()
    (tmp_path / "own").mkdir()
    folder = _hand_set(tmp_path / "set")
    text = DEFAULT_CASE.read_text().replace("smoothing_ratio = 4.5", "smoothing_ratio = 2.0")
    assert "smoothing_ratio = 2.0" in text
    (tmp_path / "my_flume.toml").write_text(text)
    toml = folder / "measurements.toml"
    toml.write_text('case = "../my_flume.toml"\n' + toml.read_text())
    assert main(["compare", str(folder), "--particle-spacing", "0.02", "--out", str(tmp_path / "o")]) == 0
    assert "note: the set's case runs k = 2 (numerics.smoothing_ratio); below 4.5" in capsys.readouterr().out
    own = _hand_set(tmp_path / "own")
    assert main(["compare", str(own), "--particle-spacing", "0.02", "--out", str(tmp_path / "p")]) == 0
    assert "numerics.smoothing_ratio" not in capsys.readouterr().out  # the shipped flume case: k = 4.5


def test_a_site_diagnosis_of_all_effects_includes_the_plugins(monkeypatch: pytest.MonkeyPatch) -> None:
    """`--effects all` on a site's maps fitted the site candidates only, dropping the --plugin effects that
    a flume diagnosis adds (docs/plugins.md section 5); the site diagnosis itself is stubbed here."""
    from pysph2d import site_compare

    root = Path(__file__).resolve().parent.parent
    seen: dict[str, list[str]] = {}

    class Stub:
        def lines(self) -> list[str]:
            return []

        def to_json(self) -> dict:
            return {}

    def fake(mset, names, *args, **kwargs):
        seen["names"] = list(names)
        return Stub()

    monkeypatch.setattr(site_compare, "diagnose_site", fake)
    site = root / "examples" / "valley" / "measurements" / "measurements.toml"
    plugin = root / "examples" / "plugins" / "cross_slope_tilt.py"
    assert main(["diagnose", str(site), "--plugin", str(plugin)]) == 0
    assert seen["names"] == [*site_compare.SITE_CANDIDATES, "cross_slope_tilt"]


def test_a_write_that_fails_half_way_leaves_none_of_compares_files(tmp_path: Path, monkeypatch, capsys) -> None:
    """compare wrote into --out directly: on a full disk its figures stayed without metrics.json (or, with
    --overwrite, beside an earlier comparison's). Its files are staged and moved in whole, as run's are."""
    from pysph2d import guard

    real = guard.write_text_atomic

    def full_disk(path, text, field):
        if Path(path).name == "metrics.json":
            raise OSError(28, "No space left on device")
        return real(path, text, field)

    monkeypatch.setattr(guard, "write_text_atomic", full_disk)
    out = tmp_path / "cmp"
    assert main(["compare", str(PAPER_SET), "--particle-spacing", "0.02", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--out: cannot write" in err and "No space left on device" in err
    assert not out.exists() or not list(out.iterdir())
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".pysph2d-")]  # no staging folder left


def test_compares_deposit_line_gives_its_content_not_its_last_station():
    """A deposit's "final error" was the residual at its last station (past both deposits: +1 mm on every
    grid-made set), no final value; its line gives the share of the measured deposit the model holds."""
    from pysph2d.compare import ObservableMetrics
    from pysph2d.measure_cli import metric_line

    deposit = ObservableMetrics("deposit", 70, 0.0028, 7.7, 0.001, math.nan, content_ratio=0.57)
    line = metric_line(deposit)
    assert "final error" not in line and "holds 57 % of the measured deposit" in line
    tip = metric_line(ObservableMetrics("tip", 41, 0.13, 1950.0, -0.187, -0.26))
    assert "final error -0.1870 m, stop-time error -0.26 s" in tip
