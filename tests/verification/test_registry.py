"""The ladder's registry: rung names, and the progress stage a rung's run opens."""

from __future__ import annotations

import types

import pytest

from pysph2d import progress
from pysph2d.errors import CaseError
from pysph2d.verification import registry


def test_an_unknown_rung_is_refused_with_the_known_names():
    with pytest.raises(CaseError, match="known rungs: ritter"):
        registry.rung_module("no_such_rung")


def test_a_rung_runs_inside_a_stage_of_its_own(monkeypatch, capsys, tmp_path):
    """progress.step deep inside a rung reaches stderr as a line of the stage `rung NAME`."""

    def run(quick, out_dir):
        progress.step("a long level")
        return "result"

    monkeypatch.setattr(registry, "rung_module", lambda name: types.SimpleNamespace(run=run))
    assert registry.run_rung("ritter", quick=True, out_dir=tmp_path) == "result"
    err = capsys.readouterr().err
    assert err.startswith("  rung ritter: 1: a long level (")
