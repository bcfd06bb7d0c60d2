"""pysph2d.verification.grid_sets and pysph2d.verification.detectability: the shipped grid-made sets, and the
bookkeeping of the smallest detected size (the runs themselves take minutes; not here)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pysph2d.compare import ModelRun
from pysph2d.effects import DEFAULT_CANDIDATES
from pysph2d.measurements import SYNTHETIC_GRID_DIR, load_measurements, shipped_sets
from pysph2d.verification import detectability, grid_sets, gridflow
from pysph2d.verification.detectability import LADDER, smallest_detected
from pysph2d.verification.grid_sets import GRID_SETS


def test_every_grid_set_is_shipped_with_its_truth():
    assert {p.name for p in SYNTHETIC_GRID_DIR.iterdir() if p.is_dir()} == set(GRID_SETS)
    for name in GRID_SETS:
        truth = json.loads((SYNTHETIC_GRID_DIR / name / "truth.json").read_text())
        assert truth["numerics"]["solver"] == "pysph2d.verification.gridflow"
        assert truth["numerics"]["cell_m"] == grid_sets.CELL_M  # the shipped data are what the module makes
        assert truth["in_library"] == (truth["hidden_effect"] in DEFAULT_CANDIDATES)
        assert name in shipped_sets()
        mset = load_measurements(SYNTHETIC_GRID_DIR / name / "measurements.toml")
        assert mset.material["yield_stress"] == GRID_SETS[name][0]["yield_stress"]


def test_the_grid_sets_cover_what_the_issue_asks():
    """Every built-in effect, two controls with different materials, at least two outside the library."""
    truths = [json.loads((SYNTHETIC_GRID_DIR / n / "truth.json").read_text()) for n in GRID_SETS]
    assert {t["hidden_effect"] for t in truths if t["in_library"]} == set(DEFAULT_CANDIDATES)
    controls = {json.dumps(t["stated_material"], sort_keys=True) for t in truths if t["hidden_effect"] is None}
    assert len(controls) >= 2
    assert sum(1 for t in truths if t["hidden_effect"] and not t["in_library"]) >= 2


def test_smallest_detected_stops_at_the_first_miss():
    rows = [
        {"effect": "coulomb_friction", "value": v, "detected": d} for v, d in ((10.0, True), (5.0, False), (2.5, True))
    ]
    rows += [{"effect": "gate_release", "value": v, "detected": True} for v in LADDER["gate_release"][1]]
    rows += [{"effect": "turbulent_drag", "value": LADDER["turbulent_drag"][1][0], "detected": False}]
    out = smallest_detected(rows)
    assert out["coulomb_friction"]["smallest_detected"] == 10.0  # 2.5 seen, but 5 missed above it
    assert out["gate_release"]["smallest_detected"] == LADDER["gate_release"][1][-1]
    assert out["turbulent_drag"]["smallest_detected"] is None
    assert out["bed_slip"]["sizes_tried"] == []


def test_a_redone_effect_keeps_its_seeds_and_the_table_says_which_commit_made_which_rows(tmp_path, monkeypatch):
    """--resume --redo runs the named effects again with the seeds a full run gives them (the effect's place in
    the ladder, not in --effects) and keeps the other effects' rows; the report names the rows' commits."""
    from pysph2d.verification import detectability
    from pysph2d.verification.against_measurements import mixed_commits

    seeds = []

    def fake_trial(effect, param, value, seed, work, settings, cell_m):
        seeds.append((effect, value, seed))
        assert cell_m == 0.0025  # the stored rows' truth cell, given again
        row = {"effect": effect, "param": param, "value": value, "seed": seed, "verdict": None, "detected": False}
        return {**row, "wall_time_s": 1.0}

    monkeypatch.setattr(detectability, "trial", fake_trial)
    monkeypatch.setattr(detectability, "_git_commit", lambda: "new")
    out = tmp_path / "d.json"
    old = [{"effect": e, "value": LADDER[e][1][0], "detected": True, "git_commit": "old"} for e in LADDER]
    out.write_text(json.dumps({"rows": old, "provenance_note": "row 1 ran earlier"}))
    args = ["--out", str(out), "--effects", "bed_slip", "--resume", "--redo", "--cell-m", "0.0025"]
    assert detectability.main(args) == 0
    k = list(LADDER).index("bed_slip")
    assert seeds == [("bed_slip", LADDER["bed_slip"][1][0], detectability.GRID_SEED + 7000 + 10 * k)]  # first miss
    table = json.loads(out.read_text())
    assert [r["effect"] for r in table["rows"] if r.get("git_commit") == "old"] == [
        e for e in LADDER if e != "bed_slip"
    ]
    assert table["row_commits"] == {"old": len(LADDER) - 1, "new": 1}
    assert table["provenance_note"] == "row 1 ran earlier"  # kept with the rows it explains
    assert (
        "4 at <code>old</code>" in mixed_commits(table)
        and mixed_commits({"git_commit": "a", "row_commits": {"a": 3}}) == ""
    )


def test_a_resumed_table_of_other_truth_cells_is_refused_in_one_line(tmp_path, capsys):
    """Rows whose truths ran on other cells are not mixed: --resume names --cell-m and the stored cell, exits
    non-zero, and leaves the table as it was (a table without truth_cell_m is the 2.5 mm one)."""
    from pysph2d.verification import detectability

    out = tmp_path / "d.json"
    text = json.dumps({"rows": [{"effect": "bed_slip", "value": 0.3, "detected": True}]})
    out.write_text(text)
    with pytest.raises(SystemExit) as stop:
        detectability.main(["--out", str(out), "--resume"])
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--cell-m" in err[0] and "0.00125" in err[0] and "0.0025" in err[0]
    assert out.read_text() == text


def _resting_run() -> ModelRun:
    """A small flowing-then-resting ModelRun on the sets' time and deposit grids (made here, not by a model)."""
    t = np.linspace(0.0, 2.5, 51)
    s = np.linspace(0.0, 1.2, 241)
    return ModelRun(
        t,
        0.9 * (1.0 - np.exp(-t / 0.4)),
        0.28 * (1.0 - np.exp(-t / 0.3)),
        np.zeros_like(t),
        s,
        np.where(s < 0.9, 0.003, 0.0),
        0.859,
    )


