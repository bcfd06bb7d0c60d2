"""The time loop: Python drives, the Fortran core (`core.sph_step`) steps.

`prepare(case)` builds terrain, particles and per-particle arrays and checks the
time step against the stability limit before anything runs; `simulate(case)`
runs to the end (or until every particle is exactly at rest) and returns a
`Result`. Effects (plug-in physics, pysph2d.effects: those of the case's [[effects]]
tables, then those passed in) get three hooks, `setup` once, `before_step` and
`after_step` every step, each given the run's `ParticleState`; the solver composes
what they contribute into the rheology arrays of the step (pysph2d.effects).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from . import core
from .case import Case
from .core import default_threads
from .effects import (
    Effect,
    ParticleState,
    effects_of,
    run_after_step,
    run_before_step,
    run_setup,
)
from .errors import CaseError, SimulationError, fmt_m
from .observables import stop_time, tip_and_width_of
from .release import Release, make_release
from .terrain import Terrain, make_terrain
from .terrain import speed_along_bed as bed_speed

QUANTITIES = {1: "x position", 2: "y position", 3: "x velocity", 4: "y velocity", 5: "depth"}
RHEOLOGY_ARRAYS = ("tau_y", "consistency", "hb_n", "tan_phi", "xi_inv")  # aux columns the effects compose


class _Column:
    """A column of one of Simulation's packed arrays (q or aux) as a contiguous 1-D view; assigning
    to it copies the values in (sim.x = a is sim.x[:] = a), so the array the core steps stays the one."""

    def __init__(self, packed: str, index: int) -> None:
        self.packed, self.index = packed, index

    def __get__(self, sim: object, owner: type | None = None) -> np.ndarray:
        return getattr(sim, self.packed)[:, self.index]

    def __set__(self, sim: object, value: np.ndarray | float) -> None:
        getattr(sim, self.packed)[:, self.index] = value


@dataclass
class Simulation:
    """Mutable run state: the packed particle arrays the core steps (plan coordinates, SI) and model arrays.

    q (n, core.NQ) and aux (n, core.NAUX), Fortran order, columns core.Q and core.AUX; x, y, u, v,
    radius and volume, radius0, ax_extra, ay_extra are views of their columns, rheo the views of the
    rheology columns by name."""

    case: Case
    terrain: Terrain
    release: Release
    q: np.ndarray  # x, y, u, v, radius: what a step advances
    aux: np.ndarray  # volume, radius0, the composed rheology, ax_extra, ay_extra
    base: dict[str, np.ndarray]  # rheology arrays from the material
    walls: np.ndarray  # (4 * n_walls,) x1, y1, x2, y2, ...
    depth: np.ndarray  # vertical depth used in the last step
    tau_b: np.ndarray  # basal stress of the last step, Pa
    dt_limit_s: float = math.inf  # stability limit at the start of the last step
    speed_bound_m_s: float = math.inf  # no physical run gets near this (see energy_speed_bound)
    t_s: float = 0.0
    steps: int = 0
    max_dt_over_limit: float = 0.0  # largest dt / stability limit met so far
    threads: int = field(default_factory=lambda: default_threads())  # OpenMP threads of the core, 0: default
    effects: list[Effect] = field(default_factory=list)  # the case's [[effects]], then those passed in
    hooks: ParticleState | None = None  # what the effects' hooks see (None without effects)
    ids: np.ndarray = field(default_factory=lambda: np.zeros(0, int))  # release index of each particle
    n_released: int = 0
    lost_volume_m3: float = 0.0  # on_leave = "remove": the volume of the particles removed so far
    on_step: Callable[[Simulation], None] | None = None  # called after every step (simulate(peaks=True))

    x = _Column("q", core.Q.x)
    y = _Column("q", core.Q.y)
    u = _Column("q", core.Q.u)
    v = _Column("q", core.Q.v)
    radius = _Column("q", core.Q.radius)  # kernel support radius R_i, m (evolves if smoothing is variable;
    # between steps: k sqrt(V/H) from the last step's depth)
    volume = _Column("aux", core.AUX.volume)
    radius0 = _Column("aux", core.AUX.radius0)  # initial R_i = k i
    ax_extra = _Column("aux", core.AUX.ax_extra)
    ay_extra = _Column("aux", core.AUX.ay_extra)

    @cached_property
    def rheo(self) -> dict[str, np.ndarray]:
        """The rheology columns of aux by name (RHEOLOGY_ARRAYS): what the next step uses, composed
        from the effects (pysph2d.effects)."""
        return {name: self.aux[:, getattr(core.AUX, name)] for name in RHEOLOGY_ARRAYS}

    @cached_property
    def params(self) -> core.StepParams:
        """The step's numerics from the case (all but the time step)."""
        nm = self.case.numerics
        return core.StepParams(
            kernel=nm.kernel,
            smoothing_k=self.smoothing_k,
            gravity_m_s2=nm.gravity_m_s2,
            density_kg_m3=self.case.material.density_kg_m3,
            av_alpha=nm.artificial_viscosity_alpha,
            av_beta=nm.artificial_viscosity_beta,
            periodic=periodic_of(self.case),
            bend=1.0 if nm.bed_curvature == "turn" else 0.0,
        )

    @property
    def n(self) -> int:
        return int(self.q.shape[0])

    @property
    def smoothing_k(self) -> float:
        """k for the variable smoothing length, 0 when it is fixed."""
        nm = self.case.numerics
        return nm.smoothing_ratio if nm.smoothing == "variable" else 0.0

    def step(self, dt: float) -> None:
        """One step of the Fortran core; raises SimulationError when it fails.

        Variable smoothing: the core first makes R consistent with the current positions,
        R_i = k sqrt(V_i/H_i) with H_i summed with the radii in `self.radius` (clipped to
        RADIUS_BOUNDS x radius0; over the step's own cell list, in the same pass as the
        depth and Omega), and computes the step with that R; on return `self.radius` holds
        k sqrt(V/H) from the step's depth (before the drift), where the next step starts.
        R lagged by one step alone would be weakly unstable (a still lattice loses its order
        at any dt: the `cfl` rung, part B)."""
        depth, tau_b, dt_lim, speed2_max, status = core.sph_step(
            state=self.q,
            aux=self.aux,
            dem=self.terrain.dem,
            walls=self.walls,
            params=self.params,
            dt_s=dt,
            threads=self.threads,
        )
        if status[0]:
            self._check(status, dt)
        self.depth, self.tau_b, self.dt_limit_s = depth, tau_b, dt_lim
        self.t_s += dt
        self.steps += 1
        if speed2_max > self.speed_bound_m_s**2:  # the core returns max(u^2 + v^2)
            self._check_speed(dt)

    def remove_outside(self) -> None:
        """Drop the particles off the DEM (on_leave = "remove"), adding their volume to lost_volume_m3."""
        off = self.terrain.off_dem(self.x, self.y)
        if not off.any():
            return
        keep = ~off
        self.lost_volume_m3 += float(self.volume[off].sum())
        self.q = np.asfortranarray(self.q[keep])
        self.aux = np.asfortranarray(self.aux[keep])
        self.depth, self.tau_b, self.ids = self.depth[keep], self.tau_b[keep], self.ids[keep]
        self.base = {k: v[keep] for k, v in self.base.items()}
        self.__dict__.pop("rheo", None)  # views of the old aux
        if self.hooks is not None:  # the effects see the remaining particles from the next step on
            self.hooks = ParticleState.create(
                self.case, self.terrain, self.release, self.x, self.y, self.u, self.v, self.volume, self.radius,
                self.ax_extra, self.ay_extra, self.base, self.ids,
            )  # fmt: skip
        if self.n == 0:
            raise SimulationError(
                f"every particle has left the DEM by t = {self.t_s:.5g} s (lost {self.lost_volume_m3:.6g} m3)",
                self.t_s,
            )

    def check_nodata(self) -> None:
        """on_leave = "stop" on a DEM with no-data nodes: a particle on a cell touching them stops the run
        (the core sees only the DEM's bounds; the filled elevations there are no terrain)."""
        outside = self.terrain.sample(self.x, self.y)["outside"]
        if outside.any():  # past the DEM's edge, not on a no-data node: said as on a DEM without holes
            raise self._left_terrain(int(np.argmax(outside)))
        bad = self.terrain.off_dem(self.x, self.y)
        if bad.any():
            p = int(np.argmax(bad))
            raise SimulationError(
                f"particle {p} reached the DEM's no-data area at t = {self.t_s:.5g} s at x = {fmt_m(self.x[p])} m, "
                f'y = {fmt_m(self.y[p])} m; fill the DEM there, or set terrain.on_leave = "remove"',
                self.t_s,
                p,
                "position",
            )

    def _check_speed(self, dt: float) -> None:
        """Stop a run whose speeds exceed any the available potential energy could give."""
        sq = self.u * self.u + self.v * self.v
        p = int(np.argmax(sq))
        if sq[p] > self.speed_bound_m_s**2:
            raise SimulationError(
                f"run went unstable at t = {self.t_s:.5g} s (step {self.steps}, dt = {dt:.4g} s): particle {p} "
                f"moves at {math.sqrt(sq[p]):.4g} m/s near x = {fmt_m(self.x[p])} m, y = {fmt_m(self.y[p])} m, above "
                f"the energy bound {self.speed_bound_m_s:.4g} m/s; the stability limit was "
                f"{self.dt_limit_s:.4g} s",
                self.t_s,
                p,
                "speed",
            )

    def _left_terrain(self, p: int) -> SimulationError:
        """The error of particle p past the DEM's edge: when, where, how fast, the DEM's extent."""
        return SimulationError(
            f"particle {p} left the terrain at t = {self.t_s:.5g} s at x = {fmt_m(self.x[p])} m, "
            f"y = {fmt_m(self.y[p])} m, moving at {math.hypot(self.u[p], self.v[p]):.3g} m/s (DEM x in "
            f"[{fmt_m(self.terrain.x0)}, {fmt_m(self.terrain.x1)}] m, y in [{fmt_m(self.terrain.y0)}, "
            f"{fmt_m(self.terrain.y1)}] m); enlarge the terrain, or, if the flow should not get there, check "
            "the release's size and depth",
            self.t_s,
            p,
            "position",
        )

    def _check(self, status: np.ndarray, dt: float) -> None:
        code, p = int(status[0]), int(status[1]) - 1
        t = self.t_s + dt
        if code == 1:
            q = QUANTITIES.get(int(status[2]), "state")
            raise SimulationError(
                f"run went unstable at t = {t:.5g} s (step {self.steps + 1}, dt = {dt:.4g} s): particle {p} "
                f"has a non-finite {q}, near x = {fmt_m(self.x[p])} m, y = {fmt_m(self.y[p])} m; the stability "
                f"limit at the previous step was {self.dt_limit_s:.4g} s",
                t,
                p,
                q,
            )
        if code == 2:
            raise self._left_terrain(p)
        if code == 3:
            raise SimulationError(
                f"a periodic length is shorter than twice the kernel radius ({2 * float(self.radius.max()):.4g} m)",
                self.t_s,
            )

    def speed_along_bed(self, bed: dict[str, np.ndarray] | None = None) -> np.ndarray:
        """|velocity| along the bed, m/s (plan velocity lifted onto the bed); `bed` is the terrain
        sample at the particles if the caller has it already."""
        return bed_speed(bed if bed is not None else self.terrain.sample(self.x, self.y), self.u, self.v)


