"""Where an ensemble's runs execute: in this process, on a local process pool, or on Dask distributed.

A task is a module-level function of one picklable argument (a frozen dataclass built by name, as
sweep.RunTask, or a tuple): a pure function of its inputs, so its result does not depend on the backend
nor on the number of workers, bit for bit. `Ensemble.map`
returns the results in submission order whatever order they finish in; `Ensemble.outcomes` also keeps
a task that raised (its reason and its inputs) instead of letting it sink the others.

    with open_ensemble(workers=4) as ens:                     # local processes (the default)
        rows = ens.map([(run_one, RunTask(case=case, values=v, index=k)) for k, v in enumerate(design)])
    with open_ensemble(scheduler="tcp://host:8786") as ens:   # an existing Dask cluster
    with open_ensemble(workers=2, scheduler="local") as ens:  # a Dask LocalCluster started here

Dask is imported only by the Dask backend (`pip install 'pysph2d[dask]'`); the process pool needs
nothing beyond the standard library.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import traceback
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures import as_completed as cf_as_completed
from concurrent.futures import wait as cf_wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass
from multiprocessing import get_context
from typing import Any

from ..errors import CaseError
from ..progress import RunProgress, silence

SCHEDULER_ENV = "PYSPH2D_SCHEDULER"  # default Dask scheduler address ("local": a LocalCluster here)
Call = tuple[Callable[[Any], Any], Any]  # (task function, its one argument)
CONNECT_TIMEOUT_S = 20.0
MAX_WORKERS_PER_CPU = 4  # local worker processes: more only wait for a CPU (and slow an interrupt)
PR_SET_PDEATHSIG = 1  # linux/prctl.h


@dataclass(frozen=True)
class Outcome:
    """One task of an ensemble: its value, or why it failed (the exception's type and message) with the
    inputs that made it fail; a failed task does not stop the others."""

    index: int
    value: Any = None
    error: str = ""
    inputs: Any = None

    @property
    def ok(self) -> bool:
        return not self.error


def _guarded(call: Call) -> tuple[bool, Any]:
    """Run one task where it executes and hand back (True, value) or (False, reason): the exception is
    turned into text on the worker (some do not pickle), with the last frame that raised it."""
    fn, arg = call
    try:
        return True, fn(arg)
    except Exception as exc:  # noqa: BLE001  (any failure of one run is recorded, not raised)
        where = traceback.extract_tb(exc.__traceback__)[-1]
        return False, f"{type(exc).__name__}: {exc} (at {os.path.basename(where.filename)}:{where.lineno})"


def _in_worker(call: Call) -> Any:
    """A task as a worker runs it: no progress display of its own (its batches would interleave with the
    caller's), then fn(arg)."""
    silence()
    fn, arg = call
    return fn(arg)


def _worker_start() -> None:
    """A pool worker's start: SIGINT and SIGTERM are the caller's to handle (a Ctrl-C reaches the whole
    process group; the caller keeps what was done and stops the rest, Ensemble.shutdown), not the worker's;
    a caller that dies without a word (SIGKILL, the out-of-memory killer) takes its workers with it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    _die_with_parent()


def _die_with_parent() -> None:
    """Ask Linux to kill this worker when the process that forked it ends (prctl PR_SET_PDEATHSIG: strictly,
    the thread that forked it, which for a pool is the thread that submits to it): an orphan would
    otherwise run its queue of minutes-long runs to the end for nobody. Elsewhere a no-op."""
    if not sys.platform.startswith("linux"):
        return
    parent = os.getppid()
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):  # no prctl in this libc: the workers stay as before
        return
    if os.getppid() != parent:  # the caller died before the request took effect
        os._exit(1)


def scheduler_address(value: str | None) -> str | None:
    """The Dask scheduler to use: the option's value, else PYSPH2D_SCHEDULER, else None (the process
    pool); an empty value means the process pool as well."""
    chosen = value if value is not None else os.environ.get(SCHEDULER_ENV)
    return chosen.strip() or None if chosen is not None else None


class Ensemble:
    """A pool of workers (see the module docstring). backend is "serial" (this process, one worker),
    "processes" (a fork-started ProcessPoolExecutor) or "dask" (a distributed.Client)."""

    def __init__(self, backend: str, workers: int, executor: Any = None, cluster: Any = None) -> None:
        self.backend = backend
        self.workers = workers
        self._executor = executor
        self._cluster = cluster
        self._pending: list[Any] = []  # the futures of the batch being waited for

    def __enter__(self) -> Ensemble:
        return self

    def __exit__(self, *exc: object) -> None:
        self.shutdown()

    @property
    def address(self) -> str | None:
        """The Dask scheduler's address (another Client can join the same cluster), or None."""
        return str(self._executor.scheduler.address) if self.backend == "dask" else None

    def describe(self) -> str:
        """`2 local processes`, `Dask at tcp://...: 8 workers`: for progress lines and reports."""
        if self.backend == "dask":
            return f"Dask at {self._executor.scheduler.address}: {self.workers} workers"
        if self.backend == "processes":
            return f"{self.workers} local processes"
        return "this process"

    def submit(self, fn: Callable[[Any], Any], arg: Any) -> Future:
        """Start one task; a future (concurrent.futures' or Dask's) whose result() is fn(arg)."""
        if self.backend == "dask":
            return self._executor.submit(_in_worker, (fn, arg), pure=False)
        if self.backend == "processes":
            return self._executor.submit(_in_worker, (fn, arg))
        done: Future = Future()
        try:
            done.set_result(fn(arg))
        except Exception as exc:  # noqa: BLE001  (kept in the future, as the pools do; an interrupt is not)
            done.set_exception(exc)
        return done

    def _completed(self, futures: Sequence[Any]) -> Iterator[Any]:
        """The futures as they finish (each backend's own as_completed)."""
        if self.backend == "dask":
            from distributed import as_completed

            yield from as_completed(list(futures))
        else:
            yield from cf_as_completed(futures)

    def _gather(self, calls: Sequence[Call], label: str | None) -> list[Any]:
        """The futures of `calls` submitted in order, waited for with a progress display (label None:
        none), returned in submission order (in this process: run one after the other). While it waits
        they are also in self._pending, for an interrupt to see what was done."""
        progress = RunProgress(label, len(calls)) if label else None
        self._pending = []
        try:
            if self.backend == "serial":
                for fn, arg in calls:
                    self._pending.append(self.submit(fn, arg))
                    if progress is not None:
                        progress.advance()
                return self._pending
            self._pending = [self.submit(fn, arg) for fn, arg in calls]
            for _ in self._completed(self._pending):
                if progress is not None:
                    progress.advance()
            return self._pending
        finally:
            if progress is not None:
                progress.close()

    def map(self, calls: Sequence[Call], label: str | None = None) -> list[Any]:
        """The results of (function, argument) calls in the order given; the first task that raised
        raises here (after every task has ended). Tasks are started in the order given: put the longest
        first."""
        if self.backend == "serial" and not label:
            return [fn(arg) for fn, arg in calls]
        return [f.result() for f in self._gather(calls, label)]

    def outcomes(self, calls: Sequence[Call], label: str | None = None) -> list[Outcome]:
        """Like map, but a task that raised (or whose worker died) is an Outcome with its reason and
        inputs, and the others go on. On an interrupt (Ctrl-C, SIGTERM) the tasks not finished are
        cancelled and the KeyboardInterrupt carries `.outcomes`: those done, the others "interrupted"."""
        try:
            futures = self._gather([(_guarded, call) for call in calls], label)
        except KeyboardInterrupt as exc:
            pending = list(self._pending)
            for f in pending:
                f.cancel()  # a no-op for those running or done
            exc.outcomes = [  # type: ignore[attr-defined]
                self._outcome(k, pending[k], call)
                if k < len(pending) and pending[k].done() and not pending[k].cancelled()
                else Outcome(k, None, "interrupted", call[1])
                for k, call in enumerate(calls)
            ]
            raise
        out = [self._outcome(k, f, call) for k, (f, call) in enumerate(zip(futures, calls))]
        if self.backend == "processes" and any(isinstance(f.exception(), BrokenProcessPool) for f in futures):
            out = self._rerun_lost(out, calls)
        return out

    def _rerun_lost(self, out: list[Outcome], calls: Sequence[Call]) -> list[Outcome]:
        """A worker process died (a crash in the core): the pool is broken and every task it had not
        finished is lost. Each lost task is run again alone on a fresh pool, so that only the one that
        kills its worker is recorded as lost."""
        for k, o in enumerate(out):
            if o.ok or not o.error.startswith("worker lost: BrokenProcessPool"):
                continue
            self._executor.shutdown(cancel_futures=True)
            self._executor = _process_pool(self.workers)
            fut = self._executor.submit(_in_worker, (_guarded, calls[k]))
            cf_wait([fut])
            out[k] = self._outcome(k, fut, calls[k])
            if not out[k].ok and out[k].error.startswith("worker lost"):
                out[k] = Outcome(k, None, "worker lost: the process running this task died", calls[k][1])
        if any(o.error.startswith("worker lost: the process") for o in out):
            self._executor.shutdown(cancel_futures=True)
            self._executor = _process_pool(self.workers)  # a working pool for the next batch
        return out

    @staticmethod
    def _outcome(index: int, fut: Any, call: Call) -> Outcome:
        """The Outcome of one finished future of a _guarded task."""
        try:
            ok, value = fut.result()
        except KeyboardInterrupt:  # the worker got the Ctrl-C too
            ok, value = False, "interrupted"
        except Exception as exc:  # noqa: BLE001  (a worker that died: the pool's own error)
            ok, value = False, f"worker lost: {type(exc).__name__}: {exc}"
        return Outcome(index, value, "", call[1]) if ok else Outcome(index, None, str(value), call[1])

    def shutdown(self, now: bool | None = None) -> None:
        """Stop the workers this ensemble started (a cluster it only connected to keeps running). `now`
        (default: while an exception propagates, as in the `finally` of a Ctrl-C or of a task's error that
        ends a diagnosis) kills the local workers at once: nobody will read their running runs (a sweep's
        are reported "interrupted"), and a diagnosis's last runs can take minutes. Otherwise the running
        tasks end first and the queued ones are cancelled."""
        if now is None:
            now = sys.exc_info()[1] is not None
        if self._executor is not None:
            if self.backend == "dask":
                self._executor.close()
            else:
                if now:
                    _kill_workers(self._executor)
                self._executor.shutdown(cancel_futures=True)
            self._executor = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None


def open_ensemble(workers: int = 2, scheduler: str | None = None) -> Ensemble:
    """An Ensemble: Dask when `scheduler` is an address ("local": a LocalCluster of `workers` processes
    started here, one thread each), else `workers` local processes (1: this process)."""
    if not isinstance(workers, int) or workers < 1:
        raise CaseError("--workers", f"must be an integer >= 1, got {workers!r}")
    most = MAX_WORKERS_PER_CPU * (os.cpu_count() or 1)
    if workers > most and scheduler in (None, "", "local"):  # processes started here
        raise CaseError("--workers", f"must lie in [1, {most}] here ({MAX_WORKERS_PER_CPU} per CPU), got {workers}")
    if scheduler:
        return _dask_ensemble(workers, scheduler)
    if workers == 1:
        return Ensemble("serial", 1)
    return Ensemble("processes", workers, _process_pool(workers))


def _kill_workers(pool: ProcessPoolExecutor) -> None:
    """SIGKILL a process pool's workers (they ignore SIGINT and SIGTERM, _worker_start); the pool then
    sees them gone and its shutdown returns at once. Python 3.11 has no public call for it (3.14's
    kill_workers), hence the pool's own table of processes."""
    procs = getattr(pool, "_processes", None) or {}
    for proc in list(procs.values()):
        proc.kill()


def _process_pool(workers: int) -> ProcessPoolExecutor:
    """A pool of fork-started workers that leave the signals to the caller."""
    return ProcessPoolExecutor(workers, mp_context=get_context("fork"), initializer=_worker_start)


def _dask_ensemble(workers: int, scheduler: str) -> Ensemble:
    """Connect to a Dask scheduler, or start a LocalCluster ("local"); a missing Dask or an address that
    cannot be reached is a CaseError on --scheduler."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise CaseError(
            "--scheduler", "needs Dask distributed, which is not installed (pip install 'pysph2d[dask]')"
        ) from None
    cluster = None
    try:
        if scheduler == "local":
            cluster = LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0", silence_logs=40
            )
            client = Client(cluster, timeout=CONNECT_TIMEOUT_S)
        else:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError, RuntimeError) as exc:
        if cluster is not None:
            cluster.close()
        raise CaseError(
            "--scheduler",
            f"cannot reach the Dask scheduler at {scheduler!r} ({exc}); allowed: local, or an address such as "
            "tcp://HOST:8786 of a running `dask scheduler`",
        ) from None
    n = len(client.scheduler_info().get("workers", {})) or workers
    return Ensemble("dask", n, client, cluster)


@contextmanager
def ensemble(workers: int = 2, scheduler: str | None = None) -> Iterator[Ensemble]:
    """open_ensemble as a context manager that always shuts the ensemble down."""
    ens = open_ensemble(workers, scheduler)
    try:
        yield ens
    finally:
        ens.shutdown()
