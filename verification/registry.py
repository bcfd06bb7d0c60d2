"""The ladder: rung names in the order the report shows them, each a module in verification/.

A rung module defines NAME, TESTS (one line) and run(quick: bool, out_dir: Path) -> RungResult.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING

from pysph2d import progress

if TYPE_CHECKING:  # the CLI's help reads RUNGS: no matplotlib import for that
    from .common import RungResult

RUNGS: tuple[str, ...] = (
    "ritter",
    "stoker",
    "bingham_uniform",
    "cfl",
    "coussot_deposit",
    "mangeney_slope",
    "lake_at_rest",
    "conservation",
    "thacker",
    "huppert",
    "flume_convergence",
    "code_to_code",
)


def rung_module(name: str) -> ModuleType:
    """The module of a rung, with a clear error for an unknown name."""
    if name not in RUNGS:
        from pysph2d.errors import CaseError

        raise CaseError("--rung", f"unknown rung {name!r}; known rungs: {', '.join(RUNGS)}")
    return importlib.import_module(f"{__package__}.{name}")


def run_rung(name: str, quick: bool, out_dir: Path) -> RungResult:
    """Run one rung (its figures into out_dir) and return its result; a long rung's steps are announced as
    lines of the stage `rung NAME` (pysph2d.progress.step)."""
    with progress.stage(f"rung {name}"):
        res: RungResult = rung_module(name).run(quick=quick, out_dir=out_dir)
    return res


def run_rungs(names: list[str] | None, quick: bool, out_dir: Path) -> list[RungResult]:
    """Run the named rungs (default: all) and return their results."""
    out_dir.mkdir(parents=True, exist_ok=True)
    return [run_rung(n, quick, out_dir) for n in (names or RUNGS)]
