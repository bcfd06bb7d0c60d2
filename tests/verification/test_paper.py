"""The paper reproduction: geometry and material helpers against the paper's own numbers, the
exactly filled release box, the shipped examples, and the flume at a coarse resolution (k-trend,
volume conservation, the h_c mass-balance bound)."""

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from pysph2d import load_case
from pysph2d.materials import mud
from pysph2d.release import make_release
from pysph2d.terrain import make_terrain
from pysph2d.verification import cola
from pysph2d.verification.paper_runs import deposit_stats, execute

ROOT = Path(__file__).resolve().parents[2]
COARSE_M = 0.01


def test_wedge_reading_gives_the_papers_volume():
    # Testing Program: "two triangular sides (7 x 14 x 12 cm), spaced out of 15 cm ... 636.5 cm3"
    w = cola.wedge_from_bed(0.07, 0.14, 0.15)
    assert w.volume_m3 * 1e6 == pytest.approx(636.5, abs=0.05)
    assert w.free_surface_m == pytest.approx(0.12, abs=0.0015)  # the paper's "12 cm"
    assert w.bed_angle_deg == pytest.approx(30.0, abs=1e-9)  # the incline's 30 deg
    assert w.gate_normal_thickness_m == pytest.approx(0.07 * math.cos(math.radians(30)))
    literal = cola.wedge_from_legs(0.07, 0.12, 0.15)  # 12 cm taken literally
    assert literal.volume_m3 * 1e6 == pytest.approx(630.0)
    assert literal.along_bed_m == pytest.approx(math.hypot(0.07, 0.12))


@pytest.mark.parametrize("spacing_m", [0.01, 0.0075, 0.005, 0.0035])
def test_release_fills_the_box_exactly(spacing_m):
    case = cola.flume_case(spacing_m=spacing_m)
    terrain = make_terrain(case.terrain)
    rel = make_release(case, terrain)
    wedge = cola.wedge_from_bed(0.07, 0.14, 0.15)
    assert rel.volume.sum() == pytest.approx(wedge.volume_m3, rel=1e-9)
    assert rel.x.max() < rel.front_x_m and rel.x.min() > 0.0  # nothing beyond the gate or the back wall
    assert np.abs(rel.y).max() < 0.075  # nor outside the triangular sides
    assert rel.front_x_m == pytest.approx(0.14 * math.cos(math.radians(30)))


def test_grid_and_particle_counts():
    # Numerical Tests: "a grid with 10,547 nodes spaced of 0.1 m ... 2,601 particles ... i = 0.005 m"
    assert cola.factor_pairs(10547) == [(53, 199)]
    assert cola.grid_nodes(0.52, 1.98, 0.01) == 10547
    assert cola.grid_nodes(0.50, 2.00, 0.1) == 126  # what a 0.1 m grid would hold
    assert (51, 51) in cola.factor_pairs(2601)
    assert cola.lattice_count(0.14 * math.cos(math.radians(30)), 0.15, 0.005) == 720
    assert cola.lattice_count(0.14, 0.15, 0.005) == 840


def test_eq12_and_the_arrest_thickness():
    # eq. (12) with h_max = 7 cm: the paper's 0.006 s is the bound for dx = i = 5 mm, not for 0.01 m
    assert cola.eq12_time_step_s(0.005, 0.07) == pytest.approx(0.00603, abs=1e-5)
    assert cola.eq12_time_step_s(0.01, 0.07) == pytest.approx(0.0121, abs=1e-4)
    # theory.md §0 table (G_s = 2.70): h_c = 1.7 cm at W = 0.67, 3.2 cm at W = 0.57
    assert cola.arrest_thickness_m(mud(0.67)) == pytest.approx(0.0173, abs=2e-4)
    assert cola.arrest_thickness_m(mud(0.57)) == pytest.approx(0.0322, abs=2e-4)
    length = cola.deposit_length_at_arrest_m(636.5e-6, cola.arrest_thickness_m(mud(0.67)), 0.24)
    assert length == pytest.approx(0.153, abs=0.002)  # issue 4: "about 15 cm"
    taus = [mud(0.67, gs).yield_stress_pa for gs in cola.GS_RANGE]
    assert taus[0] > taus[1] > taus[2]  # more solid weight per volume: fewer solids


