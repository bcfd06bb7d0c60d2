"""The model against a real site's maps: misfit terms with stated sigmas, and a diagnosis of which
effect is missing.

A measurement set's [[map]] observables (pysph2d.measurements) are compared with a run's hazard maps
(pysph2d.maps) through one misfit term each, z = value / sigma:

    outline          outline distance: the mean of the two mean distances, model outline to the
                     measured one and back (both sampled every DEM cell along their boundaries), m
    deposit_raster   thickness RMSE over the nodes where either deposit is thicker than the threshold, m
    affected_raster  area mismatch: the area of the symmetric difference of the affected areas, m2
    runout_path      run-out along the set's path, model - measured, m

chi2 = sum z^2 (one term per observable: the pixels of a map are not independent measurements).

The diagnosis (diagnose_site) fits the base model (the yield stress within its uncertainty) and then
each candidate effect's parameter within its bounds (with the base's yield stress), each a bounded
one-dimensional search, and names the best candidate when its chi2 drop exceeds the Sidak-corrected
1 % quantile of chi2(1) for m candidates (9.5 for five), as pysph2d.diagnose does, and leaves the misfit
at the noise level (chi2 below the 99 % quantile of chi2(n - 2): the yield stress and the effect's parameter
are fitted; the base's level is that of chi2(n - 1)). Unlike pysph2d.diagnose it makes no
correction towards the continuum limit: the model's own discretisation error at the case's spacing is
part of the misfit (the example site's set was made at a finer spacing for that reason).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .case import Case
from .effects import Effect, make_effect
from .errors import CaseError, PluginError, SimulationError
from .georaster import RasterGrid
from .maps import MAP_NAMES, HazardMaps, hazard_maps
from .measurements import MapObservable, MeasurementSet
from .site import node_xy, runout_along
from .solver import simulate
from .terrain import make_terrain

# the library's effects that act on any terrain (gate_release lifts the flume's gate, bed_slip acts on its plane)
SITE_CANDIDATES = ("coulomb_friction", "turbulent_drag", "herschel_bulkley")
TERM_UNITS = {"outline": "m", "deposit_raster": "m", "affected_raster": "m2", "runout_path": "m"}
TERM_NAMES = {
    "outline": "outline distance",
    "deposit_raster": "thickness RMSE",
    "affected_raster": "area mismatch",
    "runout_path": "run-out error",
}


@dataclass
class SiteRun:
    """One model run reduced to its maps (None if the run failed)."""

    maps: HazardMaps | None
    failed: str = ""
    end_speed_m_s: float = math.nan  # the largest speed at the run's end (0 when it came to rest)
    peak_speed_m_s: float = math.nan  # the largest speed over the run

    @property
    def still_moving(self) -> str:
        """A clause when the flow still moves at the run's end (above STILL_MOVING of its peak speed): its deposit
        and run-out are not final, a misfit there may be the run's length, not the model; else ""."""
        if not (self.end_speed_m_s > STILL_MOVING * self.peak_speed_m_s):
            return ""
        return (
            f" The model's flow still moves at the end of the run (largest speed {self.end_speed_m_s:.3g} m/s, "
            f"{100 * self.end_speed_m_s / self.peak_speed_m_s:.0f} % of its peak): its deposit and run-out are not "
            "final; a longer numerics.end_time_s would tell."
        )


STILL_MOVING = 0.05  # a run ending above this fraction of its peak speed is said to be still moving


@dataclass(frozen=True)
class MisfitTerm:
    """One observable's misfit, its sigma and unit."""

    kind: str
    value: float
    sigma: float

    @property
    def z(self) -> float:
        return self.value / self.sigma

    def to_json(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "name": TERM_NAMES[self.kind],
            "value": self.value if math.isfinite(self.value) else None,
            "sigma": self.sigma,
            "unit": TERM_UNITS[self.kind],
            "z": self.z if math.isfinite(self.z) else None,
        }


