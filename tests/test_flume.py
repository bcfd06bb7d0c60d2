"""One flume: every copy of the Cola flume, box and mud equals pysph2d.flume.

The case files cannot import a definition, so they carry copies; these tests make pysph2d.flume
their source (a copy that drifts, like the 136.0 Pa the default case once had, fails here).
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from pysph2d import flume
from pysph2d.case import case_from_dict, load_case
from pysph2d.materials import GS_ASSUMED, mud
from pysph2d.measurements import DEFAULT_CASE
from pysph2d.verification import cola, flume_convergence

ROOT = Path(__file__).resolve().parents[1]
COPIES = {  # case file -> the test of sample A it is
    ROOT / "examples" / "cola_A_W67.toml": "A-W67",
    ROOT / "examples" / "cola_A_W57.toml": "A-W57",
    DEFAULT_CASE: "A-W67",
}


def _defined(sample: str):
    """The definition as a Case (the numerics do not matter here)."""
    return case_from_dict(
        {
            "name": "defined",
            "terrain": flume.TERRAIN,
            "release": flume.RELEASE,
            "material": flume.shipped_material(sample),
        }
    )


@pytest.mark.parametrize("path", list(COPIES), ids=lambda p: p.name)
def test_case_files_are_copies_of_the_definition(path):
    shipped, defined = load_case(path), _defined(COPIES[path])
    assert shipped.terrain == defined.terrain
    assert shipped.release == defined.release
    assert shipped.material == defined.material
    assert tomllib.loads(path.read_text())["material"] == flume.shipped_material(COPIES[path])


@pytest.mark.parametrize("sample", list(flume.WATER_CONTENTS))
def test_shipped_values_are_the_laws_rounded(sample):
    """The printed values are eqs (1)-(3) at G_s = 2.70 to the last printed digit, not other numbers."""
    exact, shipped = flume.material(sample), flume.shipped_material(sample)
    m = mud(flume.WATER_CONTENTS[sample], GS_ASSUMED)
    assert exact["yield_stress_pa"] == m.yield_stress_pa
    for key, decimals in flume.SHIPPED_DECIMALS.items():
        assert abs(shipped[key] - exact[key]) <= 0.5 * 10.0**-decimals


def test_a_w67_yield_stress_is_136_1_pa():
    """What eq. (1) gives for W = 0.67 with the assumed G_s (the paper states no value)."""
    assert flume.material("A-W67")["yield_stress_pa"] == pytest.approx(136.075, abs=1e-3)
    assert flume.shipped_material("A-W67")["yield_stress_pa"] == 136.1


def test_the_ladder_builds_the_same_flume():
    built = cola.flume_case("A-W67")
    assert built.terrain == _defined("A-W67").terrain and built.release == _defined("A-W67").release
    assert built.material.yield_stress_pa == flume.material("A-W67")["yield_stress_pa"]
    paper = flume_convergence.MATERIALS["paper_136Pa"]
    assert paper == {k: v for k, v in flume.shipped_material("A-W67").items() if k != "rheology"}


def test_the_paper_measurement_set_states_the_defined_mud():
    """The set's [material] said eq. (1)-(2) but held 136.0 Pa and 0.0516 Pa s (the laws give 136.08 and
    0.05149): a copy of the definition, to its printed digits."""
    from pysph2d.measurements import PAPER_SET

    stated = tomllib.loads(Path(PAPER_SET).read_text())["material"]
    shipped = flume.shipped_material("A-W67")
    assert stated == {k: v for k, v in shipped.items() if k != "rheology"}