@dataclass
class Result:
    """A finished run: the series (one row per output time) and particle snapshots."""

    case: Case
    series: dict[str, np.ndarray]
    snapshots: dict[str, np.ndarray]  # time_s (T,), and (T, N) per-particle arrays
    info: dict[str, Any] = field(default_factory=dict)
    maps: Any = None  # simulate(peaks=True): the hazard maps sampled every step (pysph2d.maps.HazardMaps)

    @property
    def final_tip_m(self) -> float:
        """The tip at the last output time: m along the bed from the release's front (the gate)."""
        return float(self.series["tip_m"][-1])

    @property
    def final_width_m(self) -> float:
        """The width at the last output time, m (the region thicker than output.thickness_threshold_m)."""
        return float(self.series["width_m"][-1])

    @property
    def stop_time_s(self) -> float:
        """When the tip stopped: the first output time from which it stays within 1 mm of its final
        value, s (NaN when only the last output is there: it had not settled by the end)."""
        return stop_time(self.series["time_s"], self.series["tip_m"])


def prepare(case: Case, effects: Iterable[Effect] = ()) -> Simulation:
    """Terrain, particles and model arrays of a case, with the effects of its [[effects]] tables
    followed by `effects` set up (sim.effects); checks the case's size against the memory limit as
    `pysph2d run` does (preflight.check_resources) and the time step (CaseError)."""
    from .preflight import check_resources

    check_resources(case)  # a spacing or output grid too fine is one CaseError, not a MemoryError or a crash
    effects = _checked_effects(effects)
    terrain = make_terrain(case.terrain, case.base_dir)
    release = make_release(case, terrain)
    if case.output.path_file:  # read now: a bad path file is bad input, refused before the run
        from pathlib import Path

        from .site import read_path

        read_path(Path(case.base_dir) / case.output.path_file, "output.path_file", terrain.crs_wkt)
    n = release.x.size
    nm = case.numerics
    radius = np.full(n, nm.smoothing_ratio * nm.particle_spacing_m)
    for axis, length in (("x", nm.periodic_x_m), ("y", nm.periodic_y_m)):
        if 0.0 < length < 2.0 * radius[0]:
            raise CaseError(
                f"numerics.periodic_{axis}_m",
                f"must be at least twice the kernel radius k*i = {radius[0]:.4g} m, got {length}",
            )
    base = _rheology_arrays(case, n)
    walls = [w for w in case.walls] + list(release.walls)
    wall_arr = np.array([[w.x1_m, w.y1_m, w.x2_m, w.y2_m] for w in walls], float).ravel()
    sim = Simulation(
        case, terrain, release, core.new_state(n), core.new_aux(n), base, wall_arr, np.zeros(n), np.zeros(n)
    )
    sim.ids, sim.n_released = np.arange(n), n
    sim.x, sim.y, sim.radius = release.x, release.y, radius
    sim.volume, sim.radius0 = release.volume, radius
    for name, values in base.items():
        sim.rheo[name][:] = values
    sim.effects = [*effects_of(case), *effects]
    if sim.effects:
        sim.hooks = ParticleState.create(
            case, terrain, release, sim.x, sim.y, sim.u, sim.v, sim.volume, sim.radius, sim.ax_extra, sim.ay_extra, base
        )
        run_setup(sim.hooks, sim.effects)
    start_radius = sim.radius.copy()  # k i, or what an effect's setup set (a release of unequal spacing)
    sim.step(0.0)  # a zero step: depth and stability limit of the initial state
    sim.steps = 0
    # at rest with dt = 0 the core's holding stress is 0/0; like the NumPy reference, report 0 there
    sim.tau_b = np.where(np.isnan(sim.tau_b), 0.0, sim.tau_b)
    sim.speed_bound_m_s = energy_speed_bound(terrain, float(sim.depth.max()), nm.gravity_m_s2)
    sim.radius[:] = start_radius  # the zero step must not move R: the run starts from R = k i (or setup's)
    _check_time_step(case, sim.dt_limit_s)
    return sim