def site_case(mset: MeasurementSet, particle_spacing_m: float | None = None, **material: float) -> Case:
    """The set's case (at a chosen spacing, with material values replaced if given)."""
    case = mset.case
    if particle_spacing_m is not None:
        case = case.replace(numerics={"particle_spacing_m": particle_spacing_m})
    return case.replace(material=material) if material else case


def run_site(case: Case, effects: Iterable[Effect] = ()) -> SiteRun:
    """Simulate and make the maps; a failed run comes back with `failed` set. Kept in the run cache as a
    flume's runs are (pysph2d.runcache; its own entry name: the same case reduced to maps)."""
    from . import runcache

    effects = list(effects)

    def compute() -> SiteRun:
        try:
            result = simulate(case, effects=effects, snapshots="last", peaks=True)
        except PluginError:  # a plug-in's bug, not a misfit (compare.run_model)
            raise
        except SimulationError as exc:
            return SiteRun(None, str(exc))
        speed = result.series["max_speed_m_s"]
        maps = hazard_maps(result, make_terrain(case.terrain, case.base_dir))
        return SiteRun(maps, "", float(speed[-1]), float(speed.max()))

    return runcache.cached(runcache.run_name(case, effects, "site-"), compute, _encode, _decode)


_GRID_FIELDS = ("x0", "y0", "dx", "dy", "nx", "ny", "crs_wkt")


def _encode(run: SiteRun) -> dict[str, Any]:
    """A site run as named arrays (a cache entry): its maps and their grid, or only why it failed."""
    if run.maps is None:
        return {"failed": run.failed}
    m = run.maps
    grid = {f"grid_{k}": getattr(m.grid, k) for k in _GRID_FIELDS}
    speeds = {"run_end_speed_m_s": run.end_speed_m_s, "run_peak_speed_m_s": run.peak_speed_m_s}  # not the maps' names
    return {"failed": run.failed, "threshold_m": m.threshold_m, **speeds, **grid, **m.layers()}


def _decode(a: dict[str, Any]) -> SiteRun:
    """The site run of a cache entry."""
    if "threshold_m" not in a:
        return SiteRun(None, str(a["failed"]))
    g = {k: a[f"grid_{k}"].item() for k in _GRID_FIELDS}
    grid = RasterGrid(
        float(g["x0"]), float(g["y0"]), float(g["dx"]), float(g["dy"]), int(g["nx"]), int(g["ny"]), str(g["crs_wkt"])
    )
    layers = {name: np.asarray(a[name], float) for name in MAP_NAMES}
    maps = HazardMaps(grid, threshold_m=float(a["threshold_m"]), **layers)
    return SiteRun(maps, str(a["failed"]), float(a["run_end_speed_m_s"]), float(a["run_peak_speed_m_s"]))


def _on_grid(maps: HazardMaps, values: np.ndarray, obs: MapObservable, method: str) -> np.ndarray:
    """A model map sampled at a measured raster's nodes (the same nodes when the grids agree)."""
    from scipy.interpolate import RegularGridInterpolator

    g, m = obs.data.grid, maps.grid
    # the same nodes: origin and steps to 1e-6 of a step (a DEM's steps read from large coordinates are
    # rounded to about 1e-9 of a step)
    tol = 1e-6 * min(m.dx, m.dy)
    same = all(math.isclose(getattr(g, k), getattr(m, k), rel_tol=0.0, abs_tol=tol) for k in ("x0", "y0", "dx", "dy"))
    if (g.nx, g.ny) == (m.nx, m.ny) and same:
        return values
    interp = RegularGridInterpolator((m.y, m.x), values, method=method, bounds_error=False, fill_value=0.0)
    gx, gy = np.meshgrid(g.x, g.y)
    return interp(np.column_stack([gy.ravel(), gx.ravel()])).reshape(gy.shape)


def _model_deposit(maps: HazardMaps, obs: MapObservable) -> np.ndarray:
    """The model's deposit at a measured raster's nodes, 0 on the DEM's no-data nodes as beyond its edge (a
    particle that reaches them leaves the run; their NaN made the thickness RMSE NaN and chi2 infinite)."""
    return _on_grid(maps, np.nan_to_num(maps.deposit_thickness_m, nan=0.0), obs, "linear")


