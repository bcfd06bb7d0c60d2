"""`pysph2d sweep SWEEP.toml --out DIR`: a case run over sampled material, effect and numerics values.

The sweep file (examples/sweep_cola.toml is a worked example; README "Sweeps and ensembles" documents every key):

    case = "cola_A_W67.toml"           # the case, relative to this file
    plugins = []                       # plug-in files its effects need, relative to this file
    [fixed]                            # keys set in every run (same keys as parameters)
    "numerics.particle_spacing_m" = 0.01
    [sampling]
    method = "saltelli"                # "lhs" (Latin hypercube), "sobol", "saltelli" (Sobol + indices)
    samples = 16                       # N: N runs (lhs, sobol) or N (d + 2) runs (saltelli)
    seed = 1
    [[parameters]]
    key = "material.yield_stress_pa"   # material.KEY, numerics.KEY, effects.NAME.PARAM
    distribution = "uniform"           # uniform (low, high), normal (mean, std[, low, high]),
    low = 120.0                        # lognormal (median, log_std), list (values)
    high = 150.0
    [maps]                             # a DEM case only (terrain kind dem_file); these are the defaults
    thresholds_m = [0.1, 0.5, 1.0]     # P(peak thickness > t) per cell for each t
    speed_thresholds_m_s = [1.0]       # P(peak speed along the bed > v)
    pressure_thresholds_pa = [1000.0, 30000.0]  # P(peak pressure rho v^2 > p)

Each run is a pure function of (case, values) -> observables, run on an ensemble (pysph2d.ensembles:
local processes or Dask), so the rows do not depend on where nor on how many workers ran them. A run
that fails (bad value, unstable, off the terrain) is a row with its status and reason, not the end of
the sweep. Written whole into DIR: runs.csv (one row per run: index, inputs, final tip and width,
stop time, steps, wall time, status, reason), and with saltelli sobol_indices.csv (first-order and
total index of each observable per input with 95 % bootstrap intervals: final tip, width and stop time;
for a DEM case run-out, travel angle, affected area and deposit volume), and sweep.json (the design,
where it ran, the counts).

For a DEM case, maps/ too: per DEM node over the successful runs, P(peak > threshold) of thickness, speed
and pressure for each of their thresholds (p_exceed_Tm, p_exceed_speed_Vm_s, p_exceed_pressure_Ppa) and the
mean, 5 and 95 % of each peak (peak_thickness_mean_m, peak_speed_p05_m_s, peak_pressure_p95_pa, ...),
GeoTIFF and ESRI ASCII on the DEM's grid in its CRS (pysph2d.maps.write_layers). They enter through a
MapReducer (pysph2d.ensembles.maps.PeakMaps): each run's peak maps are made where the run executed, only
those arrays travel back, and the maps are reduced in run order.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import io
import json
import math
import shutil
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats
from scipy.stats import qmc

from ..case import Case, EffectSpec, MaterialSpec, NumericsSpec, coerce_value, load_case
from ..errors import CaseError, SimulationError, finite_number, first_repeat, is_number
from ..guard import as_if_created, write_atomic
from ..preflight import check_resources
from .calibrate import CALIBRATION_FIGURE, Misfit, calibration, load_misfit, plot_calibration, run_misfit
from .executor import Ensemble
from .maps import (
    DEFAULT_PRESSURE_THRESHOLDS_PA,
    DEFAULT_SPEED_THRESHOLDS_M_S,
    DEFAULT_THRESHOLDS_M,
    MapReducer,
    PeakMaps,
    RunMap,
    exceedance_name,
)
from .sobol import saltelli_design, sobol_indices

METHODS = ("lhs", "sobol", "saltelli")
DISTRIBUTIONS = {  # name -> its keys (required, optional)
    "uniform": (("low", "high"), ()),
    "normal": (("mean", "std"), ("low", "high")),
    "lognormal": (("median", "log_std"), ()),
    "list": (("values",), ()),
}
OBSERVABLES = ("final_tip_m", "final_width_m", "stop_time_s")  # a flume's: tip along +x, width across
SECTIONS = {"material": MaterialSpec, "numerics": NumericsSpec}
MAX_RUNS = 100_000
EDGE = 1e-12  # unit samples are kept inside (EDGE, 1 - EDGE): the normal's quantile is infinite at 0 and 1


@dataclass(frozen=True)
class Parameter:
    """One swept key and its distribution (see the module docstring)."""

    key: str
    distribution: str
    args: Mapping[str, Any]

    def value(self, u: float) -> Any:
        """The value at the unit sample u (the distribution's quantile; a list's entry)."""
        a, u = self.args, min(max(u, EDGE), 1.0 - EDGE)
        if self.distribution == "uniform":
            return float(a["low"] + u * (a["high"] - a["low"]))
        if self.distribution == "normal":
            lo, hi = a.get("low", -math.inf), a.get("high", math.inf)
            z_lo, z_hi = (lo - a["mean"]) / a["std"], (hi - a["mean"]) / a["std"]
            return float(stats.truncnorm.ppf(u, z_lo, z_hi, loc=a["mean"], scale=a["std"]))
        if self.distribution == "lognormal":
            return float(a["median"] * math.exp(a["log_std"] * stats.norm.ppf(u)))
        values = a["values"]
        return values[min(int(u * len(values)), len(values) - 1)]


@dataclass(frozen=True)
class Sweep:
    """A loaded, checked sweep file."""

    path: Path
    case: Case
    case_file: Path  # the case file the sweep names (its inputs are the sweep's too)
    parameters: tuple[Parameter, ...]
    method: str
    samples: int
    seed: int
    plugins: tuple[str, ...] = ()
    thresholds_m: tuple[float, ...] = ()  # the [maps] thresholds; () when the case has no DEM (no maps)
    fixed: tuple[tuple[str, Any], ...] = ()  # the [fixed] keys and values (already in case)
    misfit: Misfit | None = None  # `measurements`: each run's chi2 against that set (pysph2d.ensembles.calibrate)
    speed_thresholds_m_s: tuple[float, ...] = ()  # the [maps] peak-speed thresholds (a DEM case)
    pressure_thresholds_pa: tuple[float, ...] = ()  # the [maps] peak-pressure thresholds (a DEM case)

    @property
    def has_maps(self) -> bool:
        return self.case.terrain.kind == "dem_file"

    def reducer(self) -> MapReducer | None:
        """The per-cell maps of this sweep: PeakMaps for a DEM case, else None."""
        if not self.has_maps:
            return None
        return PeakMaps(self.thresholds_m, self.speed_thresholds_m_s, self.pressure_thresholds_pa)

    @property
    def runs(self) -> int:
        return self.samples * (len(self.parameters) + 2) if self.method == "saltelli" else self.samples

    def unit_design(self) -> np.ndarray:
        """The runs' points in the unit cube (runs x d), from the method and the seed."""
        d = len(self.parameters)
        if self.method == "saltelli":
            return saltelli_design(d, self.samples, self.seed)
        if self.method == "sobol":
            return qmc.Sobol(d, scramble=True, seed=self.seed).random(self.samples)
        return qmc.LatinHypercube(d, seed=self.seed).random(self.samples)

    def design(self) -> list[dict[str, Any]]:
        """Each run's values, key -> value, in run order."""
        return [{p.key: p.value(float(u)) for p, u in zip(self.parameters, row)} for row in self.unit_design()]


