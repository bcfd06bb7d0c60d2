"""pysph2d.case: a case built from plain data, its checks naming the field, and its TOML round trip."""

from __future__ import annotations

import re
import tomllib

import pytest

from pysph2d.case import case_from_dict, load_case, to_toml
from pysph2d.errors import CaseError
from tests.helpers import incline_layer, plane_site_case
from tests.test_case_effects import _with_effects


@pytest.mark.parametrize(
    "effects, field, words",
    [
        ([{"name": "coulomb_friction", "phi_deg": 40.0}], "effects[0].phi_deg", "must lie in [0, 25] deg, got 40"),
        (
            [{"name": "bed_slip"}, {"name": "coulomb_friction", "phy_deg": 4.0}],
            "effects[1].phy_deg",
            "unknown parameter; allowed: phi_deg",
        ),
        ([{"name": "coulomb_friction", "phi_deg": "5"}], "effects[0].phi_deg", "must be a number"),
        ([{"name": "coulomb_friction", "phi_deg": True}], "effects[0].phi_deg", "must be a number"),
        ([{"name": "magic"}], "effects[0].name", "unknown effect 'magic'"),
        (
            [{"name": "coulomb_friction", "phi_deg": 5.0}, {"name": "coulomb_friction", "phi_deg": 3.0}],
            "effects[1].name",
            "'coulomb_friction' is given twice (also effects[0])",
        ),
        ([{"phi_deg": 4.0}], "effects[0].name", "must name an effect"),
        ([{"name": "x", "plugin": "nowhere.py"}], "effects[0].plugin", "does not exist"),
        ([{"name": "x", "plugin": 3}], "effects[0].plugin", "must be the name of a Python file"),
        ("coulomb_friction", "effects", "must be an array of tables"),
    ],
)
def test_bad_effect_tables_are_case_errors_naming_the_field(effects, field, words):
    data = incline_layer()
    data["effects"] = effects
    with pytest.raises(CaseError, match=f"^{re.escape(field)}: ") as info:
        case_from_dict(data)
    assert words in str(info.value)


def test_to_toml_round_trip_keeps_the_effects():
    case = case_from_dict(_with_effects({"name": "herschel_bulkley", "n": 0.7}, {"name": "bed_slip"}))
    again = case_from_dict(tomllib.loads(to_toml(case)), base_dir=case.base_dir)
    assert [e.name for e in again.effects] == ["herschel_bulkley", "bed_slip"]
    assert dict(again.effects[1].values) == {"ratio": 1.0} and dict(again.effects[0].values) == {"n": 0.7}


@pytest.mark.parametrize(
    "section, line, field",
    [
        ("terrain", "incline_length_m = 5.0", "terrain.incline_length_m"),  # a flume's key on a plane
        ("release", "radius_m = 0.05", "release.radius_m"),  # a disc's key on a box
    ],
)
def test_a_case_file_key_of_another_kind_is_refused(tmp_path, section, line, field):
    """A key that the section's kind does not use was ignored: the plane kept its default length."""
    text = to_toml(case_from_dict(incline_layer()))
    good, bad = tmp_path / "good.toml", tmp_path / "bad.toml"
    good.write_text(text)
    bad.write_text(text.replace(f"[{section}]\n", f"[{section}]\n{line}\n"))
    assert load_case(good).terrain.length_m == 0.4
    with pytest.raises(CaseError, match=f"^{re.escape(field)}: is not a key of kind"):
        load_case(bad)


def test_case_replace_refuses_a_key_of_another_kind():
    """Case.replace (the API, and a sweep's values) dropped a key its kind does not use without a word, as a
    case file did: a sweep over a flume's incline_length_m on a plane ran every run on the same plane."""
    plane = case_from_dict(incline_layer())
    assert plane.replace(terrain={"length_m": 0.5}).terrain.length_m == 0.5
    with pytest.raises(CaseError, match=r"^terrain.incline_length_m: is not a key of kind 'plane'"):
        plane.replace(terrain={"incline_length_m": 5.0})
    with pytest.raises(CaseError, match=r"^release.radius_m: is not a key of kind 'box'"):
        plane.replace(release={"radius_m": 0.05})
    disc = plane.replace(release={"kind": "disc", "radius_m": 0.05, "centre_x_m": 0.2, "centre_y_m": 0.0})
    assert disc.release.kind == "disc" and disc.release.radius_m == 0.05  # a key of the kind it is given


