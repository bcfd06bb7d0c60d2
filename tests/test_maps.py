"""Hazard maps: on the DEM's grid and CRS, and their values against fields known by hand."""

import numpy as np
import pytest
import rasterio

from pysph2d.case import case_from_dict
from pysph2d.maps import MAP_NAMES, hazard_maps, write_maps
from pysph2d.release import make_release
from pysph2d.solver import Result, simulate
from pysph2d.terrain import make_terrain
from tests.helpers import SITE_CRS, plane_site_case, write_plane_tif

RHO = 1600.0


def _moved_result(tmp_path):
    """Two snapshots of the disc on a flat DEM: at rest at t = 0, then shifted 0.1 m in x and moving
    at u = 2 m/s, v = 0 at t = 0.5 s (built by hand, no run)."""
    write_plane_tif(tmp_path / "dem.tif")
    case = case_from_dict(plane_site_case("dem.tif"), base_dir=tmp_path)
    terrain = make_terrain(case.terrain, case.base_dir)
    rel = make_release(case, terrain)
    n = rel.x.size
    radius = np.full(n, 2.4 * 0.04)
    snap = {
        "time_s": np.array([0.0, 0.5]),
        "x_m": np.stack([rel.x, rel.x + 0.1]),
        "y_m": np.stack([rel.y, rel.y]),
        "volume_m3": np.stack([rel.volume, rel.volume]),
        "radius_m": np.stack([radius, radius]),
        "u_m_s": np.stack([np.zeros(n), np.full(n, 2.0)]),
        "v_m_s": np.zeros((2, n)),
    }
    return case, terrain, rel, Result(case, {}, snap)


def test_maps_against_hand_known_fields(tmp_path):
    case, terrain, rel, result = _moved_result(tmp_path)
    maps = hazard_maps(result, terrain)
    wet_late = maps.deposit_thickness_m > case.output.thickness_threshold_m
    # every particle moves at 2 m/s: the depth-weighted speed is 2 m/s wherever it is wet, rho v^2 the pressure
    assert np.allclose(maps.peak_speed_m_s[wet_late], 2.0, rtol=1e-12)
    assert np.allclose(maps.peak_pressure_pa[wet_late], RHO * 4.0, rtol=1e-12)
    # the deposit holds the released volume (flat bed: h = H); the kernel sum integrates to sum V
    vol = maps.deposit_thickness_m.sum() * terrain.dx * terrain.dy
    assert vol == pytest.approx(rel.volume.sum(), rel=0.01)
    # arrival: nodes wet at t = 0 arrive at 0, those wet only after the shift at 0.5 s
    x = terrain.x0 + terrain.dx * np.arange(terrain.nx)
    centre_col = int(np.argmin(np.abs(x - case.release.centre_x_m)))
    row = int(np.argmin(np.abs(terrain.y0 + terrain.dy * np.arange(terrain.ny) - case.release.centre_y_m)))
    # 0.31 m ahead of the centre: beyond the kernel support (R = 0.096 m) of the disc's outer particles
    # (<= 0.2 m) at t = 0, well inside it once they have moved 0.1 m
    lead = int(np.argmin(np.abs(x - (case.release.centre_x_m + 0.31))))
    assert maps.arrival_time_s[row, centre_col] == 0.0 and maps.arrival_time_s[row, lead] == 0.5
    assert np.isnan(maps.arrival_time_s[0, 0]) and maps.peak_thickness_m[0, 0] == 0.0
    assert np.all(maps.peak_thickness_m >= maps.deposit_thickness_m)
    assert maps.peak_thickness_m[row, centre_col] == pytest.approx(0.05, rel=0.05)  # the disc's 5 cm


@pytest.mark.parametrize("suffix", [".tif", ".asc"])
def test_maps_read_back_georeferenced_to_the_dem_grid(tmp_path, suffix):
    case, terrain, _, result = _moved_result(tmp_path)
    maps = hazard_maps(result, terrain)
    files = write_maps(maps, tmp_path / "maps")
    assert sorted(p.name for p in files if p.suffix == suffix) == sorted(n + suffix for n in MAP_NAMES)
    with rasterio.open(tmp_path / "dem.tif") as dem:
        dem_transform, dem_crs, dem_shape = dem.transform, dem.crs, dem.shape
    for name in MAP_NAMES:
        # GDAL reads ESRI ASCII as float32 unless told (the file holds 10 significant digits)
        with rasterio.Env(AAIGRID_DATATYPE="Float64"), rasterio.open(tmp_path / "maps" / f"{name}{suffix}") as src:
            assert src.crs == rasterio.crs.CRS.from_string(SITE_CRS) == dem_crs
            assert src.shape == dem_shape
            # the same pixels to a micrometre (coordinates of 5e6 m round at 1e-9 m)
            assert all(a == pytest.approx(b, abs=1e-6) for a, b in zip(src.transform, dem_transform))
            back = src.read(1, masked=True).filled(np.nan)[::-1]
        np.testing.assert_allclose(back, getattr(maps, name), rtol=1e-9, equal_nan=True)


