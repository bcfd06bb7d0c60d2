"""Ensemble throughput (make bench): runs per minute against the number of workers for the local process
pool and Dask distributed (a LocalCluster), and each backend's overhead per run, on flume runs of about
a second (the measurement sets' model case at i = 5 mm; each run of a batch at its own yield stress, so no
result is reused). The backends are timed in turns in one session (the fastest of ROUNDS batches each),
reported as ratios; the one target asserted is
issue 15's: Dask's own cost per task (no-op tasks) at most 10 % of a 1 s run.
"""

from __future__ import annotations

import time
from typing import Any

import pytest

from pysph2d.compare import model_case
from pysph2d.core import single_thread
from pysph2d.ensembles import open_ensemble
from pysph2d.ensembles.sweep import RunTask, run_one
from pysph2d.measurements import SYNTHETIC_DIR, load_measurements

pytestmark = pytest.mark.benchmark
RUNS = 12  # per batch
SPACING_M = 0.005  # about 0.7 s a run on the benchmark machine (one thread)
NOOPS = 200
ROUNDS = 2  # batches per backend and worker count, taken in turns
TARGET_DASK_OVERHEAD = 0.10  # of a 1 s run


def noop(arg: Any) -> Any:
    return arg


def _calls(offset: int) -> list[tuple[Any, Any]]:
    mset = load_measurements(SYNTHETIC_DIR / "control_none" / "measurements.toml")
    case = model_case(mset, SPACING_M)
    tau = case.material.yield_stress_pa
    return [
        (run_one, RunTask(case=case, values={"material.yield_stress_pa": tau * (1 + 0.001 * (offset + k))}, index=k))
        for k in range(RUNS)
    ]


def _batch(ens: Any, calls: list) -> tuple[float, list]:
    start = time.perf_counter()
    rows = ens.map(calls)
    return time.perf_counter() - start, rows


def test_throughput_and_overhead_per_backend(bench_record):
    single_thread()
    results: dict[str, dict[str, float]] = {}
    calls = _calls(0)
    with open_ensemble(1) as here:
        t_here, ref = _batch(here, calls)  # this process: the runs' own cost
    run_s = t_here / RUNS
    for workers in (1, 2):
        opened, ens = {}, {}
        for backend, scheduler in (("processes", None), ("dask", "local")):
            started = time.perf_counter()
            ens[backend] = open_ensemble(workers, scheduler)
            opened[backend] = time.perf_counter() - started
        try:
            best = dict.fromkeys(ens, float("inf"))
            per_task = {}
            for backend, e in ens.items():
                e.map([(noop, k) for k in range(2 * workers)])  # workers up and warm
                t0 = time.perf_counter()
                e.map([(noop, k) for k in range(NOOPS)])
                per_task[backend] = (time.perf_counter() - t0) / NOOPS
            for _ in range(ROUNDS):  # the backends in turns, the fastest batch of each: the least disturbed
                for backend, e in ens.items():
                    t_batch, rows = _batch(e, calls)
                    assert [r.final_tip_m for r in rows] == [r.final_tip_m for r in ref]  # bit for bit
                    best[backend] = min(best[backend], t_batch)
        finally:
            for e in ens.values():
                e.shutdown()
        for backend in ens:
            results[f"{backend}_{workers}"] = {
                "runs_per_min": 60.0 * RUNS / best[backend],
                "overhead_per_run_s": best[backend] * workers / RUNS - run_s,  # worker-seconds beyond the run
                "per_task_s": per_task[backend],
                "start_s": opened[backend],
            }
    for key, r in results.items():
        backend, workers = key.rsplit("_", 1)
        bench_record(
            f"ensemble_{backend}",
            1,
            None,
            threads=int(workers),
            runs_per_min=round(r["runs_per_min"], 1),
            overhead_per_run_s=round(r["overhead_per_run_s"], 4),
            per_task_s=round(r["per_task_s"], 5),
            start_s=round(r["start_s"], 2),
            note=f"{workers} worker(s): {r['runs_per_min']:.0f} runs/min ({run_s:.2f} s runs; in this process "
            f"{60 / run_s:.0f}/min), overhead {1000 * r['overhead_per_run_s']:.0f} ms/run, "
            f"{1000 * r['per_task_s']:.2f} ms/no-op task, start {r['start_s']:.1f} s",
        )
    for workers in (1, 2):
        d, p = results[f"dask_{workers}"], results[f"processes_{workers}"]
        bench_record(
            "ensemble_dask_vs_processes",
            1,
            None,
            threads=workers,
            throughput_ratio=round(d["runs_per_min"] / p["runs_per_min"], 3),
            note=f"{workers} worker(s): Dask/processes throughput {d['runs_per_min'] / p['runs_per_min']:.3f}; "
            f"Dask per task {1000 * d['per_task_s']:.2f} ms = {100 * d['per_task_s']:.2f} % of a 1 s run "
            f"(target <= {100 * TARGET_DASK_OVERHEAD:.0f} %)",
        )
        assert d["per_task_s"] <= TARGET_DASK_OVERHEAD * 1.0