def test_on_leave_is_checked(tmp_path):
    data = plane_site_case("dem.tif", terrain={"on_leave": "bounce"})
    with pytest.raises(CaseError, match="terrain.on_leave: must be one of"):
        case_from_dict(data, base_dir=tmp_path)


def test_bed_curvature_is_checked_and_defaults_to_the_turn():
    assert case_from_dict(incline_layer()).numerics.bed_curvature == "turn"
    with pytest.raises(CaseError, match=r"^numerics.bed_curvature: must be one of \('turn', 'force'\), got 'explicit'"):
        case_from_dict(incline_layer(numerics={"bed_curvature": "explicit"}))


def test_numpy_scalars_are_numbers():
    """np.int64 / np.float32 / np.bool_ (what np.arange, a design matrix or a mask give) are taken as the
    Python numbers they are, stored as plain int / float / bool; arrays and strings stay refused."""
    import numpy as np

    base = case_from_dict(incline_layer())
    case = base.replace(
        material={"yield_stress_pa": np.int64(80), "viscosity_pa_s": np.float32(0.5)},
        numerics={"max_steps": np.int64(1000), "stop_at_rest": np.bool_(False)},
        effects=[{"name": "coulomb_friction", "phi_deg": np.int64(5)}],
    )
    assert type(case.material.yield_stress_pa) is float and case.material.yield_stress_pa == 80.0
    assert type(case.numerics.max_steps) is int and case.numerics.stop_at_rest is False
    assert case.effects[0].values == (("phi_deg", 5.0),)
    for bad in (np.array([80.0]), "80"):
        with pytest.raises(CaseError, match="material.yield_stress_pa"):
            base.replace(material={"yield_stress_pa": bad})


def test_a_case_equals_its_pickled_copy():
    """NaN means "not given" (release.front_x_m, ...): a case equals, and hashes as, its copy sent to a
    worker process and the same case built with an explicit float('nan')."""
    import pickle

    from pysph2d.case import to_dict

    case = case_from_dict(incline_layer())
    copy = pickle.loads(pickle.dumps(case))
    assert copy == case and hash(copy) == hash(case)
    data = to_dict(case)
    data["release"]["front_x_m"] = float("nan")
    same = case_from_dict(data, base_dir=case.base_dir)
    assert same == case and hash(same) == hash(case) and len({case, copy, same}) == 1


def test_a_viscosity_below_a_gas_is_refused():
    """The friction solve overflows for viscosities far below any mud's (a 136 Pa mud's run-out jumped
    from 0.24 to 0.48 m between 1e-25 and 1e-30 Pa s): below MIN_VISCOSITY_PA_S is bad input."""
    from pysph2d.case import MIN_VISCOSITY_PA_S

    base = case_from_dict(incline_layer())
    assert base.replace(material={"viscosity_pa_s": MIN_VISCOSITY_PA_S}).material.viscosity_pa_s == 1e-6
    with pytest.raises(CaseError, match=r"^material.viscosity_pa_s: must be a finite number >= 1e-06 Pa s"):
        base.replace(material={"viscosity_pa_s": 1e-30})


@pytest.mark.parametrize("key", ["density_kg_m3", "viscosity_pa_s"])
def test_a_missing_material_key_is_named_as_not_given(key):
    """A Bingham material without one of its numbers: the one line says the key is not given (it said
    "got nan", a value the user never wrote)."""
    data = incline_layer()
    del data["material"][key]
    with pytest.raises(CaseError, match=rf"^material.{key}: must .*, not given$"):
        case_from_dict(data)
