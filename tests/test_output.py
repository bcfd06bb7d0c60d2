"""pysph2d.output: write_result writes series.csv, particles.npz and case.toml whole, FAILED on failure."""

import numpy as np
import pytest

import pysph2d.output
from pysph2d import simulate
from pysph2d.case import case_from_dict, load_case
from pysph2d.errors import CaseError
from pysph2d.output import write_result
from tests.helpers import incline_layer

COLUMNS = ["time_s", "tip_m", "width_m", "max_speed_m_s", "volume_m3", "kinetic_energy_J"]


@pytest.fixture(scope="module")
def result():
    """A small real run: the periodic layer to t = 0.1 s, outputs at 0, 0.05 and 0.1 s."""
    return simulate(case_from_dict(incline_layer(numerics={"end_time_s": 0.1})))


def _staging_left(parent):
    return [p.name for p in parent.iterdir() if p.name.startswith(".pysph2d-")]


def test_the_three_files_are_written_whole(tmp_path, result):
    out = write_result(result, tmp_path / "run")
    assert out == tmp_path / "run"
    assert sorted(p.name for p in out.iterdir()) == ["case.toml", "particles.npz", "series.csv"]
    table = np.genfromtxt(out / "series.csv", delimiter=",", names=True)
    assert list(table.dtype.names) == COLUMNS
    np.testing.assert_allclose(table["time_s"], [0.0, 0.05, 0.1], rtol=1e-12)
    for name in COLUMNS:
        np.testing.assert_allclose(table[name], result.series[name], rtol=1e-9, err_msg=name)  # 10 digits
    with np.load(out / "particles.npz") as npz:
        assert set(npz.files) == set(result.snapshots)
        for name in npz.files:
            np.testing.assert_array_equal(npz[name], result.snapshots[name], err_msg=name)
    again = load_case(out / "case.toml")  # the resolved case reads back as the case that was run
    assert (again.terrain, again.release, again.material, again.numerics) == (
        result.case.terrain,
        result.case.release,
        result.case.material,
        result.case.numerics,
    )
    assert _staging_left(tmp_path) == []


def test_a_failed_run_writes_failed_with_the_reason(tmp_path, result):
    """The reason (its whitespace folded onto one line) and the time the outputs reach, beside the outputs."""
    out = write_result(result, tmp_path / "run", failed="particle 7 left\n  the terrain")
    lines = (out / "FAILED").read_text(encoding="utf-8").splitlines()
    assert lines[0] == "particle 7 left the terrain"
    assert "t = 0.1 s" in lines[1]
    assert (out / "series.csv").is_file() and (out / "particles.npz").is_file() and (out / "case.toml").is_file()
    assert _staging_left(tmp_path) == []


def test_a_successful_write_removes_a_stale_failed(tmp_path, result):
    out = tmp_path / "run"
    write_result(result, out, failed="interrupted")
    assert (out / "FAILED").is_file()
    write_result(result, out)
    assert not (out / "FAILED").exists()
    assert sorted(p.name for p in out.iterdir()) == ["case.toml", "particles.npz", "series.csv"]
    assert _staging_left(tmp_path) == []


def test_a_write_that_fails_midway_leaves_the_previous_set(tmp_path, result, monkeypatch):
    """All or nothing: case.toml failing to stage (after series.csv and particles.npz were staged) raises a
    CaseError on --out, and the folder keeps the previous set with no staged file moved in."""
    out = tmp_path / "run"
    write_result(result, out, failed="the first run")
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def disk_full(case):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(pysph2d.output, "to_toml", disk_full)
    with pytest.raises(CaseError) as err:
        write_result(result, out)
    assert err.value.field == "--out" and "No space left on device" in str(err.value)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert _staging_left(tmp_path) == []


def test_an_unwritable_out_is_a_case_error_on_out(tmp_path, result):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    with pytest.raises(CaseError) as err:
        write_result(result, blocker / "run")
    assert err.value.field == "--out"


def test_a_run_written_over_another_drops_the_other_runs_maps(tmp_path):
    """--overwrite: a previous run's outputs that this one does not write (another DEM's maps) go; the
    user's own files stay."""
    out = tmp_path / "run"
    out.mkdir()
    for name in ("peak_thickness_m.asc", "peak_thickness_m.prj", "site.json", "notes.txt"):
        (out / name).write_text("old\n")
    write_result(simulate(case_from_dict(incline_layer(numerics={"end_time_s": 0.1}))), out)
    assert sorted(p.name for p in out.iterdir()) == ["case.toml", "notes.txt", "particles.npz", "series.csv"]
