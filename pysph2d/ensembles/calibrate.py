"""A sweep against measurements: each run's misfit to a measurement set, the best run and the runs the data
cannot tell from it (the sweep file's `measurements = "FILE"`).

A flume set's tip, width and deposit are compared as `pysph2d compare` compares them (compare.compare_run:
chi2 with the measurement sigma, the time origin fitted within its uncertainty, the model output every
compare.OUTPUT_INTERVAL_S or finer); a site set's maps as site_compare does (the sum of each map term's z^2).
The sweep's case must be the set's flume or site (same_model: terrain, release, walls, output settings).
The misfit uses the measurements' sigma only: the model's own numerical error at the sweep's spacing is
not in it (`pysph2d diagnose` corrects it towards the continuum), so a calibration at a coarse spacing
calibrates that spacing's model.

The runs the data cannot tell from the best are those whose chi2 lies within the 95 % quantile of a chi2
with d degrees of freedom (d the swept inputs) of the best (the likelihood-ratio region, Wilks): the
sampled part of the inputs' 95 % confidence region, as wide as the design's spacing allows. It assumes a
model that fits within the sigma: a best chi2 above fit_level is said to, the region being then too narrow.
"""

from __future__ import annotations

import functools
import hashlib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from scipy import stats

from ..case import Case, applicable, to_dict
from ..compare import OUTPUT_INTERVAL_S, fits_time_origin, time_note
from ..errors import CaseError, is_number
from ..measurements import MeasurementSet, files_read, load_measurements

CONFIDENCE = 0.95  # of the region of runs the data cannot tell from the best


@dataclass(frozen=True)
class Misfit:
    """What a sweep's runs are measured against (picklable: the set is loaded where the run runs)."""

    path: str  # the measurement set's TOML file, absolute
    n: int  # the points (flume observables) or map terms (a site) chi2 sums over
    site: bool  # a site's [[map]] observables (a DEM case), else a flume's tip, width, deposit
    name: str = ""  # the set's name (its `name`)
    digest: str = ""  # the hash of the set's files: a worker that loaded an earlier version loads it again
    files: tuple[str, ...] = ()  # the set's files (measurements.files_read): inputs of the sweep, not outputs
    nuisance: int = 0  # parameters each run's chi2 is minimised over besides the swept ones: a flume set's t0


def load_misfit(value: Any, here: Path, case: Case) -> Misfit:
    """The sweep file's `measurements`: a set's TOML file or folder, relative to the sweep file, whose
    observables the case can give (maps on a DEM case, tip/width/deposit on a flume or plane) and whose
    times the case runs to."""
    field = "sweep.measurements"
    if not isinstance(value, str) or not value:
        raise CaseError(field, "must name a measurement set (its TOML file or folder, relative to the sweep file)")
    try:
        mset = load_measurements(here / value)
    except CaseError as exc:
        raise CaseError(field, f"{value}: {exc}") from None
    dem = case.terrain.kind == "dem_file"
    if dem and not mset.maps:
        raise CaseError(field, f"{value} has no [[map]] observables; a DEM case is compared on maps (site sets)")
    if not dem and mset.maps:
        raise CaseError(field, f"{value} is a site set ([[map]]); the sweep's case has no DEM ({case.terrain.kind})")
    if not dem:
        if case.output.interval_s > OUTPUT_INTERVAL_S:
            raise CaseError(
                field,
                f"the case's output.interval_s = {case.output.interval_s:g} s is coarser than the "
                f"{OUTPUT_INTERVAL_S:g} s pysph2d compare runs at: the tip and width between outputs are linear, "
                f"so each run's chi2 would not be compare's; set output.interval_s <= {OUTPUT_INTERVAL_S:g} (the case)",
            )
        needed = max(mset.max_time_s + mset.time_origin_uncertainty_s, mset.deposit_time_s if _deposit(mset) else 0.0)
        note = time_note(mset)
        if case.numerics.end_time_s < needed:
            raise CaseError(
                field,
                f"{value}'s observations reach {needed:g} s (time origin uncertainty included) but the case runs to "
                f"{case.numerics.end_time_s:g} s; set numerics.end_time_s >= {needed:g} (in [fixed] or the case)"
                + (f" ({note})" if note else ""),
            )
    same_model(case, mset, field)
    files = files_read(mset)
    digest = hashlib.sha256(b"".join(f.read_bytes() for f in files)).hexdigest()
    n = len(mset.maps) if dem else mset.n_points
    nuisance = int(not dem and fits_time_origin(mset))  # compare_run fits the time origin of every run
    return Misfit(str(Path(mset.path).resolve()), n, dem, mset.name, digest, tuple(map(str, files)), nuisance)


MODEL_KEYS = ("output.thickness_threshold_m", "output.grid_spacing_m")  # the observation operator's settings


