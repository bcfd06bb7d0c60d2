"""pysph2d.diagnose.numerical: the numerical-error model (levels, probes, sigma, corrections), the search ranges."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from pysph2d.compare import ModelRun, deposit_on
from pysph2d.diagnose import NumericalError, probe_points, search_params
from pysph2d.diagnose.numerical import SIGMA_FLOOR, local_sigma
from pysph2d.effects import REGISTRY
from pysph2d.measurements import PAPER_SET, load_measurements
from tests.diagnose.helpers import _set


@pytest.fixture(scope="module", autouse=True)
def _one_thread(one_thread):
    """Many tiny runs: OpenMP threads only cost time here (conftest.one_thread)."""


def test_probe_points_double_and_clip():
    params = lambda name: REGISTRY[name].params  # noqa: E731
    assert [t for t, _ in probe_points(params("coulomb_friction"))] == [1.0, 2.0]
    assert [v["phi_deg"] for _, v in probe_points(params("coulomb_friction"))] == [5.0, 10.0]
    (t1, v1), (t2, v2) = probe_points(params("bed_slip"))  # off 1, probe 0.5: 0 clipped to 0.05
    assert (t1, v1["ratio"]) == (1.0, 0.5) and v2["ratio"] == 0.05 and t2 == pytest.approx(1.9)


def test_a_signed_parameter_is_probed_on_both_sides():
    """Off inside the bounds (a tilt, an offset of unknown sign): the probes at t = 1, 2 on the probe's side
    and, mirrored, at t = -1, -2 the same fraction of the way to the other bound. Before, only the probe's
    side was probed (and searched), so an effect of the other sign was invisible."""
    from pysph2d.effects import Param

    p = Param("beta_deg", "deg", -5.0, 2.5, 0.0, probe=1.0)
    assert p.signed and p.far == 2.5 and p.other_bound == -5.0
    points = probe_points((p,))
    assert [t for t, _ in points] == [1.0, 2.0, -1.0, -2.0]
    assert [v["beta_deg"] for _, v in points] == [1.0, 2.0, -2.0, -4.0]  # 0.4 of the way to either bound
    one_sided = Param("phi_deg", "deg", 0.0, 30.0, 0.0, probe=5.0)
    assert not one_sided.signed and one_sided.other_bound == 0.0
    assert [t for t, _ in probe_points((one_sided,))] == [1.0, 2.0]


def test_a_signed_parameter_narrowed_to_its_probes_other_side_is_probed_there():
    """effective_bounds may leave a signed parameter only the side away from its probe ([-5, 5], probe +1,
    narrowed to [-4, 0]): the probe moves to that side, the same fraction of the way to its bound (-0.8), so
    the candidate is still probed where it acts. It was moved to off: no probe at all."""
    from pysph2d.effects import Effect, Param, register

    class Narrowed(Effect):
        name = "narrowed_signed"
        params = (Param("a", "", -5.0, 5.0, 0.0, probe=1.0),)

        @classmethod
        def effective_bounds(cls, material):
            return {"a": (-4.0, 0.0)}

    register(Narrowed)
    try:
        (a,) = search_params("narrowed_signed", load_measurements(PAPER_SET))
    finally:
        REGISTRY.pop("narrowed_signed", None)
    assert (a.lower, a.upper, a.off) == (-4.0, 0.0, 0.0) and not a.signed
    assert a.probe == pytest.approx(-0.8)
    assert [v["a"] for _, v in probe_points((a,))] == pytest.approx([-0.8, -1.6])


def test_the_error_on_a_signed_parameters_other_side_comes_from_its_own_probes():
    """error_at interpolates between the nominal (t = 0) and the probes of the side the value is on, and
    holds the last one beyond; the mirrored probes are not mixed with the probe side's."""
    t = np.linspace(0.0, 1.0, 5)

    def run(c: float) -> ModelRun:
        return ModelRun(t, c * t, np.full(5, 0.02), t, np.array([0.0, 0.5]), np.array([0.001, 0.001]), 0.5)

    axes = {"b": (0.0, 1.0, -2.0)}  # off 0, probe +1, mirror -2
    num = NumericalError({}, run(0.1), {"fx": ([run(0.3), run(0.5), run(-0.1), run(-0.3)], [1.0, 2.0, -1.0, -2.0],
                                               axes)})  # fmt: skip
    err = lambda b: num.error_at("fx", {"b": b}).tip_m  # noqa: E731
    np.testing.assert_allclose(err(0.5), 0.2 * t, atol=1e-15)  # half-way to the probe: (0.1 + 0.3) / 2
    np.testing.assert_allclose(err(-1.0), 0.0 * t, atol=1e-15)  # half-way to the mirror (-2): (0.1 - 0.1) / 2
    np.testing.assert_allclose(err(-2.0), -0.1 * t, atol=1e-15)  # at the mirror
    np.testing.assert_allclose(err(-3.0), -0.2 * t, atol=1e-15)  # between the mirrored probes (t = -1.5)
    np.testing.assert_allclose(err(-9.0), -0.3 * t, atol=1e-15)  # held at the last
    np.testing.assert_allclose(err(0.0), 0.1 * t, atol=1e-15)  # off: the nominal


