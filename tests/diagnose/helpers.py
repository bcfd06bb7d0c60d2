"""The shipped synthetic measurement sets the diagnose tests read: a set's measurements.toml and its truth."""

from __future__ import annotations

import json

from pysph2d.measurements import SYNTHETIC_DIR


def _set(name: str) -> str:
    return str(SYNTHETIC_DIR / name / "measurements.toml")


def _truth(name: str) -> dict:
    return json.loads((SYNTHETIC_DIR / name / "truth.json").read_text())
