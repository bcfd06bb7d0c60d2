"""The synthetic sets shipped in pysph2d/data/synthetic are what pysph2d.synthetic makes (provenance)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pysph2d.case import load_case
from pysph2d.diagnose import LEVEL_RATIO, FitSettings
from pysph2d.measurements import DEFAULT_CASE, SYNTHETIC_DIR, load_measurements
from pysph2d.synthetic import HIDDEN, TRUTH_NUMERICS, generate


def test_truth_differs_from_the_fitting_model():
    """No inverse crime: the truth's resolution and kernel differ from the diagnosis model's (the default case)."""
    model = load_case(DEFAULT_CASE).numerics
    assert TRUTH_NUMERICS["particle_spacing_m"] != FitSettings().particle_spacing_m
    assert TRUTH_NUMERICS["kernel"] != model.kernel


def test_truth_differs_from_the_approximation_error_levels():
    """The correction is learnt from the levels i/2, i/4, ... (model kernel); the truth is none of them."""
    st = FitSettings()
    levels = [st.particle_spacing_m / LEVEL_RATIO**k for k in range(1, st.continuum_levels + 1)]
    assert all(abs(TRUTH_NUMERICS["particle_spacing_m"] - d) > 1e-6 for d in levels)


def test_every_shipped_set_is_listed_and_has_its_truth():
    assert {p.name for p in SYNTHETIC_DIR.iterdir() if p.is_dir()} == set(HIDDEN)
    for name in HIDDEN:
        truth = json.loads((SYNTHETIC_DIR / name / "truth.json").read_text())
        assert truth["numerics"] == TRUTH_NUMERICS


COARSE = {"particle_spacing_m": 0.005}  # the pipeline at a coarse truth: seconds, not minutes


def like_the_shipped_control(folder, values_within_m: float | None) -> None:
    """The generated control has the shipped one's observables, axes and sigma (and values within
    `values_within_m` RMS, when given)."""
    new = load_measurements(folder / "control_none" / "measurements.toml")
    old = load_measurements(SYNTHETIC_DIR / "control_none" / "measurements.toml")
    assert [o.kind for o in new.observables] == [o.kind for o in old.observables]
    for a, b in zip(new.observables, old.observables):
        np.testing.assert_array_equal(a.axis, b.axis)
        np.testing.assert_array_equal(a.sigma_m, b.sigma_m)
        if values_within_m is not None:
            assert np.sqrt(np.mean((a.value_m - b.value_m) ** 2)) < values_within_m


def test_the_generator_writes_the_shipped_layout(tmp_path, one_thread):
    """Same observables, axes and sigma as the shipped set, and truth.json records the numerics that ran."""
    generate(tmp_path, ["control_none"], numerics=COARSE)
    like_the_shipped_control(tmp_path, None)
    truth = json.loads((tmp_path / "control_none" / "truth.json").read_text())
    assert truth["numerics"] == {**TRUTH_NUMERICS, **COARSE}


@pytest.mark.slow  # the truth run at twice the truth's spacing (0.875 mm): about two minutes, not fifteen
def test_the_generator_writes_a_set_like_the_shipped_one(tmp_path, one_thread):
    """Same observables, axes and sigma; values equal up to the coarser run's discretisation (about 7 mm RMS
    from 0.4375 to 0.875 mm, docs/continuum.md section 14) and solver changes since generation (the shipped
    truth.json records its commit; a solver change of a few cm means: regenerate). Not a bit-for-bit
    provenance check: that is a fifteen-minute run (`python -m pysph2d.synthetic --only control_none`)."""
    generate(tmp_path, ["control_none"], numerics={"particle_spacing_m": 2 * TRUTH_NUMERICS["particle_spacing_m"]})
    like_the_shipped_control(tmp_path, 0.05)


def test_a_trial_is_the_same_truth_with_fresh_noise(tmp_path, one_thread):
    """pysph2d.verification.trials' copies: same truth run, a seed the shipped set does not use, other noise."""
    generate(tmp_path, ["control_none"], trials=(0, 2), numerics=COARSE)
    t0, t2 = (json.loads((tmp_path / d / "truth.json").read_text()) for d in ("control_none", "control_none_trial2"))
    shipped = json.loads((SYNTHETIC_DIR / "control_none" / "truth.json").read_text())
    assert t0["seed"] == shipped["seed"] != t2["seed"]
    assert t0["final_tip_m"] == t2["final_tip_m"] and t2["trial"] == 2
    a = load_measurements(tmp_path / "control_none" / "measurements.toml").observable("tip").value_m
    b = load_measurements(tmp_path / "control_none_trial2" / "measurements.toml").observable("tip").value_m
    assert not np.array_equal(a, b) and np.sqrt(np.mean((a - b) ** 2)) < 0.01  # noise of 3 mm each


def test_the_command_line_refuses_an_unknown_set_name(tmp_path, capsys):
    """--only with a name of no set made nothing and exited 0; now it is exit 2 listing the sets."""
    from pysph2d.synthetic import main

    with pytest.raises(SystemExit) as info:
        main(["--only", "hidden_coulomb", "--out", str(tmp_path)])
    assert info.value.code == 2 and "hidden_coulomb_friction" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_every_command_line_option_has_a_help_text(monkeypatch):
    """--help says what --out and --only are, and that the default --out holds the shipped sets."""
    from pysph2d.synthetic import main
    from tests.helpers import parser_of, undocumented_options

    parser = parser_of(main, monkeypatch)
    assert undocumented_options(parser) == []
    assert "shipped sets are replaced" in " ".join(parser.format_help().split())


def test_the_shipped_sets_record_the_default_lab_and_another_lab_moves_the_truth_and_the_clock():
    """Every shipped truth.json (both makers) holds synthetic.LAB's factors and clock offset; another Lab
    scales the truth case's material and shifts the observation's clock by its own offset."""
    from pysph2d.compare import ModelRun
    from pysph2d.synthetic import LAB, TIMES_S, Lab, observe, truth_case

    grid = SYNTHETIC_DIR.parent / "synthetic_grid"
    for folder in [*SYNTHETIC_DIR.iterdir(), *grid.iterdir()]:
        truth = json.loads((folder / "truth.json").read_text())
        assert {k: truth[k] for k in ("material_factors", "t0_s")} == LAB.record(), folder.name
    other = Lab(0.93, 1.07, -0.02)
    a, b = truth_case().material, truth_case(lab=other).material
    assert b.yield_stress_pa / a.yield_stress_pa == pytest.approx(0.93 / 1.06)
    assert b.viscosity_pa_s / a.viscosity_pa_s == pytest.approx(1.07 / 0.95)
    t = np.linspace(0.0, 2.5, 251)
    run = ModelRun(t, t.copy(), np.zeros_like(t), np.zeros_like(t), t, np.zeros_like(t), 1.0)  # tip = time
    quiet = np.random.default_rng(0)
    for lab in (LAB, other):
        tip = observe(run, quiet, lab)["tip"]
        inside = TIMES_S - lab.t0_s >= 0.0
        assert np.abs(tip - (TIMES_S - lab.t0_s))[inside].max() < 0.011  # the clock's offset, noise 3 mm read to 1 mm
