"""Dask distributed against the local process pool: a sweep and a short diagnosis on a LocalCluster of
two worker processes started here give the process pool's results bit for bit (every float compared
with ==; only the wall times and the record of where it ran may differ)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from pysph2d.ensembles import open_ensemble
from pysph2d.ensembles.sweep import load_sweep, run_sweep
from pysph2d.errors import CaseError

distributed = pytest.importorskip("distributed")

DATA = Path(__file__).resolve().parents[2] / "pysph2d" / "data" / "synthetic"
from tests.ensembles.test_sweep import SMALL  # noqa: E402


@pytest.fixture(scope="module")
def cluster():
    """A LocalCluster of two single-threaded worker processes, for the module."""
    c = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0", silence_logs=40
    )
    yield c.scheduler_address
    c.close()


def same(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


def test_sweep_on_dask_equals_the_process_pool(tmp_path, cluster):
    path = tmp_path / "sweep.toml"
    path.write_text(SMALL)
    sweep = load_sweep(path)
    with open_ensemble(2) as pool, open_ensemble(2, cluster) as dask:
        assert dask.backend == "dask" and dask.workers == 2
        a, b = run_sweep(sweep, pool), run_sweep(sweep, dask)
    assert len(a) == sweep.runs == 8
    for ra, rb in zip(a, b):
        assert (ra.index, ra.inputs, ra.status, ra.steps) == (rb.index, rb.inputs, rb.status, rb.steps)
        for f in ("final_tip_m", "final_width_m", "stop_time_s"):
            assert same(getattr(ra, f), getattr(rb, f)), (ra.index, f)
    assert all(r.status == "ok" for r in a) and len({r.final_tip_m for r in a}) >= 4  # not one run repeated


def _without_timing(j: dict) -> dict:
    info = dict(j["info"])
    info.pop("phase_wall_s")
    info["settings"] = {k: v for k, v in info["settings"].items() if k not in ("workers", "scheduler")}
    return {**{k: v for k, v in j.items() if k != "wall_time_s"}, "info": info}


def test_short_diagnosis_on_dask_equals_the_process_pool(cluster):
    from pysph2d.diagnose import FitSettings, diagnose

    st = FitSettings(
        particle_spacing_m=0.02, base_evals=3, candidate_evals=3, probes=2, workers=2, continuum_levels=2,
        ensemble=1, refine_top=1, refine_evals=2, iterate_top=0,
    )  # fmt: skip
    path = DATA / "hidden_coulomb_friction" / "measurements.toml"
    names = ["coulomb_friction", "turbulent_drag"]
    a = diagnose(path, names, st).to_json()
    b = diagnose(path, names, dataclasses.replace(st, scheduler=cluster)).to_json()
    assert _without_timing(a) == _without_timing(b)  # JSON-equal: every float the same to the last bit
    assert len(a["candidates"]) == 2 and all(math.isfinite(c["misfit"]) for c in a["candidates"])


def test_unreachable_scheduler_is_one_line(monkeypatch):
    from pysph2d.ensembles import executor

    monkeypatch.setattr(executor, "CONNECT_TIMEOUT_S", 1.0)
    with pytest.raises(CaseError, match="--scheduler: cannot reach the Dask scheduler"):
        open_ensemble(2, "tcp://127.0.0.1:9")


def test_sweep_command_on_dask_writes_the_process_pools_file(tmp_path, cluster, capsys):
    """`pysph2d sweep --scheduler ADDRESS` against `--workers 2`: runs.csv equal but for the wall times."""
    from pysph2d.cli import main

    path = tmp_path / "sweep.toml"
    path.write_text(SMALL.replace('"saltelli"', '"lhs"').replace("samples = 2", "samples = 4"))
    assert main(["sweep", str(path), "--out", str(tmp_path / "a"), "--workers", "2"]) == 0
    assert main(["sweep", str(path), "--out", str(tmp_path / "b"), "--scheduler", cluster]) == 0
    assert f"on Dask at {cluster}: 2 workers" in capsys.readouterr().out

    def table(folder: str) -> list[list[str]]:
        rows = [line.split(",") for line in (tmp_path / folder / "runs.csv").read_text().splitlines()]
        col = rows[0].index("wall_time_s")
        return [r[:col] + r[col + 1 :] for r in rows]

    assert table("a") == table("b") and len(table("a")) == 5


def test_diagnose_command_with_an_unreachable_scheduler_exits_2(monkeypatch, capsys):
    from pysph2d.cli import main
    from pysph2d.ensembles import executor

    monkeypatch.setattr(executor, "CONNECT_TIMEOUT_S", 1.0)
    path = DATA / "control_none" / "measurements.toml"
    assert main(["diagnose", str(path), "--quick", "--scheduler", "tcp://127.0.0.1:9"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("pysph2d: error: --scheduler: cannot reach the Dask scheduler")


def test_dem_sweep_maps_on_dask_equal_the_process_pool(tmp_path, cluster):
    import numpy as np

    from tests.ensembles.test_sweep_maps import TINY

    path = tmp_path / "sweep.toml"
    path.write_text(TINY)
    sweep = load_sweep(path)
    with open_ensemble(2) as pool, open_ensemble(2, cluster) as dask:
        a, b = run_sweep(sweep, pool, sweep.reducer()), run_sweep(sweep, dask, sweep.reducer())
    assert all(r.status == "ok" and r.map.values.dtype == np.float32 for r in a + b)
    for ra, rb in zip(a, b):
        assert (ra.map.row0, ra.map.col0) == (rb.map.row0, rb.map.col0)  # the same box ...
        np.testing.assert_array_equal(ra.map.values, rb.map.values)  # ... and peak maps, to the last bit
    reducer = sweep.reducer()
    assert reducer is not None
    ma, mb = reducer.combine([r.map for r in a]), reducer.combine([r.map for r in b])
    assert ma.keys() == mb.keys() and all(np.array_equal(ma[k], mb[k], equal_nan=True) for k in ma)
