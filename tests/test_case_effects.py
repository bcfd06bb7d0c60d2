"""Effects in the case ([[effects]] tables' checks: tests/test_case.py): run by `pysph2d run`, recorded in
the resolved case.toml (rerunnable from it), plug-ins named by a file relative to the case; the
worked plug-in of docs/plugins.md against the steady uniform flow it must reach on an incline."""

from __future__ import annotations

import math
import os
import re
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pytest

from pysph2d import cli
from pysph2d.case import case_from_dict, load_case
from pysph2d.effects import DEFAULT_CANDIDATES, PLUGIN_FILES, load_plugin, make_effect
from pysph2d.errors import CaseError
from pysph2d.measurements import load_measurements
from pysph2d.solver import simulate
from tests.helpers import incline_layer

ROOT = Path(__file__).resolve().parents[1]
PLUGINS = ROOT / "examples" / "plugins"
VOELLMY_BINGHAM = PLUGINS / "voellmy_bingham.py"
G, RHO, THETA = 9.81, 1600.0, math.radians(30.0)


def _with_effects(*tables: dict, **overrides) -> dict:
    data = incline_layer(**overrides)
    data["effects"] = list(tables)
    return data


def _toml_text(data: dict) -> str:
    """A case mapping as TOML (the writer of pysph2d.case, applied to unvalidated data)."""
    from pysph2d.case import _toml_value

    lines = [f"name = {_toml_value(data['name'])}"]
    for section, values in data.items():
        if isinstance(values, dict):
            lines.append(f"[{section}]")
            lines += [f"{k} = {_toml_value(v)}" for k, v in values.items()]
    for table in data.get("effects", []):
        lines.append("[[effects]]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def test_case_effects_run_as_if_passed_to_simulate():
    tables = ({"name": "coulomb_friction", "phi_deg": 5}, {"name": "turbulent_drag", "inv_xi_s2_m": 0.004})
    with_case = simulate(case_from_dict(_with_effects(*tables)))
    passed = simulate(
        case_from_dict(incline_layer()),
        effects=[make_effect("coulomb_friction", phi_deg=5.0), make_effect("turbulent_drag", inv_xi_s2_m=0.004)],
    )
    np.testing.assert_array_equal(with_case.series["max_speed_m_s"], passed.series["max_speed_m_s"])
    assert with_case.series["max_speed_m_s"][-1] < simulate(case_from_dict(incline_layer())).series["max_speed_m_s"][-1]


def test_bad_effect_in_case_file_exits_2_and_writes_nothing(tmp_path, capsys):
    case = tmp_path / "case.toml"
    case.write_text(_toml_text(_with_effects({"name": "gate_release", "opening_time_s": 9.0})))
    code = cli.main(["run", str(case), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and err.strip().splitlines()[-1].endswith(
        "effects[0].opening_time_s: must lie in [0, 0.6] s, got 9"
    )
    assert not (tmp_path / "out").exists()


def test_run_records_effects_in_the_resolved_case_and_reruns_from_it(tmp_path, capsys):
    """The plug-in is named relative to the case file; the resolved case names it absolutely, with
    every parameter (the ones left off included), and reruns from another folder to the same numbers."""
    here = tmp_path / "cases"
    here.mkdir()
    shutil.copy(PLUGINS / "cross_slope_tilt.py", here / "tilt.py")
    case = here / "case.toml"
    case.write_text(
        _toml_text(
            _with_effects(
                {"name": "coulomb_friction", "phi_deg": 3.0},
                {"name": "cross_slope_tilt", "plugin": "tilt.py", "beta_deg": 2.0},
            )
        )
    )
    assert cli.main(["run", str(case), "--out", str(tmp_path / "a")]) == 0
    assert "effects coulomb_friction(phi_deg=3 deg), cross_slope_tilt(beta_deg=2 deg)" in capsys.readouterr().out
    resolved = tomllib.loads((tmp_path / "a" / "case.toml").read_text())
    assert resolved["effects"] == [
        {"name": "coulomb_friction", "phi_deg": 3.0},
        {"name": "cross_slope_tilt", "plugin": str((here / "tilt.py").resolve()), "beta_deg": 2.0},
    ]
    moved = tmp_path / "elsewhere"
    moved.mkdir()
    shutil.copy(tmp_path / "a" / "case.toml", moved / "case.toml")
    assert cli.main(["run", str(moved / "case.toml"), "--out", str(tmp_path / "b")]) == 0
    assert (tmp_path / "a" / "series.csv").read_text() == (tmp_path / "b" / "series.csv").read_text()
    a, b = np.load(tmp_path / "a" / "particles.npz"), np.load(tmp_path / "b" / "particles.npz")
    np.testing.assert_array_equal(a["y_m"], b["y_m"])
    assert float(np.mean(a["v_m_s"][-1])) < -0.01  # the tilt acted (towards -y)


def test_plugin_option_of_run_is_recorded_as_the_plugins_file(tmp_path, capsys):
    case = tmp_path / "case.toml"
    case.write_text(_toml_text(_with_effects({"name": "cross_slope_tilt", "beta_deg": 1.0})))
    assert (
        cli.main(["run", str(case), "--plugin", str(PLUGINS / "cross_slope_tilt.py"), "--out", str(tmp_path / "o")])
        == 0
    )
    resolved = tomllib.loads((tmp_path / "o" / "case.toml").read_text())
    assert resolved["effects"][0]["plugin"] == str((PLUGINS / "cross_slope_tilt.py").resolve())
    assert PLUGIN_FILES["cross_slope_tilt"] == (PLUGINS / "cross_slope_tilt.py").resolve()


def test_measurement_set_effects_join_the_case(tmp_path):
    """A set's [[effects]] (known effects of the test) run after those of its case; the plug-in file
    is relative to the set."""
    shutil.copy(PLUGINS / "cross_slope_tilt.py", tmp_path / "tilt.py")
    (tmp_path / "tip.csv").write_text("time_s,value_m,sigma_m\n0.1,0.01,0.003\n0.2,0.03,0.003\n")
    case = tmp_path / "case" / "case.toml"
    case.parent.mkdir()
    case.write_text(_toml_text(_with_effects({"name": "coulomb_friction", "phi_deg": 2.0})))
    (tmp_path / "set.toml").write_text(
        'case = "case/case.toml"\n[material]\ndensity = 1600.0\nyield_stress = 100.0\nviscosity = 0.5\n'
        '[[observable]]\nkind = "tip"\nfile = "tip.csv"\n'
        '[[effects]]\nname = "cross_slope_tilt"\nplugin = "tilt.py"\nbeta_deg = 1.5\n'
    )
    mset = load_measurements(tmp_path / "set.toml")
    assert [(e.name, dict(e.values)) for e in mset.case.effects] == [
        ("coulomb_friction", {"phi_deg": 2.0}),
        ("cross_slope_tilt", {"beta_deg": 1.5}),
    ]
    (tmp_path / "bad.toml").write_text((tmp_path / "set.toml").read_text().replace("1.5", "50.0"))
    with pytest.raises(CaseError, match=r"^effects\[0\]\.beta_deg: must lie in \[-5, 5\] deg"):
        load_measurements(tmp_path / "bad.toml")


# ---- the worked plug-in of docs/plugins.md ------------------------------------------------------


def test_docs_show_exactly_the_voellmy_bingham_file():
    doc = (ROOT / "docs" / "plugins.md").read_text()
    block = re.search(r"<!-- examples/plugins/voellmy_bingham\.py -->\n```python\n(.*?)```", doc, re.DOTALL)
    assert block is not None and block.group(1) == VOELLMY_BINGHAM.read_text()
    listed = re.search(
        r"`--effects all` then fits your effect alongside the default candidates \((.*?);", doc, re.DOTALL
    )
    assert listed is not None
    assert sorted(re.findall(r"`(\w+)`", listed.group(1))) == sorted(DEFAULT_CANDIDATES)
    assert "deposition" not in DEFAULT_CANDIDATES  # the doc says: built in, fitted only when named


def _vb_run(tmp_path: Path, material: dict, end_time_s: float, **values: float) -> float:
    """The final speed of the periodic uniform layer (h = 3 cm, 30 deg) with the plug-in named by
    the case file (relative path), run by `pysph2d run`; the series as written."""
    case = tmp_path / "vb" / "case.toml"
    case.parent.mkdir(exist_ok=True)
    table = {"name": "voellmy_bingham", "plugin": os.path.relpath(VOELLMY_BINGHAM, case.parent), **values}
    case.write_text(
        _toml_text(
            _with_effects(table, material=material, numerics={"end_time_s": end_time_s}, output={"interval_s": 0.5})
        )
    )
    out = tmp_path / f"out{len(list(tmp_path.iterdir()))}"
    assert cli.main(["run", str(case), "--out", str(out)]) == 0
    series = np.genfromtxt(out / "series.csv", delimiter=",", names=True)
    speeds = series["max_speed_m_s"]
    assert abs(speeds[-1] - speeds[-2]) < 1e-3 * speeds[-1]  # steady
    assert load_case(out / "case.toml").effects[0].name == "voellmy_bingham"
    return float(speeds[-1])


def test_voellmy_bingham_plugin_reaches_the_steady_uniform_speed(tmp_path):
    """Steady uniform flow: gravity along the bed balances the basal stress of the layer,
    rho g h sin(theta) = f tau_Bingham(U) + mu rho g h cos(theta) + rho g U^2 / xi.
    Pure Voellmy (frictionless mud): U^2 = xi h (sin(theta) - mu cos(theta)) (Voellmy 1955).
    The mix (f = 0.5 of a 100 Pa, 2 Pa s mud): U solves U = U_Bingham(tau_v(U)) with the depth-averaged
    profile of docs/theory.md section 2.1 for f tau_y, f mu and tau_v the stress left for the mud."""
    h, mu, inv_xi = 0.03, 0.2, 0.02
    drive = RHO * G * h * (math.sin(THETA) - mu * math.cos(THETA))
    voellmy = math.sqrt(h / inv_xi * (math.sin(THETA) - mu * math.cos(THETA)))
    got = _vb_run(tmp_path, {"rheology": "frictionless"}, 1.5, mu=mu, inv_xi_s2_m=inv_xi, bingham_share=0.0)
    assert got == pytest.approx(voellmy, rel=2e-3)

    f, tau_y, visc = 0.5, 100.0, 2.0

    def bingham_speed(u: float) -> float:
        tau_v = drive - RHO * G * inv_xi * u * u
        if tau_v <= f * tau_y:
            return 0.0
        z = f * tau_y / tau_v
        return h * tau_v * (1 - z) ** 2 * (2 + z) / (6 * f * visc)

    lo, hi = 0.0, voellmy  # bingham_speed(u) - u falls through zero once in between
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if bingham_speed(mid) > mid else (lo, mid)
    got = _vb_run(
        tmp_path, {"yield_stress_pa": tau_y, "viscosity_pa_s": visc}, 4.0, mu=mu, inv_xi_s2_m=inv_xi, bingham_share=f
    )
    assert got == pytest.approx(lo, rel=2e-3)
    assert abs(got - voellmy) > 0.2  # the Bingham share matters: not the pure Voellmy speed


# ---- the mass-changing plug-in of docs/plugins.md section 4b --------------------------------------

ENTRAINMENT = PLUGINS / "entrainment.py"


def test_entrainment_plugin_follows_the_uniform_layers_law():
    """A periodic frictionless layer on 30 deg entraining at E: the picked-up mass starts at rest, so
    dv/dt = g sin(theta) - E v^2, v = U tanh(g sin(theta) t / U) with U^2 = g sin(theta) / E, and the volume
    grows as exp(E s) over the distance s = U^2 / (g sin(theta)) ln cosh(g sin(theta) t / U). Without the
    momentum cost v would be g sin(theta) t (2.45 m/s at 0.5 s, not 1.44); without the growth V/V0 = 1."""
    load_plugin(ENTRAINMENT)
    rate, drive = 2.0, G * math.sin(THETA)
    terminal = math.sqrt(drive / rate)
    frictionless = {"rheology": "frictionless"}
    data = incline_layer(material=frictionless, numerics={"end_time_s": 0.5}, output={"interval_s": 0.1})
    res = simulate(case_from_dict(data), effects=[make_effect("entrainment", rate_per_m=rate)])
    t, speed, volume = (res.series[k][1:] for k in ("time_s", "max_speed_m_s", "volume_m3"))
    expected_speed = terminal * np.tanh(drive * t / terminal)
    distance = terminal**2 / drive * np.log(np.cosh(drive * t / terminal))
    np.testing.assert_allclose(speed, expected_speed, rtol=1e-2)
    np.testing.assert_allclose(volume / res.series["volume_m3"][0], np.exp(rate * distance), rtol=1e-2)