def _checked_effects(effects: Iterable[Effect]) -> list[Effect]:
    """The effects passed to prepare/simulate as a list of Effect instances; anything else (a name, a
    class not instantiated, a table, one Effect not in a list) is a CaseError, never silently skipped."""
    if isinstance(effects, (Effect, str, type)) or not isinstance(effects, Iterable):
        raise CaseError(
            "simulate effects", f"must be a list of Effect instances (make_effect(NAME, ...)), got {effects!r}"
        )
    out = list(effects)
    for i, e in enumerate(out):
        if not isinstance(e, Effect):
            hint = " (a class: instantiate it)" if isinstance(e, type) else ""
            raise CaseError(
                f"simulate effects[{i}]", f"must be an Effect instance (make_effect(NAME, ...)){hint}, got {e!r}"
            )
    return out


def periodic_of(case: Case) -> core.Periodic:
    """The case's periodic box as the core takes it (lengths 0: not periodic)."""
    nm = case.numerics
    return core.Periodic(nm.periodic_x0_m, nm.periodic_x_m, nm.periodic_y0_m, nm.periodic_y_m)


def energy_speed_bound(terrain: Terrain, depth_max_m: float, g: float) -> float:
    """Twice the speed a column could reach by falling through the whole relief of the DEM
    plus its own depth, plus twice the dam-break front speed 2 sqrt(g H): a loose bound
    that only a numerical blow-up crosses."""
    relief = float(terrain.z.max() - terrain.z.min())
    return 2.0 * (math.sqrt(2.0 * g * (relief + depth_max_m)) + 2.0 * math.sqrt(g * depth_max_m))


