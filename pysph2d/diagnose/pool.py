"""The workers a diagnosis runs on (an ensemble: local processes or Dask, pysph2d.ensembles), a worker's
set-up, and running (function, args) calls on them in order with a progress display."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ..case import Case
from ..compare import model_case
from ..core import single_thread
from ..effects import load_plugin
from ..ensembles import Ensemble, open_ensemble
from ..measurements import MeasurementSet, load_measurements
from .settings import FitSettings


def worker_set(path: str, plugins: Sequence[str], spacing_m: float) -> tuple[MeasurementSet, Case]:
    """A worker process's set-up: one thread, the user's plug-ins, the set and the model case."""
    single_thread()
    for p in plugins:
        load_plugin(p)
    mset = load_measurements(path)
    return mset, model_case(mset, spacing_m)


def open_pool(settings: FitSettings) -> Ensemble:
    """The diagnosis's workers: settings.workers local processes (one: this process), or Dask at
    settings.scheduler."""
    return open_ensemble(settings.workers, settings.scheduler)


def _label(calls: Sequence[tuple[Any, tuple]]) -> str:
    """`diagnose (member)`, `diagnose (fit)`: the kinds of task in a batch, for its progress display."""
    kinds = dict.fromkeys(fn.__name__.strip("_").removesuffix("_task") for fn, _ in calls)
    return f"diagnose ({', '.join(kinds)})"


def run_tasks(pool: Any, calls: Sequence[tuple[Any, tuple]]) -> list[Any]:
    """Run (function, args) calls on the pool, longest first as given, or in this process (pool None);
    the results in the order of the calls."""
    if pool is None:
        return [fn(args) for fn, args in calls]
    if isinstance(pool, Ensemble):
        return pool.map(calls, label=_label(calls) if calls else None)
    return [f.result() for f in [pool.submit(fn, args) for fn, args in calls]]
