"""guard: files written through a temporary get the mode an ordinary write would have given them."""

import os
import stat
import tempfile
from pathlib import Path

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
