"""The executor: results in submission order on every backend, a failing task recorded with its reason
and inputs without sinking the others, and bad settings refused with one line."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from pysph2d.ensembles import open_ensemble, scheduler_address
from pysph2d.errors import CaseError
from pysph2d.progress import RunProgress


def slow_square(arg: tuple[int, float]) -> tuple[int, int]:
    """Square k after a pause (the pauses make the tasks finish out of order), and say which process."""
    k, pause = arg
    time.sleep(pause)
    if k == 3:
        raise ValueError(f"no {k}")
    return k * k, os.getpid()


CALLS = [(slow_square, (k, 0.2 if k % 2 == 0 else 0.0)) for k in range(6)]


@pytest.mark.parametrize("workers", [1, 2])
def test_outcomes_in_submission_order_with_the_failure_kept(workers):
    with open_ensemble(workers) as ens:
        out = ens.outcomes(CALLS)
    assert [o.index for o in out] == list(range(6))
    assert [o.value[0] for o in out if o.ok] == [0, 1, 4, 16, 25]
    bad = out[3]
    assert not bad.ok and bad.inputs == (3, 0.0) and bad.error.startswith("ValueError: no 3 (at test_executor.py:")
    pids = {o.value[1] for o in out if o.ok}
    assert (pids == {os.getpid()}) if workers == 1 else (os.getpid() not in pids)


def test_map_raises_the_tasks_error():
    with open_ensemble(2) as ens:
        assert [v for v, _ in ens.map(CALLS[:3])] == [0, 1, 4]
        with pytest.raises(ValueError, match="no 3"):
            ens.map(CALLS)


def test_bad_worker_count_is_one_line():
    with pytest.raises(CaseError, match="--workers: must be an integer >= 1"):
        open_ensemble(0)


def test_scheduler_from_option_then_environment(monkeypatch):
    monkeypatch.delenv("PYSPH2D_SCHEDULER", raising=False)
    assert scheduler_address(None) is None
    monkeypatch.setenv("PYSPH2D_SCHEDULER", "tcp://h:8786")
    assert scheduler_address(None) == "tcp://h:8786"
    assert scheduler_address("local") == "local"
    assert scheduler_address("") is None  # an empty option: the local processes


def test_plain_progress_lines_say_done_total_and_time_left(capsys):
    import io

    buf = io.StringIO()
    p = RunProgress("sweep", 20, stream=buf, bar=False)
    p.start -= 10.0  # ten seconds in
    for _ in range(20):
        p.advance()
    p.close()
    lines = buf.getvalue().splitlines()
    assert len(lines) == 10  # one per tenth, not one per run
    assert lines[0].startswith("sweep: 2 of 20 runs done, 10 s elapsed, about 1 min 30 s left")
    assert lines[-1] == "sweep: 20 of 20 runs done, 10 s elapsed"


def test_bar_on_a_terminal_uses_tqdm():
    import io

    buf = io.StringIO()
    p = RunProgress("diagnose", 4, stream=buf, bar=True)
    p.advance(4)
    p.close()
    assert "4/4" in buf.getvalue() and "diagnose" in buf.getvalue()


def progress_lines(arg: int) -> str:
    """A task that shows its own progress, as a diagnosis run as one task does; what it printed."""
    import io

    buf = io.StringIO()
    p = RunProgress("inner", arg, stream=buf, bar=False)
    p.advance()
    return buf.getvalue()


def test_a_task_in_a_worker_shows_no_progress_of_its_own():
    with open_ensemble(2) as ens:
        assert ens.map([(progress_lines, 1)]) == [""]
    assert progress_lines(1) == "inner: 1 of 1 runs done, 0 s elapsed\n"  # here, in the caller, it does


def interrupt_at_two(k: int) -> int:
    if k == 2:
        raise KeyboardInterrupt
    return k


def test_an_interrupt_carries_the_outcomes_done_and_marks_the_rest():
    with open_ensemble(1) as ens, pytest.raises(KeyboardInterrupt) as info:
        ens.outcomes([(interrupt_at_two, k) for k in range(5)])
    out = info.value.outcomes
    assert [o.value for o in out[:2]] == [0, 1]
    assert [o.error for o in out[2:]] == ["interrupted"] * 3 and [o.inputs for o in out[2:]] == [2, 3, 4]


def die_at_one(k: int) -> int:
    """A task whose process dies at k = 1 (as a crash in the core would), after the others have started."""
    if k == 1:
        time.sleep(0.2)
        os._exit(1)
    time.sleep(0.05)
    return k


def test_a_worker_that_dies_loses_only_its_own_task():
    with open_ensemble(2) as ens:
        out = ens.outcomes([(die_at_one, k) for k in range(6)])
        assert [o.value for o in out if o.ok] == [0, 2, 3, 4, 5]
        assert out[1].error == "worker lost: the process running this task died" and out[1].inputs == 1
        assert ens.map([(abs, -3)]) == [3]  # the pool works for the next batch


def test_dask_missing_is_one_line_naming_the_extra(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "distributed", None)  # as if not installed: its import fails
    with pytest.raises(CaseError, match=r"--scheduler: needs Dask distributed.*pysph2d\[dask\]"):
        open_ensemble(2, "local")


def test_more_local_workers_than_the_machine_can_run_are_refused():
    """--workers 1000 started 830 processes on 2 CPUs (and an interrupt then hung): at most
    MAX_WORKERS_PER_CPU per CPU for processes started here; a remote scheduler's count is its own."""
    import os

    from pysph2d.ensembles.executor import MAX_WORKERS_PER_CPU, open_ensemble
    from pysph2d.errors import CaseError

    most = MAX_WORKERS_PER_CPU * (os.cpu_count() or 1)
    with pytest.raises(CaseError, match=rf"^--workers: must lie in \[1, {most}\]"):
        open_ensemble(most + 1)


