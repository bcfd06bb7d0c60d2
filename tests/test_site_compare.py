"""compare on a site's maps: outline distance, thickness RMSE, area mismatch and run-out error against
values computed by hand (maps and measurements built by hand, no run), and the set's refusals."""

import math

import numpy as np
import pytest
import rasterio
import shapely

from pysph2d.case import case_from_dict, to_toml
from pysph2d.errors import CaseError
from pysph2d.maps import HazardMaps, terrain_grid
from pysph2d.measurements import load_measurements
from pysph2d.site_compare import SiteRun, chi2_of, misfit_terms, outline_distance
from pysph2d.terrain import make_terrain
from tests.helpers import SITE_CRS, SITE_X0_M, SITE_Y0_M, plane_site_case, write_geojson, write_plane_tif

X0, Y0 = SITE_X0_M, SITE_Y0_M


def test_outline_distance_of_two_offset_squares():
    # [0,10]^2 and [1,11]x[0,10]: from either boundary to the other the mean distance is 20/40 = 0.5 m
    # (left edge 1, right edge 10 - 2 x 1/2, the top and bottom overhangs 1/2 each; by hand)
    a, b = shapely.box(0, 0, 10, 10), shapely.box(1, 0, 11, 10)
    assert outline_distance(a, b, 0.001) == pytest.approx(0.5, abs=1e-3)
    assert outline_distance(a, a, 0.01) == 0.0
    assert math.isinf(outline_distance(a, shapely.Polygon(), 0.01))


def _site(tmp_path):
    """A flat GeoTIFF site (2 cm nodes), its case, and a measurement set of hand-made maps."""
    write_plane_tif(tmp_path / "dem.tif")
    case = case_from_dict(plane_site_case("dem.tif"), base_dir=tmp_path)
    (tmp_path / "site.toml").write_text(to_toml(case))
    terrain = make_terrain(case.terrain, case.base_dir)
    i, j = np.meshgrid(np.arange(terrain.nx), np.arange(terrain.ny))
    measured = np.where((i >= 20) & (i < 60) & (j >= 10) & (j < 30), 0.12, 0.0)  # 40 x 20 nodes of 12 cm
    profile = {
        "driver": "GTiff", "width": terrain.nx, "height": terrain.ny, "count": 1, "dtype": "float64", "crs": SITE_CRS,
    }  # fmt: skip
    with rasterio.open(tmp_path / "dem.tif") as dem:
        profile["transform"] = dem.transform
    for name, values in (("deposit.tif", measured), ("affected.tif", (measured > 0).astype(float))):
        with rasterio.open(tmp_path / name, "w", **profile) as dst:
            dst.write(values[::-1], 1)
    # the measured outline: the same 40 x 20 cells, from x0 + 19.5 dx to x0 + 59.5 dx
    d = 0.02
    x_a, x_b, y_a, y_b = X0 + 19.5 * d, X0 + 59.5 * d, Y0 + 9.5 * d, Y0 + 29.5 * d
    write_geojson(tmp_path / "outline.geojson", [[(x_a, y_a), (x_b, y_a), (x_b, y_b), (x_a, y_b)]])
    (tmp_path / "path.geojson").write_text(
        '{"type": "FeatureCollection", "crs": {"type": "name", "properties": {"name": "EPSG:32632"}}, '
        '"features": [{"type": "Feature", "properties": {}, "geometry": '
        f'{{"type": "LineString", "coordinates": [[{X0}, {Y0 + 0.4}], [{X0 + 2.0}, {Y0 + 0.4}]]}}}}]}}'
    )
    (tmp_path / "m.toml").write_text(
        'name = "hand"\ncase = "site.toml"\n[material]\ndensity = 1600.0\nyield_stress = 20.0\nviscosity = 0.5\n'
        '[[map]]\nkind = "outline"\nfile = "outline.geojson"\nsigma_m = 0.05\n'
        '[[map]]\nkind = "deposit_raster"\nfile = "deposit.tif"\nsigma_m = 0.01\n'
        '[[map]]\nkind = "affected_raster"\nfile = "affected.tif"\nsigma_m2 = 0.01\n'
        '[[map]]\nkind = "runout_path"\nfile = "path.geojson"\nvalue_m = 1.25\nsigma_m = 0.05\n'
    )
    return terrain, load_measurements(tmp_path / "m.toml")


