"""Effects: the registry's contract, each built-in's physics, the plug-in loader and the CLI syntax."""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from pysph2d.case import load_case
from pysph2d.effects import (
    BUILT_IN,
    FANN_RATES_S,
    REGISTRY,
    Effect,
    Param,
    ParticleState,
    hb_through_fann,
    load_plugin,
    make_effect,
    parse_effect_args,
    register,
    run_before_step,
    run_setup,
)
from pysph2d.errors import CaseError
from pysph2d.measurements import DEFAULT_CASE
from pysph2d.solver import prepare, simulate

ROOT = Path(__file__).resolve().parents[1]
PLUGIN = ROOT / "examples" / "plugins" / "cross_slope_tilt.py"
REQUIRED = ("coulomb_friction", "gate_release", "turbulent_drag", "bed_slip", "herschel_bulkley")


@pytest.fixture(scope="module", autouse=True)
def _one_thread(one_thread):
    """Many tiny runs: OpenMP threads only cost time here (conftest.one_thread)."""


@pytest.fixture(scope="module")
def small_flume():
    """The paper's flume at i = 2 cm, a mobile mud, 0.8 s: about 50 particles, a fraction of a second."""
    return load_case(DEFAULT_CASE).replace(
        numerics={"particle_spacing_m": 0.02, "end_time_s": 0.8},
        material={"yield_stress_pa": 25.0, "viscosity_pa_s": 0.05},
    )


def test_required_names_are_registered():
    for name in REQUIRED:
        assert name in BUILT_IN
    for name in BUILT_IN:
        cls = REGISTRY[name]
        assert cls.params and all(p.lower <= p.off <= p.upper for p in cls.params)
        for p in cls.params:  # units in key names: phi_deg is in deg, rate_per_m in 1/m, ratio has none
            assert isinstance(p.unit, str), (name, p.name)
            assert p.unit == "" or p.name.endswith("_" + p.unit.replace("1/", "per_").replace("/", "_")), (name, p.name)


@pytest.mark.parametrize("name", BUILT_IN)
def test_off_value_reproduces_the_base_model(small_flume, name):
    base = simulate(small_flume)
    off = simulate(small_flume, effects=[make_effect(name)])
    assert make_effect(name).is_off
    np.testing.assert_array_equal(base.series["tip_m"], off.series["tip_m"][: base.series["tip_m"].size])


@pytest.mark.parametrize(
    "name, value, sign, time_s",
    [
        ("coulomb_friction", 8.0, -1, 0.5),
        ("turbulent_drag", 0.005, -1, 0.5),
        ("herschel_bulkley", 0.7, +1, 0.8),
        ("gate_release", 0.4, -1, 0.3),
        ("deposition", 1.5, -1, 0.5),
    ],
)
def test_effect_moves_the_tip_the_expected_way(small_flume, name, value, sign, time_s):
    """theory.md section 6: friction, drag, deposition shorten the tip, a slow gate delays it early,
    shear thinning (a lower true yield stress) lengthens it late."""
    base = simulate(small_flume)
    param = REGISTRY[name].params[0].name
    on = simulate(small_flume, effects=[make_effect(name, **{param: value})])
    k = int(np.argmin(np.abs(base.series["time_s"] - time_s)))
    assert sign * (on.series["tip_m"][k] - base.series["tip_m"][k]) > 0.01


def _state(n: int = 4, x: np.ndarray | None = None) -> ParticleState:
    """A ParticleState of n particles of a 100 Pa, 0.05 Pa s mud, on a terrain with a slope break at 0.5 m."""
    x = np.linspace(0, 1, n) if x is None else x
    z = np.zeros(n)
    material = {"tau_y": np.full(n, 100.0), "consistency": np.full(n, 0.05), "hb_n": np.ones(n)}
    return ParticleState.create(
        SimpleNamespace(),
        SimpleNamespace(slope_break_x_m=0.5),
        SimpleNamespace(),
        x,
        z.copy(),
        z.copy(),
        z.copy(),
        np.ones(n),
        np.ones(n),
        z.copy(),
        z.copy(),
        material,
    )


def _composed(state: ParticleState, effects: list[Effect]) -> dict[str, np.ndarray]:
    """The rheology arrays of one step with these effects (hooks called as the solver calls them)."""
    rheo = {k: np.zeros(state.n) for k in ("tau_y", "consistency", "hb_n", "tan_phi", "xi_inv")}
    run_setup(state, effects)
    run_before_step(state, effects, rheo, np.zeros(state.n), np.zeros(state.n), 0.1, 1e-3)
    return rheo


