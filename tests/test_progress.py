"""progress: the run's progress off a terminal is a plain line now and then, never a bar's carriage returns."""

import io

from pysph2d.progress import _log_lines, elapsed_text


def test_off_a_terminal_a_long_run_logs_plain_lines_and_a_short_one_nothing():
    log = io.StringIO()
    every = _log_lines("valley", log, every_s=0.0)  # every call is "long enough" apart
    every(1.26, 3.0)
    every(3.0, 3.0)
    lines = log.getvalue().splitlines()
    assert lines[0].startswith("valley: 42 % (1.26 of 3 s simulated), ") and len(lines) == 2
    assert "\r" not in log.getvalue()
    quiet = io.StringIO()
    never = _log_lines("flume", quiet, every_s=3600.0)
    never(1.0, 3.0)
    assert quiet.getvalue() == ""


def test_elapsed_text_reads_at_a_glance():
    assert [elapsed_text(s) for s in (42, 185, 3720)] == ["42 s", "3 min 05 s", "1 h 02 min"]


def test_a_closed_stderr_shows_no_progress_and_fails_nothing(monkeypatch):
    """`pysph2d run ... 2>&-` (sys.stderr is None) stopped with an internal error (exit 70):
    'NoneType' object has no attribute 'isatty'."""
    import sys

    from pysph2d.progress import RunProgress, progress_bar

    monkeypatch.setattr(sys, "stderr", None)
    update = progress_bar("run")
    update(0.5, 1.0)
    update(1.0, 1.0)
    runs = RunProgress("sweep", 3)
    for _ in range(3):
        runs.advance()
    runs.close()