def test_data_file_holds_the_papers_values():
    ref = cola.paper()
    assert ref["experiment_A_W67"]["max_tip_displacement_m"] == 0.772
    assert ref["sph_A_W67"]["max_tip_displacement_k2_m"] == 0.84
    assert ref["sph_A_W67"]["time_step_s"] == 0.006
    assert ref["sph_A_W67"]["smoothing_ratios"] == [0.5, 2.0, 10.0]
    assert ref["box"]["volume_m3"] == pytest.approx(636.5e-6)


@pytest.mark.parametrize("sample", ["A-W57", "A-W67"])
def test_examples_match_the_case_builder(sample):
    path = ROOT / "examples" / f"cola_{sample.replace('-', '_')}.toml"
    shipped = load_case(path)
    built = cola.flume_case(sample, time_step_s=0.0)
    m = mud(cola.WATER_CONTENTS[sample])
    assert shipped.material.yield_stress_pa == pytest.approx(m.yield_stress_pa, abs=0.05)
    assert shipped.material.viscosity_pa_s == pytest.approx(m.viscosity_pa_s, abs=5e-5)
    assert shipped.material.density_kg_m3 == pytest.approx(m.density_kg_m3, abs=0.05)
    assert shipped.release == built.release and shipped.terrain == built.terrain
    assert "time_step_s" in tomllib.loads(path.read_text())["numerics"]


@pytest.fixture(scope="module")
def coarse_runs():
    """The flume at i = 1 cm: the paper's k with the kernel radius fixed (its h' = k i) and variable."""
    return {
        "fixed0.5": execute("k=0.5 fixed", "A-W67", 0.5, "fixed", COARSE_M, 0.006, watch=True),
        "fixed2": execute("k=2 fixed", "A-W67", 2.0, "fixed", COARSE_M, 0.006),
        "fixed10": execute("k=10 fixed", "A-W67", 10.0, "fixed", COARSE_M, 0.006),
        "var2": execute("k=2 variable", "A-W67", 2.0, "variable", COARSE_M, 0.0),
        "var10": execute("k=10 variable", "A-W67", 10.0, "variable", COARSE_M, 0.0),
    }


def test_k_trend_with_a_fixed_kernel_radius(coarse_runs):
    # Fig. 10: run-out falls as k rises. k = 0.5 columns slide alone off the 1 m horizontal plane.
    f05, f2, f10 = coarse_runs["fixed0.5"], coarse_runs["fixed2"], coarse_runs["fixed10"]
    assert not f05.ok and "left the terrain" in f05.failure
    assert f05.partial is not None and f05.partial[1][-1] > f2.result.final_tip_m
    assert f2.result.final_tip_m > f10.result.final_tip_m + 0.5


def test_variable_radius_obeys_the_arrest_bound(coarse_runs):
    # With R following the spreading no column decouples: the run-out is set by tau_c, far short of
    # the paper's 77-84 cm, and the deposit on the incline is on average thinner than h_c (a layer
    # with a flat surface thicker than h_c would still move; single particles may exceed h_c where
    # the surface gradient opposes the slope, so the maximum is not bounded by h_c).
    hc = cola.arrest_thickness_m(mud(0.67))
    for key in ("var2", "var10"):
        run = coarse_runs[key]
        assert run.ok and run.result.final_tip_m < 0.4
        assert deposit_stats(run.result, hc)["deposit_h_mean_m"] < hc


def test_flume_conserves_volume(coarse_runs):
    exact = cola.wedge_from_bed(0.07, 0.14, 0.15).volume_m3
    for run in coarse_runs.values():
        if run.ok:
            vol = run.result.series["volume_m3"]
            assert np.all(np.abs(vol / exact - 1.0) < 1e-12)
            assert run.result.snapshots["volume_m3"][-1].sum() == pytest.approx(exact, rel=1e-12)


def test_lone_particle_depth_and_the_old_lattice_volume():
    # theory.md §1.8: k = 0.5, a lone particle's depth is 7.28 times the true one (cubic spline W(0) = 1.8189/R^2)
    assert cola.lone_depth_ratio(0.5) == pytest.approx(7.28, abs=0.01)
    assert cola.lone_depth_ratio(2.0) == pytest.approx(1.8189 / 4, rel=1e-3)
    # issue 4: the square lattice of the first release held ~623.5 cm3 of the 636.5 cm3 at i = 5 mm
    wedge = cola.wedge_from_bed(0.07, 0.14, 0.15)
    assert cola.square_lattice_volume_m3(wedge, 0.005) * 1e6 == pytest.approx(623.5, abs=0.1)