def deposit_difference(maps: HazardMaps, obs: MapObservable) -> np.ma.MaskedArray:
    """Model minus measured deposit at the measured raster's nodes, the thickness RMSE's and the figure's:
    masked where neither deposit passes the threshold and where the raster has no data (a LiDAR gap, which
    the figure drew as a misfit of the model's whole thickness while the RMSE left it out)."""
    model, measured = _model_deposit(maps, obs), obs.data.values
    dry = (model <= maps.threshold_m) & ~(measured > maps.threshold_m)
    return np.ma.masked_where(dry | np.isnan(measured), model - np.nan_to_num(measured, nan=0.0))


def model_outline(maps: HazardMaps) -> Any:
    """The modelled deposit's outline (nodes thicker than the threshold, each its cell)."""
    from .polygons import outline_of

    g = maps.grid
    return outline_of(maps.deposit_thickness_m > maps.threshold_m, g.x0, g.y0, g.dx, g.dy)


def outline_distance(a: Any, b: Any, step_m: float) -> float:
    """The mean of the mean distances from a's boundary to b's and from b's to a's (sampled every step_m)."""
    import shapely

    if a.is_empty or b.is_empty:
        return math.inf

    def mean_to(src: Any, dst: Any) -> float:
        line = src.boundary
        pts = shapely.line_interpolate_point(line, np.arange(0.0, line.length, step_m))
        return float(np.mean(shapely.distance(pts, dst.boundary)))

    return 0.5 * (mean_to(a, b) + mean_to(b, a))


def misfit_terms(run: SiteRun, mset: MeasurementSet) -> list[MisfitTerm]:
    """One term per [[map]] observable (inf for a failed run or a run with no deposit)."""
    terms = []
    for obs in mset.maps:
        if run.maps is None:
            terms.append(MisfitTerm(obs.kind, math.inf, obs.sigma))
            continue
        maps = run.maps
        if obs.kind == "outline":
            value = outline_distance(model_outline(maps), obs.data, maps.grid.dx)
        elif obs.kind == "deposit_raster":
            diff = deposit_difference(maps, obs).compressed()
            value = float(np.sqrt(np.mean(diff**2))) if diff.size else 0.0
        elif obs.kind == "affected_raster":
            cell = obs.data.grid.dx * obs.data.grid.dy
            # a no-data node (a LiDAR gap, outside the survey) was not measured: left out, not taken as 0
            seen = np.isfinite(obs.data.values)
            measured_hit = np.nan_to_num(obs.data.values, nan=0.0) > 0
            model_hit = _on_grid(maps, maps.affected.astype(float), obs, "nearest") > 0.5
            value = float(np.sum(seen & (measured_hit ^ model_hit)) * cell)
        else:
            gx, gy = node_xy(maps)
            hit = maps.affected
            value = runout_along(obs.data, gx[hit], gy[hit]) - obs.value_m
        terms.append(MisfitTerm(obs.kind, value, obs.sigma))
    return terms


def chi2_of(terms: Sequence[MisfitTerm]) -> float:
    total = float(sum(t.z**2 for t in terms))
    return total if math.isfinite(total) else math.inf


@dataclass
class SiteComparison:
    """A run against a site's maps: its terms, chi2 and one sentence."""

    mset: MeasurementSet
    run: SiteRun
    terms: list[MisfitTerm]
    chi2: float
    sentence: str
    effects: list[str] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        return {
            "set": self.mset.name,
            "effects": self.effects,
            "chi2": self.chi2 if math.isfinite(self.chi2) else None,
            "n": len(self.terms),
            "terms": [t.to_json() for t in self.terms],
            "where_it_fails": self.sentence,
            "failed": self.run.failed or None,
        }