def test_herschel_bulkley_keeps_both_fann_points():
    r = _composed(_state(), [make_effect("herschel_bulkley", n=0.5)])
    for rate in FANN_RATES_S:
        hb = r["tau_y"] + r["consistency"] * rate**0.5
        assert hb == pytest.approx(100.0 + 0.05 * rate, rel=1e-12)
    assert np.all(r["hb_n"] == 0.5) and np.all(r["tau_y"] < 100.0)


def test_bed_slip_only_on_the_plane():
    r = _composed(_state(x=np.array([0.2, 0.4, 0.6, 0.8])), [make_effect("bed_slip", ratio=0.3)])
    np.testing.assert_allclose(r["tau_y"], [100.0, 100.0, 30.0, 30.0])


def test_coulomb_and_drag_set_their_arrays():
    r = _composed(
        _state(), [make_effect("coulomb_friction", phi_deg=10.0), make_effect("turbulent_drag", inv_xi_s2_m=0.002)]
    )
    assert np.allclose(r["tan_phi"], math.tan(math.radians(10.0)))
    assert np.allclose(r["xi_inv"], 0.002)


class _AddedStress(Effect):
    """A test effect: an extra basal yield stress of 7 Pa on the particles with x < 0.5 m."""

    name = "added_stress"

    def before_step(self, sim: ParticleState, t_s: float, dt_s: float) -> None:
        sim.tau_y_added[sim.x < 0.5] += 7.0


def test_composition_is_independent_of_the_order():
    """The rule of docs/plugins.md: law (here Herschel-Bulkley from the material) x factors + added
    terms; sums of friction and drag terms. Every order of six effects gives the same arrays, and
    they are the rule's own arithmetic (the yield stress of HB, x 0.3 and x ageing on the plane, + 7 Pa)."""
    from pysph2d.synthetic import ThixotropicAgeing

    x = np.array([0.2, 0.4, 0.6, 0.8])
    makers = [
        lambda: make_effect("herschel_bulkley", n=0.6),
        lambda: make_effect("bed_slip", ratio=0.3),
        lambda: make_effect("coulomb_friction", phi_deg=4.0),
        lambda: make_effect("turbulent_drag", inv_xi_s2_m=0.003),
        lambda: ThixotropicAgeing(growth_time_s=2.0),
        lambda: _AddedStress(),
    ]
    results = [_composed(_state(x=x), [makers[k]() for k in order]) for order in itertools.permutations(range(6))]
    for r in results[1:]:
        for key in r:
            np.testing.assert_allclose(r[key], results[0][key], rtol=1e-15, atol=0, err_msg=key)
    tau_hb, k_hb, n_hb = hb_through_fann(np.full(4, 100.0), np.full(4, 0.05), 0.6)
    np.testing.assert_allclose(
        results[0]["tau_y"], tau_hb * [1.05, 1.05, 0.315, 0.315] + [7.0, 7.0, 0.0, 0.0], rtol=1e-15
    )
    np.testing.assert_allclose(results[0]["consistency"], k_hb, rtol=1e-15)
    np.testing.assert_allclose(results[0]["hb_n"], n_hb, rtol=0)
    np.testing.assert_allclose(results[0]["tan_phi"], math.tan(math.radians(4.0)), rtol=1e-15)


def test_two_effects_setting_the_flow_law_is_a_case_error():
    with pytest.raises(CaseError, match=r"^effects herschel_bulkley and herschel_bulkley: both set the flow law"):
        _composed(_state(), [make_effect("herschel_bulkley", n=0.6), make_effect("herschel_bulkley", n=0.8)])
    _composed(_state(), [make_effect("herschel_bulkley", n=0.6), make_effect("herschel_bulkley", n=1.0)])  # n = 1: off


