"""Rung conservation at quick resolution: volume, momentum, energy, radial symmetry."""

from pathlib import Path

from pysph2d.verification import conservation


def test_conservation_quick(tmp_path: Path):
    res = conservation.run(quick=True, out_dir=tmp_path)
    m = res.metrics
    assert m["volume_rel_change"] < 1e-13 and m["grid_volume_rel_error"] < 1e-3
    assert m["momentum_rel_drift"] < 1e-12
    # the energy rise is the first-order integrator's: it shrinks with dt (at 10 mm the variable-R part
    # is not yet asymptotic; the full-resolution rung asserts order >= 0.8 and an extrapolated rise <= 1e-3)
    assert m["energy_rise_half_courant"] < 0.75 * m["energy_rise"] and m["energy_rise_extrapolated"] < 0.01
    assert m["energy_final_over_initial"] < 1.0
    assert m["front_radius_spread_over_spacing"] <= 2.0
    assert m["front_radius_mean_m"] > conservation.R0_M  # the disc spread
    assert (tmp_path / res.figures[0]).is_file()


def test_a_spread_below_the_sampling_step_is_not_printed_as_a_measured_zero():
    # at i = 10 mm the radii are sampled every 1.25 mm: equal samples mean a spread below that, not 0.00 mm
    assert conservation.spread_text(0.0, 0.01) == "below the radius sampling step i/8 = 1.25 mm"
    assert conservation.spread_text(0.0025, 0.01) == "2.50 mm = 0.25 i"
