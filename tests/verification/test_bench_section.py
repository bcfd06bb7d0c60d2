"""The report's speed section shows report/bench.json and never runs benchmarks."""

import json
from pathlib import Path

from pysph2d.verification import bench


def test_section_shows_the_benchmark_table(tmp_path: Path):
    entries = [
        {
            "name": "step_fortran",
            "n_particles": 100000,
            "k": 2.0,
            "threads": 1,
            "us_per_particle_step": 0.25,
            "ratio_vs_numpy": 40.0,
        }
    ]
    (tmp_path / "bench.json").write_text(json.dumps(entries))
    sec = bench.build(tmp_path)
    assert "step_fortran" in sec.html and "0.25" in sec.html and "40" in sec.html
    assert sec.summary["bench"] == entries


def test_section_says_run_make_bench_when_there_are_no_results(tmp_path: Path, monkeypatch):
    monkeypatch.setattr(bench, "REPO_REPORT", tmp_path / "none")
    sec = bench.build(tmp_path)
    assert "make bench" in sec.html and sec.summary["bench"] is None