def design_lines(sweep: Sweep) -> list[str]:
    """The design in a few lines (--dry-run): the runs, each swept key's distribution and the values its
    runs take, the fixed keys; what a user checks before committing the hours."""
    d = len(sweep.parameters)
    how = f"{sweep.samples} samples x ({d} inputs + 2)" if sweep.method == "saltelli" else f"{sweep.samples} samples"
    lines = [f"  design: {sweep.method}, {how} = {sweep.runs} runs, seed {sweep.seed}"]
    design = sweep.design()
    for p in sweep.parameters:
        args = ", ".join(f"{k} = {v:g}" if is_number(v) else f"{k} = {list(v)!r}" for k, v in p.args.items())
        taken = [run[p.key] for run in design]
        if p.distribution == "list":  # the entries drawn, in the list's order
            span = ", ".join(repr(v) for v in p.args["values"] if v in taken)
        else:
            span = f"{min(taken):.4g} to {max(taken):.4g}"
        lines.append(f"  {p.key}: {p.distribution} ({args}); the runs take {span}")
    if sweep.fixed:
        lines.append("  fixed: " + ", ".join(f"{k} = {v!r}" for k, v in sweep.fixed))
    if sweep.misfit is not None:
        what = "map terms" if sweep.misfit.site else "measured points"
        lines.append(f"  measurements: {sweep.misfit.path} ({sweep.misfit.n} {what}): each run's chi2, the calibration")
    return lines