def _rheology_arrays(case: Case, n: int) -> dict[str, np.ndarray]:
    mat = case.material
    if mat.rheology == "bingham":
        tau_y, visc = mat.yield_stress_pa, mat.viscosity_pa_s
    else:
        tau_y, visc = 0.0, 0.0
    return {
        "tau_y": np.full(n, tau_y),
        "consistency": np.full(n, visc),
        "hb_n": np.ones(n),
        "tan_phi": np.zeros(n),
        "xi_inv": np.zeros(n),
    }


def stability_limit_s(case: Case) -> float:
    """The code's own stable time step for the initial state: min_i (R_i/2) / (c_i + |v_i|)."""
    return prepare(case.replace(numerics={"allow_unstable_time_step": True})).dt_limit_s


def _check_time_step(case: Case, limit: float) -> None:
    dt = case.numerics.time_step_s
    if dt > limit and not case.numerics.allow_unstable_time_step:
        raise CaseError(
            "numerics.time_step_s",
            f"{dt:.4g} s exceeds the stability limit {limit:.4g} s of this case "
            f"(min over particles of (k i/2)/sqrt(g cos^2(theta) H)); use a time step "
            f"<= {limit:.4g} s, 0 for adaptive, or set numerics.allow_unstable_time_step = true",
        )