def test_order_of_effects_does_not_change_a_run(small_flume):
    """End to end, on a mobile mud that reaches the plane: Herschel-Bulkley with bed slip, and with a
    slow gate, in both orders. (Before the rule, HB re-fitted whatever tau_y it was handed: the final
    tip differed by 1.0 cm (slip) and 3.0 cm (gate) between the two orders.)"""
    case = small_flume.replace(numerics={"end_time_s": 2.0}, material={"yield_stress_pa": 5.0})
    hb = {"n": 0.6}
    for other, values in (("bed_slip", {"ratio": 0.5}), ("gate_release", {"opening_time_s": 0.2})):
        a = simulate(case, effects=[make_effect("herschel_bulkley", **hb), make_effect(other, **values)])
        b = simulate(case, effects=[make_effect(other, **values), make_effect("herschel_bulkley", **hb)])
        np.testing.assert_array_equal(a.series["tip_m"], b.series["tip_m"])
        np.testing.assert_array_equal(a.snapshots["x_m"][-1], b.snapshots["x_m"][-1])


def test_out_of_bounds_and_unknown_parameters_are_case_errors():
    with pytest.raises(CaseError, match=r"^effect coulomb_friction\.phi_deg: must lie in \[0, 25\] deg"):
        make_effect("coulomb_friction", phi_deg=40.0)
    with pytest.raises(CaseError, match=r"^effect bed_slip\.speed: unknown parameter"):
        make_effect("bed_slip", speed=1.0)
    with pytest.raises(CaseError, match="^effect: unknown effect 'magic'"):
        make_effect("magic")


def test_parse_effect_args():
    effects = parse_effect_args(["coulomb_friction=4", "gate_release.opening_time_s=0.2"])
    assert [e.describe() for e in effects] == ["coulomb_friction(phi_deg=4 deg)", "gate_release(opening_time_s=0.2 s)"]
    for bad, field in [("coulomb_friction", "--effect"), ("nope=1", "--effect"), ("bed_slip=abc", "--effect bed_slip")]:
        with pytest.raises(CaseError, match=f"^{field}: "):
            parse_effect_args([bad])


def test_register_rejects_bad_classes():
    class NoParams(Effect):
        name = "no_params"

    with pytest.raises(CaseError, match="must be a non-empty tuple of Param"):
        register(NoParams)

    class BadOff(Effect):
        name = "bad_off"
        params = (Param("a", "m", 0.0, 1.0, 2.0),)

    with pytest.raises(CaseError, match="off value"):
        register(BadOff)


@pytest.mark.parametrize(
    ("params", "words"),
    [
        (Param("a", "m", 0.0, 1.0, 0.0), "must be a non-empty tuple of Param"),  # no tuple: a TypeError in a fit
        (("a",), "must be a Param, got 'a'"),
        ((Param("a", "m", "0", 1.0, 0.0),), "a: lower must be a number, got '0'"),  # type: ignore[arg-type]
        ((Param("a", "m", 0.0, 1.0, 0.0, probe=5.0),), "a: probe 5.0 outside"),
        # were accepted, then failed minutes into a diagnosis (probe inf: "must lie in [0, inf], got inf";
        # the second of two same-named Params: "must lie in [0, 1], got 2"), or were exit 70
        ((Param("a", "m", 0.0, math.inf, 0.0),), "a: bounds must be finite"),
        ((Param("a", "m", 0.5, 0.5, 0.5),), "a: lower must be below upper"),
        ((Param("a", "m", 0.0, 1.0, 0.0), Param("a", "m", 0.0, 2.0, 0.0)), "a: declared twice"),
        ((Param(3, "m", 0.0, 1.0, 0.0),), "a parameter must be an identifier"),  # type: ignore[arg-type]
    ],
)
def test_register_rejects_params_a_fit_could_not_use(params, words):
    """A plug-in's Param mistakes were exit 70 (TypeError deep in a fit) or silent (a probe off its
    bounds): one line at registration."""

    class Bad(Effect):
        name = "bad_params"

    Bad.params = params  # type: ignore[assignment]
    with pytest.raises(CaseError, match=words):
        register(Bad)


def test_register_refuses_bad_names_and_a_builtin_look_alike():
    """A name that is no string was an AttributeError (exit 70); a plug-in class called like a built-in's
    (TurbulentDrag, name turbulent_drag) silently replaced the built-in for the whole process."""

    class NoStr(Effect):
        name = 5  # type: ignore[assignment]
        params = (Param("a", "", 0.0, 1.0, 0.0),)

    class All(Effect):
        name = "all"  # what --effects all means
        params = (Param("a", "", 0.0, 1.0, 0.0),)

    class TurbulentDrag(Effect):
        name = "turbulent_drag"
        params = (Param("inv_xi_s2_m", "s2/m", 0.0, 0.01, 0.0),)

    for cls in (NoStr, All):
        with pytest.raises(CaseError, match="must be a non-empty identifier"):
            register(cls)
    builtin = REGISTRY["turbulent_drag"]
    with pytest.raises(CaseError, match="^effect turbulent_drag: name already used by pysph2d.effects.TurbulentDrag"):
        register(TurbulentDrag)
    assert REGISTRY["turbulent_drag"] is builtin


