"""The runs of the paper reproduction: each one a flume case, run once, summarised once.

A `Run` is what the report, the figures and summary.json need of one simulation:
the case, the Result (None when the run failed), the failure message, and the
numbers. A run that goes unstable or leaves the flume is a result too, and is
reported as such, never dropped.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from pysph2d import SimulationError, progress, simulate
from pysph2d.case import Case
from pysph2d.effects import Effect, ParticleState
from pysph2d.observables import thickness_field, tip_and_width
from pysph2d.solver import Result

from . import cola


@dataclass
class Run:
    """One simulation of the flume and what became of it."""

    label: str  # short name shown in tables and legends
    sample: str  # "A-W67" or "A-W57"
    k: float
    smoothing: str
    spacing_m: float
    time_step_s: float  # 0 = adaptive
    case: Case
    result: Result | None = None
    failure: str = ""  # message of the SimulationError, if any
    failure_time_s: float = math.nan
    wall_time_s: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)
    partial: tuple[np.ndarray, np.ndarray] | None = None  # (time_s, tip_m) up to a failure

    @property
    def ok(self) -> bool:
        return self.result is not None

    def summary(self) -> dict[str, Any]:
        """The summary.json entry of this run."""
        r = self.result
        out: dict[str, Any] = {
            "case": self.sample,
            "label": self.label,
            "k": self.k,
            "smoothing": self.smoothing,
            "particle_spacing_m": self.spacing_m,
            "time_step_s": self.time_step_s if self.time_step_s > 0 else "adaptive",
            "n_particles": None,
            "final_tip_m": None,
            "final_width_m": None,
            "stop_time_s": None,
            "volume_m3_initial": None,
            "volume_m3_final": None,
            "max_dt_over_limit": None,
            "failure": self.failure or None,
            "failure_time_s": _num(self.failure_time_s),
            "wall_time_s": round(self.wall_time_s, 2),
        }
        if r is not None:
            out.update(
                {
                    "n_particles": int(r.info["n_particles"]),
                    "final_tip_m": _num(r.final_tip_m),
                    "final_width_m": _num(r.final_width_m),
                    "stop_time_s": _num(r.stop_time_s),
                    "volume_m3_initial": float(r.series["volume_m3"][0]),
                    "volume_m3_final": float(r.series["volume_m3"][-1]),
                    "max_dt_over_limit": _num(r.info.get("max_dt_over_limit", math.nan)),
                    "max_tip_m": _num(float(np.nanmax(r.series["tip_m"]))),
                }
            )
        if self.partial is not None and self.partial[1].size:
            out["tip_m_at_failure"] = _num(float(self.partial[1][-1]))
        out.update({k: _num(v) if isinstance(v, float) else v for k, v in self.extra.items()})
        return out


def _num(v: float) -> float | None:
    return float(v) if isinstance(v, (int, float)) and math.isfinite(v) else None


class TipRecorder(Effect):
    """A plug-in that only watches: the tip at each output time, so that a run which fails
    (blows up, leaves the flume) still has its tip curve up to the failure."""

    def __init__(self, interval_s: float) -> None:
        super().__init__()
        self.interval_s = interval_s
        self.times_s: list[float] = []
        self.tips_m: list[float] = []

    def before_step(self, sim: ParticleState, t_s: float, dt_s: float) -> None:
        """Record the tip when an output interval has passed."""
        if self.times_s and t_s < self.times_s[-1] + self.interval_s - 1e-9:
            return
        case = sim.case
        spacing = 0.5 * min(case.numerics.particle_spacing_m, float(sim.radius.min()))
        field_ = thickness_field(sim.x, sim.y, sim.volume, sim.radius, case.numerics.kernel, sim.terrain, spacing)
        tip, _ = tip_and_width(
            field_, sim.terrain, sim.release.front_x_m, sim.release.centre_y_m, case.output.thickness_threshold_m
        )
        self.times_s.append(t_s)
        self.tips_m.append(tip)


def execute(
    label: str,
    sample: str = "A-W67",
    k: float = 2.0,
    smoothing: str = "variable",
    spacing_m: float = cola.PAPER_SPACING_M,
    time_step_s: float = cola.PAPER_TIME_STEP_S,
    watch: bool = False,
    **case_kw: Any,
) -> Run:
    """Build the flume case and run it; an unstable run or one leaving the flume is recorded.

    watch=True adds a TipRecorder (Run.extra "partial_time_s", "partial_tip_m"), for runs expected
    to fail; it also disables the solver's early stop at rest, so use it only for those.
    """
    case = cola.flume_case(sample, k, smoothing, spacing_m, time_step_s, allow_unstable=time_step_s > 0, **case_kw)
    run = Run(label, sample, k, smoothing, spacing_m, time_step_s, case)
    recorder = TipRecorder(case.output.interval_s) if watch else None
    t0 = time.perf_counter()
    try:
        run.result = simulate(case, [recorder] if recorder else [])
    except SimulationError as exc:
        run.failure = str(exc)
        run.failure_time_s = _failure_time(exc)
        if recorder is not None:
            run.partial = (np.array(recorder.times_s), np.array(recorder.tips_m))
    run.wall_time_s = time.perf_counter() - t0
    progress.step(
        f"run {label if sample in label else f'{sample} {label}'}: "
        + (
            f"tip {100 * run.result.final_tip_m:.1f} cm"
            if run.result is not None
            else f"failed at t = {run.failure_time_s:.2f} s"
        )
        + f", {progress.elapsed_text(run.wall_time_s)}"
    )
    return run


def _failure_time(exc: SimulationError) -> float:
    """The time at which the run failed."""
    return float(exc.time_s)


def final_state(result: Result) -> dict[str, np.ndarray]:
    """The last snapshot's per-particle arrays."""
    return {key: val[-1] for key, val in result.snapshots.items() if key != "time_s"}