def _parameter(item: Any, where: str, case: Case) -> Parameter:
    """One [[parameters]] table, checked: a known key, a known distribution with sensible arguments."""
    if not isinstance(item, Mapping):
        raise CaseError(where, "must be a table with key, distribution and its arguments")
    key, dist = item.get("key"), item.get("distribution")
    if not isinstance(key, str):
        raise CaseError(f"{where}.key", "must be a string: material.KEY, numerics.KEY or effects.NAME.PARAM")
    check_key(key, f"{where}.key", case)
    if dist not in DISTRIBUTIONS:
        raise CaseError(f"{where}.distribution", f"must be one of {', '.join(DISTRIBUTIONS)}, got {dist!r}")
    required, optional = DISTRIBUTIONS[dist]
    for k in item:
        if k not in ("key", "distribution", *required, *optional):
            raise CaseError(f"{where}.{k}", f"unknown key for {dist}; allowed: {', '.join(required + optional)}")
    for k in required:
        if k not in item:
            raise CaseError(f"{where}.{k}", f"missing; {dist} needs {', '.join(required)}")
    if dist == "list":
        values = item["values"]
        if not isinstance(values, list) or not values:
            raise CaseError(f"{where}.values", "must be a non-empty array")
        for k, v in enumerate(values):  # an entry of the wrong type is a bad sweep file (its range: each run)
            _check_value(case, key, v, f"{where}.values[{k}]")
        return Parameter(key, dist, {"values": tuple(values)})
    _check_real(case, key, dist, f"{where}.distribution")
    args = {k: finite_number(item[k], f"{where}.{k}") for k in (*required, *optional) if k in item}
    if dist == "uniform" and not args["low"] < args["high"]:
        raise CaseError(f"{where}.high", f"must be above low = {args['low']}, got {args['high']}")
    if dist == "normal" and not args["std"] > 0:
        raise CaseError(f"{where}.std", f"must be > 0, got {args['std']}")
    if dist == "normal" and args.get("low", -math.inf) >= args.get("high", math.inf):
        raise CaseError(f"{where}.high", "must be above low")
    if dist == "lognormal" and not (args["median"] > 0 and args["log_std"] > 0):
        raise CaseError(f"{where}.median", "median and log_std must be > 0")
    prm = Parameter(key, dist, args)
    for name, u in (("low", 0.0), ("high", 1.0)):  # a bound of the range: its end value must be one the case takes
        if name in args and dist in ("uniform", "normal"):
            try:
                apply_values(case, {key: prm.value(u)})
            except CaseError as exc:
                raise CaseError(
                    f"{where}.{name}", f"{args[name]:g} reaches outside the values the case allows ({exc})"
                ) from None
    return prm


def _check_real(case: Case, key: str, dist: str, where: str) -> None:
    """A continuous distribution only for a key that takes a real number: an integer, a string or a
    true/false key would make every run a bad input (the sweep file is wrong, exit 2 before any run)."""
    section, _, name = key.partition(".")
    if section not in SECTIONS:
        return  # an effect's parameters are real numbers
    default = next(f.default for f in dataclasses.fields(SECTIONS[section]) if f.name == name)
    if isinstance(default, float) or default is dataclasses.MISSING:
        return
    kind = "true or false" if isinstance(default, bool) else "an integer" if isinstance(default, int) else "a string"
    raise CaseError(where, f"{dist} gives real numbers but {key} takes {kind}; allowed: list (values = [...])")


def _check_value(case: Case, key: str, value: Any, where: str) -> None:
    """A list entry of the type its key takes (a number, a string, true/false): a string in a list of
    yield stresses is a bad sweep file (exit 2), not a failed run; the range is checked by each run."""
    section, _, name = key.partition(".")
    if section in SECTIONS:
        coerce_value(value, next(f.default for f in dataclasses.fields(SECTIONS[section]) if f.name == name), where)
    elif not is_number(value):
        raise CaseError(where, f"must be a number, got {value!r}")


def check_key(key: str, where: str, case: Case) -> None:
    """A key a sweep may vary: a field of [material] or [numerics], or effects.NAME.PARAM of a known
    effect (built-in, or of a plug-in loaded before)."""
    from ..effects import REGISTRY

    parts = key.split(".")
    if parts[0] in SECTIONS and len(parts) == 2:
        known = [f.name for f in dataclasses.fields(SECTIONS[parts[0]])]
        if parts[1] not in known:
            raise CaseError(where, f"{parts[0]} has no key {parts[1]!r}; allowed: {', '.join(known)}")
        return
    if parts[0] == "effects" and len(parts) == 3:
        cls = REGISTRY.get(parts[1])  # the case's own plug-ins were loaded with it
        if cls is None:
            raise CaseError(where, f"unknown effect {parts[1]!r}; known: {', '.join(sorted(REGISTRY))}")
        names = [p.name for p in cls.params]
        if parts[2] not in names:
            raise CaseError(where, f"effect {parts[1]} has no parameter {parts[2]!r}; allowed: {', '.join(names)}")
        return
    raise CaseError(where, f"must be material.KEY, numerics.KEY or effects.NAME.PARAM, got {key!r}")


