"""Build the example site: a synthetic valley in UTM 33N, a release polygon file, and a measurement set.

    python examples/valley/make_valley.py          # rewrites the files beside it (about a minute)

Writes, beside this script (nothing is downloaded):
  valley_dem.tif         a 600 m x 300 m valley at 5 m nodes (EPSG:32633), GeoTIFF north-up
  release.geojson        two release areas with a `thickness` attribute (AvaFrame's convention)
  thalweg.geojson        the valley's axis, the path of the run-out
  ../valley.toml         the case (run with `pysph2d run examples/valley.toml --out DIR`)
  measurements_control/  the same from a run with no effect (a control: nothing should be named)
  measurements/          a measurement set made by pysph2d itself from a run with a hidden effect
                         (truth.json says which; the diagnosis is not told): the deposit outline
                         (outline.geojson), the deposit thickness (deposit_thickness.tif, a
                         "LiDAR difference" with 5 cm noise), the affected area (affected.tif) and
                         the run-out along the thalweg, at a finer particle spacing than the case's.
The set is SPH-made: it shows the workflow and checks the comparison, it is no test of the model.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
EPSG = 32633
X0, Y0 = 650000.0, 5200000.0  # south-west node, UTM 33N
NX, NY, SPACING = 121, 61, 5.0
TRUTH = {"name": "coulomb_friction", "phi_deg": 6.0}
TRUTH_SPACING_M = 1.5
SEED = 20261216

CASE = f"""# The example site (built by examples/valley/make_valley.py): a mudflow released from two areas
# on a synthetic valley in UTM 33N, run down its thalweg onto the fan.
name = "valley"
description = "synthetic valley in EPSG:{EPSG}, two release areas of 2.0 and 1.5 m, Bingham mud"

[terrain]
kind = "dem_file"
file = "valley/valley_dem.tif"
on_leave = "remove"  # go on without the particles that leave the DEM, their volume logged as lost ("stop": end)

[release]
kind = "polygon"
file = "valley/release.geojson"
thickness_attribute = "thickness"

[material]
rheology = "bingham"
density_kg_m3 = 1900.0
yield_stress_pa = 1500.0
viscosity_pa_s = 100.0

[numerics]
kernel = "wendland_c2"
particle_spacing_m = 2.5
smoothing_ratio = 3.0
end_time_s = 60.0