def describe(terms: Sequence[MisfitTerm]) -> str:
    """The largest misfit, in words."""
    if not terms:
        return "no map observable to compare."
    worst = max(terms, key=lambda t: abs(t.z) if math.isfinite(t.z) else math.inf)
    unit = TERM_UNITS[worst.kind]
    text = f"the largest misfit is the {TERM_NAMES[worst.kind]}, {worst.value:.4g} {unit} ({worst.z:+.3g} sigma)"
    if worst.kind == "runout_path" and math.isfinite(worst.value):
        text += ": the model runs " + ("too far" if worst.value > 0 else "too short")
    return text[0].upper() + text[1:] + "."


def compare_site(mset: MeasurementSet, effects: Iterable[Effect] = (), case: Case | None = None) -> SiteComparison:
    """Run the model for the set's site (with effects) and compare it with the set's maps."""
    effects = list(effects)
    run = run_site(case or site_case(mset), effects)
    terms = misfit_terms(run, mset)
    sentence = f"The model run failed: {run.failed}" if run.failed else describe(terms) + run.still_moving
    return SiteComparison(mset, run, terms, chi2_of(terms), sentence, [e.describe() for e in effects])


def plot_site_comparison(comps: list[tuple[str, SiteComparison]], out_dir: Path, stem: str) -> list[Path]:
    """The measured and modelled deposit outlines over the DEM, and the first run's thickness difference."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .quicklook import draw_hillshade

    out_dir.mkdir(parents=True, exist_ok=True)
    mset = comps[0][1].mset
    terrain = make_terrain(mset.case.terrain, mset.case.base_dir)
    fig, axes = plt.subplots(2, 1, figsize=(8.0, 8.0), sharex=True)
    for ax in axes:
        draw_hillshade(ax, terrain)
        ax.ticklabel_format(useOffset=False, style="plain")
        ax.set_ylabel("y (m, DEM CRS)")
    measured = next((o for o in mset.maps if o.kind == "outline"), None)
    if measured is not None:
        for k, ring in enumerate(_rings(measured.data)):
            axes[0].plot(ring[:, 0], ring[:, 1], "k-", lw=1.6, label="measured outline" if k == 0 else None)
    for j, (label, comp) in enumerate(comps):
        if comp.run.maps is None:
            continue
        color = None
        # the first (the base model) dashed and on top: a candidate at its "off" value (HB n = 1) lies on it
        style = {"ls": "--", "lw": 1.4, "zorder": 5} if j == 0 else {"ls": "-", "lw": 1.0}
        for k, ring in enumerate(_rings(model_outline(comp.run.maps))):
            (line,) = axes[0].plot(
                ring[:, 0],
                ring[:, 1],
                color=color,
                label=f"{label} (chi2 {comp.chi2:.3g})" if k == 0 else None,
                **style,
            )
            color = line.get_color()
    path_obs = next((o for o in mset.maps if o.kind == "runout_path"), None)
    if path_obs is not None:
        xy = np.asarray(path_obs.data.coords)
        axes[0].plot(xy[:, 0], xy[:, 1], "--", color="white", lw=0.8, label="run-out path")
    axes[0].legend(fontsize=7, loc="upper right")
    axes[0].set_title(f"{mset.name}: deposit outlines")
    dep = next((o for o in mset.maps if o.kind == "deposit_raster"), None)
    first = comps[0][1].run.maps
    if dep is not None and first is not None:
        diff = deposit_difference(first, dep)
        lim = max(float(np.abs(diff).max()), 1e-3)
        im = axes[1].imshow(diff, cmap="RdBu_r", vmin=-lim, vmax=lim, origin="lower", extent=dep.data.grid.extent)
        fig.colorbar(im, ax=axes[1], shrink=0.8, label="model − measured thickness (m)")
        axes[1].set_title(f"deposit thickness: {comps[0][0]} − measured")
    axes[1].set_xlabel("x (m, DEM CRS)")
    fig.tight_layout()
    path = out_dir / f"{stem}_site.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return [path]


def _rings(geometry: Any) -> list[np.ndarray]:
    from .quicklook import _rings as rings

    return rings(geometry)


# ---------------------------------------------------------------------------------------------
# Diagnosis


@dataclass
class SiteFit:
    """A fitted model: the effect (or "base"), its parameter value, chi2 and terms."""

    name: str
    value: float
    chi2: float
    comparison: SiteComparison
    lower: float = math.nan  # the range its parameter was searched in (the base: the yield stress's uncertainty)
    upper: float = math.nan

    @property
    def edge(self) -> str:
        """ "lower" or "upper" when the fitted value lies at that end of its searched range (within the search's
        own tolerance, SEARCH_TOL of the range): the best value may lie beyond it; "" inside."""
        from .diagnose.evidence import range_end

        return range_end(self.value, self.lower, self.upper, SEARCH_TOL) if self.upper > self.lower else ""

    def edge_note(self, what: str) -> str:
        """A clause for the verdict's reason when the fit lies at an end of its range, else ""."""
        if not self.edge:
            return ""
        return (
            f"; {what} = {self.value:.4g} lies at the {self.edge} end of its searched range [{self.lower:.4g}, "
            f"{self.upper:.4g}]: its best value may lie beyond it"
        )

    def to_json(self) -> dict[str, Any]:
        return {"name": self.name, "value": self.value, "chi2": self.chi2, "searched_range": [self.lower, self.upper],
                "at_range_edge": self.edge or None, **self.comparison.to_json()}  # fmt: skip


