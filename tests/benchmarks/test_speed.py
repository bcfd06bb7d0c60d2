"""Speed benchmarks (make bench): neighbour build, one step (Fortran and NumPy twin),
threads, the paper's flume run, memory per particle, the machine's own bandwidth
and flop rate. Out of the default run (marker `benchmark`). Targets are reported
in the table (report/bench.md), never asserted on times here.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pysph2d import _core, load_case, reference, simulate

from tests.benchmarks.conftest import ROOT, best_seconds
from tests.benchmarks.lattice import DT_S, SPACING_M, lattice_sim

pytestmark = pytest.mark.benchmark
SIZES = (1_000, 10_000, 100_000, 1_000_000)


def _rounds(n: int, budget: float = 2e6) -> int:
    """Rounds so that a size costs about the same: many for 1e3, a few for 1e6."""
    return int(min(200, max(3, budget // n)))


@pytest.mark.parametrize("n", SIZES)
def test_neighbour_build(benchmark, bench_record, n):
    """Cell-list build and neighbour count at radius 2 x spacing (one call, one thread)."""
    sim = lattice_sim(n, 2.0)
    per = sim.case.numerics
    args = (sim.x, sim.y, 2.0 * SPACING_M, 0.0, per.periodic_x_m, 0.0, per.periodic_y_m)
    counts, ierr = _core.neighbour_counts(*args)
    assert ierr == 0 and abs(np.mean(counts) - 13.0) < 1.0        # 12 neighbours + self
    benchmark.pedantic(_core.neighbour_counts, args=args, rounds=_rounds(n), warmup_rounds=1)
    bench_record("neighbour_build", sim.n, best_seconds(benchmark), k=2.0, threads=1)


@pytest.mark.parametrize("k", (2.0, 3.0))
@pytest.mark.parametrize("n", SIZES)
def test_step_fortran(benchmark, bench_record, n, k):
    """One step of the Fortran core on one thread."""
    sim = lattice_sim(n, k, threads=1)
    benchmark.pedantic(sim.step, args=(DT_S,), rounds=_rounds(n), warmup_rounds=1)
    assert np.all(np.isfinite(sim.u)) and np.max(np.abs(sim.u)) > 0.0
    bench_record("step_fortran", sim.n, best_seconds(benchmark), k=k, threads=1)


@pytest.mark.parametrize("k", (2.0, 3.0))
@pytest.mark.parametrize("n", SIZES[:3] + (1_000_000,))
def test_step_numpy(benchmark, bench_record, n, k):
    """The same step in the NumPy twin (pysph2d.reference), for the ratio in the same run."""
    if n >= 1_000_000 and k > 2.0:
        pytest.skip("NumPy twin at 1e6 particles measured for k = 2 only (about a minute a step at k = 3)")
    sim = lattice_sim(n, k, threads=1)
    benchmark.pedantic(reference.step, args=(sim, DT_S), rounds=_rounds(n, 2e5), warmup_rounds=0)
    bench_record("step_numpy", sim.n, best_seconds(benchmark), k=k, threads=1)


@pytest.mark.parametrize("threads", (1, 2))
@pytest.mark.parametrize("n", (100_000, 1_000_000))
def test_step_threads(benchmark, bench_record, n, threads):
    """One step with 1 and 2 OpenMP threads (the 2-core speed-up)."""
    sim = lattice_sim(n, 2.0, threads=threads)
    benchmark.pedantic(sim.step, args=(DT_S,), rounds=_rounds(n), warmup_rounds=1)
    bench_record("step_threads", sim.n, best_seconds(benchmark), k=2.0, threads=threads)


@pytest.mark.parametrize("threads", (1, 2))
def test_flume_run(benchmark, bench_record, threads, monkeypatch):
    """The paper's flume run (examples/cola_A_W67.toml: k = 2, dt = 0.006 s, 3 s), whole simulate()."""
    monkeypatch.setenv("PYSPH2D_THREADS", str(threads))
    case = load_case(ROOT / "examples" / "cola_A_W67.toml")
    result = benchmark.pedantic(simulate, args=(case,), rounds=3, warmup_rounds=1)
    wall = best_seconds(benchmark)
    steps, n = result.info["steps"], result.info["n_particles"]
    bench_record("flume_run", n, wall / steps, k=2.0, threads=threads, wall_time_s=wall, steps=steps,
                 note=f"whole run {wall:.3g} s wall, {steps} steps")


_MEMORY_PROBE = """
import resource, sys
from tests.benchmarks.lattice import lattice_sim
n = int(sys.argv[1])
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
sim = lattice_sim(n, 2.0)
for _ in range(2):
    sim.step(1e-4)
print(sim.n, before, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""


def _peak_kib(n: int) -> tuple[int, int]:
    out = subprocess.run([sys.executable, "-c", _MEMORY_PROBE, str(n)], capture_output=True, text=True,
                         cwd=ROOT, check=True).stdout.split()
    return int(out[0]), int(out[2]) - int(out[1])


def test_memory_per_particle(bench_record):
    """Peak resident memory of a prepared run plus two steps, per particle (difference of 1e5 and 1e6)."""
    n1, kib1 = _peak_kib(100_000)
    n2, kib2 = _peak_kib(1_000_000)
    per = 1024.0 * (kib2 - kib1) / (n2 - n1)
    assert per > 0
    bench_record("memory", n2, 0.0, k=2.0, threads=1, bytes_per_particle=per,
                 note=f"{per:.0f} B per particle (peak RSS, whole Python run)")


_MACHINE_PROBE = """
import json, time, numpy as np
def best(f, reps):
    t = []
    for _ in range(reps):
        t0 = time.perf_counter(); f(); t.append(time.perf_counter() - t0)
    return min(t)
n = 1 << 25
a, b, c = np.zeros(n), np.ones(n), np.ones(n)
triad = best(lambda: np.add(b, c, out=a), 5)           # 2 reads + 1 write per element
m = 1500
x, y = np.random.rand(m, m), np.random.rand(m, m)
mm = best(lambda: x @ y, 3)
print(json.dumps({"stream_add_GB_s": 24 * n / triad / 1e9, "dgemm_GFlop_s": 2 * m**3 / mm / 1e9}))
"""


def test_machine_bandwidth_and_flops(bench_record):
    """This machine's memory bandwidth (NumPy add, 3 x 8 B per element) and one-thread DGEMM rate."""
    env = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
           "PATH": "/usr/bin:/bin"}
    out = subprocess.run([sys.executable, "-c", _MACHINE_PROBE], capture_output=True, text=True, env=env,
                         check=True).stdout
    m = json.loads(out)
    bench_record("machine", 1, 0.0, threads=1, **m,
                 note=f"memory {m['stream_add_GB_s']:.1f} GB/s, DGEMM {m['dgemm_GFlop_s']:.1f} GFlop/s (1 thread)")