def load_sweep(path: str | Path) -> Sweep:
    """Read and check a sweep file (module docstring); CaseErrors name the field and what is allowed."""
    from ..effects import load_plugin
    from ..guard import read_toml

    path = Path(path)
    data = read_toml(path, "sweep", "the sweep file")
    for k in data:
        if k not in TOP_KEYS:
            raise CaseError(f"sweep.{k}", f"unknown key; allowed: {', '.join(TOP_KEYS)}")
    if not isinstance(data.get("case"), str):
        raise CaseError("sweep.case", "must name the case file (relative to the sweep file)")
    plugins = data.get("plugins", [])
    if not isinstance(plugins, list) or not all(isinstance(p, str) for p in plugins):
        raise CaseError("sweep.plugins", "must be an array of plug-in file names")
    here = path.resolve().parent  # beside the file itself, a symlink followed (as load_case and a set do)
    plug = tuple(str((here / p).resolve()) for p in plugins)
    for p in plug:
        load_plugin(p, "sweep.plugins")
    case_file = here / data["case"]
    if not case_file.is_file():  # load_case would name its own field, `case`, not the sweep file's key
        what = "is a folder" if case_file.is_dir() else "does not exist"
        raise CaseError("sweep.case", f"the case file {case_file} {what} (a path relative to the sweep file)")
    case = load_case(case_file)
    fixed = data.get("fixed", {})
    if not isinstance(fixed, Mapping):
        raise CaseError("sweep.fixed", 'must be a table of "KEY" = value')
    for key in fixed:
        check_key(key, f"sweep.fixed.{key}", case)
    try:
        case = apply_values(case, fixed)  # a bad fixed value is bad input of the whole sweep
    except CaseError as exc:
        raise CaseError("sweep.fixed", str(exc)) from None
    sampling = data.get("sampling", {})
    if not isinstance(sampling, Mapping):
        raise CaseError("sweep.sampling", "must be a table")
    for k in sampling:
        if k not in ("method", "samples", "seed"):
            raise CaseError(f"sweep.sampling.{k}", "unknown key; allowed: method, samples, seed")
    method = sampling.get("method", "lhs")
    if method not in METHODS:
        raise CaseError("sweep.sampling.method", f"must be one of {', '.join(METHODS)}, got {method!r}")
    samples, seed = sampling.get("samples", 16), sampling.get("seed", 0)
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 2:
        raise CaseError("sweep.sampling.samples", f"must be an integer >= 2, got {samples!r}")
    if method != "lhs" and samples & (samples - 1):
        raise CaseError("sweep.sampling.samples", f"must be a power of 2 for {method} (balance), got {samples}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise CaseError("sweep.sampling.seed", f"must be an integer >= 0, got {seed!r}")
    items = data.get("parameters")
    if not isinstance(items, list) or not items:
        raise CaseError("sweep.parameters", "must be an array of tables [[parameters]], at least one")
    params = tuple(_parameter(item, f"sweep.parameters[{i}]", case) for i, item in enumerate(items))
    for i, prm in enumerate(params):
        if prm.key in fixed:
            raise CaseError(f"sweep.parameters[{i}].key", f"{prm.key!r} is also in [fixed]: fix it or sweep it")
    repeat = first_repeat([prm.key for prm in params])
    if repeat is not None:
        i, j = repeat
        raise CaseError(f"sweep.parameters[{i}].key", f"{params[i].key!r} is swept twice (also parameters[{j}])")
    thresholds = _thresholds(data.get("maps"), case)
    misfit = load_misfit(data["measurements"], here, case) if "measurements" in data else None
    sweep = Sweep(
        path, case, case_file, params, method, samples, seed, plug, thresholds["thresholds_m"], tuple(fixed.items()),
        misfit, thresholds["speed_thresholds_m_s"], thresholds["pressure_thresholds_pa"],
    )  # fmt: skip
    if sweep.runs > MAX_RUNS:
        raise CaseError("sweep.sampling.samples", f"{sweep.runs} runs; allowed: at most {MAX_RUNS}")
    return sweep


TOP_KEYS = ("case", "plugins", "sampling", "fixed", "parameters", "maps", "measurements")


# the [maps] keys: the default of each, what its values are, the file name's unit (maps.exceedance_maps)
MAP_THRESHOLDS = {
    "thresholds_m": (DEFAULT_THRESHOLDS_M, "thicknesses > 0 m", "m", ("m", "")),
    "speed_thresholds_m_s": (DEFAULT_SPEED_THRESHOLDS_M_S, "speeds > 0 m/s", "m/s", ("m_s", "speed")),
    "pressure_thresholds_pa": (DEFAULT_PRESSURE_THRESHOLDS_PA, "pressures > 0 Pa", "Pa", ("pa", "pressure")),
}


def _thresholds(table: Any, case: Case) -> dict[str, tuple[float, ...]]:
    """The [maps] table's thresholds of peak thickness, speed and pressure (each sorted; its default when
    absent); () for a case without a DEM, whose [maps] table is refused."""
    dem = case.terrain.kind == "dem_file"
    if table is None:
        return {k: (v[0] if dem else ()) for k, v in MAP_THRESHOLDS.items()}
    if not dem:
        raise CaseError("sweep.maps", f"per-cell maps need a DEM case (terrain kind dem_file), not {case.terrain.kind}")
    if not isinstance(table, Mapping):
        raise CaseError("sweep.maps", f"must be a table with {', '.join(MAP_THRESHOLDS)}")
    for k in table:
        if k not in MAP_THRESHOLDS:
            raise CaseError(f"sweep.maps.{k}", f"unknown key; allowed: {', '.join(MAP_THRESHOLDS)}")
    return {k: _threshold_list(table.get(k, list(v[0])), k, *v[1:]) for k, v in MAP_THRESHOLDS.items()}


def _threshold_list(values: Any, key: str, what: str, unit: str, naming: tuple[str, str]) -> tuple[float, ...]:
    """One [maps] key's thresholds: a non-empty array of numbers > 0, sorted, no two printing alike in file names."""
    field_name = f"sweep.maps.{key}"
    if not isinstance(values, list) or not values:
        raise CaseError(field_name, f"must be a non-empty array of {what}")
    out = sorted({finite_number(v, field_name) for v in values})
    if out[0] <= 0:
        raise CaseError(field_name, f"{what.split(' >')[0]} must be > 0 {unit}, got {out[0]:g}")
    for a, b in zip(out, out[1:]):  # the file names use %g: two thresholds that print alike would share one
        if f"{a:g}" == f"{b:g}":
            raise CaseError(
                field_name,
                f"{a!r} and {b!r} would both be written as {exceedance_name(a, *naming)}: give distinct values",
            )
    return tuple(out)


def apply_values(case: Case, values: Mapping[str, Any]) -> Case:
    """The case with the swept values put in (validated again: a bad value is a CaseError of this run);
    an effect the case does not have is added with the swept parameters, the others off."""
    sections: dict[str, dict[str, Any]] = {}
    effects = {s.name: dict(s.values) for s in case.effects}
    plugins = {s.name: s.plugin for s in case.effects}
    for key, value in values.items():
        parts = key.split(".")
        if parts[0] == "effects":
            effects.setdefault(parts[1], {})[parts[2]] = value
        else:
            sections.setdefault(parts[0], {})[parts[1]] = value
    specs = tuple(EffectSpec(n, tuple(v.items()), plugins.get(n, "")) for n, v in effects.items())
    return case.replace(**sections, effects=list(specs))


@dataclass
class RunRow:
    """One run of a sweep: its index, inputs, observables and status."""

    index: int
    inputs: dict[str, Any]
    status: str = "ok"  # ok, bad input, failed, error, interrupted (not run)
    reason: str = ""
    final_tip_m: float = math.nan
    final_width_m: float = math.nan
    stop_time_s: float = math.nan
    steps: int = 0
    wall_time_s: float = math.nan
    # a DEM case's site observables (pysph2d.site; NaN for a flume case or without output.path_file)
    runout_m: float = math.nan
    travel_angle_deg: float = math.nan
    affected_area_m2: float = math.nan
    deposit_volume_m3: float = math.nan
    # against the sweep's measurements (calibrate): chi2 with their sigma, and a flume set's fitted time origin
    chi2: float = math.nan
    t0_s: float = math.nan
    map: RunMap | None = field(default=None, repr=False)  # a DEM run's peak maps (its reducer's per_run)

    def observable(self, name: str) -> float:
        return getattr(self, name) if self.status == "ok" else math.nan


def start_worker(plugins: Sequence[str]) -> None:
    """Where a sweep's task runs: the core on one thread and the sweep's plug-ins loaded (run_one, the
    cost pilot)."""
    from ..core import single_thread
    from ..effects import load_plugin

    single_thread()
    for p in plugins:
        load_plugin(p)


@dataclass(frozen=True, kw_only=True)
class RunTask:
    """One run of a sweep as it travels to its worker (pickled for a process pool or Dask): fields by name
    only, so that a field added later (with a default) breaks no caller that builds one by hand."""

    case: Case
    values: Mapping[str, Any]  # swept key -> value (apply_values)
    index: int  # the run's place in the design
    plugins: tuple[str, ...] = ()  # plug-in files the worker loads first (start_worker)
    reducer: MapReducer | None = None  # a DEM sweep's per-run maps
    misfit: Misfit | None = None  # the sweep's measurements: each run's chi2


def sweep_tasks(sweep: Sweep, todo: Sequence[int], reducer: MapReducer | None) -> list[RunTask]:
    """The tasks of the runs `todo` of a sweep (the one place a sweep's tasks are made)."""
    design = sweep.design()
    return [
        RunTask(case=sweep.case, values=design[k], index=k, plugins=sweep.plugins, reducer=reducer, misfit=sweep.misfit)
        for k in todo
    ]


def run_one(task: RunTask) -> RunRow:
    """Task: one run of a sweep, where it executes (one thread, the plug-ins loaded); a bad value or a
    failed run is a row with its status and reason."""
    from ..solver import simulate

    case, values, reducer, misfit = task.case, task.values, task.reducer, task.misfit
    start_worker(task.plugins)
    row = RunRow(task.index, dict(values))
    start = time.perf_counter()
    try:
        dem = case.terrain.kind == "dem_file"
        run_case = apply_values(case, values)
        check_resources(run_case)  # as `pysph2d run` does: a swept spacing too fine is refused, not a MemoryError
        result = simulate(run_case, peaks=reducer is not None or dem)
    except CaseError as exc:
        row.status, row.reason = "bad input", str(exc)
        return row
    except SimulationError as exc:
        row.status, row.reason = "failed", f"{exc} (at t = {exc.time_s:.4g} s)"
        row.wall_time_s = time.perf_counter() - start
        partial = getattr(exc, "partial", None)  # the steps it took before it failed (solver.simulate)
        row.steps = int(partial.info.get("steps", 0)) if partial is not None else 0
        return row
    row.wall_time_s = time.perf_counter() - start
    row.final_tip_m, row.final_width_m = result.final_tip_m, result.final_width_m
    row.stop_time_s, row.steps = result.stop_time_s, int(result.info.get("steps", 0))
    if dem:
        from ..site import observe_site

        obs = observe_site(result)[-1]
        row.runout_m, row.travel_angle_deg = obs.runout_m, obs.travel_angle_deg
        row.affected_area_m2, row.deposit_volume_m3 = obs.affected_area_m2, obs.deposit_volume_m3
    if reducer is not None:
        row.map = reducer.per_run(result)
    if misfit is not None:
        row.chi2, row.t0_s = run_misfit(misfit, result, run_case)
    return row


def run_sweep(
    sweep: Sweep, ens: Ensemble, reducer: MapReducer | None = None, done: Mapping[int, RunRow] | None = None
) -> list[RunRow]:
    """Every run of the sweep on the ensemble, in design order, but those in `done` (kept from an earlier,
    interrupted run: previous_rows); a task that raised for another reason (a bug, a worker lost) is a
    row with status "error"."""
    design, done = sweep.design(), done or {}
    todo = [k for k in range(len(design)) if k not in done]
    calls = [(run_one, task) for task in sweep_tasks(sweep, todo, reducer)]
    try:
        outcomes = ens.outcomes(calls, label="sweep")
    except KeyboardInterrupt as exc:  # the runs done so far travel with it, the others "interrupted"
        exc.rows = _rows(getattr(exc, "outcomes", []), design, todo, done)  # type: ignore[attr-defined]
        raise
    return _rows(outcomes, design, todo, done)


def _rows(
    outcomes: Sequence[Any], design: Sequence[dict[str, Any]], todo: Sequence[int], done: Mapping[int, RunRow]
) -> list[RunRow]:
    """The rows in run order: those kept (done), then the outcomes of the runs in todo (a task that raised
    is status "error", one not run "interrupted")."""
    rows = dict(done)
    for k, out in zip(todo, outcomes):
        if out.ok:
            rows[k] = out.value
        else:
            status = "interrupted" if out.error == "interrupted" else "error"
            rows[k] = RunRow(k, dict(design[k]), status, out.error if status == "error" else "")
    return [rows[k] if k in rows else RunRow(k, dict(design[k]), "interrupted") for k in range(len(design))]


KEPT = ("ok", "bad input", "failed")  # what --resume keeps; "interrupted" and "error" rows run again
DONE_MAPS = ".maps_of_runs_done.npz"  # an interrupted DEM sweep's per-run maps, for --resume


def fingerprint(sweep: Sweep) -> str:
    """What names a sweep's results: the case with the fixed values, each run's values, the plug-ins, the
    thresholds and the bytes of every input file (the case, its DEM, release and path, the plug-ins; the
    measurement set's by their hash, Misfit.digest)."""
    from ..case import to_dict
    from ..preflight import input_files

    plain = {
        "case": to_dict(sweep.case),
        "design": sweep.design(),
        "plugins": list(sweep.plugins),
        "thresholds_m": list(sweep.thresholds_m),
        "speed_thresholds_m_s": list(sweep.speed_thresholds_m_s),
        "pressure_thresholds_pa": list(sweep.pressure_thresholds_pa),
        "measurements": sweep.misfit.path if sweep.misfit else "",
        "measurements_digest": sweep.misfit.digest if sweep.misfit else "",  # the hash of the set's files
    }
    h = hashlib.sha256(json.dumps(plain, sort_keys=True, default=repr).encode())
    for f in [*map(Path, sweep.plugins), *input_files(sweep.case_file, sweep.case)]:
        h.update(f.read_bytes())
    return h.hexdigest()


def set_files(sweep: Sweep) -> list[Path]:
    """The files of the sweep's measurement set (its TOML, CSV and map files, its case's): inputs of the sweep."""
    return [Path(f) for f in sweep.misfit.files] if sweep.misfit else []


def previous_rows(sweep: Sweep, out: Path) -> dict[int, RunRow]:
    """--resume: the rows of an earlier run of this same sweep in out that ran (KEPT), read back bit for
    bit from runs.csv (and, for a DEM sweep, their maps from DONE_MAPS; an ok row without one runs again).
    Another sweep's results (the sweep file, the case or an input file changed) are refused."""
    allowed = "allowed: the --out of an earlier, interrupted run of this same sweep"
    if not out.exists() or not any(out.iterdir()):  # nothing done yet: the whole sweep runs
        return {}
    try:
        summary = json.loads((out / "sweep.json").read_text())
        records = list(csv.DictReader(io.StringIO((out / "runs.csv").read_text())))
    except (OSError, ValueError) as exc:
        raise CaseError("--resume", f"cannot read the earlier sweep in {out} ({exc}); {allowed}") from None
    if not isinstance(summary, dict) or summary.get("fingerprint") != fingerprint(sweep):
        raise CaseError(
            "--resume",
            f"{out} holds the results of another sweep (the sweep file, the case or an input file changed); "
            f"{allowed}, or --overwrite to run this one whole",
        )
    maps: dict[str, RunMap] = {}
    if sweep.has_maps and (out / DONE_MAPS).is_file():
        with np.load(out / DONE_MAPS) as npz:
            # a run's box (RunMap.to_arrays); a file of before 2026-12-18 holds each run's whole stack
            maps = {
                k: RunMap.from_arrays(npz, k) if f"{k}_box" in npz.files else RunMap.of(npz[k])
                for k in npz.files
                if not k.endswith("_box")
            }
    design = sweep.design()
    rows: dict[int, RunRow] = {}
    try:
        for rec in records:
            k, status = int(rec["run"]), rec["status"]
            if status not in KEPT or (sweep.has_maps and status == "ok" and str(k) not in maps):
                continue
            cells = {name: FIELD_TYPES[name](text) for name, text in rec.items() if name in FIELD_TYPES}
            row = RunRow(k, dict(design[k]), **cells)
            row.map = maps.get(str(k)) if status == "ok" else None
            rows[k] = row
    except (KeyError, ValueError, IndexError) as exc:
        raise CaseError("--resume", f"{out / 'runs.csv'} is not this sweep's ({exc!r}); {allowed}") from None
    return rows


CSV_FIELDS = ("status", "final_tip_m", "final_width_m", "stop_time_s", "steps", "wall_time_s", "reason")
SITE_FIELDS = ("runout_m", "travel_angle_deg", "affected_area_m2", "deposit_volume_m3")  # DEM cases only
MISFIT_FIELDS = ("chi2", "t0_s")  # with `measurements` (t0_s: a flume set's)
# each runs.csv column's type (str, int or float: RunRow's defaults), to read a row back (_cell's inverse)
FIELD_TYPES: dict[str, Callable[[str], Any]] = {
    f.name: type(f.default) for f in dataclasses.fields(RunRow) if f.name in (*CSV_FIELDS, *SITE_FIELDS, *MISFIT_FIELDS)
}


def failed_runs(rows: Sequence[RunRow]) -> int:
    """Runs that failed in the model or the task (not a bad input, not one left unrun): a DEM sweep's maps
    leave them out, and a run that left the DEM is the farthest-reaching."""
    return sum(r.status in ("failed", "error") for r in rows)


def _cell(v: Any) -> str:
    """A CSV cell: floats in their shortest exact form (repr), so the file round-trips bit for bit."""
    if isinstance(v, float):
        return repr(v)
    return str(v)


def misfit_fields(sweep: Sweep) -> tuple[str, ...]:
    """runs.csv's misfit columns: chi2 (and a flume set's t0_s) with `measurements`, else none."""
    if sweep.misfit is None:
        return ()
    return MISFIT_FIELDS[:1] if sweep.misfit.site else MISFIT_FIELDS


def rows_csv(sweep: Sweep, rows: Sequence[RunRow]) -> str:
    """runs.csv: run, the swept keys, then CSV_FIELDS (a DEM case's SITE_FIELDS, the misfit's)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    keys = [p.key for p in sweep.parameters]
    fields = CSV_FIELDS + (SITE_FIELDS if sweep.case.terrain.kind == "dem_file" else ()) + misfit_fields(sweep)
    w.writerow(["run", *keys, *fields])
    for r in rows:
        w.writerow([r.index, *(_cell(r.inputs[k]) for k in keys), *(_cell(getattr(r, f)) for f in fields)])
    return buf.getvalue()


def _finite(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None  # JSON has no NaN


def indices_table(sweep: Sweep, rows: Sequence[RunRow]) -> list[dict[str, Any]]:
    """First-order and total indices (with 95 % intervals) of each observable per input (saltelli): the
    flume's, or for a DEM case the site's (a tip along +x and a width in y say nothing of a valley's flow)."""
    d = len(sweep.parameters)
    out = []
    for name in SITE_FIELDS if sweep.has_maps else OBSERVABLES:
        idx = sobol_indices(np.array([r.observable(name) for r in rows]), d, seed=sweep.seed)
        for k, p in enumerate(sweep.parameters):
            out.append(
                {
                    "observable": name,
                    "input": p.key,
                    "first_order": _finite(idx.first[k]),
                    "first_order_ci95": [_finite(v) for v in idx.first_ci[k]],
                    "total": _finite(idx.total[k]),
                    "total_ci95": [_finite(v) for v in idx.total_ci[k]],
                    "groups_used": idx.used,
                }
            )
    return out


def _fmt(v: float | None) -> str:
    return "" if v is None else f"{v:.4f}"


def indices_csv(table: Sequence[dict[str, Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["observable", "input", "first_order", "first_lo", "first_hi", "total", "total_lo", "total_hi", "n"])
    for t in table:
        w.writerow(
            [t["observable"], t["input"], *(_fmt(v) for v in (t["first_order"], *t["first_order_ci95"])),
             *(_fmt(v) for v in (t["total"], *t["total_ci95"])), t["groups_used"]]
        )  # fmt: skip
    return buf.getvalue()


def write_sweep(sweep: Sweep, rows: Sequence[RunRow], ens: Ensemble, out: Path, wall_s: float) -> list[Path]:
    """runs.csv, sobol_indices.csv (saltelli) and sweep.json into out, each written whole."""
    from ..guard import write_text_atomic

    written = [write_text_atomic(out / "runs.csv", rows_csv(sweep, rows), "--out")]
    table = indices_table(sweep, rows) if sweep.method == "saltelli" else []
    if table:
        written.append(write_text_atomic(out / "sobol_indices.csv", indices_csv(table), "--out"))
    else:  # an earlier sweep's indices (--overwrite) are not this one's
        (out / "sobol_indices.csv").unlink(missing_ok=True)
    status: dict[str, int] = {}
    for r in rows:
        status[r.status] = status.get(r.status, 0) + 1
    summary = {
        "sweep": str(sweep.path),
        "case": sweep.case.name,
        "method": sweep.method,
        "samples": sweep.samples,
        "seed": sweep.seed,
        "runs": len(rows),
        "status": status,
        "parameters": [{"key": p.key, "distribution": p.distribution, **p.args} for p in sweep.parameters],
        "ran_on": ens.describe(),
        "wall_time_s": round(wall_s, 2),
        "sobol_indices": table,
        "fixed": dict(sweep.fixed),
        "fingerprint": fingerprint(sweep),  # what --resume checks
    }
    if sweep.misfit is not None:
        keys = [p.key for p in sweep.parameters]
        summary["calibration"] = cal = calibration(sweep.misfit, keys, rows)
        if cal is not None:
            written.append(plot_calibration(cal, keys, rows, out / CALIBRATION_FIGURE))
    if sweep.misfit is None or summary.get("calibration") is None:  # an earlier sweep's figure is not this one's
        (out / CALIBRATION_FIGURE).unlink(missing_ok=True)
    if sweep.has_maps:
        files, used = write_sweep_maps(sweep, rows, out)
        written += files
        # every file of maps/, the ESRI grids' .prj beside them included (a GIS user copies them together)
        names = sorted(f.name for f in (out / MAPS_DIR).iterdir()) if files else []
        summary["maps"] = {
            "thresholds_m": list(sweep.thresholds_m),
            "speed_thresholds_m_s": list(sweep.speed_thresholds_m_s),
            "pressure_thresholds_pa": list(sweep.pressure_thresholds_pa),
            "runs_used": used,
            "runs_failed_not_used": failed_runs(rows),
            "files": names,
        }
    elif (out / MAPS_DIR).is_dir():  # an earlier DEM sweep's maps (--overwrite) are not this flume sweep's
        shutil.rmtree(out / MAPS_DIR)
    _keep_done_maps(sweep, rows, out)
    written.append(write_text_atomic(out / "sweep.json", json.dumps(summary, indent=1, default=list) + "\n", "--out"))
    return written


def _keep_done_maps(sweep: Sweep, rows: Sequence[RunRow], out: Path) -> None:
    """An unfinished DEM sweep keeps its ok runs' maps (DONE_MAPS) for --resume; a finished one drops them."""
    target = out / DONE_MAPS
    if not (sweep.has_maps and any(r.status == "interrupted" for r in rows)):
        target.unlink(missing_ok=True)
        return
    done: dict[str, Any] = {}  # each ok run's box and values (RunMap.to_arrays)
    for r in rows:
        if r.status == "ok" and r.map is not None:
            done |= r.map.to_arrays(str(r.index))
    write_atomic(target, lambda fh: np.savez(fh, **done), "--out")


MAPS_DIR = "maps"


def write_sweep_maps(sweep: Sweep, rows: Sequence[RunRow], out: Path) -> tuple[list[Path], int]:
    """The per-cell maps of the successful runs (in run order) into out/maps/, written into a staging
    folder and moved in whole; (files, runs used). No successful run: no maps."""
    from ..maps import terrain_grid, write_layers
    from ..terrain import make_terrain

    reducer = sweep.reducer()
    peaks = [r.map for r in rows if r.status == "ok" and r.map is not None]
    if reducer is None:
        return [], 0
    if not peaks:
        if (out / MAPS_DIR).is_dir():  # an earlier sweep's maps (--overwrite) are not this one's
            shutil.rmtree(out / MAPS_DIR)
        return [], 0
    terrain = make_terrain(sweep.case.terrain, sweep.case.base_dir)
    layers = reducer.combine(peaks, terrain.nodata)  # the DEM's no-data nodes are no data in the maps, as in a run's
    grid = terrain_grid(terrain)
    target = out / MAPS_DIR
    stage = Path(tempfile.mkdtemp(prefix=f".{MAPS_DIR}.", dir=out))
    try:
        names = [f.name for f in write_layers(grid, layers, stage)]
        as_if_created(stage)  # mkdtemp's 0700 is no mode for a user's maps folder
        if target.exists():
            shutil.rmtree(target)
        stage.rename(target)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return [target / n for n in names], len(peaks)