@dataclass
class SiteDiagnosis:
    """The base fit, each candidate's fit, the threshold and the verdict."""

    mset: MeasurementSet
    base: SiteFit
    candidates: list[SiteFit]
    threshold: float
    noise_level: float  # the base's (n - 1 degrees of freedom: the yield stress fitted)
    named: str
    reason: str
    indistinguishable_from: list[str] = field(default_factory=list)
    candidate_noise_level: float = math.nan  # a candidate's (n - 2: the yield stress and its parameter)

    def lines(self) -> list[str]:
        out = [f"{self.mset.name}: base chi2 {self.base.chi2:.3g} (yield stress {self.base.value:.4g} Pa)"]
        for c in sorted(self.candidates, key=lambda f: f.chi2):
            out.append(f"  {c.name:18s} = {c.value:.4g}: chi2 {c.chi2:.3g} (drop {self.base.chi2 - c.chi2:.3g})")
        out.append(f"verdict: {self.named or 'no effect named'}: {self.reason}")
        return out

    def to_json(self) -> dict[str, Any]:
        return {
            "set": self.mset.name,
            "base": self.base.to_json(),
            "candidates": [c.to_json() for c in self.candidates],
            "threshold_chi2_drop": self.threshold,
            "noise_level_chi2": self.noise_level,
            "noise_level_candidate_chi2": self.candidate_noise_level,
            "verdict": {
                "named": self.named or None,
                "reason": self.reason,
                "indistinguishable_from": self.indistinguishable_from,
            },
        }


SEARCH_TOL = 1e-3  # _fit_1d's tolerance, of the searched range; a fit this close to an end sits at it
SITE_MIN_TERMS = 3  # the yield stress and a candidate's parameter fitted, one degree of freedom left


def _fit_1d(evaluate: Any, lower: float, upper: float, budget: int) -> tuple[float, SiteComparison]:
    """The bounded minimum of chi2 over one parameter: a coarse scan, then Brent in the best bracket."""
    from scipy.optimize import minimize_scalar

    grid = np.linspace(lower, upper, 5)
    comps = {float(v): evaluate(float(v)) for v in grid}
    k = int(np.argmin([comps[float(v)].chi2 for v in grid]))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
    if budget > 5 and hi > lo:
        minimize_scalar(
            lambda v: (
                comps[float(v)].chi2 if float(v) in comps else comps.setdefault(float(v), evaluate(float(v))).chi2
            ),
            bounds=(lo, hi),
            method="bounded",
            options={"maxiter": budget - 5, "xatol": SEARCH_TOL * (upper - lower)},
        )
    best = min(comps, key=lambda v: comps[v].chi2)
    return best, comps[best]