def test_maps_sampled_every_step_contain_those_of_the_output_times(tmp_path):
    # the output states are steps of the run too: every peak sampled per step is >= the one read from the
    # snapshots, the arrival no later, the deposit the same
    from pysph2d.solver import simulate

    write_plane_tif(tmp_path / "dem.tif", slope_deg=15.0)
    case = case_from_dict(plane_site_case("dem.tif", numerics={"end_time_s": 0.4}), base_dir=tmp_path)
    res = simulate(case, peaks=True)
    every_step = res.maps
    res.maps = None
    at_outputs = hazard_maps(res)
    assert np.all(every_step.peak_thickness_m >= at_outputs.peak_thickness_m)
    assert np.all(every_step.peak_speed_m_s >= at_outputs.peak_speed_m_s)
    assert np.all(every_step.peak_pressure_pa >= at_outputs.peak_pressure_pa)
    assert np.array_equal(every_step.deposit_thickness_m, at_outputs.deposit_thickness_m)
    both = np.isfinite(at_outputs.arrival_time_s)
    assert np.all(every_step.arrival_time_s[both] <= at_outputs.arrival_time_s[both])
    assert np.isfinite(every_step.arrival_time_s).sum() >= both.sum()
    assert (every_step.peak_speed_m_s > at_outputs.peak_speed_m_s).any()  # the steps between outputs count


def test_a_release_at_rest_keeps_its_volume_in_the_deposit_map(tmp_path):
    # a yield stress far above the drive: nothing moves, so the deposit map must hold the released volume
    # (the kernel sum's quadrature on the DEM nodes; independent of the solver's time stepping) and the
    # peak thickness is the deposit, every wet node arriving at t = 0
    from pysph2d.site import release_top, site_observables
    from pysph2d.solver import simulate

    write_plane_tif(tmp_path / "dem.tif", slope_deg=10.0)
    data = plane_site_case("dem.tif", material={"yield_stress_pa": 1e5}, numerics={"end_time_s": 0.2})
    case = case_from_dict(data, base_dir=tmp_path)
    res = simulate(case, peaks=True)
    maps = res.maps
    # peak = deposit and arrival 0 up to the kernel radius's one adaptation at the first step (R = k i at
    # t = 0, then k sqrt(V/H): the fringe of the field moves by a fraction of a cell, nothing else)
    first_step = res.info["at_rest_since_s"]
    assert 0 < first_step < 0.1 and res.info["steps"] == 1
    assert np.all(maps.peak_thickness_m >= maps.deposit_thickness_m)
    arrival = maps.arrival_time_s[np.isfinite(maps.arrival_time_s)]
    assert np.all((arrival == 0.0) | (arrival == first_step)) and np.mean(arrival == 0.0) > 0.8
    assert np.all(maps.peak_speed_m_s == 0.0)
    terrain = make_terrain(case.terrain, case.base_dir)
    top = release_top(terrain, res.snapshots["x_m"][0], res.snapshots["y_m"][0])
    obs = site_observables(maps, terrain, top)
    assert obs.deposit_volume_m3 == pytest.approx(res.info["released_volume_m3"], rel=0.02)
    assert obs.deposit_centroid_x_m == pytest.approx(case.release.centre_x_m, abs=0.01)


def test_a_run_that_kept_only_its_last_snapshot_has_no_maps_to_read(tmp_path):
    """Its "peaks" would be those of the last time (a valley at 20 s: 1.60 m against 5.19 m sampled every
    step): refused, naming what to simulate with."""
    write_plane_tif(tmp_path / "dem.tif", slope_deg=15.0)
    case = case_from_dict(plane_site_case("dem.tif", numerics={"end_time_s": 0.3}), base_dir=tmp_path)
    res = simulate(case, snapshots="last")
    with pytest.raises(ValueError, match="snapshots='all' or peaks=True"):
        hazard_maps(res)