SNAPSHOT_MODES = ("all", "last")


def simulate(
    case: Case,
    effects: Iterable[Effect] = (),
    progress: Callable[[float, float], None] | None = None,
    snapshots: str = "all",
    peaks: bool = False,
) -> Result:
    """Run a case to numerics.end_time_s and return the observables and snapshots.

    snapshots="all" keeps a particle snapshot at every output time; "last" only at the final one
    (a failed run then has none): the series are the same, and a caller that reads only the
    final state (compare.run_model) skips a depth sum and ten array copies per output.
    peaks=True (a DEM case) samples the hazard maps after every step (pysph2d.maps.PeakRecorder):
    Result.maps."""
    if snapshots not in SNAPSHOT_MODES:
        raise ValueError(f"snapshots must be one of {SNAPSHOT_MODES}, got {snapshots!r}")
    sim = prepare(case, effects)
    _check_threshold(sim)
    recorder = _record_peaks(sim) if peaks else None
    rows: list[dict[str, float]] = []
    snaps: list[dict[str, np.ndarray]] = []
    info: dict[str, Any] = {"dt_limit_initial_s": sim.dt_limit_s, "at_rest_since_s": math.nan}
    times = output_times(case.numerics.end_time_s, case.output.interval_s)
    started = time.perf_counter()
    try:
        _record(sim, rows, snaps, snapshots == "all" or times.size == 1)
        info["at_rest_since_s"] = _run_outputs(sim, rows, snaps, progress, times, snapshots == "all")
    except (SimulationError, KeyboardInterrupt) as exc:
        if rows:  # what was computed up to the failure, for the caller to keep
            # read by cli._keep_partial; KeyboardInterrupt carries it too, hence no declared attribute
            exc.partial = _result(  # type: ignore[union-attr]
                sim, rows, snaps, {**info, "wall_time_s": time.perf_counter() - started}
            )
            exc.partial.maps = recorder.maps() if recorder is not None else None  # type: ignore[union-attr]
        raise
    result = _result(sim, rows, snaps, {**info, "wall_time_s": time.perf_counter() - started})
    result.maps = recorder.maps() if recorder is not None else None
    return result