def test_compare_on_an_outline_a_deposit_raster_an_area_and_a_path(tmp_path):
    terrain, mset = _site(tmp_path)
    assert [o.kind for o in mset.maps] == ["outline", "deposit_raster", "affected_raster", "runout_path"]
    i, j = np.meshgrid(np.arange(terrain.nx), np.arange(terrain.ny))
    # the model: the same rectangle moved 5 nodes (10 cm) east, 10 cm thick
    dep = np.where((i >= 25) & (i < 65) & (j >= 10) & (j < 30), 0.10, 0.0)
    shape = dep.shape
    arrival = np.where(dep > 0, 1.0, np.nan)
    maps = HazardMaps(terrain_grid(terrain), dep, np.zeros(shape), np.zeros(shape), dep, arrival, 0.001)
    terms = {t.kind: t for t in misfit_terms(SiteRun(maps), mset)}
    # outline: two 0.8 x 0.4 m rectangles 0.1 m apart along x: the mean distance 0.1 x (0.4 + 0.4 + 0.7 ...)
    # by the square argument above: left 0.4 x 0.1, right 0.4 x 0.1 - 2 x 0.1^2/2, overhangs 0.1^2/2 each
    expected = (0.4 * 0.1 + (0.4 * 0.1 - 0.01) + 0.005 + 0.005) / 2.4
    assert terms["outline"].value == pytest.approx(expected, abs=2e-4)
    # thickness: overlap 35 x 20 nodes differ by 2 cm, 5 x 20 only measured (12 cm), 5 x 20 only modelled (10 cm)
    rmse = math.sqrt((700 * 0.02**2 + 100 * 0.12**2 + 100 * 0.10**2) / 900)
    assert terms["deposit_raster"].value == pytest.approx(rmse, rel=1e-9)
    assert terms["deposit_raster"].z == pytest.approx(rmse / 0.01, rel=1e-9)
    assert terms["affected_raster"].value == pytest.approx(200 * 0.02**2, rel=1e-6)  # 2 x 5 x 20 cells
    # run-out: the model's last affected node is at x0 + 64 dx = 1.28 m along the path; measured 1.25 m
    assert terms["runout_path"].value == pytest.approx(1.28 - 1.25, abs=1e-6)
    assert chi2_of(list(terms.values())) == pytest.approx(sum(t.z**2 for t in terms.values()))
    failed = misfit_terms(SiteRun(None, "left the DEM"), mset)
    assert all(math.isinf(t.value) for t in failed) and math.isinf(chi2_of(failed))


def test_bad_map_observables_are_refused_naming_the_field(tmp_path):
    _site(tmp_path)
    text = (tmp_path / "m.toml").read_text()
    with rasterio.open(tmp_path / "deposit.tif") as src:
        profile, data = src.profile, src.read(1)
    profile["crs"] = "EPSG:32633"  # the next UTM zone: the same numbers, another place
    with rasterio.open(tmp_path / "deposit33.tif", "w", **profile) as dst:
        dst.write(data, 1)
    for bad, words in (
        (text.replace("sigma_m = 0.05\n", "sigma_m = -1.0\n", 1), r"map\[0\].sigma_m: must be > 0"),
        (text.replace('kind = "outline"', 'kind = "outlines"'), r"map\[0\].kind: must be one of"),
        (text.replace('file = "outline.geojson"', 'file = "path.geojson"'), r"map\[0\].file: .*LineString"),
        (text.replace('case = "site.toml"\n', ""), "case: a set with"),
        (text + '[[observable]]\nkind = "tip"\nfile = "tip.csv"\n', "map: a set holds either"),
        (text.replace("deposit.tif", "deposit33.tif"), r"map\[1\].file: deposit33.tif is in EPSG:32633, not in"),
    ):
        (tmp_path / "bad.toml").write_text(bad)
        with pytest.raises(CaseError, match=words):
            load_measurements(tmp_path / "bad.toml")


