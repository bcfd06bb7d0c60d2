"""Progress: a minimal bar for terminals (nothing is printed when stderr is not a TTY), and plain
progress lines for the long parts of a job (`stage` / `step`: the report's sections), which are
written whether or not stderr is a terminal, so a log shows where a long run is."""

from __future__ import annotations

import contextlib
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import TextIO


def progress_bar(label: str, width: int = 30) -> Callable[[float, float], None] | None:
    """A callback(done, total) drawing a bar on stderr, or None when not on a terminal."""
    if not sys.stderr.isatty():
        return None
    start = time.perf_counter()

    def update(done: float, total: float) -> None:
        frac = min(max(done / total, 0.0), 1.0) if total > 0 else 1.0
        bar = "#" * int(frac * width)
        sys.stderr.write(f"\r{label} [{bar:<{width}}] {100 * frac:5.1f}%  {time.perf_counter() - start:6.1f} s")
        if frac >= 1.0:
            sys.stderr.write("\n")
        sys.stderr.flush()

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
