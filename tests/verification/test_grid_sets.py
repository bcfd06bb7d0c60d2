"""pysph2d.verification.grid_sets and pysph2d.verification.detectability: the shipped grid-made sets, and the
bookkeeping of the smallest detected size (the runs themselves take minutes; not here)."""

from __future__ import annotations

import json

from pysph2d.effects import DEFAULT_CANDIDATES
from pysph2d.measurements import SYNTHETIC_GRID_DIR, load_measurements, shipped_sets
from pysph2d.verification.detectability import LADDER, smallest_detected
from pysph2d.verification.grid_sets import GRID_SETS


def test_every_grid_set_is_shipped_with_its_truth():
    assert {p.name for p in SYNTHETIC_GRID_DIR.iterdir() if p.is_dir()} == set(GRID_SETS)
    for name in GRID_SETS:
        truth = json.loads((SYNTHETIC_GRID_DIR / name / "truth.json").read_text())
        assert truth["numerics"]["solver"] == "pysph2d.verification.gridflow"
        assert truth["in_library"] == (truth["hidden_effect"] in DEFAULT_CANDIDATES)
        assert name in shipped_sets()
        mset = load_measurements(SYNTHETIC_GRID_DIR / name / "measurements.toml")
        assert mset.material["yield_stress"] == GRID_SETS[name][0]["yield_stress"]


def test_the_grid_sets_cover_what_the_issue_asks():
    """Every built-in effect, two controls with different materials, at least two outside the library."""
    truths = [json.loads((SYNTHETIC_GRID_DIR / n / "truth.json").read_text()) for n in GRID_SETS]
    assert {t["hidden_effect"] for t in truths if t["in_library"]} == set(DEFAULT_CANDIDATES)
    controls = {json.dumps(t["stated_material"], sort_keys=True) for t in truths if t["hidden_effect"] is None}
    assert len(controls) >= 2
    assert sum(1 for t in truths if t["hidden_effect"] and not t["in_library"]) >= 2


def test_smallest_detected_stops_at_the_first_miss():
    rows = [
        {"effect": "coulomb_friction", "value": v, "detected": d} for v, d in ((10.0, True), (5.0, False), (2.5, True))
    ]
    rows += [{"effect": "gate_release", "value": v, "detected": True} for v in LADDER["gate_release"][1]]
    rows += [{"effect": "turbulent_drag", "value": LADDER["turbulent_drag"][1][0], "detected": False}]
    out = smallest_detected(rows)
    assert out["coulomb_friction"]["smallest_detected"] == 10.0  # 2.5 seen, but 5 missed above it
    assert out["gate_release"]["smallest_detected"] == LADDER["gate_release"][1][-1]
    assert out["turbulent_drag"]["smallest_detected"] is None
    assert out["bed_slip"]["sizes_tried"] == []
