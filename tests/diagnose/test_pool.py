"""pysph2d.diagnose.pool: the diagnosis's workers (one worker: this process; more: other processes, gone
after shutdown; the scheduler passed on), run_tasks' results in the order of the calls whatever order
they finish in, on every kind of pool, the batch's progress label, and a worker's set-up."""

from __future__ import annotations

import os
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from pysph2d import core, effects
from pysph2d.diagnose.pool import _label, open_pool, run_tasks, worker_set
from pysph2d.diagnose.settings import FitSettings
from pysph2d.errors import CaseError
from tests.diagnose.helpers import _set

PLUGIN = Path(__file__).resolve().parents[2] / "examples" / "plugins" / "cross_slope_tilt.py"


def _square_task(arg: tuple[int, float]) -> tuple[int, int, float]:
    """k squared after a pause; the process that ran it and when it finished."""
    k, pause = arg
    time.sleep(pause)
    return k * k, os.getpid(), time.time()


def _cube_task(arg: tuple[int, float]) -> tuple[int, int, float]:
    k, pause = arg
    time.sleep(pause)
    return k**3, os.getpid(), time.time()


def _fail_task(arg: tuple[int]) -> int:
    raise ValueError(f"no {arg[0]}")


# the first call pauses, so that on two workers it finishes after the others
CALLS = [(_square_task, (0, 0.3)), (_cube_task, (1, 0.0)), (_square_task, (2, 0.0)), (_cube_task, (3, 0.0))]
VALUES = [0, 1, 4, 27]  # 0^2, 1^3, 2^2, 3^3


def test_one_worker_is_this_process():
    """open_pool's docstring: settings.workers local processes, one: this process."""
    pool = open_pool(FitSettings(workers=1))
    try:
        assert pool.workers == 1 and pool.describe() == "this process"
        assert [pid for _, pid, _ in run_tasks(pool, [(_square_task, (2, 0.0))])] == [os.getpid()]
    finally:
        pool.shutdown()


def test_two_workers_are_two_other_processes_that_shutdown_stops():
    pool = open_pool(FitSettings(workers=2))
    try:
        assert pool.workers == 2 and pool.describe() == "2 local processes"
        out = run_tasks(pool, [(_square_task, (k, 0.2)) for k in range(4)])
    finally:
        pool.shutdown()
    assert [v for v, _, _ in out] == [0, 1, 4, 9]
    pids = {pid for _, pid, _ in out}
    assert len(pids) == 2 and os.getpid() not in pids  # four 0.2 s tasks: both workers took some
    for pid in pids:  # shut down: the worker processes have ended (and were waited for)
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


@pytest.mark.parametrize(
    ("settings", "field", "words"),
    [
        (FitSettings(workers=0), "--workers", ">= 1"),
        (FitSettings(workers=1, scheduler="local"), "--scheduler", "Dask"),
    ],
)
def test_bad_pool_settings_are_one_case_error_on_their_option(monkeypatch, settings, field, words):
    """workers below one is refused; settings.scheduler is used (Dask made missing here: a LocalCluster
    is refused on --scheduler rather than the local processes opened without it)."""
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(CaseError) as info:
        open_pool(settings)
    assert info.value.field == field and words in str(info.value)


def test_no_pool_runs_the_calls_here_in_order(capsys):
    out = run_tasks(None, CALLS)
    assert [v for v, _, _ in out] == VALUES
    assert {pid for _, pid, _ in out} == {os.getpid()}
    assert [t for _, _, t in out] == sorted(t for _, _, t in out)  # one after the other, in the order given


@pytest.mark.parametrize("workers", [1, 2])
def test_an_ensemble_gives_the_results_in_call_order_with_the_batchs_label(capsys, workers):
    """run_tasks' docstring: the results in the order of the calls; on two workers the paused first call
    finishes last, and still comes first. The progress display is labelled with the kinds of task
    (`diagnose (member)`, `diagnose (fit)`), each once, and counts the batch's runs."""
    pool = open_pool(FitSettings(workers=workers))
    try:
        out = run_tasks(pool, CALLS)
    finally:
        pool.shutdown()
    assert [v for v, _, _ in out] == VALUES
    if workers == 2:
        assert out[0][2] > out[3][2]  # finished out of order, returned in order
    assert "diagnose (square, cube): 4 of 4 runs done" in capsys.readouterr().err


def test_any_executor_with_submit_gives_the_results_in_call_order():
    with ThreadPoolExecutor(2) as pool:
        out = run_tasks(pool, CALLS)
    assert [v for v, _, _ in out] == VALUES
    assert out[0][2] > out[3][2]  # finished out of order, returned in order


def test_the_label_names_each_kind_of_task_once_in_order():
    calls = [(_cube_task, (1, 0.0)), (_square_task, (2, 0.0)), (_cube_task, (3, 0.0))]
    assert _label(calls) == "diagnose (cube, square)"


@pytest.mark.parametrize("workers", [None, 1, 2])
def test_an_empty_batch_is_no_results_and_no_display(capsys, workers):
    pool = None if workers is None else open_pool(FitSettings(workers=workers))
    try:
        assert run_tasks(pool, []) == []
    finally:
        if pool is not None:
            pool.shutdown()
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("workers", [None, 1, 2])
def test_a_task_that_raises_raises_here(workers):
    pool = None if workers is None else open_pool(FitSettings(workers=workers))
    try:
        with pytest.raises(ValueError, match="no 5"):
            run_tasks(pool, [(_square_task, (1, 0.0)), (_fail_task, (5,))])
    finally:
        if pool is not None:
            pool.shutdown()


def test_worker_set_is_one_thread_the_plugins_the_set_and_its_model_case(monkeypatch):
    """worker_set's docstring: one thread, the user's plug-ins, the set and the model case. control_none's
    [material] is 1605 kg/m3, 18 Pa, 0.04 Pa s and its frames run to 2.0 s (41 frames at 20 fps); the model
    case is at the spacing asked for and runs at least that long (compare.model_case: long enough for
    its observables). The registry is a copy for the test: the plug-in's effect is not left behind."""
    monkeypatch.setattr(effects, "REGISTRY", {k: v for k, v in effects.REGISTRY.items() if k != "cross_slope_tilt"})
    monkeypatch.setattr(effects, "PLUGIN_FILES", dict(effects.PLUGIN_FILES))
    monkeypatch.setenv("OMP_NUM_THREADS", "2")
    core.set_openmp_threads(2)  # conftest puts the thread count back after the test
    mset, case = worker_set(_set("control_none"), [str(PLUGIN)], 0.03)
    assert os.environ["OMP_NUM_THREADS"] == "1" and core.openmp_threads() == 1
    assert "cross_slope_tilt" in effects.REGISTRY
    assert mset.name == "control_none" and [o.kind for o in mset.observables] == ["tip", "width", "deposit"]
    m = case.material
    assert (m.density_kg_m3, m.yield_stress_pa, m.viscosity_pa_s) == (1605.0, 18.0, 0.04)
    assert case.numerics.particle_spacing_m == 0.03
    assert case.numerics.end_time_s >= 2.0