def test_a_measured_map_wholly_off_the_dem_is_refused(tmp_path):
    """An outline without a CRS in lon/lat on a metre DEM was taken in the DEM's CRS and compared (an outline
    distance of about 6e5 m, unrefused); a map that does not overlap the DEM is refused naming it."""
    import pyogrio
    from rasterio.warp import transform_geom

    _site(tmp_path)
    text = (tmp_path / "m.toml").read_text()
    square = shapely.box(X0 + 0.4, Y0 + 0.2, X0 + 1.2, Y0 + 0.6)
    lonlat = shapely.geometry.shape(transform_geom(SITE_CRS, "EPSG:4326", shapely.geometry.mapping(square)))
    wkb = np.array([shapely.to_wkb(lonlat)], dtype=object)
    pyogrio.raw.write(tmp_path / "deg.shp", wkb, [], [], geometry_type="Polygon", crs=None, driver="ESRI Shapefile")
    (tmp_path / "bad.toml").write_text(text.replace('file = "outline.geojson"', 'file = "deg.shp"'))
    with pytest.raises(CaseError, match=r"^map\[0\].file: deg.shp lies wholly off the DEM .*give the file its CRS"):
        load_measurements(tmp_path / "bad.toml")


def test_a_measured_raster_of_another_cell_size_is_sampled_not_read_node_by_node(tmp_path):
    """A deposit raster with the DEM's first node and node counts but 4 cm cells (the DEM's 2 cm) was
    compared node by node with the model's map, as if on the DEM's grid; it is sampled at its own nodes."""
    from pysph2d.georaster import RasterGrid, write_raster

    terrain, _ = _site(tmp_path)
    grid = RasterGrid(terrain.x0, terrain.y0, 2 * terrain.dx, 2 * terrain.dy, terrain.nx, terrain.ny, terrain.crs_wkt)
    gx, gy = np.meshgrid(grid.x, grid.y)  # every other node of the DEM's, and as many beyond it
    write_raster(tmp_path / "coarse.tif", grid, np.where((gx < X0 + 0.39) & (gy < Y0 + 0.19), 0.1, 0.0))
    text = (tmp_path / "m.toml").read_text().replace("deposit.tif", "coarse.tif")
    (tmp_path / "coarse.toml").write_text(text)
    mset = load_measurements(tmp_path / "coarse.toml")
    shape = (terrain.ny, terrain.nx)
    i, j = np.meshgrid(np.arange(terrain.nx), np.arange(terrain.ny))
    dep = np.where((i < 20) & (j < 10), 0.1, 0.0)  # x < x0 + 0.4 m, y < y0 + 0.2 m: the measured block
    maps = HazardMaps(terrain_grid(terrain), dep, np.zeros(shape), np.zeros(shape), dep, np.ones(shape), 0.001)
    terms = {t.kind: t for t in misfit_terms(SiteRun(maps), mset)}
    assert terms["deposit_raster"].value == pytest.approx(0.0, abs=1e-9)


def test_a_site_run_is_read_back_from_the_run_cache(tmp_path, monkeypatch):
    """A site set's runs were never cached (each site diagnosis ran them all again); the entry gives the
    same maps and grid, bit for bit, and a failed run keeps its reason."""
    from pysph2d import runcache
    from pysph2d.maps import MAP_NAMES
    from pysph2d.site_compare import SiteRun, _decode, _encode, run_site, site_case

    monkeypatch.setenv("PYSPH2D_CACHE", "1")
    monkeypatch.setenv("PYSPH2D_CACHE_DIR", str(tmp_path / "runs"))
    monkeypatch.setattr(runcache, "MIN_STORE_S", 0.0)  # this run takes a fraction of a second
    _, mset = _site(tmp_path)
    first = run_site(site_case(mset))
    assert len(list((tmp_path / "runs").glob("site-*.npz"))) == 1
    monkeypatch.setattr("pysph2d.site_compare.simulate", lambda *a, **k: pytest.fail("ran again"))
    again = run_site(site_case(mset))
    assert first.maps is not None and again.maps is not None and again.maps.grid == first.maps.grid
    for name in MAP_NAMES:
        np.testing.assert_array_equal(getattr(again.maps, name), getattr(first.maps, name))
    assert again.maps.threshold_m == first.maps.threshold_m
    assert (again.end_speed_m_s, again.peak_speed_m_s) == (first.end_speed_m_s, first.peak_speed_m_s)
    assert _decode(_encode(SiteRun(None, "left the DEM"))) == SiteRun(None, "left the DEM")


