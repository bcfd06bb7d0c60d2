"""Writing a Result: series.csv, particles.npz and the resolved case, all or nothing."""
from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from .case import to_toml
from .solver import Result

SERIES_COLUMNS = ("time_s", "tip_m", "width_m", "max_speed_m_s", "volume_m3", "kinetic_energy_J")


def write_result(result: Result, out_dir: str | Path) -> Path:
    """Write DIR/series.csv, DIR/particles.npz and DIR/case.toml (staged, then moved in)."""
    out = Path(out_dir)
    out.parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=".pysph2d-", dir=out.parent))
    try:
        table = np.column_stack([result.series[c] for c in SERIES_COLUMNS])
        np.savetxt(stage / "series.csv", table, delimiter=",", header=",".join(SERIES_COLUMNS),
                   comments="", fmt="%.10g")
        np.savez_compressed(stage / "particles.npz", **result.snapshots)
        (stage / "case.toml").write_text(to_toml(result.case))
        out.mkdir(parents=True, exist_ok=True)
        for f in stage.iterdir():
            os.replace(f, out / f.name)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return out