def _record_peaks(sim: Simulation) -> Any:
    """A PeakRecorder sampling the hazard maps from now on, after every step (simulate(peaks=True))."""
    from .maps import PeakRecorder

    recorder = PeakRecorder(sim.terrain, sim.case)
    recorder.update(sim)
    sim.on_step = recorder.update
    return recorder


@dataclass(frozen=True)
class StepTiming:
    """What the first steps of a case cost on this machine (time_steps): a cost estimate's pilot."""

    particles: int
    setup_s: float  # prepare: terrain, release, effects' setup, the zero step
    record_s: float  # one output time: the series row and a snapshot
    step_s: float  # one step, the effects' hooks and (peaks) the hazard maps' sampling included
    steps: int  # steps timed (fewer than asked when the release was at rest)
    dt_limit_initial_s: float


def time_steps(case: Case, steps: int, peaks: bool = False) -> StepTiming:
    """Time the setup, one output and the first `steps` steps of a case through simulate's own code (the
    same loop, hooks and map sampling), so a sweep can say what its runs will cost before it starts."""
    started = time.perf_counter()
    sim = prepare(case)
    prepared = time.perf_counter()
    _record(sim, [], [], True)
    recorded = time.perf_counter()
    if peaks:
        _record_peaks(sim)
    dt_initial = sim.dt_limit_s
    stepping = time.perf_counter()
    _advance_to(sim, case.numerics.end_time_s, step_cap=steps)
    done = time.perf_counter()
    return StepTiming(
        sim.n,
        prepared - started,
        recorded - prepared,
        (done - stepping) / max(sim.steps, 1),
        sim.steps,
        dt_initial,
    )


def _check_threshold(sim: Simulation) -> None:
    """A detection threshold above the release's largest depth would give a NaN tip from t = 0."""
    limit = float(sim.depth.max())
    threshold = sim.case.output.thickness_threshold_m
    if not threshold < limit:
        raise CaseError(
            "output.thickness_threshold_m",
            f"must be below the release's largest depth {limit:.4g} m, got {threshold:g}",
        )


def output_times(end_time_s: float, interval_s: float) -> np.ndarray:
    """0, interval, 2 interval, ... and end_time_s itself when it is not a multiple of the interval."""
    n_out = math.floor(end_time_s / interval_s + 1e-9)
    times = interval_s * np.arange(n_out + 1)
    if end_time_s - times[-1] > 1e-9 * end_time_s:
        times = np.append(times, end_time_s)
    return times