def isolated_share(result: Result, time_index: int = -1) -> float:
    """Share of particles with no other particle within their kernel radius R: columns that
    feel no pressure and keep the depth V W(0) of a lone particle however far the mass spreads."""
    s = result.snapshots
    pts = np.column_stack([s["x_m"][time_index], s["y_m"][time_index]])
    radius = s["radius_m"][time_index]
    tree = cKDTree(pts)
    counts = np.array([len(tree.query_ball_point(p, r)) for p, r in zip(pts, radius)])
    return float(np.mean(counts <= 1))


def deposit_stats(result: Result, arrest_thickness_m: float) -> dict[str, float]:
    """Final bed-normal particle thickness against the arrest thickness h_c (volume-weighted)."""
    f = final_state(result)
    h, vol = f["h_m"], f["volume_m3"]
    return {
        "deposit_h_max_m": float(h.max()),
        "deposit_h_mean_m": float(np.average(h, weights=vol)),
        "deposit_volume_share_above_hc": float(vol[h > arrest_thickness_m].sum() / vol.sum()),
        "moving_particles_at_end": int(np.count_nonzero(np.hypot(f["u_m_s"], f["v_m_s"]))),
        "max_speed_at_end_m_s": float(np.hypot(f["u_m_s"], f["v_m_s"]).max()),
    }


def converge(
    sample: str, k: float, spacings_m: tuple[float, ...], tolerance_m: float = 0.01, min_levels: int = 3
) -> list[Run]:
    """Refine the particle spacing (adaptive step) until the run-out changes by less than tolerance
    (at least min_levels spacings, so that one small change is not taken for convergence)."""
    runs: list[Run] = []
    for d in spacings_m:
        runs.append(execute(f"{sample} k={k:g} i={d * 1000:g} mm", sample, k, "variable", d, 0.0))
        if len(runs) >= min(min_levels, len(spacings_m)) and all(r.ok for r in runs[-2:]):
            if abs(runs[-1].result.final_tip_m - runs[-2].result.final_tip_m) < tolerance_m:
                break
    return runs