def _hb_yield_pa(n: float, tau_pa: float, mu_pa_s: float) -> float:
    """tau_y of the HB curve through both FANN points of a Bingham fit (theory.md 2.5), by hand."""
    t511, t1022 = tau_pa + 511.0 * mu_pa_s, tau_pa + 1022.0 * mu_pa_s
    return t511 - (t1022 - t511) / (2.0**n - 1.0)


def test_search_params_narrow_herschel_bulkley_to_where_it_acts():
    mset = load_measurements(_set("hidden_herschel_bulkley"))  # 18 Pa, 0.04 Pa s, +-10 %
    (n,) = search_params("herschel_bulkley", mset)
    tau, mu = 18.0 * 1.1, 0.04 * 0.9  # the corner with the smallest n_min
    assert abs(_hb_yield_pa(n.lower, tau, mu)) < 1e-6  # tau_y reaches 0 at the new bound
    assert _hb_yield_pa(n.lower + 0.01, tau, mu) > 0.0
    assert 0.55 < n.lower < 0.6 and n.upper == 1.0 and n.off == 1.0
    assert n.probe == pytest.approx(1.0 - 0.4 * (1.0 - n.lower) / 0.7)  # same fraction of the way as 0.6 of [0.3, 1]
    assert search_params("coulomb_friction", mset) == REGISTRY["coulomb_friction"].params
    paper = load_measurements(PAPER_SET)  # a stiff mud: n_min below the 0.3 bound
    (n_paper,) = search_params("herschel_bulkley", paper)
    assert (n_paper.lower, n_paper.probe) == (0.3, 0.6)


def test_local_sigma_smooths_and_floors():
    var = np.zeros(20)
    var[10] = 5.0 * 1e-4
    sig = local_sigma(var)
    assert sig.shape == var.shape
    pooled = np.sqrt(np.mean(var))
    assert np.all(sig >= SIGMA_FLOOR * pooled - 1e-15)  # floored
    assert sig[10] == pytest.approx(np.sqrt(1e-4))  # a 5-sample moving average
    assert sig[8] == pytest.approx(sig[12]) and sig[0] == pytest.approx(SIGMA_FLOOR * pooled)


