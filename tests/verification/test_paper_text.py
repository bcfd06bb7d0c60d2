"""The paper section's sentences say what was run: the number of refinement levels, no claim about
the time step without the run that tests it, the fixed-R run-out beside the paper's 84 cm, and a
failure's whole first clause. Built from made-up runs: nothing is simulated."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from pysph2d.verification import cola, paper
from pysph2d.verification.paper_runs import Run

MESSAGE = (
    "particle 7 left the terrain at t = 0.774 s at x = 1.893 m, y = -0.070 m, moving at 11.5 m/s "
    "(DEM x in [0.000, 1.871] m, y in [-0.250, 0.250] m, the long clause goes on past 160 characters)"
    "; enlarge the terrain, or, if the flow should not get there, check the release's size and depth"
)


def _run(label: str, k: float, smoothing: str, spacing_m: float, tip_m: float | None) -> Run:
    """A run of the A-W = 67 % flume that ended with its tip at tip_m (None: it failed)."""
    run = Run(label, "A-W67", k, smoothing, spacing_m, 0.006, cola.flume_case("A-W67", k, smoothing, 0.02))
    if tip_m is None:
        run.failure, run.failure_time_s = MESSAGE, 0.77
    else:
        run.result = SimpleNamespace(  # type: ignore[assignment]
            final_tip_m=tip_m,
            final_width_m=0.26,
            stop_time_s=0.4,
            info={"n_particles": 180, "max_dt_over_limit": 1.9},
            series={"volume_m3": np.full(2, 636.5e-6), "tip_m": np.array([0.0, tip_m])},
        )
    return run


def _runs() -> dict:
    """The runs the k-trend and mass-balance paragraphs read, as a quick report has them."""
    return {
        "k0.5_fixed_dt": _run("k=0.5 fixed R, dt=0.006", 0.5, "fixed", 0.01, None),
        "k0.5_fixed_adapt": _run("k=0.5 fixed R, adaptive dt", 0.5, "fixed", 0.01, 23.4),
        "k2_fixed_dt": _run("k=2 fixed R, dt=0.006", 2.0, "fixed", 0.01, 1.234),
        "k10_fixed_dt": _run("k=10 fixed R, dt=0.006", 10.0, "fixed", 0.01, 0.224),
        "k2_var_dt": _run("k=2 variable R, dt=0.006", 2.0, "variable", 0.01, 0.201),
        "k10_var_dt": _run("k=10 variable R, dt=0.006", 10.0, "variable", 0.01, 0.218),
        "converge": [
            _run("A-W67 k=2 i=10 mm", 2.0, "variable", 0.01, 0.2014),
            _run("A-W67 k=2 i=7 mm", 2.0, "variable", 0.007, 0.2047),
        ],
        "fixed_refine": [],
    }


CHECKS = {
    "h_c_m": 0.01728,
    "arrest_ratio_bingham_uniform": 1.0002,
    "area_at_h_c_m2": 0.0368,
    "deposit_length_at_h_c_over_24cm_m": 0.153,
}


def test_the_refinement_states_the_levels_it_ran():
    text = paper._convergence(_runs())
    assert "at least three levels" not in text  # two were run
    assert "Ran 2 levels (i = 10, 7 mm)" in text and "two levels only" in text
    assert "0.33 cm, below 1 cm" in text


def test_no_claim_about_the_time_step_without_the_stable_step_run():
    text = paper._k_trend(_runs(), CHECKS)
    assert "The time step is not the cause" not in text
    assert "not tested here" in text


def test_the_time_step_claim_follows_the_stable_step_run():
    runs = _runs()
    runs["k2_fixed_adapt"] = _run("k=2 fixed R, adaptive dt", 2.0, "fixed", 0.01, 0.21)  # decoupling gone
    assert "The time step matters" in paper._k_trend(runs, CHECKS)
    runs["k2_fixed_adapt"] = _run("k=2 fixed R, adaptive dt", 2.0, "fixed", 0.01, 1.1)
    assert "The time step is not the cause" in paper._k_trend(runs, CHECKS)


def test_the_mass_balance_gives_the_fixed_radius_run_out_not_the_papers():
    text = paper._mass_balance(_runs(), CHECKS)
    assert "reproduced here" not in text  # 123.4 cm is not the paper's 84 cm
    assert "i = 10 mm: 123.4 cm, against the paper’s 84 cm" in text


def test_a_failure_is_quoted_to_the_end_of_its_first_clause():
    runs = _runs()
    runs["k0.5_fixed_adapt"] = _run("k=0.5 fixed R, adaptive dt", 0.5, "fixed", 0.01, None)
    text = paper._k05_text(runs)
    assert "goes on past 160 characters)" in text and "enlarge the terrain" not in text
