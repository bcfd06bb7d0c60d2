"""pysph2d.preflight: the size estimate of a case and the refusal of cases that cannot be held."""

import time
from pathlib import Path

import pytest

from pysph2d.case import case_from_dict
from pysph2d.errors import CaseError
from pysph2d.preflight import check_resources, estimate, memory_limit_bytes
from tests.helpers import incline_layer


def _case(**overrides):
    return case_from_dict(incline_layer(**overrides))


def test_the_small_layer_is_counted_and_passes():
    """By hand: the 0.2 m x 0.1 m release at 1 cm is 20 x 10 = 200 lattice points; the 0.4 m x 0.2 m plane at
    1 cm has at least 41 x 21 nodes; outputs at 0, 0.05, ..., 0.2 s are at least 5; the automatic output
    grid (min(i, R)/2 = 5 mm) at least 81 x 41 cells. A few hundred particles and a few thousand grid
    values are well under a megabyte, and check_resources returns the estimate."""
    case = _case()
    est = estimate(case)
    assert est.particles == pytest.approx(200.0, rel=1e-9)
    assert 41 * 21 <= est.terrain_nodes <= 1.2 * 41 * 21
    assert 5 <= est.outputs <= 7
    assert 81 * 41 <= est.grid_cells <= 2.0 * 81 * 41
    assert 0 < est.bytes < 1e6
    assert check_resources(case) == est
    assert est.bytes < memory_limit_bytes(case)[0]


def test_the_limit_is_the_key_in_mb_or_half_the_machine():
    """numerics.memory_limit_mb in MB (1e6 bytes); at 0, half of the physical memory (read here from
    /proc/meminfo, not from the module's sysconf)."""
    assert memory_limit_bytes(_case(numerics={"memory_limit_mb": 5.0})) == (5e6, "numerics.memory_limit_mb")
    limit, how = memory_limit_bytes(_case())
    assert "half of this machine's memory" in how and "numerics.memory_limit_mb" in how
    meminfo = Path("/proc/meminfo")
    if meminfo.is_file():
        total_kb = next(
            int(line.split()[1]) for line in meminfo.read_text().splitlines() if line.startswith("MemTotal")
        )
        assert limit == pytest.approx(0.5 * total_kb * 1024, rel=1e-3)


def test_a_tiny_memory_limit_refuses_the_case_naming_its_largest_part():
    """0.1 MB is below the layer's ~0.5 MB; the largest part is the automatic output grid (~6e3 cells of
    tens of bytes, against 200 particles of hundreds), whose key is the particle spacing: the error names
    it and says the limit came from numerics.memory_limit_mb."""
    with pytest.raises(CaseError) as err:
        check_resources(_case(numerics={"memory_limit_mb": 0.1}))
    assert err.value.field == "numerics.particle_spacing_m"
    assert "numerics.memory_limit_mb" in str(err.value) and "\n" not in str(err.value)


def test_too_many_output_times_are_refused_on_the_output_interval():
    """At 0.1 ms, 2001 output times of 200 particles' 10 float64 fields are 32 MB: under the machine's
    limit, refused at 1 MB, and the key named is output.interval_s."""
    check_resources(_case(output={"interval_s": 1e-4}))
    with pytest.raises(CaseError) as err:
        check_resources(_case(numerics={"memory_limit_mb": 1.0}, output={"interval_s": 1e-4}))
    assert err.value.field == "output.interval_s"


def test_absurd_cases_are_refused_at_once_with_one_line():
    """The module docstring's examples: a 1e-9 s output interval (2e8 snapshots of 200 particles: terabytes)
    and a 1e-5 m spacing (an output grid of ~3e9 cells, above the core's 32-bit count) are refused
    in well under a second, each with a one-line CaseError naming the key to change."""
    start = time.perf_counter()
    for overrides, key in (
        ({"output": {"interval_s": 1e-9}}, "output.interval_s"),
        ({"numerics": {"particle_spacing_m": 1e-5}}, "numerics.particle_spacing_m"),
    ):
        with pytest.raises(CaseError) as err:
            check_resources(_case(**overrides))
        assert err.value.field == key and "\n" not in str(err.value)
    assert time.perf_counter() - start < 1.0


def test_a_release_thicker_than_it_is_wide_is_noted(tmp_path, capsys):
    """release_note: the example valley's polygons (2 m on 76 m) say nothing; the same with the thickness typed in
    mm (2000 "m") is noted, naming the thickness and the extent; `pysph2d run` prints the note on stderr once
    the run has started, and a case refused while it is prepared says its error line alone. A box layer 1 m
    thick on 0.1 m too."""
    import json
    import shutil

    from pysph2d.case import load_case
    from pysph2d.cli import main
    from pysph2d.preflight import release_note

    examples = Path(__file__).resolve().parents[1] / "examples"
    assert release_note(load_case(examples / "valley.toml")) is None
    shutil.copytree(examples / "valley", tmp_path / "valley")
    areas = json.loads((tmp_path / "valley" / "release.geojson").read_text())
    for f in areas["features"]:
        f["properties"]["thickness"] *= 1000.0  # mm given as m
    (tmp_path / "valley" / "release.geojson").write_text(json.dumps(areas))
    text = (examples / "valley.toml").read_text().replace("particle_spacing_m = 2.5", "particle_spacing_m = 10.0")
    text = text.replace("end_time_s = 60.0", "end_time_s = 0.2").replace("interval_s = 1.0", "interval_s = 0.1")
    (tmp_path / "valley.toml").write_text(text)
    note = release_note(load_case(tmp_path / "valley.toml"))
    assert note is not None and "up to 2000 m thick on an extent 76 m across" in note and "in mm or cm" in note
    assert main(["run", str(tmp_path / "valley.toml"), "--out", str(tmp_path / "out")]) == 0
    assert capsys.readouterr().err.count("note: the release is up to 2000 m thick") == 1
    (tmp_path / "bad.toml").write_text(text.replace("particle_spacing_m = 10.0", "particle_spacing_m = 500.0"))
    assert main(["run", str(tmp_path / "bad.toml"), "--out", str(tmp_path / "bad")]) == 2
    err = capsys.readouterr().err
    assert "particle_spacing_m" in err and "note" not in err and len(err.strip().splitlines()) == 1
    box = _case(release={"kind": "box", "x_min_m": 0.05, "x_max_m": 0.25, "y_min_m": -0.05, "y_max_m": 0.05,
                         "thickness_m": 1.0})  # fmt: skip
    assert "1 m thick on an extent 0.1 m across (10 times" in release_note(box)
