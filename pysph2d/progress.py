"""Progress: a minimal bar for terminals (off one, a plain line every LOG_EVERY_S of a long run), plain
progress lines for the long parts of a job (`stage` / `step`: the report's sections), which are
written whether or not stderr is a terminal, so a log shows where a long run is, and RunProgress for
an ensemble's runs (done / total and the time left: a tqdm bar on a terminal, plain lines on a log)."""

from __future__ import annotations

import contextlib
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import TextIO

LOG_EVERY_S = 30.0  # off a terminal (a batch job's log): one progress line this often, none for short runs


def progress_bar(label: str, width: int = 30) -> Callable[[float, float], None]:
    """A callback(done, total): a bar on stderr on a terminal; off one, a plain line every LOG_EVERY_S
    (a long run in a batch job's log shows where it is; a short one prints nothing); with stderr closed
    (sys.stderr None: `2>&-`), nothing."""
    if sys.stderr is None:
        return lambda done, total: None
    if not sys.stderr.isatty():
        return _log_lines(label, sys.stderr)
    start = time.perf_counter()

    def update(done: float, total: float) -> None:
        frac = min(max(done / total, 0.0), 1.0) if total > 0 else 1.0
        bar = "#" * int(frac * width)
        sys.stderr.write(f"\r{label} [{bar:<{width}}] {100 * frac:5.1f}%  {time.perf_counter() - start:6.1f} s")
        if frac >= 1.0:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return update


def _log_lines(label: str, stream: TextIO, every_s: float = LOG_EVERY_S) -> Callable[[float, float], None]:
    """progress_bar off a terminal: `label: 42 % (1.26 of 3 s simulated), 1 min 05 s` every every_s."""
    start = time.perf_counter()
    last = [start]  # the time of the last line (a cell the closure may write)

    def update(done: float, total: float) -> None:
        now = time.perf_counter()
        if now - last[0] >= every_s and total > 0:
            last[0] = now
            stream.write(f"{label}: {100 * min(done / total, 1.0):.0f} % ({done:.4g} of {total:.4g} s simulated), "
                         f"{elapsed_text(now - start)}\n")  # fmt: skip
            stream.flush()

    return update


def elapsed_text(seconds: float) -> str:
    """`42 s`, `3 min 05 s`, `1 h 02 min`: an elapsed time a reader takes in at a glance."""
    s = int(round(seconds))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} min"


@dataclass
class Stage:
    """A long part of a job (a report section) that announces its steps as plain lines."""

    label: str
    total: int | None  # steps expected (None: unknown)
    upper_bound: bool = False  # total is a maximum (a refinement may stop early)
    stream: TextIO | None = None  # default: sys.stderr at the time of writing
    start: float = field(default_factory=time.perf_counter)
    done: int = 0

    def step(self, what: str) -> None:
        """Count one step and write one line: label, k of n, what, time in the stage."""
        self.done += 1
        of = "" if self.total is None else f" of {'up to ' if self.upper_bound else ''}{self.total}"
        print(
            f"  {self.label}: {self.done}{of}: {what} ({elapsed_text(time.perf_counter() - self.start)} "
            f"into {self.label})",
            file=self.stream or sys.stderr,
            flush=True,
        )


_open_stages: list[Stage] = []


@contextlib.contextmanager
def stage(
    label: str, total: int | None = None, upper_bound: bool = False, stream: TextIO | None = None
) -> Iterator[Stage]:
    """Open a stage: code deep inside it reports its steps with `step` without being handed it."""
    st = Stage(label, total, upper_bound, stream)
    _open_stages.append(st)
    try:
        yield st
    finally:
        _open_stages.remove(st)


def step(what: str) -> None:
    """One progress line for the innermost open stage; nothing when none is open (a run from a test)."""
    if _open_stages:
        _open_stages[-1].step(what)


_silenced: list[bool] = [False]


def silence() -> None:
    """No RunProgress display from now on in this process (an ensemble's worker: its tasks' own batches,
    e.g. a diagnosis run as one task, would interleave with the caller's display)."""
    _silenced[0] = True


class RunProgress:
    """Runs done of a known total and the time left: a tqdm bar on a terminal (its rate and ETA, redrawn
    in place), plain lines on a log (stderr not a TTY), one each tenth of the runs or PLAIN_EVERY_S."""

    PLAIN_EVERY_S = 30.0

    def __init__(self, label: str, total: int, stream: TextIO | None = None, bar: bool | None = None) -> None:
        self.label, self.total, self.done = label, total, 0
        self.stream = stream or sys.stderr
        self.start = self._last = time.perf_counter()
        self._bar = None
        self.silent = _silenced[0] or self.stream is None  # stderr closed (`2>&-`): nothing to show
        if not self.silent and (bar if bar is not None else self.stream.isatty()):
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=label, unit="run", file=self.stream, leave=True, dynamic_ncols=True)

    def advance(self, n: int = 1) -> None:
        """Count n runs done (bar redrawn; a plain line when a tenth more is done or time has passed)."""
        before, self.done = self.done, self.done + n
        if self.silent:
            return
        if self._bar is not None:
            self._bar.update(n)
            return
        now = time.perf_counter()
        tenth = max(1, self.total // 10)
        if self.done >= self.total or self.done // tenth > before // tenth or now - self._last >= self.PLAIN_EVERY_S:
            self._last = now
            print(self.line(now - self.start), file=self.stream, flush=True)

    def line(self, elapsed_s: float) -> str:
        """`sweep: 12 of 64 runs done, 1 min 05 s elapsed, about 4 min 42 s left`."""
        text = f"{self.label}: {self.done} of {self.total} runs done, {elapsed_text(elapsed_s)} elapsed"
        if 0 < self.done < self.total:
            text += f", about {elapsed_text(elapsed_s / self.done * (self.total - self.done))} left"
        return text

    def close(self) -> None:
        """End the bar (its last state stays on the terminal)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
