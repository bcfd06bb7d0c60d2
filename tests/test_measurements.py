"""The measurement-set loader: the shipped sets load; every kind of bad input is a CaseError naming the field."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pysph2d.errors import CaseError
from pysph2d.measurements import DEFAULT_UNCERTAINTY, PAPER_SET, load_measurements, measurements_from_dict, shipped_sets

TIP = "time_s,value_m,sigma_m\n0.0,0.0,0.005\n0.5,0.3,0.005\n1.0,0.5,0.005\n"


def _write_set(tmp: Path, tip: str = TIP, extra: str = "", material: str | None = None) -> Path:
    (tmp / "tip.csv").write_text(tip)
    mat = material if material is not None else "[material]\ndensity = 1600.0\nyield_stress = 30.0\nviscosity = 0.05\n"
    path = tmp / "m.toml"
    path.write_text(f'name = "t"\n{extra}{mat}[[observable]]\nkind = "tip"\nfile = "tip.csv"\n')
    return path


def test_paper_set_quotes_the_paper():
    mset = load_measurements(PAPER_SET)
    tip, width = mset.observable("tip"), mset.observable("width")
    assert tip.value_m[-1] == pytest.approx(0.772)  # "experimental value of 77.2 cm"
    assert width.value_m[0] == pytest.approx(0.15) and width.value_m[-1] == pytest.approx(0.245)
    assert mset.material["yield_stress"] == pytest.approx(136.1)
    assert mset.uncertainty["yield_stress"] == DEFAULT_UNCERTAINTY
    assert mset.case.release.kind == "wedge" and mset.case.material.yield_stress_pa == pytest.approx(136.1)


def test_shipped_synthetic_sets_load():
    sets = shipped_sets()
    assert "control_none" in sets and "outside_thixotropy" in sets
    for name, path in sets.items():
        mset = load_measurements(path)
        assert mset.n_points > 0, name


def test_minimal_set_and_overrides(tmp_path):
    path = _write_set(tmp_path, extra="time_origin_uncertainty_s = 0.1\n[uncertainty]\nyield_stress = 0.25\n")
    mset = load_measurements(path)
    assert mset.uncertainty == {"density": 0.1, "yield_stress": 0.25, "viscosity": 0.1}
    assert mset.time_origin_uncertainty_s == 0.1
    np.testing.assert_allclose(mset.observable("tip").axis, [0.0, 0.5, 1.0])
    assert mset.case.material.viscosity_pa_s == 0.05


def test_material_keys_with_their_units_as_in_a_case(tmp_path):
    """density_kg_m3, yield_stress_pa, viscosity_pa_s (a case's names) read the same as the short names."""
    short = load_measurements(_write_set(tmp_path, extra="[uncertainty]\nyield_stress = 0.2\n"))
    (tmp_path / "u").mkdir()
    unit = load_measurements(
        _write_set(
            tmp_path / "u",
            material="[material]\ndensity_kg_m3 = 1600.0\nyield_stress_pa = 30.0\nviscosity_pa_s = 0.05\n",
            extra="[uncertainty]\nyield_stress_pa = 0.2\n",
        )
    )
    assert unit.material == short.material and unit.uncertainty == short.uncertainty


def test_case_key_points_to_another_case(tmp_path):
    case = Path(__file__).resolve().parents[1] / "pysph2d" / "data" / "cola_flume.toml"
    (tmp_path / "c.toml").write_text(case.read_text().replace("incline_deg = 30.0", "incline_deg = 25.0"))
    mset = load_measurements(_write_set(tmp_path, extra='case = "c.toml"\n'))
    assert mset.case.terrain.incline_deg == 25.0
    with pytest.raises(CaseError, match="^case: "):
        load_measurements(_write_set(tmp_path, extra='case = "nope.toml"\n'))
    (tmp_path / "cases").mkdir()  # a folder "did not exist"
    with pytest.raises(CaseError, match="^case: case file .*cases is a folder, not a case TOML file$"):
        load_measurements(_write_set(tmp_path, extra='case = "cases"\n'))


@pytest.mark.parametrize(
    "tip, message",
    [
        ("time_s,value_m\n0,0\n", "missing: sigma_m"),
        ("time_s,value_m,sigma_m,colour\n0,0,1,2\n", "unknown: colour"),
        # a trailing comma (a spreadsheet's export) was "missing: none; unknown: none"
        ("time_s,value_m,sigma_m,\n0,0,0.01,\n", "unknown: an empty name in column 4)"),
        ("time_s,value_m,sigma_m,,\n0,0,0.01,,\n", "unknown: an empty name in column 4, an empty name in column 5"),
        ("time_s;value_m;sigma_m\n0;0;0.01\n", "separated by ';', not by commas"),
        ("time_s,value_m,sigma_m\n0,abc,0.01\n", "line 2, column value_m: not a number"),
        # float() reads "0_005" as 5.0: a 5 m sigma (or a 772 m tip from "0_772"), read silently
        ("time_s,value_m,sigma_m\n0,0,0_005\n", "line 2, column sigma_m: not a number ('0_005'"),
        ("time_s,value_m,sigma_m\n0,\u0660.\u0665,0.01\n", "line 2, column value_m: not a number"),
        ("time_s,value_m,sigma_m\n0,nan,0.01\n", "must be finite"),
        ("time_s,value_m,sigma_m\n0,0,0.01\n0.5,0.1,0.01\n0.5,0.2,0.01\n", "line 4: time_s must increase"),
        ("time_s,value_m,sigma_m\n0,0,0.01\n0.5,0.1,0\n", "line 3: sigma_m must be > 0"),
        ("time_s,value_m,sigma_m\n", "no data rows"),
        ("", "is empty"),
    ],
)
def test_bad_csv_names_the_file_field(tmp_path, tip, message):
    with pytest.raises(CaseError, match=r"^observable\[0\]\.file: ") as err:
        load_measurements(_write_set(tmp_path, tip=tip))
    assert message in str(err.value)


@pytest.mark.parametrize(
    "data, field",
    [
        ({"material": {"density": 1600.0, "yield_stress": 30.0}}, "material.viscosity_pa_s"),
        ({"material": {"density": 1600.0, "yield_stress": -1.0, "viscosity": 0.1}}, "material.yield_stress"),
        ({"material": {"density": 1600.0, "yield_stress": 30.0, "viscosity": 0.1, "colour": 1}}, "material.colour"),
        ({"uncertainty": {"yield_stress": 1.5}}, "uncertainty.yield_stress"),
        ({"uncertainty": {"spin": 0.1}}, "uncertainty.spin"),
        ({"material": {"density": 1.6, "yield_stress": 30.0, "viscosity": 0.1}}, "material.density"),
        (
            {"material": {"density_kg_m3": 1600.0, "yield_stress_pa": -1.0, "viscosity_pa_s": 0.1}},
            "material.yield_stress_pa",
        ),
        (
            {"material": {"density": 1600.0, "density_kg_m3": 1600.0, "yield_stress": 30.0, "viscosity": 0.1}},
            "material.density_kg_m3",
        ),
        ({"observable": [{"kind": "speed", "file": "tip.csv"}]}, r"observable\[0\]\.kind"),
        ({"observable": [{"kind": "tip", "file": "missing.csv"}]}, r"observable\[0\]\.file"),
        ({"observable": [{"kind": "tip", "file": "tip.csv", "unit": "cm"}]}, r"observable\[0\]\.unit"),
        ({"observable": []}, "observable"),
        ({"colour": "red"}, "colour"),
        ({"time_origin_uncertainty_s": -0.1}, "time_origin_uncertainty_s"),
        ({"deposit_time_s": 0.0}, "deposit_time_s"),
        ({"deposit_time_s": "late"}, "deposit_time_s"),
    ],
)
def test_bad_keys_name_the_field(tmp_path, data, field):
    (tmp_path / "tip.csv").write_text(TIP)
    base = {
        "name": "t",
        "material": {"density": 1600.0, "yield_stress": 30.0, "viscosity": 0.05},
        "observable": [{"kind": "tip", "file": "tip.csv"}],
    }
    with pytest.raises(CaseError, match=rf"^{field}: "):
        measurements_from_dict({**base, **data}, tmp_path)


@pytest.mark.parametrize(
    "material, message",
    [
        ({"density": 1.6, "yield_stress": 30.0, "viscosity": 0.1}, "must lie in [100.0, 10000.0] kg/m3, got 1.6"),
        ({"density": 1600.0, "yield_stress": -136.0, "viscosity": 0.1}, "must be a finite number >= 0 Pa, got -136.0"),
        ({"density": 1600.0, "yield_stress": 1.0, "viscosity": 0.0}, "must be a finite number > 0 Pa s, got 0.0"),
        ({"density": 1600.0, "density_kg_m3": 1.6e3, "yield_stress": 1.0, "viscosity": 0.1}, "gives density a second"),
    ],
)
def test_material_errors_give_the_unit_and_the_allowed_range(tmp_path, material, message):
    (tmp_path / "tip.csv").write_text(TIP)
    data = {"name": "t", "material": material, "observable": [{"kind": "tip", "file": "tip.csv"}]}
    with pytest.raises(CaseError) as err:
        measurements_from_dict(data, tmp_path)
    assert message in str(err.value)


@pytest.mark.parametrize(
    "kind, rows, column, words",
    [
        (
            "tip",
            "0.1,772.0,0.003\n",
            "value_m",
            "a tip of 772 m (row 1 of obs.csv) does not fit the flume: at most 2 m",
        ),
        (
            "width",
            "0.1,23.5,0.003\n",
            "value_m",
            "a width of 23.5 m (row 1 of obs.csv) does not fit the flume: at most 0.5",
        ),
        ("deposit", "0.5,0.01,0.001\n850.0,0.02,0.001\n", "distance_m", "a distance of 850 m (row 2 of obs.csv)"),
        ("deposit", "0.5,12.0,0.001\n", "value_m", "a deposit thickness of 12 m (row 1 of obs.csv)"),
        # sigma in mm beside values in m: a 10 m sigma made the tip's chi2/n 0.002 (the tip dropped out of chi2)
        ("tip", "0.1,0.2,0.005\n2.0,0.772,10\n", "sigma_m", "a tip's sigma of 10 m (row 2 of obs.csv)"),
        ("tip", "0.1,0.2,1\n", "sigma_m", "at most 0.2 m (a tenth of along the bed)"),
        ("width", "0.1,0.2,5\n", "sigma_m", "a width's sigma of 5 m (row 1 of obs.csv) does not fit the flume"),
        ("deposit", "0.5,0.01,2\n", "sigma_m", "a deposit thickness's sigma of 2 m (row 1 of obs.csv)"),
    ],
)
def test_lengths_that_do_not_fit_the_flume_are_refused(tmp_path, kind, rows, column, words):
    """mm or cm written as m: a 772 m tip on the 2 m flume is refused naming the row, not compared."""
    axis = "distance_m" if kind == "deposit" else "time_s"
    (tmp_path / "obs.csv").write_text(f"{axis},value_m,sigma_m\n{rows}")
    data = {
        "name": "t",
        "material": {"density": 1600.0, "yield_stress": 30.0, "viscosity": 0.05},
        "observable": [{"kind": kind, "file": "obs.csv"}],
    }
    with pytest.raises(CaseError, match=rf"^observable\[0\]\.{column}: ") as err:
        measurements_from_dict(data, tmp_path)
    assert words in str(err.value) and "are these mm or cm?" in str(err.value)


@pytest.mark.parametrize(
    "kind, rows, words",
    [
        ("tip", "0.0,0.0,0.005\n2.0,-0.772,0.01\n", "line 3: value_m must be >= 0 (a tip is a length"),
        ("width", "0.0,-0.15,0.005\n", "line 2: value_m must be >= 0 (a width is a length"),
        ("deposit", "0.5,0.002,0.001\n0.8,-0.01,0.001\n", "got -0.01 m with sigma 0.001 m; a sign error?"),
    ],
)
def test_a_negative_length_is_refused(tmp_path, kind, rows, words):
    """A negative tip, width or deposit thickness (a sign error: bed minus surface) was compared, exit 0;
    noise about zero (within 6 sigma: a 1 mm reading of sigma 0.5 mm reaches -4 sigma) is still read."""
    axis = "distance_m" if kind == "deposit" else "time_s"
    data = {
        "name": "t",
        "material": {"density": 1600.0, "yield_stress": 30.0, "viscosity": 0.05},
        "observable": [{"kind": kind, "file": "obs.csv"}],
    }
    (tmp_path / "obs.csv").write_text(f"{axis},value_m,sigma_m\n{rows}")
    with pytest.raises(CaseError, match=r"^observable\[0\]\.file: obs.csv ") as err:
        measurements_from_dict(data, tmp_path)
    assert words in str(err.value)
    (tmp_path / "obs.csv").write_text(f"{axis},value_m,sigma_m\n0.9,-0.002,0.0005\n")  # -4 sigma
    assert measurements_from_dict(data, tmp_path).observables[0].value_m[0] == -0.002


def test_a_single_observable_table_is_refused_as_such(tmp_path):
    """[observable] (one bracket) said "at least one [[observable]] ... is required" of a set that gave one."""
    (tmp_path / "tip.csv").write_text(TIP)
    data = {
        "name": "t",
        "material": {"density": 1600.0, "yield_stress": 30.0, "viscosity": 0.05},
        "observable": {"kind": "tip", "file": "tip.csv"},
    }
    with pytest.raises(CaseError, match=r"^observable: must be an array of tables: write \[\[observable\]\]"):
        measurements_from_dict(data, tmp_path)


def test_missing_toml_is_a_case_error(tmp_path):
    with pytest.raises(CaseError, match="^measurements: cannot read"):
        load_measurements(tmp_path / "nothing.toml")


def test_a_sets_folder_reads_its_measurements_toml(tmp_path):
    """The shipped sets are folders: a folder reads as its measurements.toml; one without it is refused in
    one line naming the file it lacks (it used to be the OS's 'Is a directory')."""
    path = shipped_sets()["control_none"]
    assert path.name == "measurements.toml"
    by_folder, by_file = load_measurements(path.parent), load_measurements(path)
    assert by_folder.path == str(path) and by_folder.name == by_file.name
    np.testing.assert_array_equal(by_folder.observable("tip").value_m, by_file.observable("tip").value_m)
    with pytest.raises(CaseError, match="^measurements: .* is a folder without measurements.toml"):
        load_measurements(tmp_path)


HAND_SET = """name = {name}
[material]
density_kg_m3 = 1605.0
yield_stress_pa = 35.0
viscosity_pa_s = 0.04
[[observable]]
kind = "tip"
file = "tip.csv"
"""
HAND_TIP = "time_s,value_m,sigma_m\n0,0,0.005\n1,0.5,0.005\n"


def _hand_set(tmp_path: Path, name: str = '"ok"', tip: str = HAND_TIP) -> Path:
    (tmp_path / "measurements.toml").write_text(HAND_SET.format(name=name))
    (tmp_path / "tip.csv").write_text(tip)
    return tmp_path


@pytest.mark.parametrize("name", ['"../../escaped"', '"site/test 1"', '""', '"a\\\\b"'])
def test_a_set_name_that_is_no_file_name_is_refused(tmp_path: Path, name: str) -> None:
    """The name becomes <out>/<name>_tip.png: "../../x" wrote a figure outside --out, "a/b" failed after the runs."""
    with pytest.raises(CaseError, match="^name: "):
        load_measurements(_hand_set(tmp_path, name))


def test_a_column_given_twice_is_refused(tmp_path: Path) -> None:
    """A repeated column was read silently (its first copy)."""
    tip = "time_s,value_m,sigma_m,value_m\n0,0,0.005,0.3\n1,0.5,0.005,0.9\n"
    with pytest.raises(CaseError, match="value_m given twice"):
        load_measurements(_hand_set(tmp_path, tip=tip))


def test_a_sigma_whose_square_underflows_is_refused(tmp_path: Path) -> None:
    """sigma_m = 1e-300 gave chi2 = inf with two numpy warnings."""
    tip = "time_s,value_m,sigma_m\n0,0,1e-300\n1,0.5,0.005\n"
    with pytest.raises(CaseError, match="line 2: sigma_m must be > 0"):
        load_measurements(_hand_set(tmp_path, tip=tip))


def test_the_model_runs_at_least_until_the_deposit_was_measured(tmp_path):
    """A slow mud's deposit measured at 20 s was compared with the model's moving flow at 2.5 s (the fixed
    end of a deposit set): deposit_time_s (default 2.5 s, the shipped sets') sets how long the model runs."""
    from pysph2d.compare import model_case

    for extra, end in (("", 2.5), ("deposit_time_s = 20.0\n", 20.0)):
        (tmp_path / "deposit.csv").write_text("distance_m,value_m,sigma_m\n0.5,0.01,0.001\n0.6,0.005,0.001\n")
        text = (
            f'name = "dep"\n{extra}[material]\ndensity_kg_m3 = 1800.0\nyield_stress_pa = 10.0\n'
            'viscosity_pa_s = 2.0\n[[observable]]\nkind = "deposit"\nfile = "deposit.csv"\n'
        )
        (tmp_path / "measurements.toml").write_text(text)
        mset = load_measurements(tmp_path / "measurements.toml")
        assert mset.deposit_time_s == end and model_case(mset).numerics.end_time_s == end


FACTORS = {"s": 1.0, "ms": 1e3, "m": 1.0, "cm": 1e2, "mm": 1e3}  # SI value -> the value in that unit


@pytest.mark.parametrize(
    "header", ["time_ms,value_mm,sigma_mm", "time_s,value_cm,sigma_mm", "sigma_cm,time_ms,value_m"]
)
def test_units_named_in_the_columns_are_read_as_si(tmp_path: Path, header: str) -> None:
    """A lab's file in ms and mm had no way to say so: its header was refused (or, named time_s, its
    milliseconds were read as seconds). The unit in each column's name is read and converted to SI."""
    (tmp_path / "si").mkdir()
    (tmp_path / "other").mkdir()
    si = load_measurements(_write_set(tmp_path / "si")).observable("tip")
    assert si.axis[-1] == 1.0 and si.sigma_m[0] == 0.005  # the SI file as written (TIP)
    columns = {"time": si.axis, "value": si.value_m, "sigma": si.sigma_m}
    names = [n.split("_") for n in header.split(",")]
    rows = [",".join(f"{columns[c][r] * FACTORS[u]:.10g}" for c, u in names) for r in range(si.n)]
    ob = load_measurements(_write_set(tmp_path / "other", tip=header + "\n" + "\n".join(rows) + "\n")).observable("tip")
    np.testing.assert_allclose(ob.axis, si.axis, rtol=1e-12)
    np.testing.assert_allclose(ob.value_m, si.value_m, rtol=1e-12)
    np.testing.assert_allclose(ob.sigma_m, si.sigma_m, rtol=1e-12)


def test_a_deposit_in_mm_along_cm(tmp_path: Path) -> None:
    """A deposit's distance and thickness in their own units."""
    (tmp_path / "dep.csv").write_text("distance_cm,value_mm,sigma_mm\n20,3,0.5\n40,6,0.5\n")
    (tmp_path / "m.toml").write_text(
        'name = "t"\n[material]\ndensity = 1600.0\nyield_stress = 30.0\nviscosity = 0.05\n'
        '[[observable]]\nkind = "deposit"\nfile = "dep.csv"\n'
    )
    dep = load_measurements(tmp_path / "m.toml").observable("deposit")
    np.testing.assert_allclose(dep.axis, [0.2, 0.4])
    np.testing.assert_allclose(dep.value_m, [0.003, 0.006])
    np.testing.assert_allclose(dep.sigma_m, [0.0005, 0.0005])


@pytest.mark.parametrize(
    "tip, message",
    [
        ("time_s,time_ms,value_m,sigma_m\n0,0,0,0.01\n", "column time (time_s and time_ms) given twice"),
        ("time_min,value_m,sigma_m\n0,0,0.01\n", "missing: time_s; unknown: time_min"),
        ("time_s,value_km,sigma_m\n0,0,0.01\n", "missing: value_m; unknown: value_km"),
        (
            "time_ms,value_m,sigma_m\n0,0,0.01\n4e6,0.1,0.01\n",
            "line 3, column time_ms: must be finite and of magnitude <= 3600 s",
        ),
        ("time_ms,value_m,sigma_mm\n0,0,0\n", "line 2: sigma_mm must be > 0 (at least 1e-09 m), got 0"),
        (
            "time_ms,value_m,sigma_m\n0,0,0.01\n50,0.1,0.01\n50,0.2,0.01\n",
            "line 4: time_ms must increase strictly (50 then 50)",
        ),
    ],
)
def test_bad_unit_columns_are_named(tmp_path: Path, tip: str, message: str) -> None:
    """A unit the loader does not know, a column in two units, and the checks after conversion name the column as
    the file writes it."""
    with pytest.raises(CaseError, match=r"^observable\[0\]\.file: ") as err:
        load_measurements(_write_set(tmp_path, tip=tip))
    assert message in str(err.value)


def test_a_value_in_mm_is_the_same_number_as_written_in_m(tmp_path: Path) -> None:
    """9 mm was read as 9 x 1e-3 = 0.009000000000000001, not the 0.009 the same value written in m gives: a set
    rewritten in mm gave other bits (and chi2) than the set in m."""
    (tmp_path / "dep.csv").write_text("distance_cm,value_mm,sigma_mm\n35,9,13\n41,51,43\n")
    (tmp_path / "m.toml").write_text(
        'name = "t"\n[material]\ndensity = 1600.0\nyield_stress = 30.0\nviscosity = 0.05\n'
        '[[observable]]\nkind = "deposit"\nfile = "dep.csv"\n'
    )
    dep = load_measurements(tmp_path / "m.toml").observable("deposit")
    assert dep.axis.tolist() == [0.35, 0.41] and dep.value_m.tolist() == [0.009, 0.051]
    assert dep.sigma_m.tolist() == [0.013, 0.043]


def test_a_length_too_large_for_the_flume_names_the_files_column_and_its_unit(tmp_path: Path) -> None:
    """The message named value_m / sigma_m and advised renaming the column to _mm even when the file's column
    was already sigma_mm; it names the file's column and asks whether the unit its name states is right."""
    with pytest.raises(CaseError) as err:
        load_measurements(_write_set(tmp_path, tip="time_s,value_m,sigma_mm\n0,0,300\n1,0.5,300\n"))
    assert err.value.field == "observable[0].sigma_mm"
    assert "a tip's sigma of 0.3 m" in str(err.value) and "is the column's unit (mm, as its name sigma_mm says)" in str(
        err.value
    )
    with pytest.raises(CaseError, match=r"are these mm or cm\? \(then name the column value_mm or value_cm\)"):
        load_measurements(_write_set(tmp_path, tip="time_s,value_m,sigma_m\n0,0,0.003\n1,500,0.003\n"))
