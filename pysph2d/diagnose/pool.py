"""The process pool a diagnosis runs on: a worker's set-up and running (function, args) calls."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ..case import Case
from ..compare import model_case
from ..core import single_thread
from ..effects import load_plugin
from ..measurements import MeasurementSet, load_measurements


def worker_set(path: str, plugins: Sequence[str], spacing_m: float) -> tuple[MeasurementSet, Case]:
    """A worker process's set-up: one thread, the user's plug-ins, the set and the model case."""
    single_thread()
    for p in plugins:
        load_plugin(p)
    mset = load_measurements(path)
    return mset, model_case(mset, spacing_m)


def run_tasks(pool: Any, calls: Sequence[tuple[Any, tuple]]) -> list[Any]:
    """Run (function, args) calls on the pool, longest first as given, or in this process."""
    if pool is None:
        return [fn(args) for fn, args in calls]
    return [f.result() for f in [pool.submit(fn, args) for fn, args in calls]]