ORPHAN_PARENT = r"""
import os, time
from pysph2d.ensembles import open_ensemble

def nap(k):
    os.write(1, f"{os.getpid()}\n".encode())  # one write: the two workers' lines do not interleave
    time.sleep(120)
    return k

with open_ensemble(2) as ens:
    ens.map([(nap, k) for k in range(4)])
"""


def _alive(pid: int) -> bool:
    """The process exists and is not a zombie (a dead orphan waits for its reaper in some containers)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="reads /proc (Linux)")
def test_workers_die_with_a_caller_that_is_killed():
    """A SIGKILLed caller (the out-of-memory killer, kill -9) left its workers running their queue for nobody."""
    import signal
    import subprocess
    import sys

    parent = subprocess.Popen([sys.executable, "-c", ORPHAN_PARENT], stdout=subprocess.PIPE, text=True)
    assert parent.stdout is not None
    workers = [int(parent.stdout.readline()) for _ in range(2)]
    parent.send_signal(signal.SIGKILL)
    parent.wait()
    deadline = time.monotonic() + 20.0
    while any(_alive(p) for p in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    left = [p for p in workers if _alive(p)]
    for p in left:  # do not leave them behind on the old code
        os.kill(p, signal.SIGKILL)
    assert not left


def mark_nap_mark(arg: tuple[str, int]) -> int:
    """Write started<k>, sleep long, write done<k>: what a worker reached."""
    folder, k = arg
    (Path(folder) / f"started{k}").write_text("")
    time.sleep(30)
    (Path(folder) / f"done{k}").write_text("")
    return k


@pytest.mark.parametrize("error", [KeyboardInterrupt, ValueError])
def test_an_interrupt_or_an_error_stops_the_running_tasks_at_once(error, tmp_path):
    """After a Ctrl-C (or a task's error that ends a diagnosis) the pool waited for its running tasks (a
    diagnosis's finest runs: minutes), whose results nobody reads; now they are stopped as it leaves."""
    with pytest.raises(error), open_ensemble(2) as ens:
        for k in range(2):
            ens.submit(mark_nap_mark, (str(tmp_path), k))
        while len(list(tmp_path.glob("started*"))) < 2:
            time.sleep(0.05)
        raise error
    assert not list(tmp_path.glob("done*"))