def same_model(case: Case, mset: MeasurementSet, field: str) -> None:
    """The sweep's case must be the flume or site the set was measured on, as compare runs it (its terrain,
    release, walls and observation operator: the set's own case's); a CaseError names the first key that differs."""
    ours, theirs = _model_of(case), _model_of(mset.case)
    for key in sorted(set(ours) | set(theirs)):
        if ours.get(key) != theirs.get(key):
            raise CaseError(
                field,
                f"the set was measured with {key} = {theirs.get(key)!r} (its case, {mset.case_file}) but the sweep's "
                f"case has {ours.get(key)!r}: its chi2 would not be the set's; give the case the set's {key}",
            )


def _model_of(case: Case) -> dict[str, Any]:
    """What of a case the measurements depend on, flat (files absolute): the terrain and release its kinds use,
    the walls and MODEL_KEYS."""
    data = to_dict(case)
    out: dict[str, Any] = {}
    for section in ("terrain", "release"):
        for k, v in applicable(section, data[section], data[section]["kind"]).items():
            out[f"{section}.{k}"] = str((Path(case.base_dir) / v).resolve()) if k == "file" and v else v
    out["walls"] = data["walls"]
    for key in MODEL_KEYS:
        section, name = key.split(".")
        out[key] = data[section][name]
    return out


def _deposit(mset: MeasurementSet) -> bool:
    return mset.observable("deposit") is not None


@functools.lru_cache(maxsize=4)
def _set(path: str, digest: str) -> MeasurementSet:
    """The set, loaded once per worker process and version of its files (a Dask worker outlives a sweep)."""
    return load_measurements(path)


def run_misfit(misfit: Misfit, result: Any, case: Case) -> tuple[float, float]:
    """(chi2, time origin s) of one finished run against the set (a site: no time origin, NaN)."""
    mset = _set(misfit.path, misfit.digest)
    if misfit.site:
        from ..maps import hazard_maps
        from ..site_compare import SiteRun, chi2_of, misfit_terms
        from ..terrain import make_terrain

        maps = hazard_maps(result, make_terrain(case.terrain, case.base_dir))
        return chi2_of(misfit_terms(SiteRun(maps), mset)), math.nan
    from ..compare import compare_run, reduce_result

    comp = compare_run(mset, reduce_result(result))
    return comp.chi2, comp.t0_s


def region_threshold(d: int) -> float:
    """The chi2 rise over the best within which the data cannot tell a run from it (d inputs, CONFIDENCE)."""
    return float(stats.chi2.ppf(CONFIDENCE, d))


def calibration(misfit: Misfit, keys: Sequence[str], rows: Sequence[Any]) -> dict[str, Any] | None:
    """The best run, the runs within region_threshold of it and each input's range over them (sweep.json's
    `calibration`); None when no run has a finite chi2."""
    scored = [r for r in rows if r.status == "ok" and math.isfinite(r.chi2)]
    if not scored:
        return None
    best = min(scored, key=lambda r: r.chi2)
    rise = region_threshold(len(keys))
    within = sorted((r for r in scored if r.chi2 <= best.chi2 + rise), key=lambda r: r.chi2)
    ranges = {
        k: [min(r.inputs[k] for r in within), max(r.inputs[k] for r in within)] for k in keys if _numeric(within, k)
    }
    return {
        "measurements": misfit.path,
        "set": misfit.name,
        "n": misfit.n,
        "runs_scored": len(scored),
        "best_run": best.index,
        "best_chi2": best.chi2,
        "best_inputs": dict(best.inputs),
        "confidence": CONFIDENCE,
        "chi2_rise": rise,
        "runs_within": [r.index for r in within],
        "input_ranges_within": ranges,
        "sigma": "the measurements' only (the model's numerical error at the sweep's spacing is not in it)",
        "best_near_range_edge": near_edge(best, rows, keys),
        "best_fit_level": fit_level(misfit.n, len(keys) + misfit.nuisance),
    }


def fit_level(n: int, d: int) -> float:
    """The chi2 a model that fits to within the sigma stays below (CONFIDENCE quantile, n - d degrees of
    freedom, d the parameters fitted: the swept inputs and the nuisance time origin): a best run above it does not
    fit, and the region, which assumes it does, is too narrow."""
    return float(stats.chi2.ppf(CONFIDENCE, max(n - d, 1)))


EDGE_SHARE = 0.1  # the best run's value among the lowest or highest tenth of an input's sampled values


