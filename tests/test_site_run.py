"""The example site end to end: `pysph2d run examples/valley.toml` writes the five maps (GeoTIFF and
ESRI ASCII, on the DEM's grid and CRS, read back with rasterio), site.json, the quick-look PNG and VTU."""

import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import meshio
import numpy as np
import pytest
import rasterio

from pysph2d import cli
from pysph2d.maps import MAP_NAMES

ROOT = Path(__file__).resolve().parent.parent
CASE = ROOT / "examples" / "valley.toml"
DEM = ROOT / "examples" / "valley" / "valley_dem.tif"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("valley") / "run"
    assert cli.main(["run", str(CASE), "--out", str(out)]) == 0
    return out


def test_the_five_maps_are_on_the_dem_grid_in_its_crs(run_dir):
    with rasterio.open(DEM) as dem:
        transform, crs, shape = dem.transform, dem.crs, dem.shape
    assert crs.to_epsg() == 32633
    for name in MAP_NAMES:
        for suffix in (".tif", ".asc"):
            with rasterio.open(run_dir / f"{name}{suffix}") as src:
                assert src.crs.to_epsg() == 32633, (name, suffix)
                assert src.shape == shape
                assert all(a == pytest.approx(b, abs=1e-6) for a, b in zip(src.transform, transform))
    with rasterio.open(run_dir / "peak_thickness_m.tif") as a, rasterio.open(run_dir / "deposit_thickness_m.tif") as b:
        peak, dep = a.read(1), b.read(1)
    assert peak.max() >= 1.5 and np.all(peak >= dep - 1e-12)  # the release areas are 2.0 and 1.5 m thick


def test_site_json_the_quicklook_and_the_vtu_series(run_dir):
    site = json.loads((run_dir / "site.json").read_text())
    assert site["lost_volume_m3"] == 0.0
    assert 0 < site["deposit_volume_m3"] <= 1.05 * site["released_volume_m3"]
    assert 5.0 < site["travel_angle_deg"] < 40.0 and site["runout_m"] > 100.0
    series = np.genfromtxt(run_dir / "series.csv", delimiter=",", names=True)
    assert site["end_time_s"] == series["time_s"][-1]
    assert site["max_speed_at_end_m_s"] == pytest.approx(series["max_speed_m_s"][-1], rel=1e-8)  # csv: 10 digits
    assert (run_dir / "quicklook.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    sets = ET.parse(run_dir / "particles.pvd").getroot().findall(".//DataSet")
    times = [float(d.get("timestep")) for d in sets]
    snaps = np.load(run_dir / "particles.npz")
    np.testing.assert_allclose(times, snaps["time_s"])
    mesh = meshio.read(run_dir / sets[-1].get("file"))
    np.testing.assert_allclose(mesh.points[:, 0], snaps["x_m"][-1])
    np.testing.assert_allclose(mesh.point_data["h_m"], snaps["h_m"][-1])
    assert math.isclose(mesh.points[:, 0].min(), float(snaps["x_m"][-1].min()))


def test_the_resolved_case_has_only_the_keys_of_its_kinds(run_dir):
    import tomllib

    from pysph2d.case import load_case

    text = (run_dir / "case.toml").read_text()
    data = tomllib.loads(text)
    assert set(data["terrain"]) == {"kind", "on_leave", "file"}
    assert set(data["release"]) == {"kind", "file", "thickness_attribute"}
    for flume_or_wedge in ("incline_deg", "runout_length_m", "gate_height_m", "box_walls", "centre_x_m"):
        assert flume_or_wedge not in text
    again = load_case(run_dir / "case.toml")  # and it reruns: the same case
    assert again.release.file == str(ROOT / "examples" / "valley" / "release.geojson")
    assert again.release.thickness_attribute == "thickness"
    assert again.terrain.file == str(DEM) and again.material == load_case(CASE).material


def test_the_vtu_speed_is_the_series_speed_along_the_bed(run_dir):
    """ParaView showed each particle's plan speed |(u, v)| and a horizontal velocity, below series.csv's
    max_speed_m_s and the peak speed map (speeds along the bed) by up to 13 % on a 30 deg slope; the fastest
    particle in each file moves at the series' speed, and its velocity is tangent to the bed."""
    series = np.genfromtxt(run_dir / "series.csv", delimiter=",", names=True)
    sets = ET.parse(run_dir / "particles.pvd").getroot().findall(".//DataSet")
    assert len(sets) == series.size
    for k, d in enumerate(sets):
        mesh = meshio.read(run_dir / d.get("file"))
        speed, vel = mesh.point_data["speed_m_s"], mesh.point_data["velocity_m_s"]
        assert speed.max() == pytest.approx(series["max_speed_m_s"][k], rel=1e-8, abs=1e-12), k  # csv: 10 digits
        np.testing.assert_allclose(np.linalg.norm(vel, axis=1), speed, rtol=1e-12)
