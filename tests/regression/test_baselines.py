"""Regression baselines (not verification): the reference cases of cases.py must
reproduce the values stored in baselines.json, written by an earlier run of this
code (provenance in the file), to RTOL.

RTOL = 1e-8: round-off alone (reordered sums, thread count, compiler flags)
moves these results by about 1e-12 (measured when the core was restructured:
1.3e-12 on the flume tip; a 1e-13 relative nudge of the initial positions moves it
3e-12), while any change to the physics or the numerics moves them by far more.
After a deliberate change, regenerate on purpose: `pytest tests/regression
--regen-baselines`, and say why in the commit.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from tests.regression.cases import CASES
from tests.regression.provenance import provenance

BASELINES = Path(__file__).resolve().parent / "baselines.json"
RTOL = 1e-8


def _stored() -> dict:
    return json.loads(BASELINES.read_text()) if BASELINES.exists() else {"cases": {}}


@pytest.mark.parametrize("name", sorted(CASES))
def test_result_matches_regression_baseline(name, request):
    values = CASES[name]()
    data = _stored()
    if request.config.getoption("--regen-baselines"):
        data["what"] = (
            "regression baselines: this code's own earlier results for the cases of "
            "tests/regression/cases.py (not verification against exact solutions)"
        )
        data["rtol"] = RTOL
        line = f"regenerated {time.strftime('%Y-%m-%d')} at {provenance()['git_commit'][:10]}"
        if line not in data.setdefault("history", []):
            data["history"].append(line)
        data.setdefault("cases", {})[name] = {"values": values, "provenance": provenance()}
        BASELINES.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
        return
    assert name in data["cases"], f"no baseline for {name}: run pytest tests/regression --regen-baselines"
    stored = data["cases"][name]["values"]
    assert set(values) == set(stored)
    for key, ref in stored.items():
        assert values[key] == pytest.approx(ref, rel=RTOL, abs=1e-300), (
            f"{name}.{key} drifted: {values[key]!r} vs baseline {ref!r} "
            f"(from commit {data['cases'][name]['provenance']['git_commit'][:10]})"
        )