def test_numerical_error_correction_removes_the_mean():
    t = np.linspace(0.0, 1.0, 5)
    mean = ModelRun(t, 0.1 * t, np.full(5, 0.02), t, np.array([0.0, 0.5]), np.array([0.001, 0.001]), 0.5)
    run = ModelRun(t, 0.5 * t, np.full(5, 0.3), t, np.array([0.0, 0.25, 0.5]), np.array([0.003, 0.0005, 0.0]), 0.5)
    fixed = NumericalError({}, mean).correct(run)
    probe = ModelRun(t, 0.3 * t, np.full(5, 0.04), t, np.array([0.0, 0.5]), np.array([0.001, 0.001]), 0.5)
    far = ModelRun(t, 0.5 * t, np.full(5, 0.04), t, np.array([0.0, 0.5]), np.array([0.001, 0.001]), 0.5)
    num = NumericalError({}, mean, {"fx": ([probe, far], [1.0, 2.0], {"p": (0.0, 2.0, 0.0)})})
    np.testing.assert_allclose(num.correct(run, "fx", {"p": 1.0}).tip_m, 0.3 * t)  # half-way: 0.2 t
    np.testing.assert_allclose(num.correct(run, "fx", {"p": 2.0}).tip_m, 0.2 * t)  # at the probe
    np.testing.assert_allclose(num.correct(run, "fx", {"p": 3.0}).tip_m, 0.1 * t)  # between the probes
    np.testing.assert_allclose(num.correct(run, "fx", {"p": 9.0}).tip_m, 0.0 * t)  # held at the last
    np.testing.assert_allclose(num.correct(run, "fx", {"p": 0.0}).tip_m, 0.4 * t)  # off: the nominal
    np.testing.assert_allclose(num.correct(run, "other", {"p": 1.0}).tip_m, 0.4 * t)
    np.testing.assert_allclose(fixed.tip_m, 0.4 * t)
    np.testing.assert_allclose(fixed.width_m, 0.28)
    np.testing.assert_allclose(deposit_on(fixed, np.array([0.0, 0.25, 0.5])), [0.002, 0.0, 0.0])  # kept >= 0
    assert NumericalError({}).correct(run) is run


def test_point_error_and_the_continuum_at_a_point_use_their_own_levels():
    """The iterated error model at a fitted point: the guide correction is the point's guide level plus the
    nominal's gap from that level to the limit, the judged run the point's judge level plus the gap from
    that one. With levels f(i) = L + c i (formula data, not a model run) and gaps of the same law, the
    guide's error of the model at i is c i exactly and the judged run is L exactly."""
    from pysph2d.diagnose.numerical import continuum_at_point, guide_spacing, iterates, judge_spacing, point_error
    from pysph2d.diagnose.settings import FitSettings

    st = FitSettings(particle_spacing_m=0.01, continuum_levels=4, ensemble=1)
    # not the 0.625 mm level: that one runs at the nominal only
    assert (judge_spacing(st), guide_spacing(st)) == pytest.approx((0.00125, 0.0025))
    assert iterates(st) and not iterates(replace(st, continuum_levels=2)) and not iterates(replace(st, iterate_top=0))
    t = np.linspace(0.0, 2.0, 41)
    s = np.linspace(0.0, 1.0, 401)

    def level(i: float) -> ModelRun:
        return ModelRun(t, 0.9 * t / 2 + 3.0 * i, 0.3 + 0 * t + 2.0 * i, 0 * t, s, 0.004 + 0 * s + 0.1 * i, 0.86)

    limit = level(0.0)
    num = NumericalError({"tip": np.zeros(3)}, None, {}, limit.minus(level(0.00125)), {}, limit.minus(level(0.0025)))
    e = point_error([level(0.0025), level(0.01)], st, num)
    assert e is not None and e.nominal is not None and e.probes == {}
    assert np.allclose(e.nominal.tip_m, 3.0 * 0.01, atol=1e-12)
    assert np.allclose(e.nominal.width_m, 2.0 * 0.01, atol=1e-12)
    corrected = e.correct(level(0.01))  # the model at i, corrected: the limit
    assert np.allclose(corrected.tip_m, 0.9 * t / 2, atol=1e-12)
    judged = continuum_at_point([level(0.00125)], num)
    assert judged is not None
    assert np.allclose(judged.tip_m, limit.tip_m, atol=1e-12) and np.allclose(judged.width_m, limit.width_m)
    assert np.allclose(deposit_on(judged, s), 0.004, atol=1e-12)
    failed = ModelRun(t, t, t, t, s, s, 0.86, failed="unstable")
    assert point_error([failed, level(0.01)], st, num) is None
    assert continuum_at_point([failed], num) is None
    assert point_error([level(0.0025), level(0.01)], st, NumericalError({}, None, {})) is None
    assert continuum_at_point([level(0.00125)], NumericalError({}, None, {})) is None


