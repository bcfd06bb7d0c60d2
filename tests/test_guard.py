"""guard: files written through a temporary get the mode an ordinary write would have given them."""

import os
import stat
import tempfile
from pathlib import Path

import pytest

from pysph2d.guard import UMASK, as_if_created, write_text_atomic


def test_atomic_text_files_follow_the_umask_not_mkstemps_0600(tmp_path):
    path = write_text_atomic(tmp_path / "metrics.json", "{}", "--json")
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~UMASK
    assert path.read_text() == "{}"


def test_a_staged_folder_follows_the_umask_not_mkdtemps_0700(tmp_path):
    stage = Path(tempfile.mkdtemp(dir=tmp_path))
    assert stat.S_IMODE(stage.stat().st_mode) == 0o700
    as_if_created(stage)
    assert stat.S_IMODE(stage.stat().st_mode) == 0o777 & ~UMASK


def test_the_umask_is_the_process_one():
    mask = os.umask(UMASK)  # set it to what guard read; what it was must be the same
    os.umask(mask)
    assert mask == UMASK


def test_an_output_folder_holding_an_input_at_any_depth_is_refused(tmp_path):
    """check_out_dir: a writer may replace a subfolder of --out whole (a sweep's maps/), so an input anywhere
    below the folder is refused, even with overwrite, naming the input by its place in the folder."""

    from pysph2d.errors import CaseError
    from pysph2d.guard import check_out_dir

    (tmp_path / "maps").mkdir()
    dem = tmp_path / "maps" / "dem.tif"
    dem.write_bytes(b"x")
    with pytest.raises(CaseError) as err:
        check_out_dir(tmp_path, "--out", [dem], overwrite=True)
    assert err.value.field == "--out" and "maps/dem.tif" in str(err.value)
    other = tmp_path.parent / f"{tmp_path.name}_inputs"
    other.mkdir()
    assert check_out_dir(tmp_path, "--out", [other / "dem.tif"], overwrite=True) == tmp_path


class _ClosedPipe:
    """A stdout whose reader has gone (`pysph2d diagnose ... | head -1`, the pager quit)."""

    def write(self, text):
        raise BrokenPipeError(32, "Broken pipe")

    def flush(self):
        raise BrokenPipeError(32, "Broken pipe")

    def fileno(self):
        import io

        raise io.UnsupportedOperation("fileno")


def test_a_reader_that_went_away_does_not_lose_the_commands_outputs(tmp_path, monkeypatch):
    """`pysph2d diagnose SET --json d.json | true`: the first summary line raised BrokenPipeError, the
    command stopped as an internal error (exit 70) and the diagnosis (minutes of fits) was never written.
    The command goes on with stdout discarded and ends with its own status."""
    import sys

    from pysph2d.guard import run_guarded

    monkeypatch.setattr(sys, "stdout", _ClosedPipe())

    def command() -> int:
        print("verdict: none", flush=True)
        print("-> d.json")
        (tmp_path / "d.json").write_text("{}")
        return 0

    assert run_guarded(command) == 0
    assert (tmp_path / "d.json").read_text() == "{}"


@pytest.mark.parametrize(
    "value, wanted",
    [("", False), ("0", False), ("off", False), ("False", False), (" no ", False), ("1", True), ("yes", True)],
)
def test_the_debug_flag_takes_the_words_that_switch_the_cache_off(value, wanted, monkeypatch):
    """PYSPH2D_DEBUG=false, no or off turned the tracebacks on (only "" and 0 meant off; PYSPH2D_CACHE took all)."""
    from pysph2d.guard import debug_wanted

    monkeypatch.setenv("PYSPH2D_DEBUG", value)
    assert debug_wanted() is wanted