def test_a_measured_rasters_no_data_nodes_are_left_out(tmp_path):
    """A LiDAR gap (no-data nodes) inside the deposit was read as 0 m of deposit (and as not affected): the
    model's deposit there counted as misfit. Not measured is not zero: the nodes are left out of the terms."""
    from pysph2d.georaster import RasterGrid, write_raster

    terrain, _ = _site(tmp_path)
    grid = RasterGrid(terrain.x0, terrain.y0, terrain.dx, terrain.dy, terrain.nx, terrain.ny, terrain.crs_wkt)
    i, j = np.meshgrid(np.arange(terrain.nx), np.arange(terrain.ny))
    dep = np.where((i < 20) & (j < 10), 0.1, 0.0)
    gap = (i >= 5) & (i < 10) & (j < 10)  # a strip of the deposit the survey missed
    write_raster(tmp_path / "gappy.tif", grid, np.where(gap, np.nan, dep))
    write_raster(tmp_path / "gappy_hit.tif", grid, np.where(gap, np.nan, (dep > 0).astype(float)))
    text = (
        (tmp_path / "m.toml").read_text().replace("deposit.tif", "gappy.tif").replace("affected.tif", "gappy_hit.tif")
    )
    (tmp_path / "gappy.toml").write_text(text)
    mset = load_measurements(tmp_path / "gappy.toml")
    assert np.isnan(mset.maps[[m.kind for m in mset.maps].index("deposit_raster")].data.values).sum() == gap.sum()
    shape = (terrain.ny, terrain.nx)
    arrival = np.where(dep > 0, 1.0, np.nan)  # wet where the deposit is: the model's affected area is the block
    maps = HazardMaps(terrain_grid(terrain), dep, np.zeros(shape), np.zeros(shape), dep, arrival, 0.001)
    terms = {t.kind: t for t in misfit_terms(SiteRun(maps), mset)}
    assert terms["deposit_raster"].value == pytest.approx(0.0, abs=1e-12)
    assert terms["affected_raster"].value == pytest.approx(0.0, abs=1e-12)


def test_a_candidate_is_held_to_the_noise_level_of_its_two_fitted_parameters(monkeypatch):
    """diagnose_site fits the yield stress and then a candidate's parameter on the same n map terms: the
    candidate's misfit has n - 2 degrees of freedom, not the base's n - 1 (the flume diagnosis's n - N_BASE - q).
    Four terms: the 99 % levels are 11.34 (chi2 with 3) for the base and 9.21 (chi2 with 2) for a candidate, so a
    candidate left at chi2 10 is not at its noise level. Every run is made up (compare_site replaced): the base
    stays at chi2 50 whatever its yield stress, coulomb_friction falls to 10, the drop far above 8.6."""
    from scipy.stats import chi2 as chi2_dist

    from pysph2d import site_compare

    mset = load_measurements("examples/valley/measurements/measurements.toml")
    assert len(mset.maps) == 4

    def fake(mset, effects=(), case=None):
        c2 = 10.0 if list(effects) else 50.0
        return site_compare.SiteComparison(mset, SiteRun(None), [], c2, "made up")

    monkeypatch.setattr(site_compare, "compare_site", fake)
    diag = site_compare.diagnose_site(mset, ["coulomb_friction"], budget=5)
    assert diag.named == "", diag.reason  # the old rule named it: 10 <= 11.34
    assert diag.noise_level == pytest.approx(chi2_dist.ppf(0.99, 3))  # the base's: 11.34
    assert diag.candidate_noise_level == pytest.approx(chi2_dist.ppf(0.99, 2))  # 9.21
    assert "above the noise level 9.21" in diag.reason
    assert diag.to_json()["noise_level_candidate_chi2"] == pytest.approx(chi2_dist.ppf(0.99, 2))


def test_a_site_set_of_two_map_terms_is_refused_before_any_run(monkeypatch):
    """The site diagnosis fits the yield stress and a candidate's parameter: two map terms leave no degree of
    freedom for its noise level (the quantile of chi2 with n - 2 was clipped to 1). It is refused, naming the
    set's [[map]] count, before any run (compare_site replaced by one that fails the test)."""
    from dataclasses import replace

    from pysph2d import site_compare

    mset = load_measurements("examples/valley/measurements/measurements.toml")

    def no_run(*args, **kwargs):
        raise AssertionError("a run was started")

    monkeypatch.setattr(site_compare, "compare_site", no_run)
    with pytest.raises(CaseError, match=r"map: .*2 \[\[map\]\] observables.* at least 3"):
        site_compare.diagnose_site(replace(mset, maps=mset.maps[:2]), ["coulomb_friction"])


