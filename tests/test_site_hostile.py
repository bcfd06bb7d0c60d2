"""Bad site input: one line naming the field, exit 2, nothing written (the run never starts)."""

import pytest

from pysph2d import cli
from pysph2d.case import case_from_dict, to_toml
from tests.helpers import SITE_X0_M, SITE_Y0_M, plane_site_case, write_geojson, write_plane_tif

X0, Y0 = SITE_X0_M, SITE_Y0_M


def _run(tmp_path, capsys, release=None, output=None, extra_files=()):
    write_plane_tif(tmp_path / "dem.tif", slope_deg=20.0)
    data = plane_site_case("dem.tif", numerics={"end_time_s": 0.1})
    if release is not None:
        data["release"] = release
    if output is not None:
        data["output"] = {**data["output"], **output}
    for name, text in extra_files:
        (tmp_path / name).write_text(text)
    case = tmp_path / "case.toml"
    # written through to_toml only where the case validates; the file checks come at prepare
    case.write_text(to_toml(case_from_dict(data, base_dir=tmp_path)))
    code = cli.main(["run", str(case), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    return code, err, tmp_path / "out"


POLY = {"kind": "polygon", "file": "rel.geojson", "thickness_m": 0.05}


@pytest.mark.parametrize(
    "files, words",
    [
        ((), "release.file: no such polygon file"),
        ((("rel.geojson", "this is no json"),), "release.file: rel.geojson is not a polygon file"),
        (
            (
                (
                    "rel.geojson",
                    '{"type": "FeatureCollection", "crs": {"type": "name", "properties": {"name": '
                    '"EPSG:32632"}}, "features": [{"type": "Feature", "properties": {}, "geometry": {"type": '
                    f'"LineString", "coordinates": [[{X0}, {Y0}], [{X0 + 1}, {Y0}]]}}}}]}}',
                ),
            ),
            "is a LineString; release areas must be polygons",
        ),
    ],
)
def test_bad_release_files(tmp_path, capsys, files, words):
    code, err, out = _run(tmp_path, capsys, POLY, extra_files=files)
    assert code == 2 and words in err and len(err.strip().splitlines()) == 1 and not out.exists()


def test_a_release_area_off_the_dem(tmp_path, capsys):
    write_geojson(tmp_path / "rel.geojson", [[(X0 + 1.8, Y0 + 0.2), (X0 + 2.3, Y0 + 0.2), (X0 + 2.3, Y0 + 0.5)]])
    code, err, out = _run(tmp_path, capsys, POLY)
    assert code == 2 and "release: lies outside the terrain" in err and "x=4000" in err and not out.exists()


def test_a_bad_path_file_is_refused_before_the_run(tmp_path, capsys):
    write_geojson(tmp_path / "path.geojson", [[(X0, Y0), (X0 + 1, Y0), (X0 + 1, Y0 + 1)]])  # a polygon
    code, err, out = _run(tmp_path, capsys, output={"path_file": "path.geojson"})
    assert code == 2 and "output.path_file: path.geojson: the path must be a LineString" in err and not out.exists()
