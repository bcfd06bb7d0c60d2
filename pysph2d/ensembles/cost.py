"""What a sweep will cost, said before it starts: a short pilot timed where the runs run, extrapolated.

A run costs its setup, its steps and its outputs. The pilot measures each on the real case:

- the cost of a step, of the setup and of an output: PILOT_STEPS steps of the first piloted run at its own
  spacing (solver.time_steps: simulate's own loop, the effects' hooks and a DEM case's map sampling);
- the number of steps (and the outputs recorded before the flow comes to rest): PILOT_RUNS runs spread
  over those to do (the first and the last among them), each run whole at COARSE times its spacing. The
  adaptive step is courant x (R/2)/(c + |v|) with R = k i, so the same flow at spacing i takes COARSE
  times the steps it takes at COARSE i (a fixed time step: the same steps). The initial stability limit
  alone misjudges them by a factor 0.2-4 (a flow that speeds up down a valley takes more steps, one that
  spreads thin or stops takes fewer: docs/ensembles.md, "Cost estimate");
- a run's particles, when a swept key changes them (the spacing, the release): the timed run's, times
  preflight's lattice count of that run over the timed run's.

The pilot costs PILOT_STEPS steps at full resolution plus PILOT_RUNS runs of 1/COARSE^3 of the
particle-steps each: for a run of thousands of steps, a tenth of one run or less.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..case import Case
from ..errors import CaseError, SimulationError
from ..progress import elapsed_text
from ..solver import StepTiming
from .executor import Ensemble

PILOT_STEPS = 10  # steps timed at the run's own spacing
PILOT_RUNS = 3  # runs run whole at COARSE times their spacing, for their step counts
COARSE = 3.0  # 1/27 of a run's particle-steps


@dataclass(frozen=True)
class CoarseRun:
    """One pilot run at COARSE times its spacing: what it says of the run at full spacing."""

    index: int
    steps: float  # the run's steps at its own spacing (the coarse run's, scaled)
    outputs: int  # output times recorded before the flow came to rest
    particles_ratio: float  # the run's lattice points over the timed run's (preflight.estimate)


@dataclass(frozen=True)
class Pilot:
    """The pilot's measurements (pilot_task), or why there are none."""

    index: int = -1  # the run timed at full spacing
    spacing_m: float = math.nan
    timing: StepTiming | None = None
    runs: tuple[CoarseRun, ...] = ()
    fallback_steps: float = math.nan  # from the initial stability limit, when no coarse run finished
    fallback_outputs: int = 0
    wall_s: float = 0.0  # what the pilot itself cost
    error: str = ""  # why no run could be timed, or why a coarse run failed


def run_cost_s(timing: StepTiming, steps: float, outputs: int, particles_ratio: float = 1.0) -> float:
    """One run's seconds: the setup, plus steps and outputs at the timed cost, scaled by its particles."""
    return timing.setup_s + particles_ratio * (steps * timing.step_s + outputs * timing.record_s)


@dataclass(frozen=True)
class CostEstimate:
    """A sweep's predicted cost: the piloted runs' costs, extrapolated to the runs to do on the workers."""

    per_run_s: tuple[float, ...]
    runs: int
    workers: int

    @property
    def mean_s(self) -> float:
        return sum(self.per_run_s) / len(self.per_run_s)

    @property
    def serial_s(self) -> float:
        """The worker time of every run."""
        return self.mean_s * self.runs

    @property
    def parallel_s(self) -> float:
        """On the workers, each at the pilot's pace (the runs are independent; cores shared with other jobs,
        or workers sharing a core's memory bandwidth, run slower: docs/ensembles.md, Cost estimate)."""
        return self.serial_s / max(1, min(self.workers, self.runs))