def test_the_probes_guide_shape_keeps_the_errors_change_along_the_parameter_shifted_to_the_point():
    """guide_shape "probes": the candidate's guide correction is its interpolated error model moved by one run,
    so that at the fitted point it is the point's own error (formula data: tip errors 0.4 t at off, 0.2 t at
    the probe, the point's own error 0.5 t at p = 1, half-way): the shift is +0.2 t everywhere; "flat" holds
    0.5 t at every p, as does the base (no probes of its own)."""
    from pysph2d.diagnose.numerical import point_error
    from pysph2d.diagnose.settings import FitSettings

    st = FitSettings(particle_spacing_m=0.01, continuum_levels=4, ensemble=1, guide_shape="probes")
    t = np.linspace(0.0, 2.0, 41)
    s = np.linspace(0.0, 1.0, 401)

    def run(tip: np.ndarray) -> ModelRun:
        return ModelRun(t, tip, 0.3 + 0 * t, 0 * t, s, 0.004 + 0 * s, 0.86)

    zero = run(0 * t)
    axes = {"p": (0.0, 2.0, 0.0)}
    num = NumericalError({"tip": np.zeros(3)}, run(0.4 * t), {"fx": ([run(0.2 * t)], [1.0], axes)}, zero, {}, zero)
    guide, model = run(0 * t), run(0.5 * t)  # the point's own error: model at i minus its guide level, 0.5 t
    e = point_error([guide, model], st, num, "fx", {"p": 1.0})
    assert e is not None
    at = {p: e.error_at("fx", {"p": p}) for p in (0.0, 1.0, 2.0)}
    np.testing.assert_allclose(at[1.0].tip_m, 0.5 * t, atol=1e-12)  # its own error at the point
    np.testing.assert_allclose(at[0.0].tip_m, 0.6 * t, atol=1e-12)  # off: the nominal's 0.4 t, shifted
    np.testing.assert_allclose(at[2.0].tip_m, 0.4 * t, atol=1e-12)  # the probe's 0.2 t, shifted
    flat = point_error([guide, model], replace(st, guide_shape="flat"), num, "fx", {"p": 1.0})
    base = point_error([guide, model], st, num)
    for other in (flat, base):
        assert other is not None and other.probes == {}
        np.testing.assert_allclose(other.error_at("fx", {"p": 2.0}).tip_m, 0.5 * t, atol=1e-12)


def test_a_probes_error_is_its_own_run_at_the_guide_level_plus_the_nominal_gap(monkeypatch):
    """numerical_error on formula levels (not model runs): nominal f(i) = L + c i, a probe's g(i) = L' + c' i.
    The probe's error is g(i) - g(i/4) - (L - f(i/4)) = 3/4 c' i + 1/4 c i: the probe's own error from i to
    i/4 and the nominal's below; exact (c' i) when the two error constants agree."""
    from pysph2d.diagnose import numerical
    from pysph2d.diagnose.settings import FitSettings

    t = np.linspace(0.0, 2.0, 41)
    s = np.linspace(0.0, 1.0, 401)

    def law(c_tip: float, limit_tip: float):
        return lambda i: ModelRun(t, limit_tip * t + c_tip * i, 0.3 + 2.0 * i + 0 * t, 0 * t, s, 0.004 + 0 * s, 0.86)

    nominal, probe = law(3.0, 0.45), law(5.0, 0.5)

    def fake_tasks(pool, calls):
        out = []
        for fn, a in calls:
            if fn is numerical._member_task:
                out.append(nominal(a[2]))
            else:
                out.append({"diff": probe(a[3]).minus(probe(a[4]))})
        return out

    monkeypatch.setattr(numerical, "run_tasks", fake_tasks)
    path = _set("control_none")
    mset = load_measurements(path)
    st = FitSettings(continuum_levels=4, ensemble=1, finest_ensemble=1)
    num, info = numerical.numerical_error(path, mset, ["coulomb_friction"], st, ())
    errs, ts, _ = num.probes["coulomb_friction"]
    i = st.particle_spacing_m
    assert len(errs) == 2 and ts[0] == 1.0
    for e in errs:
        np.testing.assert_allclose(e.tip_m, 0.75 * 5.0 * i + 0.25 * 3.0 * i, atol=1e-12)
    np.testing.assert_allclose(num.nominal.tip_m, 3.0 * i, atol=1e-12)  # the nominal: model minus the limit
    assert info["per_observable"]["tip"]["observed_order"] == pytest.approx(1.0)  # linear levels: first order
    quick = FitSettings(continuum_levels=2, ensemble=1, finest_ensemble=1)
    qnum, _ = numerical.numerical_error(path, mset, ["coulomb_friction"], quick, ())
    # --quick: the two-level change 2 (g(i) - g(i/2)) - 2 (f(i) - f(i/2)) on the nominal error
    np.testing.assert_allclose(qnum.probes["coulomb_friction"][0][0].tip_m, 3.0 * i + (5.0 - 3.0) * i, atol=1e-12)