def test_a_truth_cell_outside_its_range_is_refused_in_one_line(tmp_path, capsys):
    """--cell-m names the field and the allowed range, exits non-zero and writes nothing."""
    with pytest.raises(SystemExit) as stop:
        grid_sets.main(["--out", str(tmp_path / "sets"), "--cell-m", "0.02"])
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--cell-m" in err[0] and "[0.0005, 0.01]" in err[0]
    assert not (tmp_path / "sets").exists()
    from pysph2d.verification import detectability

    with pytest.raises(SystemExit) as stop:  # the same check for the detectability table's truths
        detectability.main(["--out", str(tmp_path / "d.json"), "--cell-m", "0.02"])
    assert stop.value.code == 2 and "[0.0005, 0.01]" in capsys.readouterr().err
    assert not (tmp_path / "d.json").exists()


def test_the_truth_records_the_cell_it_was_made_on(tmp_path):
    """write_sets writes the cell the truth ran on into truth.json, not the module's default."""
    assert grid_sets.CELL_M != 0.005
    written = grid_sets.write_sets(tmp_path, {"grid_control_18Pa": (_resting_run(), [])}, cell_m=0.005)
    truth = json.loads((written[0] / "truth.json").read_text())
    assert truth["numerics"]["cell_m"] == 0.005


def test_a_grid_truth_is_run_once_and_read_back(tmp_path, monkeypatch):
    """gridflow.cached_run_grid: the second call with the same case, effects and cell reads the run back bit for bit
    without running; another cell or another exact effect value runs again; with the cache off every call
    runs (the grid method replaced by a counting stand-in: the bookkeeping, not the solver, is checked)."""
    from pysph2d import runcache
    from pysph2d.effects import make_effect
    from pysph2d.synthetic import truth_case

    monkeypatch.setenv("PYSPH2D_CACHE", "1")
    monkeypatch.setenv("PYSPH2D_CACHE_DIR", str(tmp_path / "runs"))
    monkeypatch.setattr(runcache, "MIN_STORE_S", 0.0)
    calls = []

    def fake(case, effects, cell_m):
        calls.append(cell_m)
        t = np.linspace(0.0, 1.0, 5)
        return ModelRun(t, t * cell_m * 100, 0.2 + t, t, t, np.sqrt(t) / 7, 0.86)

    monkeypatch.setattr(gridflow, "run_grid", fake)
    case = truth_case(grid_sets.STATED)
    gate = [make_effect("gate_release", opening_time_s=0.3)]
    first = gridflow.cached_run_grid(case, gate, 0.0025)
    again = gridflow.cached_run_grid(case, gate, 0.0025)
    assert len(calls) == 1
    for name in ("time_s", "tip_m", "width_m", "max_speed_m_s", "deposit_s_m", "deposit_h_m"):
        assert np.array_equal(getattr(first, name), getattr(again, name))
    gridflow.cached_run_grid(case, gate, 0.00125)
    gridflow.cached_run_grid(case, [make_effect("gate_release", opening_time_s=0.3 + 1e-12)], 0.0025)
    assert len(calls) == 3
    monkeypatch.setenv("PYSPH2D_CACHE", "0")
    gridflow.cached_run_grid(case, gate, 0.0025)
    assert len(calls) == 4


