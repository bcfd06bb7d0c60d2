"""The outcome of a diagnosis (Diagnosis) and how it is shown: JSON, the terminal table and the
error ladder's comparisons."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..compare import ModelRun, compare_run
from ..convergence import Limit
from ..measurements import MeasurementSet
from .evidence import Thresholds, evidence, rivals
from .fitting import Fit
from .settings import SigmaMap, num_or_none


@dataclass
class Diagnosis:
    """The outcome: base fit, candidates (best first), the decision and its reasons."""

    mset: MeasurementSet
    base: Fit
    candidates: list[Fit]
    sigma_num: SigmaMap
    verdict: str | None
    reason: str
    thresholds: Thresholds
    base_metrics: dict[str, Any] = field(default_factory=dict)
    after_metrics: dict[str, Any] = field(default_factory=dict)
    wall_time_s: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)
    free_run: ModelRun | None = None  # the free-yield-stress run ("what it would take"), if made
    limit: Limit | None = None  # the Richardson limit at the nominal material (the continuum estimate)

    def sigma_rms(self) -> dict[str, float]:
        """The numerical sigma per observable as one number (RMS over its points; for the correlated
        profiles, of their root-sum-square), for display."""
        return {
            k: float(np.sqrt(np.mean(np.sum(np.square(np.atleast_2d(v)), axis=0)))) for k, v in self.sigma_num.items()
        }

    def to_json(self) -> dict[str, Any]:
        n = self.mset.n_points
        best = next((c for c in self.candidates if c.effect == self.verdict), None)
        return {
            "set": self.mset.name,
            "n_points": n,
            "base": {**self.base.to_json(n), "metrics": self.base_metrics},
            "candidates": [
                {
                    **c.to_json(n),
                    "delta_chi2": num_or_none(self.base.chi2 - c.chi2),
                    "delta_bic": num_or_none(self.base.criterion(n) - c.criterion(n)),
                    **evidence(self.base, c, n, self.thresholds),
                }
                for c in self.candidates
            ],
            "verdict": {
                "missing_effect": self.verdict,
                "misfit_before": num_or_none(self.base.chi2),
                "misfit_after": num_or_none(best.chi2) if best else num_or_none(self.base.chi2),
                "reason": self.reason,
                "metrics_after": self.after_metrics,
                "indistinguishable_from": (
                    [c.effect for c in rivals(self.base, self.candidates, n, self.thresholds)] if self.verdict else []
                ),
            },
            "numerical_sigma_m": self.sigma_rms(),
            "numerical_sigma_per_point_m": {k: np.asarray(v, float).tolist() for k, v in self.sigma_num.items()},
            "thresholds": self.thresholds.to_json(),
            "wall_time_s": round(self.wall_time_s, 1),
            "info": self.info,
        }


def metrics(mset: MeasurementSet, fit: Fit, sigma_num: SigmaMap) -> dict[str, Any]:
    if fit.run is None:
        return {}
    comp = compare_run(mset, fit.run, sigma_num)
    return {"per_observable": {m.kind: m.to_json() for m in comp.metrics}, "where_it_fails": comp.sentence}


def ladder_comparisons(diag: Diagnosis) -> list[tuple[str, Any]]:
    """The error ladder: the base fit, then the best candidate added (accepted or not)."""
    out = [("base fit", compare_run(diag.mset, diag.base.run, diag.sigma_num))] if diag.base.run else []
    best_run = diag.candidates[0].run if diag.candidates else None
    if best_run is not None:
        best = diag.candidates[0]
        label = f"+ {best.effect}" + ("" if best.effect == diag.verdict else " (not accepted)")
        out.append((label, compare_run(diag.mset, best_run, diag.sigma_num)))
    free = diag.info.get("what_it_would_take")
    if diag.free_run is not None and free:
        out.append(
            (
                f"free yield stress {free['yield_stress_pa']:.3g} Pa (outside its uncertainty)",
                compare_run(diag.mset, diag.free_run, diag.sigma_num),
            )
        )
    return out


def write_json(diag: Diagnosis, path: str | Path) -> Path:
    """The diagnosis as JSON (base, candidates best first, verdict)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(diag.to_json(), indent=2) + "\n")
    return path


def _chi2_text(value: float | None) -> str:
    return "failed" if value is None else f"{value:.1f}"


def summary_lines(diag: Diagnosis) -> list[str]:
    """A short text table for the terminal."""
    n = diag.mset.n_points
    lines = [
        f"{diag.mset.name}: n = {n} points, numerical sigma "
        + ", ".join(f"{k} {1000 * v:.2g} mm" for k, v in diag.sigma_rms().items())
        + " (RMS)",
        f"  base: chi2 = {diag.base.chi2:.2f} (yield x{diag.base.tau_factor:.3f}, viscosity "
        f"x{diag.base.mu_factor:.3f}, t0 = {diag.base.t0_s:+.3f} s)",
    ]
    for c in diag.candidates:
        par = ", ".join(f"{k} = {v:.4g}" for k, v in c.params.items())
        lines.append(f"  {c.effect:18s} chi2 = {c.chi2:9.2f}  BIC = {c.criterion(n):9.2f}  ({par})")
    first = diag.info.get("first_stage_only") or []
    if first:
        lines.append(
            "  not judged (first stage only, under the nominal error's correction): "
            + ", ".join(f"{f['effect']} {_chi2_text(f['chi2_first_stage'])}" for f in first)
        )
    lines.append(f"  verdict: {diag.verdict or 'none'}: {diag.reason} [{diag.wall_time_s:.0f} s]")
    has_deposit = diag.mset.observable("deposit") is not None
    note = diag.base.run.moving_note() if diag.base.run is not None and has_deposit else None
    if note:
        lines.append(f"  {note} (the base fit)")
    free = diag.info.get("what_it_would_take")
    if free:
        lines.append(
            f"  what it would take: a free yield stress of {free['yield_stress_pa']:.3g} Pa "
            f"(x{free['yield_stress_factor']:.3g} the measured value, outside its uncertainty) gives "
            f"chi2 = {free['misfit']:.1f}{_free_level(free)}"
        )
    return lines


def _free_level(free: dict[str, Any]) -> str:
    """Whether the free-yield-stress fit reaches the noise level: said either way, since a fit above it is no remedy."""
    if free["at_noise_level"]:
        return " (at the noise level)"
    level = free.get("noise_level")
    return (
        f", still above the noise level{f' {level:.1f}' if level is not None else ''}: "
        "a free yield stress alone does not explain the misfit either"
    )
