"""Particles that leave the DEM: stop the run (saying when and where), or remove them and log the lost volume."""

import numpy as np
import pytest

from pysph2d.case import case_from_dict
from pysph2d.errors import SimulationError
from pysph2d.solver import simulate
from tests.helpers import SITE_X0_M, plane_site_case, write_plane_tif


def _case(tmp_path, on_leave):
    write_plane_tif(tmp_path / "dem.tif", slope_deg=25.0, nx=61, ny=41)  # 1.2 m x 0.8 m
    data = plane_site_case(
        "dem.tif",
        terrain={"on_leave": on_leave},
        release={"centre_x_m": SITE_X0_M + 0.85, "radius_m": 0.15},
        material={"rheology": "frictionless"},
        numerics={"end_time_s": 0.6},
    )
    return case_from_dict(data, base_dir=tmp_path)


def test_stop_says_when_and_where_in_full_coordinates(tmp_path):
    with pytest.raises(
        SimulationError, match=r"left the terrain at t = .* at x = 400001\.\d{3} m, y = 5000000\.\d{3} m"
    ):
        simulate(_case(tmp_path, "stop"))


def test_remove_goes_on_and_accounts_for_every_cubic_metre(tmp_path):
    res = simulate(_case(tmp_path, "remove"))
    ser = res.series
    released = res.info["released_volume_m3"]
    lost = ser["lost_volume_m3"]
    assert lost[0] == 0.0 and lost[-1] > 0.2 * released and np.all(np.diff(lost) >= 0)
    # what is on the DEM plus what left it is what was released, at every output time
    np.testing.assert_allclose(ser["volume_m3"] + lost, released, rtol=1e-12)
    assert res.info["lost_volume_m3"] == lost[-1]
    # snapshots keep the release's particles in its order, NaN once removed
    x = res.snapshots["x_m"]
    assert np.isfinite(x[0]).all() and np.isnan(x[-1]).any()
    gone = np.isnan(x[-1])
    np.testing.assert_allclose(res.snapshots["volume_m3"][0][gone].sum(), lost[-1], rtol=1e-12)


def _holed(tmp_path, on_leave):
    """The tilted plane with no data downslope of x = 1.0 m (columns 50 on), as real DEMs have at their margins."""
    import rasterio

    case = _case(tmp_path, on_leave)
    with rasterio.open(tmp_path / "dem.tif", "r+") as dem:
        dem.nodata = -9999.0
        z = dem.read(1)
        z[:, 50:] = -9999.0
        dem.write(z, 1)
    return case.replace(numerics={"end_time_s": 0.3})


def test_no_data_cells_stop_or_remove_like_the_dem_edge(tmp_path):
    from pysph2d.maps import hazard_maps

    with pytest.raises(SimulationError, match=r"no-data area at t = .* x = 40000\d\.\d{3} m"):
        simulate(_holed(tmp_path, "stop"))
    res = simulate(_holed(tmp_path, "remove"))
    lost = res.series["lost_volume_m3"]
    assert lost[-1] > 0.2 * res.info["released_volume_m3"]
    # removed before any recorded time once on a cell whose stencil touches the hole: the hole starts at
    # node 50 (x = 1.00 m), the slopes reach one node further (49), so cells from node 48 (0.96 m) are off
    assert np.nanmax(res.snapshots["x_m"]) < SITE_X0_M + 0.96
    maps = hazard_maps(res)
    assert np.isnan(maps.peak_thickness_m[:, 50:]).all() and np.isfinite(maps.peak_thickness_m[:, :50]).all()


def test_leaving_past_the_edge_of_a_dem_with_holes_is_said_as_leaving_it(tmp_path):
    """On a DEM with no-data nodes (here a corner far upslope of the flow), a particle that ran past the DEM's
    edge was reported as having "reached the DEM's no-data area" (fill the DEM there), without its speed or the
    DEM's extent; the flow never came near the hole, so the run must stop as the hole-free DEM's run does."""
    import rasterio

    case = _case(tmp_path, "stop")
    with pytest.raises(SimulationError) as plain:
        simulate(case)
    with rasterio.open(tmp_path / "dem.tif", "r+") as dem:
        dem.nodata = -9999.0
        z = dem.read(1)
        z[-3:, :3] = -9999.0  # the last rows are the southern edge, the first columns upslope (x < 0.06 m)
        dem.write(z, 1)
    with pytest.raises(SimulationError) as holed:
        simulate(case)
    assert "left the terrain" in str(plain.value)
    assert str(holed.value) == str(plain.value)


def test_remove_with_an_effect_goes_on_with_the_remaining_particles(tmp_path):
    case = _case(tmp_path, "remove")
    plain = simulate(case)
    rough = simulate(case.replace(effects=[{"name": "coulomb_friction", "phi_deg": 15.0}]))
    lost = rough.series["lost_volume_m3"]
    np.testing.assert_allclose(rough.series["volume_m3"] + lost, rough.info["released_volume_m3"], rtol=1e-12)
    assert 0 < lost[-1] < plain.series["lost_volume_m3"][-1]  # friction keeps more of it on the DEM


def test_a_release_on_no_data_cells_says_so_without_the_dem_extent(tmp_path):
    """A release on cells next to the no-data hole is refused as such; the DEM's extent, which holds the
    point, is not quoted as if the point lay outside it."""
    from pysph2d.errors import CaseError

    case = _holed(tmp_path, "stop").replace(release={"centre_x_m": SITE_X0_M + 1.0})
    with pytest.raises(CaseError, match="lies on a cell next to the DEM's no-data nodes: particle at") as err:
        simulate(case)
    assert "off the DEM" not in str(err.value) and err.value.field == "release"


def test_an_effect_with_per_particle_state_follows_the_particles_that_remain(tmp_path):
    """A plug-in keeping per-particle state (a travelled distance) had no way to know which particles were
    removed: its arrays stayed at the release's length and its next step raised a broadcast error (exit 3).
    sim.ids, each particle's index in the release, lets it index its state."""
    from pysph2d.effects import Effect, Param

    class Travelled(Effect):
        name = "travelled_test"
        params = (Param("growth_per_m", "1/m", 0.0, 10.0, 0.0),)

        def setup(self, sim):
            self.s = np.zeros(sim.n)

        def before_step(self, sim, t_s, dt_s):
            sim.tau_y_factor[:] *= 1.0 + self["growth_per_m"] * self.s[sim.ids]

        def after_step(self, sim, t_s, dt_s):
            self.s[sim.ids] += sim.speed_along_bed() * dt_s

    case = _case(tmp_path, "remove").replace(material={"rheology": "bingham", "yield_stress_pa": 1.0})
    effect = Travelled(growth_per_m=0.1)
    result = simulate(case, effects=[effect])
    assert result.series["lost_volume_m3"][-1] > 0 and effect.s.max() > 0.1