def test_a_plugin_constructor_that_raises_is_one_line(tmp_path):
    """A plug-in whose __init__ raised a TypeError was an internal error (exit 70)."""
    path = tmp_path / "bad_init.py"
    path.write_text(
        "from pysph2d.effects import Effect, Param\n"
        "class BadInit(Effect):\n"
        "    name = 'bad_init'\n"
        "    params = (Param('a', '', 0.0, 1.0, 0.0),)\n"
        "    def __init__(self, **values):\n"
        "        super().__init__(**values)\n"
        "        raise TypeError('no')\n"
    )
    load_plugin(path)
    with pytest.raises(CaseError, match=r"^plug-in bad_init: creating it raised TypeError: no"):
        make_effect("bad_init", a=0.5)


def test_example_plugin_loads_and_acts(small_flume):
    classes = load_plugin(PLUGIN)
    assert [c.name for c in classes] == ["cross_slope_tilt"] and "cross_slope_tilt" in REGISTRY
    tilted = simulate(small_flume, effects=[make_effect("cross_slope_tilt", beta_deg=3.0)])
    straight = simulate(small_flume)
    drift = np.average(tilted.snapshots["y_m"][-1], weights=tilted.snapshots["volume_m3"][-1])
    assert drift < np.average(straight.snapshots["y_m"][-1], weights=straight.snapshots["volume_m3"][-1]) - 0.005


def test_plugin_errors(tmp_path):
    with pytest.raises(CaseError, match="^--plugin: file"):
        load_plugin(tmp_path / "none.py")
    empty = tmp_path / "empty.py"
    empty.write_text("x = 1\n")
    with pytest.raises(CaseError, match="defines no subclass"):
        load_plugin(empty)
    broken = tmp_path / "broken.py"
    broken.write_text("raise RuntimeError('oops')\n")
    with pytest.raises(CaseError, match="importing .* failed: RuntimeError: oops"):
        load_plugin(broken)


def test_stop_at_rest_ends_runs_whose_effects_are_steady():
    """A layer below its arrest thickness (1 cm against 1.27 cm) is at rest from the first step: with
    steady effects (state-only) the run ends there with the same series as stepping on; with an
    effect that may depend on time it steps to the end (the old rule for every effect)."""
    from pysph2d.case import case_from_dict
    from tests.helpers import incline_layer

    case = case_from_dict(incline_layer(release={"thickness_m": 0.01}, numerics={"end_time_s": 0.5}))
    steady = [make_effect("coulomb_friction", phi_deg=5.0), make_effect("turbulent_drag", inv_xi_s2_m=0.002)]
    assert all(e.steady for e in steady) and not _AddedStress.steady
    early = simulate(case, effects=steady)
    full = simulate(case.replace(numerics={"stop_at_rest": False}), effects=steady)
    assert early.info["at_rest_since_s"] < 0.05 and early.info["steps"] < full.info["steps"]
    for key in ("max_speed_m_s", "volume_m3"):
        np.testing.assert_array_equal(early.series[key], full.series[key])
    for key in ("tip_m", "width_m"):  # at rest only the variable radius still relaxes (as without effects)
        np.testing.assert_allclose(early.series[key], full.series[key], rtol=0, atol=1e-6)
    assert math.isnan(simulate(case, effects=[_AddedStress()]).info["at_rest_since_s"])


def _check_outcome(check, state: ParticleState) -> str:
    """The CaseError message of one check (empty when it passes)."""
    try:
        check("plugin", "before_step")
    except CaseError as exc:
        return str(exc)
    return ""


