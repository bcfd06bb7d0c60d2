"""Provenance of stored baselines (regression and benchmark): git commit and state, compiler, date."""

from __future__ import annotations

import subprocess
import time
from pathlib import Path

import numpy

ROOT = Path(__file__).resolve().parents[2]


def _run(cmd: list[str]) -> str:
    try:
        return subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT).stdout.strip()
    except OSError:
        return "unavailable"


def provenance() -> dict[str, str]:
    """Where a stored number came from."""
    return {
        "git_commit": _run(["git", "rev-parse", "HEAD"]),
        "git_dirty": str(bool(_run(["git", "status", "--porcelain", "--untracked-files=no"]))),
        "compiler": (_run(["gfortran", "--version"]).splitlines() or ["unknown"])[0],
        "numpy": numpy.__version__,
        "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
    }