def _run_outputs(
    sim: Simulation,
    rows: list,
    snaps: list,
    progress: Callable[[float, float], None] | None,
    times: np.ndarray,
    every_snapshot: bool,
) -> float:
    """Advance through the output times after the first, recording each (a snapshot at each if
    every_snapshot, else at the last only); returns the time since which all is at rest."""
    nm = sim.case.numerics
    at_rest_since = math.nan
    rest_row = rest_snap = -1  # the row and snapshot recorded first at rest: later ones repeat them
    for k, t_next in enumerate(times[1:], start=2):
        if math.isnan(at_rest_since):
            at_rest_since = _advance_to(sim, float(t_next))
        if not math.isnan(at_rest_since):
            sim.t_s = float(t_next)  # exact fixed point: every velocity is zero and stays zero
        snapshot = every_snapshot or k == times.size
        if rest_row >= 0 and (not snapshot or rest_snap >= 0):  # the same state again: no sums recomputed
            rows.append({**rows[rest_row], "time_s": sim.t_s})
            if snapshot:
                snaps.append({**snaps[rest_snap], "time_s": sim.t_s})
        else:
            _record(sim, rows, snaps, snapshot)
            if not math.isnan(at_rest_since):
                rest_row = len(rows) - 1
                rest_snap = len(snaps) - 1 if snapshot else rest_snap
        if progress is not None:
            progress(float(t_next), nm.end_time_s)
    return at_rest_since


def _result(sim: Simulation, rows: list, snaps: list, info: dict[str, Any]) -> Result:
    """A Result from the rows and snapshots recorded so far."""
    series = {k: np.array([r[k] for r in rows]) for k in rows[0]}
    snapshots = {k: np.array([s[k] for s in snaps]) for k in snaps[0]} if snaps else {}
    info = {
        "steps": sim.steps,
        "wall_time_s": info["wall_time_s"],
        "n_particles": sim.n,
        "at_rest_since_s": info["at_rest_since_s"],
        "dt_limit_initial_s": info["dt_limit_initial_s"],
        "max_dt_over_limit": sim.max_dt_over_limit,
        "released_volume_m3": float(sim.release.volume.sum()),
        "lost_volume_m3": sim.lost_volume_m3,
        "on_leave": sim.case.terrain.on_leave,
        "expected_volume_m3": sim.release.expected_volume_m3,
    }
    return Result(sim.case, series, snapshots, info)


def _advance_to(sim: Simulation, t_end: float, step_cap: int | None = None) -> float:
    """Step until t_end (or, with step_cap, until sim.steps reaches it: a timing pilot); returns the time
    since which all particles are at rest (or NaN)."""
    nm = sim.case.numerics
    effects = sim.effects
    steady = all(getattr(e, "steady", False) for e in effects)  # at rest, state-only effects keep it so
    remove = sim.case.terrain.on_leave == "remove"
    holes = sim.terrain.nodata is not None
    while sim.t_s < t_end - 1e-12 and (step_cap is None or sim.steps < step_cap):
        if sim.steps >= nm.max_steps:
            raise SimulationError(f"numerics.max_steps = {nm.max_steps} reached at t = {sim.t_s:.5g} s", sim.t_s)
        dt = nm.time_step_s if nm.time_step_s > 0 else nm.courant * sim.dt_limit_s
        dt = min(dt, t_end - sim.t_s)
        _check_fixed_step(sim, dt)
        if sim.hooks is not None:
            run_before_step(sim.hooks, effects, sim.rheo, sim.depth, sim.tau_b, sim.t_s, dt)
        sim.step(dt)
        if sim.hooks is not None:
            run_after_step(sim.hooks, effects, sim.depth, sim.tau_b, sim.t_s, dt)
        if remove:
            sim.remove_outside()
        elif holes:
            sim.check_nodata()
        if sim.on_step is not None:
            sim.on_step(sim)
        if nm.stop_at_rest and steady and not np.any(sim.u) and not np.any(sim.v):
            return sim.t_s
    return math.nan


