"""Effects: the registry's contract, each built-in's physics, the plug-in loader and the CLI syntax."""
from __future__ import annotations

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
    load_plugin,
    make_effect,
    parse_effect_args,
    register,
)
from pysph2d.errors import CaseError
from pysph2d.measurements import DEFAULT_CASE
from pysph2d.solver import simulate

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
        material={"yield_stress_pa": 25.0, "viscosity_pa_s": 0.05})


def test_required_names_are_registered():
    for name in REQUIRED:
        assert name in BUILT_IN
    for name in BUILT_IN:
        cls = REGISTRY[name]
        assert cls.params and all(p.lower <= p.off <= p.upper for p in cls.params)
        for p in cls.params:       # units in key names: phi_deg is in deg, rate_per_m in 1/m, ratio has none
            assert isinstance(p.unit, str), (name, p.name)
            assert p.unit == "" or p.name.endswith("_" + p.unit.replace("1/", "per_").replace("/", "_")), (name, p.name)


@pytest.mark.parametrize("name", BUILT_IN)
def test_off_value_reproduces_the_base_model(small_flume, name):
    base = simulate(small_flume)
    off = simulate(small_flume, effects=[make_effect(name)])
    assert make_effect(name).is_off
    np.testing.assert_array_equal(base.series["tip_m"], off.series["tip_m"][:base.series["tip_m"].size])


@pytest.mark.parametrize("name, value, sign, time_s", [
    ("coulomb_friction", 8.0, -1, 0.5), ("turbulent_drag", 0.005, -1, 0.5), ("herschel_bulkley", 0.7, +1, 0.8),
    ("gate_release", 0.4, -1, 0.3), ("deposition", 1.5, -1, 0.5)])
def test_effect_moves_the_tip_the_expected_way(small_flume, name, value, sign, time_s):
    """theory.md section 6: friction, drag, deposition shorten the tip, a slow gate delays it early,
    shear thinning (a lower true yield stress) lengthens it late."""
    base = simulate(small_flume)
    param = REGISTRY[name].params[0].name
    on = simulate(small_flume, effects=[make_effect(name, **{param: value})])
    k = int(np.argmin(np.abs(base.series["time_s"] - time_s)))
    assert sign * (on.series["tip_m"][k] - base.series["tip_m"][k]) > 0.01


def _fake_sim(n: int = 4, x: np.ndarray | None = None) -> SimpleNamespace:
    rheo = {"tau_y": np.full(n, 100.0), "visc": np.full(n, 0.05), "hb_n": np.ones(n), "tan_phi": np.zeros(n),
            "xi_inv": np.zeros(n)}
    terrain = SimpleNamespace(slope_break_x_m=0.5)
    return SimpleNamespace(rheo=rheo, x=np.linspace(0, 1, n) if x is None else x, terrain=terrain, n=n)


def test_herschel_bulkley_keeps_both_fann_points():
    sim = _fake_sim()
    eff = make_effect("herschel_bulkley", n=0.5)
    eff.before_step(sim, 0.0, 1e-3)
    for rate in FANN_RATES_S:
        hb = sim.rheo["tau_y"] + sim.rheo["visc"] * rate ** 0.5
        assert hb == pytest.approx(100.0 + 0.05 * rate, rel=1e-12)
    assert np.all(sim.rheo["hb_n"] == 0.5) and np.all(sim.rheo["tau_y"] < 100.0)


def test_bed_slip_only_on_the_plane():
    sim = _fake_sim(x=np.array([0.2, 0.4, 0.6, 0.8]))
    eff = make_effect("bed_slip", ratio=0.3)
    eff.setup(sim)
    eff.before_step(sim, 0.0, 1e-3)
    np.testing.assert_allclose(sim.rheo["tau_y"], [100.0, 100.0, 30.0, 30.0])


def test_coulomb_and_drag_set_their_arrays():
    sim = _fake_sim()
    make_effect("coulomb_friction", phi_deg=10.0).before_step(sim, 0.0, 1e-3)
    make_effect("turbulent_drag", inv_xi_s2_m=0.002).before_step(sim, 0.0, 1e-3)
    assert np.allclose(sim.rheo["tan_phi"], math.tan(math.radians(10.0)))
    assert np.allclose(sim.rheo["xi_inv"], 0.002)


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
    with pytest.raises(CaseError, match="at least one Param"):
        register(NoParams)

    class BadOff(Effect):
        name = "bad_off"
        params = (Param("a", "m", 0.0, 1.0, 2.0),)
    with pytest.raises(CaseError, match="off value"):
        register(BadOff)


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
