"""pysph2d.compare: the lattice ensemble and the deposit grids it averages on."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pysph2d.compare import (
    LATTICE_FACTORS,
    ModelRun,
    compare,
    deposit_grid,
    deposit_on,
    model_case,
    predict,
    run_ensemble,
    run_model,
)
from pysph2d.measurements import PAPER_SET, load_measurements


@pytest.fixture(scope="module")
def case(one_thread):
    mset = load_measurements(PAPER_SET)
    return model_case(mset, 0.02).replace(numerics={"end_time_s": 0.6})


def test_one_member_is_the_plain_run(case):
    a, b = run_ensemble(case, [], 1), run_model(case)
    np.testing.assert_array_equal(a.tip_m, b.tip_m)
    np.testing.assert_array_equal(a.deposit_h_m, b.deposit_h_m)


def test_two_members_are_the_mean_of_two_lattices(case):
    ens = run_ensemble(case, [], 2)
    one = run_model(case)
    two = run_model(case.replace(numerics={"particle_spacing_m": 0.02 * LATTICE_FACTORS[1]}))
    assert not np.array_equal(one.tip_m, two.tip_m)  # the lattices do differ
    np.testing.assert_allclose(ens.tip_m, 0.5 * (one.tip_m + two.tip_m), rtol=0, atol=1e-15)
    np.testing.assert_allclose(ens.width_m, 0.5 * (one.width_m + two.width_m), rtol=0, atol=1e-15)
    s = ens.deposit_s_m
    np.testing.assert_allclose(ens.deposit_h_m, 0.5 * (deposit_on(one, s) + deposit_on(two, s)), atol=1e-15)
    assert ens.particle_width_m == pytest.approx(0.5 * (one.particle_width_m + two.particle_width_m), abs=1e-15)


def test_the_particles_extent_lies_inside_the_box_at_the_start_and_inside_the_width_after(case):
    """particle_width_m, the y-range of the final particles: just after the release the lattice's rows fill
    the 15 cm box less part of a spacing; the mass leaving the box does not narrow, and the 1 mm contour lies
    outside its outermost particles."""
    early = run_model(case.replace(numerics={"end_time_s": 0.002}, output={"interval_s": 0.002}))
    assert 0.15 - 0.02 < early.particle_width_m < 0.15
    late = run_model(case)
    assert early.particle_width_m <= late.particle_width_m < late.width_m[-1]


def test_member_count_is_checked(case):
    with pytest.raises(ValueError, match="members"):
        run_ensemble(case, [], len(LATTICE_FACTORS) + 1)


def test_deposit_grid_covers_every_run():
    g = deposit_grid(np.array([0.1, 0.2]), np.array([-0.05, 0.15]))
    assert g[0] == pytest.approx(-0.05) and g[-1] == pytest.approx(0.2)
    assert np.allclose(np.diff(g), g[1] - g[0])
    run = ModelRun(np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1), np.array([0.0, 1.0]), np.array([2.0, 4.0]), 0.5)
    np.testing.assert_allclose(deposit_on(run, np.array([-1.0, 0.5, 2.0])), [0.0, 3.0, 0.0])


def test_chi2_with_a_systematic_profile_is_the_full_covariance_form():
    """chi2 with sigma_num[kind + ':systematic'] = g equals r' (D + g g')^-1 r computed by dense algebra,
    and a misfit shaped like g costs far less than the same size of misfit with another shape."""
    from pysph2d.compare import SYSTEMATIC, chi2
    from pysph2d.measurements import MeasurementSet, Observable

    t = np.linspace(0.0, 1.0, 9)
    g = 0.01 * (0.5 + t)
    s = np.full(t.size, 0.003)
    mk = lambda v: MeasurementSet("m", "", {}, {}, (Observable("tip", "f", t, v, s),), None)  # type: ignore[arg-type]  # noqa: E731
    run = ModelRun(t, 0 * t, 0 * t, 0 * t, np.array([0.0, 1.0]), np.zeros(2), 0.86)
    for value in (2.0 * g, 0.02 * np.cos(7 * t)):
        got = chi2(run, mk(value), 0.0, {"tip": np.full(t.size, 0.002), "tip" + SYSTEMATIC: g})
        cov = np.diag(s**2 + 0.002**2) + np.outer(g, g)
        assert got == pytest.approx(float(value @ np.linalg.solve(cov, value)), rel=1e-10)
    # two profiles, as the diagnosis carries with three levels or more (convergence.richardson): S = D + G'G
    G = np.array([g, 0.004 * np.sin(3.0 * t)])
    value = 0.02 * np.cos(7 * t) + g
    got = chi2(run, mk(value), 0.0, {"tip": np.full(t.size, 0.002), "tip" + SYSTEMATIC: G})
    cov = np.diag(s**2 + 0.002**2) + G.T @ G
    assert got == pytest.approx(float(value @ np.linalg.solve(cov, value)), rel=1e-10)
    shaped = chi2(run, mk(2.0 * g), 0.0, {"tip" + SYSTEMATIC: g})
    other = chi2(run, mk(np.linalg.norm(2.0 * g) / 3.0 * np.cos(7 * t)), 0.0, {"tip" + SYSTEMATIC: g})
    assert shaped < 0.1 * other


def test_a_phase_with_one_measured_point_is_not_named_as_where_it_fails():
    """The width at t = 0 alone (the release's kernel-smoothed edge) is no bias "during acceleration": a
    phase needs MIN_SPLIT_POINTS points before where_it_fails may name it."""
    from pysph2d.compare import MIN_SPLIT_POINTS, observable_metrics, where_it_fails
    from pysph2d.measurements import MeasurementSet, Observable

    t = np.linspace(0.0, 2.0, 21)
    speed = np.where(t < 0.05, 1.0 + t, np.maximum(1.0 - t, 0.0))  # peak at t = 0.05 s: one frame before it
    run = ModelRun(t, 0.4 * np.minimum(t, 1.0), np.full(t.size, 0.2), speed, np.array([0.0, 1.0]), np.zeros(2), 0.86)
    measured = np.full(t.size, 0.2)
    measured[0] = 0.175  # the model 2.5 cm wider at t = 0 only
    measured[1:] -= 0.003  # and 3 mm wider after it
    obs = Observable("width", "w.csv", t, measured, np.full(t.size, 0.003))
    mset = MeasurementSet("m", "", {}, {}, (obs,), None)  # type: ignore[arg-type]
    m = observable_metrics(run, mset, obs, 0.0)
    assert MIN_SPLIT_POINTS == 2 and "acceleration" not in m.by_phase and "deceleration" in m.by_phase
    assert "acceleration" not in where_it_fails([m])


def test_an_observable_with_one_point_is_still_in_the_sentence():
    """A deposit set of one point said "no observable to compare." and a one-point tip beside a width
    was left out of the sentence (no phase or zone held two points): its points as a whole are named."""
    from pysph2d.compare import observable_metrics, where_it_fails
    from pysph2d.measurements import MeasurementSet, Observable

    t = np.linspace(0.0, 2.0, 21)
    run = ModelRun(t, 0.4 * np.minimum(t, 1.0), np.full(t.size, 0.2), np.maximum(1.0 - t, 0.0),
                   np.array([0.0, 2.0]), np.full(2, 0.01), 0.86)  # fmt: skip
    dep = Observable("deposit", "d.csv", np.array([1.0]), np.array([0.022]), np.array([0.001]))
    tip = Observable("tip", "t.csv", np.array([2.0]), np.array([0.9]), np.array([0.01]))
    mset = MeasurementSet("m", "", {}, {}, (dep, tip), None)  # type: ignore[arg-type]
    sentence = where_it_fails([observable_metrics(run, mset, o, 0.0) for o in (dep, tip)])
    assert "deposit thickness is 1.2 cm thinner at its one measured point" in sentence
    assert "tip is 50 cm behind at its one measured point (final tip off by 50 cm" in sentence


@pytest.fixture(scope="module", autouse=True)
def _one_thread(one_thread):
    """Many tiny runs: OpenMP threads only cost time here (conftest.one_thread)."""


def test_compare_paper_set_shows_the_gap(tmp_path):
    """The paper-parameter model against the paper's A-W=67 % values: the final tip error is reported."""
    mset = load_measurements(PAPER_SET)
    comp = compare(mset, case=model_case(mset, 0.01))
    tip = next(m for m in comp.metrics if m.kind == "tip")
    final_model = float(predict(comp.run, mset.observable("tip"), comp.t0_s)[-1])
    assert tip.final_error_m == pytest.approx(final_model - 0.772, abs=1e-12)
    assert final_model < 0.772 - 0.3  # the paper-parameter model stops far short (theory.md section 0)
    assert "tip" in comp.sentence and "final tip" in comp.sentence


def test_a_run_whose_tip_has_not_settled_says_so():
    """A deposit compared while the modelled flow still moved had no warning (a slow mud's tip went on
    from 0.47 m at 2.5 s to 0.86 m): moving_note says so; a settled tip, or a failed run, gets none."""
    t = np.array([0.0, 0.05, 0.1, 0.15])
    nan = np.array([np.nan])

    def run(tip):
        z = np.zeros(4)
        return ModelRun(t, np.array(tip), z, z, nan, nan, 1.0)

    note = run([0.0, 0.1, 0.2, 0.3]).moving_note()
    assert note is not None and "still moving at the end of the run (t = 0.15 s, 100 mm" in note
    assert run([0.0, 0.1, 0.2, 0.2]).moving_note() is None
    assert ModelRun(t, np.array([0.0, 0.1, 0.2, 0.3]), t, t, nan, nan, 1.0, failed="x").moving_note() is None


def test_the_measured_stop_time_is_not_the_end_of_a_noisy_record():
    """A tip that stops at 1 s, measured with 5 mm noise to 3 s: with a one-sigma band the noise alone left
    it and the measured stop was the record's end (a stop-time error of about -2 s for a model equal to the
    truth). With the 3 sqrt(2) sigma band, both judged alike, the error is a frame or two at most."""
    from pysph2d.compare import observable_metrics
    from pysph2d.measurements import MeasurementSet, Observable

    t = np.linspace(0.0, 3.0, 61)
    truth = 0.5 * np.minimum(t, 1.0)
    run = ModelRun(t, truth, np.full(t.size, 0.2), np.ones(t.size), np.array([0.0, 1.0]), np.zeros(2), 0.86)
    noisy = truth + np.random.default_rng(5).normal(0.0, 0.005, t.size)
    obs = Observable("tip", "tip.csv", t, noisy, np.full(t.size, 0.005))
    mset = MeasurementSet("m", "", {}, {}, (obs,), None)  # type: ignore[arg-type]
    assert abs(observable_metrics(run, mset, obs, 0.0).stop_time_error_s) <= 0.1


def test_a_plugin_that_raises_in_a_step_is_an_error_not_a_failed_run(case, tmp_path):
    """run_model turned every SimulationError into a failed run, so a plug-in whose hook raised in every
    run came out of `pysph2d diagnose` as a candidate that explains nothing ("none", exit 0): its bug is
    now raised (exit 3), while a model run that fails at its parameters is still a failed run."""
    from pysph2d.effects import load_plugin, make_effect
    from pysph2d.errors import SimulationError

    path = tmp_path / "raises_late.py"
    path.write_text(
        "from pysph2d.effects import Effect, Param\n"
        "class RaisesLate(Effect):\n"
        "    name = 'raises_late'\n"
        "    params = (Param('a', '', 0.0, 1.0, 0.0, probe=0.5),)\n"
        "    def before_step(self, sim, t_s, dt_s):\n"
        "        if t_s > 0.05:\n"
        "            raise RuntimeError('boom')\n"
    )
    load_plugin(path)
    with pytest.raises(SimulationError, match=r"^plug-in raises_late: before_step raised RuntimeError: boom \(at t = "):
        run_model(case, [make_effect("raises_late", a=0.5)])


def test_times_beyond_a_lab_test_get_a_note(tmp_path: Path) -> None:
    """Milliseconds in a time_s column were read as seconds without a word: a 2 s test became a 2000 s model
    run on the flume. The note says so (and names time_ms); the same file named time_ms gets none."""
    from pysph2d.compare import time_note

    mat = "[material]\ndensity = 1600.0\nyield_stress = 30.0\nviscosity = 0.05\n"
    (tmp_path / "m.toml").write_text(f'name = "t"\n{mat}[[observable]]\nkind = "tip"\nfile = "tip.csv"\n')
    for header, expect in (("time_s", "times reach 2000 s on the laboratory flume"), ("time_ms", None)):
        (tmp_path / "tip.csv").write_text(f"{header},value_m,sigma_m\n0,0,0.003\n1000,0.5,0.003\n2000,0.8,0.003\n")
        note = time_note(load_measurements(tmp_path / "m.toml"))
        assert (note is None) if expect is None else (expect in note and "time_ms" in note)


def test_a_deposit_says_how_much_of_the_measured_material_the_model_holds():
    """A deposit half as thick everywhere is also one holding half the material (a mass gained or lost on the
    way, e.g. bed entrainment): the metrics give model/measured area under the profile over the measured
    stations, and the sentence says it; one station has no area."""
    from pysph2d.compare import observable_metrics, where_it_fails
    from pysph2d.measurements import MeasurementSet, Observable

    t = np.linspace(0.0, 2.0, 21)
    s = np.linspace(0.0, 1.0, 101)
    run = ModelRun(t, np.minimum(t, 1.0), np.full(t.size, 0.2), np.maximum(1.0 - t, 0.0), s, 0.002 * (1.0 - s), 0.5)
    stations = np.linspace(0.1, 0.9, 9)
    dep = Observable("deposit", "d.csv", stations, 0.004 * (1.0 - stations), np.full(9, 0.001))
    mset = MeasurementSet("m", "", {}, {}, (dep,), None)  # type: ignore[arg-type]
    m = observable_metrics(run, mset, dep, 0.0)
    assert m.content_ratio == pytest.approx(0.5, rel=1e-12)
    assert "holds 50 % of the measured deposit" in where_it_fails([m])
    one = Observable("deposit", "d.csv", stations[:1], np.array([0.004]), np.array([0.001]))
    single = observable_metrics(run, MeasurementSet("m", "", {}, {}, (one,), None), one, 0.0)  # type: ignore[arg-type]
    assert np.isnan(single.content_ratio) and "holds" not in where_it_fails([single])


def test_a_set_without_a_time_series_fits_no_time_origin():
    """A deposit does not depend on the time origin, so the chi2 of a deposit-only set is flat in t0 and
    best_t0 reported the first grid point, t0 = -0.05 s, as if fitted; it is 0 there, and the same flat
    chi2. With a tip beside the deposit t0 is fitted (here the shift the made-up tip asks for, +0.02 s)."""
    from pysph2d.compare import best_t0, chi2, fits_time_origin
    from pysph2d.measurements import MeasurementSet, Observable

    s = np.linspace(0.1, 1.0, 10)
    t = np.linspace(0.0, 2.0, 41)
    run = ModelRun(t, 0.4 * t, 0.2 + 0 * t, 0 * t, s, 0.01 + 0.0 * s, 0.86)
    dep = Observable("deposit", "d.csv", s, np.full(s.size, 0.011), np.full(s.size, 0.001))
    tip = Observable("tip", "t.csv", t, 0.4 * (t - 0.02), np.full(t.size, 0.003))
    alone = MeasurementSet("m", "", {}, {}, (dep,), None)  # type: ignore[arg-type]
    assert alone.time_origin_uncertainty_s == 0.05 and not fits_time_origin(alone)
    assert best_t0(run, alone) == (0.0, pytest.approx(chi2(run, alone, 0.0)))
    both = MeasurementSet("m", "", {}, {}, (dep, tip), None)  # type: ignore[arg-type]
    assert fits_time_origin(both)
    assert best_t0(run, both)[0] == pytest.approx(0.02, abs=1e-3)
    fixed = MeasurementSet("m", "", {}, {}, (dep, tip), None, time_origin_uncertainty_s=0.0)  # type: ignore[arg-type]
    assert not fits_time_origin(fixed) and best_t0(run, fixed)[0] == 0.0