def test_a_measured_deposit_on_the_dems_no_data_nodes_counts_as_misfit_not_nan(tmp_path):
    """The model's maps hold no data (NaN) on the DEM's no-data nodes; a measured deposit there (a survey that
    reaches past the DEM's data, or a raster on its own grid interpolated next to them) made the thickness RMSE
    NaN and chi2 infinite, as if the run had failed. The model has no deposit there (a particle that gets there
    leaves the run), as beyond the DEM's edge: the measured 0.12 m counts in full."""
    terrain, mset = _site(tmp_path)
    i, j = np.meshgrid(np.arange(terrain.nx), np.arange(terrain.ny))
    block = (i >= 20) & (i < 60) & (j >= 10) & (j < 30)  # the measured 12 cm block of _site
    hole = (i >= 55) & (j >= 10) & (j < 30)  # the DEM's no-data nodes: the block's last 5 columns and beyond
    dep = np.where(hole, np.nan, np.where(block, 0.12, 0.0))
    shape = dep.shape
    arrival = np.where(block & ~hole, 1.0, np.nan)
    maps = HazardMaps(terrain_grid(terrain), dep, np.zeros(shape), np.zeros(shape), dep, arrival, 0.001)
    terms = {t.kind: t for t in misfit_terms(SiteRun(maps), mset)}
    # 800 nodes measured at 12 cm; the model matches 700 of them and has 0 on the 100 under the hole
    assert terms["deposit_raster"].value == pytest.approx(math.sqrt(100 * 0.12**2 / 800), rel=1e-9)
    assert math.isfinite(chi2_of(list(terms.values())))


def _drawn_images(monkeypatch, comps, out_dir):
    """The (array, extent) of every imshow of plot_site_comparison, in drawing order."""
    import matplotlib.axes

    from pysph2d.site_compare import plot_site_comparison

    drawn = []
    imshow = matplotlib.axes.Axes.imshow

    def spy(self, data, *args, **kwargs):
        drawn.append((np.ma.asarray(data), kwargs.get("extent")))
        return imshow(self, data, *args, **kwargs)

    monkeypatch.setattr(matplotlib.axes.Axes, "imshow", spy)
    plot_site_comparison(comps, out_dir, "fig")
    return drawn


def test_the_figure_draws_no_thickness_difference_in_a_lidar_gap(tmp_path, monkeypatch):
    """The thickness RMSE leaves a measured raster's no-data nodes out, but the figure drew them as measured 0 m
    (the model's whole thickness in red, a block of false misfit over a LiDAR gap)."""
    from pysph2d.georaster import RasterGrid, write_raster
    from pysph2d.site_compare import SiteComparison

    terrain, _ = _site(tmp_path)
    grid = RasterGrid(terrain.x0, terrain.y0, terrain.dx, terrain.dy, terrain.nx, terrain.ny, terrain.crs_wkt)
    i, j = np.meshgrid(np.arange(terrain.nx), np.arange(terrain.ny))
    dep = np.where((i < 20) & (j < 10), 0.1, 0.0)
    gap = (i >= 5) & (i < 10) & (j < 10)
    write_raster(tmp_path / "gappy.tif", grid, np.where(gap, np.nan, dep))
    (tmp_path / "gappy.toml").write_text((tmp_path / "m.toml").read_text().replace("deposit.tif", "gappy.tif"))
    mset = load_measurements(tmp_path / "gappy.toml")
    model = dep + 0.01  # 1 cm thicker than measured everywhere on the block
    shape = dep.shape
    maps = HazardMaps(terrain_grid(terrain), model, np.zeros(shape), np.zeros(shape), model, np.ones(shape), 0.001)
    comp = SiteComparison(mset, SiteRun(maps), misfit_terms(SiteRun(maps), mset), 1.0, "")
    diff = _drawn_images(monkeypatch, [("model", comp)], tmp_path / "fig")[-1][0]
    assert diff.shape == shape and diff.mask[gap].all()
    block = (i < 20) & (j < 10) & ~gap
    np.testing.assert_allclose(diff[block].filled(np.nan), 0.01, rtol=1e-12)  # the measured rest: +1 cm