def near_edge(best: Any, rows: Sequence[Any], keys: Sequence[str]) -> dict[str, str]:
    """The inputs whose best value lies among the lowest or highest EDGE_SHARE of the values the design
    sampled ("low" / "high"): the optimum may lie beyond the swept range, which should then be widened."""
    out = {}
    for k in keys:
        if not _numeric(rows, k):
            continue
        values = sorted({r.inputs[k] for r in rows})
        if len(values) < 3:
            continue
        share = values.index(best.inputs[k]) / (len(values) - 1)
        if share <= EDGE_SHARE or share >= 1 - EDGE_SHARE:
            out[k] = "low" if share <= EDGE_SHARE else "high"
    return out


def _numeric(rows: Sequence[Any], key: str) -> bool:
    """Whether every row's value of `key` is a number (an input drawn from a list may hold strings)."""
    return all(is_number(r.inputs[key]) for r in rows)


def calibration_lines(cal: Mapping[str, Any] | None) -> list[str]:
    """What the sweep prints after its runs about the calibration."""
    if cal is None:
        return ["  calibration: no run finished with a misfit (every run failed or was refused)"]
    inputs = ", ".join(f"{k} = {_g(v)}" for k, v in cal["best_inputs"].items())
    ranges = "; ".join(f"{k} {_g(lo)} to {_g(hi)}" for k, (lo, hi) in cal["input_ranges_within"].items())
    lines = [
        f"  calibration: best run {cal['best_run']}, chi2 = {cal['best_chi2']:.4g} (n = {cal['n']}) at {inputs}",
        f"  {len(cal['runs_within'])} of {cal['runs_scored']} runs within chi2 + {cal['chi2_rise']:.3g} of it "
        f"({100 * cal['confidence']:g} %, {len(cal['best_inputs'])} inputs): " + (ranges or "no numeric input"),
        "  (sigma: the measurements' only; the model's own error at this spacing is not in it: pysph2d diagnose)",
    ]
    level = cal.get("best_fit_level")
    if level is not None and cal["best_chi2"] > level:
        lines.append(
            f"  the best run does not fit the set within its sigma (chi2 {cal['best_chi2']:.4g} > {level:.3g}, the "
            f"{100 * cal['confidence']:g} % level): the region assumes a model that fits, so the inputs' real "
            "uncertainty is wider than it"
        )
    edges = cal.get("best_near_range_edge") or {}
    if edges:
        where = ", ".join(f"{k} ({side} end)" for k, side in edges.items())
        lines.append(
            f"  the best run lies near the edge of the swept range of {where}: widen it, the optimum may lie beyond"
        )
    if len(cal["runs_within"]) < 3:
        lines.append(
            "  fewer than 3 runs within the region: the design is too coarse to map it; sample more, or narrow "
            "the ranges"
        )
    return lines


def _g(v: Any) -> str:
    return f"{v:.4g}" if isinstance(v, float) else repr(v)


CALIBRATION_FIGURE = "calibration.png"


def plot_calibration(cal: Mapping[str, Any], keys: Sequence[str], rows: Sequence[Any], path: Path) -> Path:
    """The dotty plot of a calibration (chi2 of every scored run against each numeric input; the region's
    runs and its threshold marked, the best starred): where the data pin an input down, and where not."""
    import matplotlib

    from ..guard import write_atomic

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scored = [r for r in rows if r.status == "ok" and math.isfinite(r.chi2)]
    numeric = [k for k in keys if _numeric(scored, k)]
    within = set(cal["runs_within"])
    fig, axes = plt.subplots(1, max(len(numeric), 1), figsize=(3.6 * max(len(numeric), 1), 3.7), squeeze=False)
    limit = cal["best_chi2"] + cal["chi2_rise"]
    for ax, k in zip(axes[0], numeric):
        out = [r for r in scored if r.index not in within]
        inside = [r for r in scored if r.index in within]
        ax.plot([r.inputs[k] for r in out], [r.chi2 for r in out], ".", color="0.6", label="runs")
        ax.plot([r.inputs[k] for r in inside], [r.chi2 for r in inside], "o", color="tab:orange", ms=4,
                label=f"in the {100 * cal['confidence']:g} % region")  # fmt: skip
        ax.plot([cal["best_inputs"][k]], [cal["best_chi2"]], "*", color="tab:red", ms=11, label="best")
        ax.axhline(limit, color="tab:orange", ls="--", lw=1)
        ax.set_yscale("log")
        ax.set_xlabel(k)
        ax.set_ylabel("chi2 (measurement sigma)")
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8, frameon=False)  # off the data
    fig.suptitle(f"{cal.get('set') or 'calibration'}: chi2 of each run (n = {cal['n']}); dashed: best + "
                 f"{cal['chi2_rise']:.3g}", fontsize=9)  # fmt: skip
    fig.tight_layout(rect=(0.0, 0.08, 1.0, 1.0))
    try:
        return write_atomic(path, lambda fh: fig.savefig(fh, format="png", dpi=90), "--out")  # whole, or not at all
    finally:
        plt.close(fig)
