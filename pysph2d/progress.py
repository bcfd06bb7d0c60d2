"""A minimal progress bar for terminals (nothing is printed when stderr is not a TTY)."""
from __future__ import annotations

import sys
import time
from collections.abc import Callable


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