def test_packed_check_reports_what_the_check_of_each_array_reports():
    """ParticleState.check's packed pass decides only when every array passes; on bad input the
    same error as the array-by-array check (_check_each, the code it replaced), for bad values in
    one array and in two (the first named), huge sums, empty states."""
    labels = [
        "x",
        "y",
        "u",
        "v",
        "volume",
        "radius",
        "tau_y_factor",
        "tau_y_added",
        "consistency_factor",
        "tan_phi",
        "xi_inv",
        "ax_extra",
        "ay_extra",
    ]
    bad = [math.nan, math.inf, -math.inf, -1.0, 0.0, -0.0, 1e308, -1e308, 1e300, 1e301, -5e-324]
    seen = set()
    for first, second in itertools.product(labels, [None, "x", "volume", "tan_phi", "ay_extra"]):
        for value, other in itertools.product(bad, [math.nan, -2.0, 1e308]):
            state = _state(5)
            getattr(state, first)[[1, 3]] = value
            if second is not None:
                getattr(state, second)[2] = other
            with np.errstate(over="ignore"):  # two 1e308: the sum overflows (that is the point)
                fast, each = _check_outcome(state.check, state), _check_outcome(state._check_each, state)
            assert fast == each, (first, value, second, other)
            seen.add(bool(each))
    assert seen == {True, False}  # both outcomes were exercised
    empty = _state(0)
    assert _check_outcome(empty.check, empty) == ""
    assert _check_outcome(_state(5).check, _state(5)) == ""


def test_a_plugins_own_case_error_in_a_step_is_a_failed_run(small_flume):
    """A CaseError a plug-in raised in before_step at t = 0.1 s was exit 2 (bad input, nothing kept, the
    plug-in not named) after the run had computed to 0.1 s: it is a failed run at that time, naming the
    plug-in; two effects setting the flow law stay bad input."""
    from pysph2d.errors import SimulationError

    class Odd(Effect):
        name = "odd_state"
        params = (Param("a", "", 0.0, 1.0, 0.0),)

        def before_step(self, sim, t_s, dt_s):
            if t_s > 0.05:
                raise CaseError("mine", "state went odd")

    with pytest.raises(
        SimulationError, match=r"^plug-in odd_state: before_step raised CaseError: mine: state went odd \(at t = "
    ):
        simulate(small_flume, effects=[Odd(a=0.5)])


def test_a_signed_parameter_is_searched_on_its_probes_side():
    """With off inside the bounds the fit searched towards the lower bound, and the error probes lay on
    the probe's side: the shipped cross_slope_tilt (probe +1 deg) was fitted over [-5, 0] deg."""
    assert Param("a", "", -5.0, 5.0, 0.0, probe=1.0).far == 5.0
    assert Param("a", "", -5.0, 5.0, 0.0, probe=-1.0).far == -5.0
    assert Param("a", "", 0.0, 5.0, 0.0).far == 5.0 and Param("n", "", 0.3, 1.0, 1.0).far == 0.3  # as before


def test_example_tilt_is_gravity_along_the_tilted_cross_slope_direction(small_flume):
    """Tilting a bed of slope theta (along x, normal n = (sin t, 0, cos t)) by beta about its long axis
    t = (cos t, 0, -sin t) turns e_y into cos(beta) e_y + sin(beta) (t x e_y) = cos(beta) e_y + sin(beta) n;
    gravity -g e_z projects on it as -g sin(beta) cos(theta): on the 30 deg incline g sin(beta) cos(30 deg),
    on the horizontal plane g sin(beta) (the plug-in once added g sin(beta) everywhere, 15 % too much on the slope)."""
    load_plugin(PLUGIN)
    beta = 3.0
    tilt = make_effect("cross_slope_tilt", beta_deg=beta)
    sim = prepare(small_flume, effects=[tilt])
    assert sim.hooks is not None
    xb = sim.terrain.slope_break_x_m
    half = sim.x.size // 2
    sim.x[half:] = xb + 0.2  # move half of the particles onto the horizontal plane
    run_before_step(sim.hooks, [tilt], sim.rheo, sim.depth, sim.tau_b, 0.0, 1e-3)
    g_sin_beta = small_flume.numerics.gravity_m_s2 * math.sin(math.radians(beta))
    on_slope = sim.x < xb - 0.02  # clear of the break, which the DEM spreads over one cell
    assert on_slope[:half].all()
    np.testing.assert_allclose(sim.hooks.ay_extra[:half], -g_sin_beta * math.cos(math.radians(30.0)), rtol=1e-12)
    np.testing.assert_allclose(sim.hooks.ay_extra[half:], -g_sin_beta, rtol=1e-12)