def diagnose_site(
    mset: MeasurementSet, names: Sequence[str], particle_spacing_m: float | None = None, budget: int = 9,
    progress: Any = None,
) -> SiteDiagnosis:  # fmt: skip
    """Fit the base and each candidate (see the module docstring) and name the missing effect, or none."""
    from .diagnose.evidence import noise_level, sidak_lrt
    from .effects import REGISTRY

    if len(mset.maps) < SITE_MIN_TERMS:
        raise CaseError(
            "map",
            f"{mset.name} holds {len(mset.maps)} [[map]] observables; the site diagnosis fits the yield stress and a "
            f"candidate's parameter, so it needs at least {SITE_MIN_TERMS} (one degree of freedom left for its "
            "noise level)",
        )
    case = site_case(mset, particle_spacing_m)
    tau0 = mset.material["yield_stress"]
    unc = mset.uncertainty["yield_stress"]

    def with_tau(tau: float, effects: Sequence[Effect] = ()) -> SiteComparison:
        if progress is not None:
            progress(f"yield stress {tau:.4g} Pa" + "".join(f", {e.describe()}" for e in effects))
        return compare_site(mset, effects, case.replace(material={"yield_stress_pa": tau}))

    tau_range = (tau0 * (1 - unc), tau0 * (1 + unc))
    tau, base_comp = _fit_1d(with_tau, *tau_range, budget)
    base = SiteFit("base", tau, base_comp.chi2, base_comp, *tau_range)
    fits = []
    for name in names:
        param = REGISTRY[name].params[0]

        def with_effect(v: float, name: str = name, pname: str = param.name) -> SiteComparison:
            return with_tau(tau, [make_effect(name, **{pname: v})])

        lower, upper = param.lower, param.upper
        value, comp = _fit_1d(with_effect, lower, upper, budget)
        fits.append(SiteFit(name, value, comp.chi2, comp, lower, upper))
    m = max(len(fits), 1)
    threshold = sidak_lrt(1, m)  # the flume diagnosis's rule: 9.5 for m = 5
    n = len(mset.maps)
    noise = noise_level(n - 1)  # one base parameter (the yield stress); independent terms
    noise_c = noise_level(n - 2)  # a candidate: the base's yield stress and its own parameter, both fitted here
    named, reason, rivals = "", "", []
    if not fits:
        reason = "no candidate was fitted"
    else:
        best = min(fits, key=lambda f: f.chi2)
        drop = base.chi2 - best.chi2
        rivals = [f.name for f in fits if f is not best and f.chi2 - best.chi2 < 1.0]
        if base.chi2 <= noise:
            reason = f"the base model fits at the noise level (chi2 {base.chi2:.3g} <= {noise:.3g})"
        elif drop <= threshold:
            reason = f"the best candidate, {best.name}, lowers chi2 by {drop:.3g}, not above {threshold:.3g}"
        elif best.chi2 > noise_c:
            reason = (
                f"{best.name} lowers chi2 by {drop:.3g} but leaves it at {best.chi2:.3g}, above the noise level "
                f"{noise_c:.3g}: no candidate explains the misfit"
            )
        else:
            named = best.name
            also = [f"{f.name} (chi2 {f.chi2:.3g})" for f in fits if f is not best and f.name not in rivals
                    and f.chi2 <= noise_c]  # fmt: skip
            reason = (
                f"{best.name} = {best.value:.4g} lowers chi2 from {base.chi2:.3g} to {best.chi2:.3g} (drop "
                f"{drop:.3g} > {threshold:.3g}, Sidak 1 % for {m} candidates) and fits at the noise level"
                + (f"; indistinguishable from {', '.join(rivals)}" if rivals else "")
                + (f"; also at the noise level, with a larger misfit: {', '.join(also)}" if also else "")
            )
    if fits:  # a fit at the end of its range: said, the verdict unchanged (the flume's best_at_search_edge)
        best = min(fits, key=lambda f: f.chi2)
        reason += base.edge_note("the base's yield stress (Pa)") + best.edge_note(f"{best.name}'s parameter")
    return SiteDiagnosis(mset, base, fits, threshold, noise, named, reason, rivals if named else [], noise_c)