def _check_fixed_step(sim: Simulation, dt: float) -> None:
    """A fixed time step that the flow has made unstable stops the run (unless allowed)."""
    ratio = dt / sim.dt_limit_s
    sim.max_dt_over_limit = max(sim.max_dt_over_limit, ratio)
    nm = sim.case.numerics
    if ratio > 1.0 and nm.time_step_s > 0 and not nm.allow_unstable_time_step:
        speed = sim.speed_along_bed()
        p = int(np.argmax(speed))
        raise SimulationError(
            f"numerics.time_step_s = {nm.time_step_s:.4g} s exceeds the stability limit "
            f"{sim.dt_limit_s:.4g} s at t = {sim.t_s:.5g} s (step {sim.steps}): the limit "
            f"min (R/2)/(c + |v|) fell as the flow sped up (fastest particle {p} at {speed[p]:.3g} m/s, "
            f"x = {fmt_m(sim.x[p])} m, y = {fmt_m(sim.y[p])} m); use a smaller or adaptive time step, or set "
            f"numerics.allow_unstable_time_step = true to run it anyway",
            sim.t_s,
            p,
            "time step",
        )


def _record(sim: Simulation, rows: list, snaps: list, snapshot: bool = True) -> None:
    """Observables (a row of the series) and, if snapshot, a snapshot at the current time.

    The tip and width come from the thickness field's wet extent (observables.tip_and_width_of,
    equal to scanning the whole field). The snapshot's h_m is a depth sum at the current
    positions: the step's own depth is taken before its drift, so it cannot stand in for it."""
    case = sim.case
    kernel = case.numerics.kernel
    spacing = case.output.grid_spacing_m or 0.5 * min(case.numerics.particle_spacing_m, float(sim.radius.min()))
    tip, width = tip_and_width_of(
        sim.x,
        sim.y,
        sim.volume,
        sim.radius,
        kernel,
        sim.terrain,
        spacing,
        sim.release.front_x_m,
        sim.release.centre_y_m,
        case.output.thickness_threshold_m,
    )
    bed = sim.terrain.sample(sim.x, sim.y)
    speed = sim.speed_along_bed(bed)
    rho = case.material.density_kg_m3
    rows.append(
        {
            "time_s": sim.t_s,
            "tip_m": tip,
            "width_m": width,
            "max_speed_m_s": float(speed.max()),
            "volume_m3": float(sim.volume.sum()),
            "kinetic_energy_J": float(0.5 * rho * np.sum(sim.volume * speed**2)),
            **({"lost_volume_m3": sim.lost_volume_m3} if case.terrain.on_leave == "remove" else {}),
        }
    )
    if not snapshot:
        return
    try:
        depth = core.depth_sum(
            x=sim.x, y=sim.y, volume=sim.volume, radius=sim.radius, kernel=kernel, periodic=periodic_of(case)
        )
    except ValueError as exc:  # the step checks the box first, so this is a bug, said plainly
        raise SimulationError(f"snapshot at t = {sim.t_s:.5g} s: {exc}", sim.t_s) from None
    cos = 1.0 / np.sqrt(1.0 + bed["bx"] ** 2 + bed["by"] ** 2)
    snap = {
        "x_m": sim.x,
        "y_m": sim.y,
        "z_m": bed["b"],
        "h_m": depth * cos,
        "u_m_s": sim.u,
        "v_m_s": sim.v,
        "volume_m3": sim.volume,
        "tau_b_pa": sim.tau_b,
        "radius_m": sim.radius,
    }
    snaps.append({"time_s": sim.t_s, **{k: _released_order(sim, v) for k, v in snap.items()}})


def _released_order(sim: Simulation, values: np.ndarray) -> np.ndarray:
    """A copy of a per-particle array over every released particle (NaN for one removed), so that
    every snapshot has the release's particles in the release's order."""
    if sim.n == sim.n_released:
        return values.copy()
    out = np.full(sim.n_released, np.nan)
    out[sim.ids] = values
    return out