def test_levels_have_their_own_lattice_counts():
    """The finest level runs finest_ensemble lattices, the others ensemble; the runs are grouped back
    by level in the order they were made."""
    from pysph2d.diagnose.numerical import level_calls, level_members, level_sizes
    from pysph2d.diagnose.settings import FitSettings

    st = FitSettings(continuum_levels=4, ensemble=3, finest_ensemble=1)
    calls, spacings = level_calls("p", (), st)
    assert spacings == pytest.approx([0.000625, 0.00125, 0.0025, 0.005, 0.01])
    assert level_sizes(st) == [1, 3, 3, 3, 3] and len(calls) == 13
    assert [c[1][2] for c in calls[:2]] == pytest.approx([0.000625, 0.00125])  # finest first
    groups = level_members(list(range(13)), level_sizes(st))
    assert groups[0] == [0] and groups[1] == [1, 2, 3] and groups[-1] == [10, 11, 12]


def test_the_noise_of_a_fit_corrected_at_its_own_point():
    """point_noise2 by hand: members whose tips differ by constant offsets have a known spread per level;
    the finest level's noise is bounded by the second-finest's when it has one lattice, and measured when
    it has more (formula data, not a model run)."""
    from pysph2d.diagnose.numerical import point_noise2
    from pysph2d.diagnose.settings import FitSettings
    from pysph2d.measurements import Observable

    t = np.linspace(0.0, 2.0, 41)
    s = np.linspace(0.0, 1.0, 11)

    def members(offsets: list[float]) -> list[ModelRun]:
        return [ModelRun(t, 0.5 * t + d, 0.3 + 0 * t, 0 * t, s, 0 * s, 0.86) for d in offsets]

    obs = Observable("tip", "tip.csv", t[5:30], 0.5 * t[5:30], np.full(25, 0.003))
    fine = members([0.0, 0.002, 0.004])  # sample standard deviation 2 mm
    st = FitSettings(ensemble=3, finest_ensemble=1, judge_ensemble=3)
    # the judge level's 2 mm over 3 lattices, and the gap: (2/(2-1))^2 x (2^2 / 1 + 2^2 / 3), in mm^2;
    # the 6 mm lattice noise at i does not enter (no run at i is in a judged chi2)
    got = point_noise2([members([0.0]), fine, members([0.0, 0.006, 0.012])], obs, 2.0, st)
    assert np.allclose(got, 1e-6 * (4 / 3 + 4 * (4 + 4 / 3)))
    finest = members([0.0, 0.001, 0.002])  # 1 mm, measured when the finest has three lattices
    got3 = point_noise2([finest, fine], obs, 2.0, FitSettings(ensemble=3, finest_ensemble=3, judge_ensemble=3))
    assert np.allclose(got3, 1e-6 * (4 / 3 + 4 * (1 / 3 + 4 / 3)))
    # five lattices at the judged point: its own term over 5, the gap's (nominal levels, 3 lattices) unchanged
    got5 = point_noise2([finest, fine], obs, 2.0, FitSettings(ensemble=3, finest_ensemble=3, judge_ensemble=5))
    assert np.allclose(got5, 1e-6 * (4 / 5 + 4 * (1 / 3 + 4 / 3)))