def test_the_figures_hillshade_lies_on_the_dems_cells(tmp_path, monkeypatch):
    """The site figure stretched the hillshade's pixels between the first and last nodes (extent x0 .. x1), half
    a cell inside the DEM's cells on each side, while the thickness difference over it sat on its cells."""
    from pysph2d.site_compare import SiteComparison

    terrain, mset = _site(tmp_path)
    shape = (terrain.ny, terrain.nx)
    dep = np.zeros(shape)
    maps = HazardMaps(terrain_grid(terrain), dep, dep, dep, dep, np.full(shape, np.nan), 0.001)
    comp = SiteComparison(mset, SiteRun(maps), misfit_terms(SiteRun(maps), mset), 1.0, "")
    drawn = _drawn_images(monkeypatch, [("model", comp)], tmp_path / "fig")
    x0, y0, dx, dy = terrain.x0, terrain.y0, terrain.dx, terrain.dy  # 2 cm cells, the first node at (X0, Y0)
    cells = (x0 - dx / 2, x0 + (terrain.nx - 0.5) * dx, y0 - dy / 2, y0 + (terrain.ny - 0.5) * dy)
    assert len(drawn) == 3  # the hillshade on each panel, then the difference
    for _, extent in drawn:  # to a micrometre (the rasters' steps are read rounded; half a cell is 1 cm)
        assert extent == pytest.approx(cells, abs=1e-6)


def test_a_fit_at_the_end_of_its_range_is_said(monkeypatch):
    """A base whose chi2 keeps falling with the yield stress is fitted at the upper end of its uncertainty, and a
    candidate whose chi2 keeps falling with its parameter at the end of its range: the reason says both (the
    data ask for more than the range allows), the JSON marks them, and the verdict is the rule's. Every run is
    made up (compare_site replaced): chi2 = 100 - tau / 100 for the base, 60 - phi for coulomb_friction."""
    from pysph2d import site_compare
    from pysph2d.effects import REGISTRY

    mset = load_measurements("examples/valley/measurements/measurements.toml")
    tau0, unc = mset.material["yield_stress"], mset.uncertainty["yield_stress"]

    def fake(mset, effects=(), case=None):
        effects = list(effects)
        c2 = 60.0 - effects[0].values["phi_deg"] if effects else 100.0 - case.material.yield_stress_pa / 100.0
        return site_compare.SiteComparison(mset, SiteRun(None), [], c2, "made up")

    monkeypatch.setattr(site_compare, "compare_site", fake)
    diag = site_compare.diagnose_site(mset, ["coulomb_friction"], budget=5)
    upper = REGISTRY["coulomb_friction"].params[0].upper
    assert diag.base.edge == "upper" and diag.base.value == pytest.approx(tau0 * (1 + unc))
    assert diag.candidates[0].edge == "upper" and diag.candidates[0].value == pytest.approx(upper)
    assert (
        "the base's yield stress (Pa) = " in diag.reason
        and "lies at the upper end of its searched range" in diag.reason
    )
    assert "coulomb_friction's parameter = " in diag.reason
    js = diag.to_json()
    assert js["base"]["at_range_edge"] == "upper" and js["candidates"][0]["at_range_edge"] == "upper"


def test_a_flow_still_moving_at_the_end_of_its_run_is_said():
    """A deposit compared while the model's flow still runs is no deposit: compare's sentence says so, with the
    speed, when the run ends above 5 % of its peak speed, and not when it came to rest."""
    from pysph2d.site_compare import STILL_MOVING, compare_site, site_case

    assert SiteRun(None, "", 0.0, 10.0).still_moving == ""
    assert SiteRun(None, "", STILL_MOVING * 10.0, 10.0).still_moving == ""
    assert "still moves at the end of the run (largest speed 1 m/s, 10 %" in SiteRun(None, "", 1.0, 10.0).still_moving
    mset = load_measurements("examples/valley/measurements/measurements.toml")
    short = compare_site(mset, case=site_case(mset).replace(numerics={"end_time_s": 10.0}))
    assert short.run.end_speed_m_s > 0.5 * short.run.peak_speed_m_s
    assert "The model's flow still moves at the end of the run" in short.sentence
