"""diagnose on the example site's measurement set names its hidden effect (truth.json), through
pysph2d.site_compare, and names none on the control set made with no effect (about a minute each: slow)."""

import json
from pathlib import Path

import pytest
from scipy.stats import chi2

from pysph2d import cli
from pysph2d.diagnose.evidence import ALPHA

ROOT = Path(__file__).resolve().parent.parent
SET = ROOT / "examples" / "valley" / "measurements" / "measurements.toml"
CONTROL = ROOT / "examples" / "valley" / "measurements_control" / "measurements.toml"


@pytest.mark.slow
def test_diagnose_names_the_hidden_effect_of_the_example_site(tmp_path, capsys):
    truth = json.loads((SET.parent / "truth.json").read_text())["effect"]["name"]
    assert cli.main(["diagnose", str(SET), "--json", str(tmp_path / "d.json"), "--out", str(tmp_path / "d")]) == 0
    diag = json.loads((tmp_path / "d.json").read_text())
    assert diag["verdict"]["named"] == truth, diag["verdict"]
    # the Sidak level of pysph2d.diagnose (9.5 for five candidates; three here: 8.6)
    assert diag["threshold_chi2_drop"] == pytest.approx(chi2.isf(1 - (1 - ALPHA) ** (1 / 3), 1))
    assert diag["threshold_chi2_drop"] == pytest.approx(8.61, abs=0.01)
    assert (tmp_path / "d" / "valley_site.png").is_file()


@pytest.mark.slow
def test_diagnose_names_nothing_on_the_control_set(tmp_path, capsys):
    assert json.loads((CONTROL.parent / "truth.json").read_text())["effect"] is None
    assert cli.main(["diagnose", str(CONTROL), "--json", str(tmp_path / "d.json")]) == 0
    verdict = json.loads((tmp_path / "d.json").read_text())["verdict"]
    assert verdict["named"] is None and "noise level" in verdict["reason"], verdict