[output]
interval_s = 1.0
thickness_threshold_m = 0.05
path_file = "valley/thalweg.geojson"
"""


def thalweg_y(x: np.ndarray) -> np.ndarray:
    """The valley axis: a gentle meander about y = Y0 + 150 m."""
    return Y0 + 150.0 + 20.0 * np.sin((x - X0) / 120.0)


def elevation(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """A concave long profile (39 deg at the top, 4 deg on the fan) and a parabolic cross-section."""
    s = x - X0
    return 1200.0 + 200.0 * np.exp(-s / 250.0) + 0.004 * (y - thalweg_y(x)) ** 2 - 0.02 * s


def write_dem(path: Path) -> None:
    import rasterio
    from rasterio.crs import CRS
    from rasterio.transform import from_origin

    x = X0 + SPACING * np.arange(NX)
    y = Y0 + SPACING * np.arange(NY)
    z = elevation(x[None, :], y[:, None])
    transform = from_origin(X0 - 0.5 * SPACING, Y0 + (NY - 0.5) * SPACING, SPACING, SPACING)
    with rasterio.open(
        path, "w", driver="GTiff", width=NX, height=NY, count=1, dtype="float64", transform=transform,
        crs=CRS.from_epsg(EPSG), nodata=-9999.0, compress="deflate",
    ) as dst:  # fmt: skip
        dst.write(z[::-1], 1)  # north-up: the first row is the northern edge


def write_vectors() -> None:
    import shapely
    from rasterio.crs import CRS

    from pysph2d.polygons import write_polygons

    crs = CRS.from_epsg(EPSG).to_wkt()
    main = shapely.Polygon(
        [(X0 + 40, Y0 + 128), (X0 + 95, Y0 + 122), (X0 + 110, Y0 + 150), (X0 + 92, Y0 + 178), (X0 + 45, Y0 + 170)]
    )
    side = shapely.Polygon([(X0 + 120, Y0 + 178), (X0 + 150, Y0 + 176), (X0 + 148, Y0 + 196), (X0 + 122, Y0 + 198)])
    write_polygons(HERE / "release.geojson", [main, side], crs, {"thickness": [2.0, 1.5], "name": ["main", "side"]})
    xs = X0 + np.linspace(20.0, 590.0, 58)
    write_polygons(HERE / "thalweg.geojson", [shapely.LineString(np.column_stack([xs, thalweg_y(xs)]))], crs, {})


def write_measurements(folder: str = "measurements", effect: dict | None = TRUTH, seed: int = SEED) -> None:
    """Run the case with the hidden effect (None: none, a control) at a finer spacing; observe its deposit
    with noise into HERE/folder."""
    from pysph2d.case import load_case
    from pysph2d.georaster import write_raster
    from pysph2d.maps import hazard_maps
    from pysph2d.polygons import outline_of, write_polygons
    from pysph2d.site import read_path, release_top, site_observables
    from pysph2d.solver import simulate
    from pysph2d.terrain import make_terrain

    case = load_case(HERE.parent / "valley.toml")
    case = case.replace(numerics={"particle_spacing_m": TRUTH_SPACING_M}, effects=[dict(effect)] if effect else [])
    result = simulate(case, peaks=True)  # the maps sampled every step, as `pysph2d run` writes them
    terrain = make_terrain(case.terrain, case.base_dir)
    maps = hazard_maps(result, terrain)
    rng = np.random.default_rng(seed)
    out = HERE / folder
    out.mkdir(exist_ok=True)
    dep = maps.deposit_thickness_m
    noisy = np.where(dep > maps.threshold_m, np.maximum(dep + rng.normal(0.0, 0.05, dep.shape), 0.0), 0.0)
    write_raster(out / "deposit_thickness.tif", maps.grid, noisy)
    write_raster(out / "affected.tif", maps.grid, maps.affected.astype(float))
    g = maps.grid
    outline = outline_of(dep > maps.threshold_m, g.x0, g.y0, g.dx, g.dy)
    write_polygons(out / "outline.geojson", [outline], g.crs_wkt, {"what": ["deposit outline"]})
    path = read_path(HERE / "thalweg.geojson", "path", terrain.crs_wkt)
    obs = site_observables(
        maps, terrain, release_top(terrain, result.snapshots["x_m"][0], result.snapshots["y_m"][0]), path
    )
    runout = obs.runout_m + rng.normal(0.0, 5.0)
    how = "with a hidden effect" if effect else "a control: with no effect"
    (out / "measurements.toml").write_text(
        f"""# A measurement set of the example site, made by examples/valley/make_valley.py from a pysph2d run
# ({how}, truth.json) at i = {TRUTH_SPACING_M} m: the deposit outline and thickness,
# the affected area and the run-out along the thalweg, with the sigmas the comparison uses.
name = "{"valley" if effect else "valley_control"}"
description = "synthetic: SPH-made from a run ({how}; see truth.json)"
case = "../../valley.toml"

[material]
density_kg_m3 = 1900.0
yield_stress_pa = 1500.0
viscosity_pa_s = 100.0

[[map]]
kind = "outline"
file = "outline.geojson"
sigma_m = 10.0

[[map]]
kind = "deposit_raster"
file = "deposit_thickness.tif"
sigma_m = 0.1

[[map]]
kind = "affected_raster"
file = "affected.tif"
sigma_m2 = 2500.0

[[map]]
kind = "runout_path"
file = "../thalweg.geojson"
value_m = {runout:.2f}
sigma_m = 5.0
""",
        encoding="utf-8",
    )
    (out / "truth.json").write_text(
        json.dumps(
            {"effect": effect, "particle_spacing_m": TRUTH_SPACING_M, "seed": seed, "site": obs.to_json()}, indent=1
        ),
        encoding="utf-8",
    )
    print(f"measurements: run-out {obs.runout_m:.1f} m, deposit {obs.deposit_volume_m3:.0f} m3, "
          f"travel angle {obs.travel_angle_deg:.1f} deg")  # fmt: skip


def main() -> None:
    write_dem(HERE / "valley_dem.tif")
    write_vectors()
    (HERE.parent / "valley.toml").write_text(CASE, encoding="utf-8")
    write_measurements()
    write_measurements("measurements_control", None, SEED + 1)
    print(f"wrote the example site in {HERE} and {HERE.parent / 'valley.toml'}")


if __name__ == "__main__":
    main()
