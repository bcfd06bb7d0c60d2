"""Fuzzing the site inputs (issue 14 on issue 13's harness): release polygon files mutated from a valid
GeoJSON. Whatever the bytes, `pysph2d run` ends with 0, 2 or 3, one line on failure, no traceback."""

from __future__ import annotations

import json

from hypothesis import given
from hypothesis import strategies as st

from tests.test_fuzz import FUZZ, asc_text, dem_case, run_case_text, to_toml_text

RING = [[0.1, 0.05], [0.3, 0.05], [0.3, 0.15], [0.1, 0.15], [0.1, 0.05]]


def polygon_case() -> dict:
    data = dem_case()
    data["release"] = {"kind": "polygon", "file": "rel.geojson", "thickness_attribute": "h"}
    return data


def geojson(h: object = 0.02, ring: list | None = None) -> str:
    feat = {"type": "Feature", "properties": {"h": h}, "geometry": {"type": "Polygon", "coordinates": [ring or RING]}}
    return json.dumps({"type": "FeatureCollection", "features": [feat]})


TOKENS = ["abc", "nan", "null", "-1", "0", "1e308", "[]", "{}", '"x"', "", "]", "true", "2.5"]


@st.composite
def mutated_geojson(draw: st.DrawFn) -> bytes:
    """The valid release with a thickness, a coordinate or a token replaced, or bytes spliced in."""
    action = draw(st.sampled_from(["h", "coord", "token", "splice"]))
    if action == "h":
        return geojson(draw(st.sampled_from([0.0, -0.1, 1e9, "abc", None, [], True, float("inf")]))).encode()
    if action == "coord":
        ring = [list(p) for p in RING]
        ring[draw(st.integers(0, 4))][draw(st.integers(0, 1))] = draw(
            st.sampled_from([1e308, -5.0, 0.1, 0.3, 0.15, 7.0])
        )
        return geojson(ring=ring).encode()
    text = geojson()
    at = draw(st.integers(0, len(text)))
    if action == "token":
        end = min(len(text), at + draw(st.integers(0, 6)))
        return (text[:at] + draw(st.sampled_from(TOKENS)) + text[end:]).encode()
    raw = text.encode()
    return raw[:at] + draw(st.binary(max_size=8)) + raw[at:]


def test_the_valid_polygon_release_runs():
    code, err = run_case_text(
        to_toml_text(polygon_case()), {"dem.asc": asc_text().encode(), "rel.geojson": geojson().encode()}
    )
    assert code == 0, err


@FUZZ
@given(mutated_geojson())
def test_mutated_release_polygons(raw):
    run_case_text(to_toml_text(polygon_case()), {"dem.asc": asc_text().encode(), "rel.geojson": raw})


def _load_set(outline: bytes, deposit: bytes) -> None:
    """Load a site set with these outline and deposit files: a MeasurementSet or a CaseError, nothing else."""
    import tempfile
    from pathlib import Path

    from pysph2d.errors import CaseError
    from pysph2d.measurements import load_measurements

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        (root / "dem.asc").write_text(asc_text())
        (root / "rel.geojson").write_text(geojson())
        (root / "case.toml").write_text(to_toml_text(polygon_case()))
        (root / "outline.geojson").write_bytes(outline)
        (root / "deposit.asc").write_bytes(deposit)
        (root / "m.toml").write_text(
            'case = "case.toml"\n[material]\ndensity = 1600.0\nyield_stress = 20.0\nviscosity = 0.5\n'
            '[[map]]\nkind = "outline"\nfile = "outline.geojson"\nsigma_m = 0.05\n'
            '[[map]]\nkind = "deposit_raster"\nfile = "deposit.asc"\nsigma_m = 0.01\n'
        )
        try:
            load_measurements(root / "m.toml")
        except CaseError as exc:
            assert "\n" not in str(exc).strip()


@FUZZ
@given(mutated_geojson(), st.binary(max_size=40))
def test_mutated_site_measurement_files(outline, junk):
    text = asc_text().encode()
    _load_set(outline, text[: len(junk) * 7] + junk + text[len(junk) * 7 :])