def test_a_path_too_long_for_the_system_is_bad_input(capsys):
    """`pysph2d compare <a 300-byte name>` was an internal error (exit 70): OSError ENAMETOOLONG."""
    from pysph2d.cli import main

    long_name = "m" * 300 + ".toml"
    assert main(["compare", long_name]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "the path is too long for this system" in err[0], err


def test_a_fresh_out_is_claimed_whole_with_the_umask(tmp_path):
    """staged(fresh=True) into a new folder: the staged folder becomes it, mode as mkdir would give."""
    from pysph2d.guard import staged

    out = tmp_path / "new"
    with staged(out, "--out", fresh=True) as stage:
        (stage / "metrics.json").write_text("{}")
    assert (out / "metrics.json").read_text() == "{}"
    assert stat.S_IMODE(out.stat().st_mode) == 0o777 & ~UMASK
    assert [p.name for p in tmp_path.iterdir()] == ["new"]  # no stage left behind


def test_a_fresh_out_that_another_run_filled_meanwhile_is_not_replaced(tmp_path):
    """Two runs into one new --out: the second to finish neither replaces nor mixes with the first's files;
    its own go to out-2, and it says so on --out (CaseError: exit 2)."""
    from pysph2d.errors import CaseError
    from pysph2d.guard import staged

    out = tmp_path / "res"
    with pytest.raises(CaseError) as err:
        with staged(out, "--out", fresh=True) as stage:
            (stage / "metrics.json").write_text("second")
            out.mkdir()  # the other run, started at the same time, finished first
            (out / "metrics.json").write_text("first")
            (out / "tip.png").write_bytes(b"png")
    assert err.value.field == "--out" and str(tmp_path / "res-2") in str(err.value)
    assert (out / "metrics.json").read_text() == "first" and (out / "tip.png").exists()
    assert sorted(p.name for p in (tmp_path / "res-2").iterdir()) == ["metrics.json"]
    assert (tmp_path / "res-2" / "metrics.json").read_text() == "second"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res", "res-2"]


def test_a_fresh_out_that_exists_empty_keeps_its_own_mode(tmp_path):
    """An empty folder the user made (here mode 0750) is filled, not replaced by the staged folder."""
    from pysph2d.guard import staged

    out = tmp_path / "made"
    out.mkdir()
    os.chmod(out, 0o750)
    with staged(out, "--out", fresh=True) as stage:
        (stage / "a.txt").write_text("a")
    assert (out / "a.txt").read_text() == "a"
    assert stat.S_IMODE(out.stat().st_mode) == 0o750


def test_a_third_run_that_takes_out_2_meanwhile_does_not_lose_this_runs_outputs(tmp_path, monkeypatch):
    """Three runs into one new --out: this one finds out filled and out-2 free, and a third run fills out-2
    before this one's rename lands there: this run's files go to out-3. The rename into out-2 failed
    (ENOTEMPTY), a CaseError "cannot write", and the staged files were removed with everything computed."""
    from pysph2d.errors import CaseError
    from pysph2d.guard import staged

    out, second = tmp_path / "res", tmp_path / "res-2"
    real = os.rename

    def third_run_first(src, dst):
        if Path(dst) == second and not second.exists():
            second.mkdir()
            (second / "metrics.json").write_text("third")
        return real(src, dst)

    monkeypatch.setattr(os, "rename", third_run_first)
    with pytest.raises(CaseError) as err:
        with staged(out, "--out", fresh=True) as stage:
            (stage / "metrics.json").write_text("this")
            out.mkdir()
            (out / "metrics.json").write_text("first")
    assert str(tmp_path / "res-3") in str(err.value), err.value
    kept = [(tmp_path / n / "metrics.json").read_text() for n in ("res", "res-2", "res-3")]
    assert kept == ["first", "third", "this"]


def test_a_dangling_link_as_out_is_refused_at_once(tmp_path):
    """--out a link to nothing: refused before any work, naming the target. It passed the check and, at the
    end, its outputs went to out-2 as if another run had filled it."""
    from pysph2d.errors import CaseError
    from pysph2d.guard import check_out_dir

    link = tmp_path / "out"
    link.symlink_to(tmp_path / "nowhere")
    with pytest.raises(CaseError) as err:
        check_out_dir(link, "--out")
    assert err.value.field == "--out" and "does not exist" in str(err.value) and "nowhere" in str(err.value)


@pytest.mark.parametrize("field", ["case", "measurements", "sweep"])
def test_a_toml_file_that_does_not_parse_is_one_error_on_its_field(tmp_path, field):
    """The case, the measurement set and the sweep file are read by guard.read_toml: a file that is not TOML
    is a CaseError on the file's field naming it and where the parser stopped."""
    from pysph2d.case import load_case
    from pysph2d.ensembles.sweep import load_sweep
    from pysph2d.errors import CaseError
    from pysph2d.measurements import load_measurements

    path = tmp_path / "f.toml"
    path.write_text("name = \n")
    loader = {"case": load_case, "measurements": load_measurements, "sweep": load_sweep}[field]
    with pytest.raises(CaseError) as err:
        loader(path)
    assert err.value.field == field and f"{path} is not valid TOML: " in str(err.value) and "line 1" in str(err.value)