def estimate_of(pilot: Pilot, runs: int, workers: int) -> CostEstimate | None:
    """The estimate from a pilot's measurements (None when it timed nothing)."""
    if pilot.timing is None:
        return None
    if pilot.runs:
        costs = tuple(run_cost_s(pilot.timing, r.steps, r.outputs, r.particles_ratio) for r in pilot.runs)
    else:
        costs = (run_cost_s(pilot.timing, pilot.fallback_steps, pilot.fallback_outputs),)
    return CostEstimate(costs, runs, workers)


def duration_text(seconds: float) -> str:
    """`0.21 s`, `42 s`, `3 min 05 s`, `50 h 10 min`: short times with two digits, long ones as elapsed_text."""
    return f"{seconds:.2g} s" if seconds < 10 else elapsed_text(seconds)


def estimate_lines(pilot: Pilot, runs: int, workers: int) -> list[str]:
    """What the sweep prints before its runs: the estimate, then its basis (or why there is none)."""
    est = estimate_of(pilot, runs, workers)
    if est is None or pilot.timing is None:
        return [f"  estimate: none, the pilot could not time a run ({pilot.error})"]
    t = pilot.timing
    spread = ""
    if len(pilot.runs) > 1:
        names = ", ".join(str(r.index) for r in pilot.runs)
        low, high = duration_text(min(est.per_run_s)), duration_text(max(est.per_run_s))
        if low.endswith(" s") and high.endswith(" s") and "min" not in high:  # 0.1-0.19 s, not 0.1 s-0.19 s
            low = low[:-2]
        spread = f" ({low}-{high} over runs {names})"
    on = f", {duration_text(est.parallel_s)} on {workers} workers at that pace" if workers > 1 and runs > 1 else ""
    total = f"{runs} runs: {duration_text(est.serial_s)} of worker time{on}"
    # rough: its checks against whole sweeps (docs/ensembles.md) were off by up to 2.5x either way
    head = f"  estimate: {duration_text(est.mean_s)} a run{spread}; {total} (rough: a factor 2-3 either way)"
    timed = (
        f"run {pilot.index} timed where the runs run, {t.steps} steps at i = {pilot.spacing_m:g} m "
        f"({t.particles} particles, {1e3 * t.step_s:.3g} ms a step, {1e3 * t.record_s:.3g} ms an output, "
        f"setup {1e3 * t.setup_s:.3g} ms; a flow that spreads costs more a step later)"
    )
    if pilot.runs:
        steps = f"their steps from whole runs at {COARSE:g}x the spacing (x{COARSE:g} for the adaptive step)"
    else:
        steps = f"its steps from the initial stability limit, {pilot.fallback_steps:.0f} (no coarse run finished)"
    failed = f"; {pilot.error}" if pilot.error and pilot.runs else ""
    basis = f"  basis: {timed}; {steps}{failed}; the pilot took {duration_text(pilot.wall_s)}"
    return [head, basis]


def full_steps(coarse_steps: int, case: Case) -> float:
    """The steps of a run at its spacing from its run at COARSE times it: x COARSE for the adaptive step
    (it scales with the kernel radius k i), the same for a fixed one."""
    return coarse_steps * COARSE if case.numerics.time_step_s == 0 else float(coarse_steps)


def outputs_before_rest(case: Case, at_rest_since_s: float) -> int:
    """The output times a run records anew: all of them, or those up to the first at rest (later ones
    repeat it)."""
    from ..solver import output_times

    times = output_times(case.numerics.end_time_s, case.output.interval_s)
    if math.isnan(at_rest_since_s):
        return int(times.size)
    return min(int(times.size), int((times <= at_rest_since_s).sum()) + 1)


def _coarse_task(arg: tuple[Case, int, tuple[str, ...]]) -> CoarseRun | str:
    """Task: one run whole at COARSE times its spacing: its steps (scaled to its own spacing) and outputs,
    or why it failed (a coarse lattice can fail where the run would not)."""
    from ..solver import simulate
    from .sweep import start_worker

    case, index, plugins = arg
    start_worker(plugins)
    coarse = case.replace(numerics={"particle_spacing_m": COARSE * case.numerics.particle_spacing_m})
    try:
        result = simulate(coarse, snapshots="last")
    except (CaseError, SimulationError) as exc:
        return f"run {index} at {COARSE:g}x the spacing failed: {exc}"
    steps = full_steps(int(result.info["steps"]), case)
    return CoarseRun(index, steps, outputs_before_rest(case, result.info["at_rest_since_s"]), 1.0)