def test_a_fitted_point_is_judged_on_its_own_lattice_count():
    """point_calls gives settings.ensemble lattices per spacing by default and `members` when asked (the
    judge level's judge_ensemble), each a distinct member index; the default judges on all five lattices."""
    from pysph2d.compare import LATTICE_FACTORS
    from pysph2d.diagnose.numerical import point_calls
    from pysph2d.diagnose.settings import DEFAULT_SETTINGS, FitSettings

    st = FitSettings(ensemble=3, judge_ensemble=5)
    point = (1.0, 1.0, None, {})
    calls = point_calls("set.toml", (), st, point, [0.0025, 0.01])
    assert [(c[1][2], c[1][3]) for c in calls] == [(d, m) for d in (0.0025, 0.01) for m in range(3)]
    judged = point_calls("set.toml", (), st, point, [0.00125], st.judge_ensemble)
    assert [c[1][3] for c in judged] == [0, 1, 2, 3, 4]
    assert DEFAULT_SETTINGS.judge_ensemble == len(LATTICE_FACTORS)


def test_a_plugins_effective_bounds_that_raises_is_one_line():
    """A plug-in's effective_bounds reading a wrong key (yield_stress for yield_stress_pa) was a KeyError out
    of the diagnosis: exit 70, "internal error". It is a CaseError naming the plug-in and what it gets."""
    from pysph2d.effects import Effect, Param, register
    from pysph2d.errors import CaseError

    class WrongKey(Effect):
        name = "wrong_key_bounds"
        params = (Param("a", "", 0.0, 1.0, 0.0, probe=0.5),)

        @classmethod
        def effective_bounds(cls, material):
            return {"a": (0.0, material["yield_stress"][1])}

    register(WrongKey)
    try:
        with pytest.raises(
            CaseError,
            match=r"^plug-in wrong_key_bounds: effective_bounds raised KeyError: 'yield_stress' "
            r"\(it gets yield_stress_pa, viscosity_pa_s",
        ):
            search_params("wrong_key_bounds", load_measurements(PAPER_SET))
    finally:
        REGISTRY.pop("wrong_key_bounds", None)


def test_a_signed_parameter_without_a_probe_is_refused_before_the_fits():
    """With off inside the bounds and no probe the fit searched [lower, off] and probed the middle of the
    range, i.e. off itself: no error probe. A diagnosis of it asks for the probe, the size of a typical effect."""
    from pysph2d.effects import Effect, Param, register
    from pysph2d.errors import CaseError

    class Signed(Effect):
        name = "signed_no_probe"
        params = (Param("a", "", -1.0, 1.0, 0.0),)

    register(Signed)
    try:
        with pytest.raises(CaseError, match=r"^effect signed_no_probe.a: off value 0 inside \[-1, 1\]: give a probe"):
            search_params("signed_no_probe", load_measurements(PAPER_SET))
    finally:
        REGISTRY.pop("signed_no_probe", None)


def test_the_mirrored_probes_of_a_mixed_effect_are_on_its_other_side():
    """An effect with a signed and a one-sided parameter: its mirrored probes (the signed one at its mirror,
    the other at its probe, both at t = 1, 2) lie at t = -1, -2 of axis_position, where probe_points records
    them, so error_at at such a probe is that probe's own error. The tie went to the probe's side (+1, +2):
    the mirrored runs were never used and the other side got the probe side's error."""
    from pysph2d.diagnose.numerical import axis_position, mirror_value, probe_value
    from pysph2d.effects import Param

    params = (Param("a", "deg", -3.0, 3.0, 0.0, probe=1.0), Param("b", "", 0.0, 1.0, 0.0, probe=0.25))
    axes = {p.name: (p.off, probe_value(p), mirror_value(p)) for p in params}
    points = probe_points(params)
    assert [t for t, _ in points] == [1.0, 2.0, -1.0, -2.0]
    assert [axis_position(axes, v) for _, v in points] == [1.0, 2.0, -1.0, -2.0]
    assert axis_position(axes, {"a": 0.0, "b": 0.25}) == 1.0  # the signed one at off: the probe's side
    assert axis_position(axes, {"a": -0.5, "b": 0.25}) == 1.0  # the one-sided one farther along
    assert axis_position(axes, {"a": -2.0, "b": 0.25}) == -2.0  # the signed one farther along
