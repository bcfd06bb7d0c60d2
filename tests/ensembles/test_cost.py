"""pysph2d.ensembles.cost: a sweep's cost said before it starts. The arithmetic on injected timings (no
assertion on a wall-clock time anywhere), the step scaling of the coarse pilot, the points it pilots, and
the pilot on a real small sweep (what it measured, not how long it took)."""

from __future__ import annotations

import math

import pytest

from pysph2d.ensembles import open_ensemble
from pysph2d.ensembles.cost import (
    COARSE,
    PILOT_RUNS,
    PILOT_STEPS,
    CoarseRun,
    Pilot,
    _spread,
    estimate_lines,
    estimate_of,
    full_steps,
    outputs_before_rest,
    run_cost_s,
    run_pilot,
)
from pysph2d.ensembles.sweep import load_sweep
from pysph2d.solver import StepTiming
from tests.ensembles.test_sweep import SMALL, write

# a run measured at: 1 s of setup, 10 ms a step, 0.5 s an output, 100 particles
TIMING = StepTiming(particles=100, setup_s=1.0, record_s=0.5, step_s=0.01, steps=PILOT_STEPS, dt_limit_initial_s=0.1)


def test_a_run_costs_its_setup_steps_and_outputs_scaled_by_its_particles():
    assert run_cost_s(TIMING, 200, 4) == pytest.approx(1.0 + 200 * 0.01 + 4 * 0.5)  # 5 s
    assert run_cost_s(TIMING, 200, 4, particles_ratio=2.0) == pytest.approx(1.0 + 2 * (2.0 + 2.0))  # 9 s


def test_the_sweep_is_the_piloted_runs_mean_times_the_runs_over_the_workers():
    runs = (CoarseRun(0, 200, 4, 1.0), CoarseRun(5, 600, 4, 1.0))  # 5 s and 9 s
    pilot = Pilot(0, 0.01, TIMING, runs, wall_s=0.3)
    est = estimate_of(pilot, runs=10, workers=2)
    assert est is not None and est.per_run_s == pytest.approx((5.0, 9.0))
    assert (est.mean_s, est.serial_s, est.parallel_s) == pytest.approx((7.0, 70.0, 35.0))
    assert estimate_of(pilot, runs=1, workers=4).parallel_s == pytest.approx(7.0)  # one run: one worker busy
    head, basis = estimate_lines(pilot, 10, 2)
    assert "7 s a run (5-9 s over runs 0, 5)" in head and "10 runs: 1 min 10 s of worker time" in head
    assert "35 s on 2 workers" in head
    assert "run 0 timed" in basis and "100 particles, 10 ms a step" in basis and f"{COARSE:g}x the spacing" in basis


def test_without_a_coarse_run_the_steps_come_from_the_initial_stability_limit_and_it_says_so():
    pilot = Pilot(0, 0.01, TIMING, (), fallback_steps=300, fallback_outputs=2, error="run 0 at 3x failed: X")
    est = estimate_of(pilot, 4, 1)
    assert est is not None and est.per_run_s == pytest.approx((1.0 + 3.0 + 1.0,))
    head, basis = estimate_lines(pilot, 4, 1)
    assert "5 s a run; 4 runs: 20 s of worker time" in head and "on 1 workers" not in head
    assert "initial stability limit, 300" in basis


def test_no_timed_run_is_said_in_one_line():
    assert estimate_of(Pilot(error="run 0: bad"), 3, 2) is None
    assert estimate_lines(Pilot(error="run 0: bad"), 3, 2) == [
        "  estimate: none, the pilot could not time a run (run 0: bad)"
    ]


def test_steps_scale_with_the_spacing_for_the_adaptive_step_only(tmp_path):
    case = load_sweep(write(tmp_path, SMALL)).case
    assert full_steps(40, case) == 40 * COARSE
    assert full_steps(40, case.replace(numerics={"time_step_s": 1e-3})) == 40


def test_outputs_are_counted_up_to_the_first_at_rest(tmp_path):
    case = load_sweep(write(tmp_path, SMALL)).case  # 1 s, every 0.05 s: 21 output times
    assert outputs_before_rest(case, math.nan) == 21
    assert outputs_before_rest(case, 0.5) == 12  # 0, ..., 0.5 and the first after it


def test_the_piloted_points_are_spread_over_the_runs_ends_included():
    assert _spread(list(range(9)), 3) == [0, 4, 8]
    assert _spread([1, 2], 3) == [1, 2]


def test_the_pilot_of_a_small_sweep_times_its_first_run_and_runs_spread_points_coarse(tmp_path, one_thread):
    sweep = load_sweep(
        write(tmp_path, SMALL.replace('"numerics.particle_spacing_m" = 0.02', '"numerics.particle_spacing_m" = 0.01'))
    )
    points = list(enumerate(sweep.design()))
    with open_ensemble(1) as ens:
        pilot = run_pilot(sweep.case, points, sweep.plugins, ens)
    assert pilot.error == "" and pilot.index == 0 and pilot.spacing_m == 0.01
    assert pilot.timing is not None and pilot.timing.steps == PILOT_STEPS and pilot.timing.particles > 100
    assert [r.index for r in pilot.runs] == [p[0] for p in _spread(points, PILOT_RUNS)]
    assert all(r.steps > 0 and r.steps % COARSE == 0 and r.particles_ratio == 1.0 for r in pilot.runs)