def _timing_task(arg: tuple[Sequence[tuple[int, Case]], tuple[str, ...], bool]) -> tuple[int, StepTiming] | str:
    """Task: the first run that runs timed for PILOT_STEPS steps at its spacing, its setup counted as a
    run's (sweep.run_one checks its resources first); or why none could be."""
    from ..preflight import check_resources
    from ..solver import time_steps
    from .sweep import start_worker

    cases, plugins, peaks = arg
    start_worker(plugins)
    errors = []
    for index, case in cases:
        try:
            t0 = time.perf_counter()
            check_resources(case)
            checked = time.perf_counter() - t0
            found = time_steps(case, PILOT_STEPS, peaks)
        except (CaseError, SimulationError) as exc:
            errors.append(f"run {index}: {exc}")
            continue
        return index, dataclasses.replace(found, setup_s=found.setup_s + checked)
    return "; ".join(errors) or "no run to time"


def _spread(points: Sequence[Any], count: int) -> list[Any]:
    """`count` of the points evenly spread over them, the first and the last included (a design's first
    few points are no fair sample of its inputs: a Saltelli design's first block holds one input's values)."""
    if len(points) <= count:
        return list(points)
    return [points[round(j * (len(points) - 1) / (count - 1))] for j in range(count)]


def _initial_limit_steps(case: Case, timing: StepTiming) -> float:
    """Steps to end_time_s at the initial stability limit (or at the fixed step): the fallback."""
    nm = case.numerics
    dt = nm.time_step_s if nm.time_step_s > 0 else nm.courant * timing.dt_limit_initial_s
    return nm.end_time_s / dt


def _cases(case: Case, points: Sequence[tuple[int, Mapping[str, Any]]], count: int) -> list[tuple[int, Case]]:
    """The first `count` points whose values the case takes, as (index, case); a bad one is skipped (its run
    will be a bad-input row)."""
    from .sweep import apply_values

    out = []
    for index, values in points:
        try:
            out.append((index, apply_values(case, values)))
        except CaseError:
            continue
        if len(out) == count:
            break
    return out


def run_pilot(
    case: Case, points: Sequence[tuple[int, Mapping[str, Any]]], plugins: tuple[str, ...], ens: Ensemble
) -> Pilot:
    """The pilot of the runs to do ((index, values) in run order), on the ensemble, timed where the runs
    run: PILOT_STEPS steps of one run in one task, then PILOT_RUNS runs spread over the design whole at
    COARSE x spacing, one task each."""
    from ..preflight import estimate

    started = time.perf_counter()
    peaks = case.terrain.kind == "dem_file"
    cases = _cases(case, _spread(points, PILOT_RUNS), PILOT_RUNS)
    found = ens.map([(_timing_task, (cases, plugins, peaks))])[0] if cases else "no run of the design is a case"
    if isinstance(found, str):
        return Pilot(error=found, wall_s=time.perf_counter() - started)
    index, timing = found
    first = dict(cases)[index]
    coarse = ens.map([(_coarse_task, (c, k, plugins)) for k, c in cases])
    base = estimate(first).particles
    runs = tuple(
        dataclasses.replace(r, particles_ratio=estimate(dict(cases)[r.index]).particles / base)
        for r in coarse
        if not isinstance(r, str)
    )
    return Pilot(
        index,
        first.numerics.particle_spacing_m,
        timing,
        runs,
        _initial_limit_steps(first, timing),
        outputs_before_rest(first, math.nan),
        time.perf_counter() - started,
        "; ".join(r for r in coarse if isinstance(r, str)),
    )