def _made(folder, name, effects, tip_m, deposit_m):
    """A set as the makers write it: a constant tip and deposit, width 0.2 m, and a truth.json."""
    from pysph2d.synthetic import DEPOSIT_S_M, STATED, TIMES_S, write_set

    data = {
        "tip": np.full(TIMES_S.size, tip_m),
        "width": np.full(TIMES_S.size, 0.2),
        "deposit": np.full(DEPOSIT_S_M.size, deposit_m),
    }
    truth = {"effects": effects, "stated_material": STATED, "final_tip_m": tip_m, "final_width_m": 0.2}
    write_set(folder / name, name, "test", data, truth)
    return folder / name


def test_the_makers_sets_of_one_truth_are_paired_and_their_distance_is_counted(tmp_path):
    """same_truth_pairs pairs sets hiding the same effects; makers_apart, by hand: tips 6 mm apart with
    sigma 3 mm sqrt(2) give 2 per point (41 frames), equal widths 0, deposits 1 mm apart with 1 mm sqrt(2)
    0.5 per point (70 stations): chi2 82 + 0 + 35 = 117 over 152 points."""
    sph, grid = tmp_path / "sph", tmp_path / "grid"
    _made(sph, "a_control", [], 0.5, 0.003)
    _made(sph, "a_friction", ["coulomb_friction(phi_deg=10 deg)"], 0.5, 0.003)
    _made(grid, "g_control", [], 0.506, 0.002)
    _made(grid, "g_drag", ["turbulent_drag(inv_xi_s2_m=0.005 s2/m)"], 0.5, 0.003)
    assert grid_sets.same_truth_pairs(sph, grid) == [("a_control", "g_control")]
    r = grid_sets.makers_apart(sph / "a_control" / "measurements.toml", grid / "g_control" / "measurements.toml")
    obs = r["observables"]
    assert obs["tip"]["chi2"] == pytest.approx(82.0) and obs["width"]["chi2"] == 0.0
    assert obs["deposit"]["chi2"] == pytest.approx(35.0)
    assert r["chi2"] == pytest.approx(117.0) and r["n"] == 152
    assert obs["tip"]["mean_difference_m"] == pytest.approx(-0.006) and obs["deposit"][
        "mean_difference_m"
    ] == pytest.approx(0.001)
    assert r["final_tip_m"] == {"sph": 0.5, "grid": 0.506}


@pytest.mark.parametrize("module", [grid_sets, detectability])
def test_every_command_line_option_has_a_help_text(module, monkeypatch):
    """--help says what each option is and that the default --out is the shipped file or folder."""
    from tests.helpers import parser_of, undocumented_options

    parser = parser_of(module.main, monkeypatch)
    assert undocumented_options(parser) == []
    text = " ".join(parser.format_help().split())
    assert "is replaced" in text or "are replaced" in text


def test_named_sizes_are_run_again_with_their_ladder_seeds_and_the_other_rows_kept(tmp_path, monkeypatch, capsys):
    """--size EFFECT=VALUE runs exactly the trials named (no stop at a miss, no other size), each with the seed
    a full run gives it, replaces their stored rows and keeps every other; a size off the ladder is refused in
    one line naming --size and the ladder, and the table is left as it was."""
    from pysph2d.verification import detectability

    seeds = []

    def fake_trial(effect, param, value, seed, work, settings, cell_m):
        seeds.append((effect, value, seed))
        return {
            "effect": effect,
            "param": param,
            "value": value,
            "verdict": None,
            "detected": False,
            "wall_time_s": 1.0,
        }

    monkeypatch.setattr(detectability, "trial", fake_trial)
    monkeypatch.setattr(detectability, "_git_commit", lambda: "new")
    out = tmp_path / "d.json"
    old = [
        {"effect": e, "value": v, "detected": True, "verdict": e, "git_commit": "old"}
        for e, (_, sizes) in LADDER.items()
        for v in sizes
    ]
    out.write_text(json.dumps({"rows": old, "truth_cell_m": 0.00125}))
    coulomb, gate = LADDER["coulomb_friction"][1], LADDER["gate_release"][1]
    args = ["--out", str(out), "--size", f"coulomb_friction={coulomb[1]:g}", "--size", f"gate_release={gate[2]:g}"]
    assert detectability.main(args) == 0
    base = detectability.GRID_SEED + 7000
    assert seeds == [("coulomb_friction", coulomb[1], base + 1), ("gate_release", gate[2], base + 10 + 2)]
    table = json.loads(out.read_text())
    assert len(table["rows"]) == len(old)
    redone = {(r["effect"], r["value"]) for r in table["rows"] if r["git_commit"] == "new"}
    assert redone == {("coulomb_friction", coulomb[1]), ("gate_release", gate[2])}
    assert table["smallest"]["coulomb_friction"]["smallest_detected"] == coulomb[0]  # the redone row missed
    text = out.read_text()
    with pytest.raises(SystemExit) as stop:
        detectability.main(["--out", str(out), "--size", "coulomb_friction=7"])
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "--size coulomb_friction=7" in err[-1] and f"{coulomb[2]:g}" in err[-1]
    assert out.read_text() == text
