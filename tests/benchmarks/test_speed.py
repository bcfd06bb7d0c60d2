"""Speed benchmarks (make bench): neighbour build, one step (Fortran and NumPy twin),
threads, the paper's flume run, memory per particle, the machine's own bandwidth
and flop rate. Out of the default run (marker `benchmark`). Targets are reported
in the table (report/bench.md), never asserted on times here.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from pysph2d import core, load_case, reference, simulate
from pysph2d.core import Periodic
from tests.benchmarks.conftest import ROOT, best_seconds
from tests.benchmarks.lattice import DT_S, SPACING_M, lattice_sim

pytestmark = pytest.mark.benchmark
SIZES = (1_000, 10_000, 100_000, 1_000_000)


def _rounds(n: int, budget: float = 2e6) -> int:
    """Rounds so that a size costs about the same: many for 1e3, a few for 1e6."""
    return int(min(200, max(3, budget // n)))


@pytest.mark.parametrize("n", SIZES)
def test_neighbour_build(benchmark, bench_record, n):
    """Cell-list build and neighbour count at radius 2 x spacing (one call, one thread). On the
    lattice 12 points lie within r <= 2 d, the 4 at r = 2 d exactly on the rim (W = 0 there):
    the strict r < 2 d count is 9 with self, 10 on average with the x jiggle."""
    sim = lattice_sim(n, 2.0)
    per = sim.case.numerics
    kwargs = {
        "x": sim.x,
        "y": sim.y,
        "radius": 2.0 * SPACING_M,
        "periodic": Periodic(lx=per.periodic_x_m, ly=per.periodic_y_m),
    }
    counts, ierr = core.neighbour_counts(**kwargs)
    assert ierr == 0 and 9.0 <= np.mean(counts) <= 13.0
    benchmark.pedantic(core.neighbour_counts, kwargs=kwargs, rounds=_rounds(n), warmup_rounds=1)
    bench_record("neighbour_build", sim.n, best_seconds(benchmark), k=2.0, threads=1)


class Interleaved:
    """A second timed function run in pedantic's (untimed) setup, every `every`-th round, so both
    see the same machine load; keeps the fastest of its rounds."""

    def __init__(self, fn, every: int) -> None:
        self.fn, self.every, self.calls, self.best = fn, max(1, every), 0, float("inf")

    def __call__(self) -> None:
        if self.calls % self.every == 0:
            t0 = time.perf_counter()
            self.fn()
            self.best = min(self.best, time.perf_counter() - t0)
        self.calls += 1


@pytest.mark.parametrize("k", (2.0, 3.0))
@pytest.mark.parametrize("n", SIZES)
def test_step_fortran_and_numpy_twin(benchmark, bench_record, n, k):
    """One step of the Fortran core on one thread (benchmarked), and the same step in the NumPy
    twin (pysph2d.reference) timed between its rounds, for the ratio under the same load.
    At 10^6 particles and k = 3 the twin (about a minute a step) is left out."""
    sim, twin = lattice_sim(n, k, threads=1), lattice_sim(n, k, threads=1)
    rounds = _rounds(n)
    with_twin = not (n >= 1_000_000 and k > 2.0)
    twin_rounds = min(rounds, _rounds(n, 2e5) if n < 1_000_000 else 2)
    other = Interleaved(lambda: reference.step(twin, DT_S), rounds // twin_rounds) if with_twin else None
    benchmark.pedantic(sim.step, args=(DT_S,), setup=other, rounds=rounds, warmup_rounds=1)
    assert np.all(np.isfinite(sim.u)) and np.max(np.abs(sim.u)) > 0.0
    bench_record("step_fortran", sim.n, best_seconds(benchmark), k=k, threads=1)
    if other is not None:
        bench_record("step_numpy", twin.n, other.best, k=k, threads=1)


@pytest.mark.parametrize("n", (100_000, 1_000_000))
def test_step_two_threads(benchmark, bench_record, n):
    """One step with 2 OpenMP threads (benchmarked) and with 1 thread between its rounds: the
    2-core speed-up under the same load."""
    sim2, sim1 = lattice_sim(n, 2.0, threads=2), lattice_sim(n, 2.0, threads=1)
    other = Interleaved(lambda: sim1.step(DT_S), 1)
    benchmark.pedantic(sim2.step, args=(DT_S,), setup=other, rounds=_rounds(n), warmup_rounds=1)
    one = bench_record("step_threads", sim1.n, other.best, k=2.0, threads=1)
    two = bench_record("step_threads", sim2.n, best_seconds(benchmark), k=2.0, threads=2)
    two["speedup_vs_1_thread"] = one["us_per_particle_step"] / two["us_per_particle_step"]
    two["note"] = f"2-thread speed-up {two['speedup_vs_1_thread']:.2f}"


FLUME_VARIANTS = {
    "example": {},  # as shipped: adaptive dt
    "paper_dt": {"time_step_s": 0.006, "allow_unstable_time_step": True},  # the paper's fixed 0.006 s
}


@pytest.mark.parametrize("threads", (1, 2))
@pytest.mark.parametrize("variant", sorted(FLUME_VARIANTS))
def test_flume_run(benchmark, bench_record, variant, threads, monkeypatch):
    """The paper's flume run (examples/cola_A_W67.toml, k = 2, 3 s): the whole simulate(), with the
    example's adaptive step and with the paper's dt = 0.006 s."""
    monkeypatch.setenv("PYSPH2D_THREADS", str(threads))
    case = load_case(ROOT / "examples" / "cola_A_W67.toml").replace(numerics=FLUME_VARIANTS[variant])
    result = benchmark.pedantic(simulate, args=(case,), rounds=3, warmup_rounds=1)
    wall = best_seconds(benchmark)
    steps, n = result.info["steps"], result.info["n_particles"]
    bench_record(
        f"flume_run_{variant}",
        n,
        wall / steps,
        k=2.0,
        threads=threads,
        wall_time_s=wall,
        steps=steps,
        note=f"whole run {wall:.3g} s wall, {steps} steps",
    )


_MEMORY_PROBE = """
import sys
from tests.benchmarks.lattice import lattice_sim
def hwm_kib():   # peak RSS of this process (VmHWM; getrusage's maxrss would inherit pytest's peak)
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1])
n = int(sys.argv[1])
before = hwm_kib()
sim = lattice_sim(n, 2.0)
for _ in range(2):
    sim.step(1e-4)
print(sim.n, before, hwm_kib())
"""


MEMORY_MAX_B_PER_PARTICLE = 1024.0


def _state_bytes_per_particle() -> float:
    """Bytes per particle of the arrays a prepared run holds (Simulation's per-particle arrays)."""
    sim = lattice_sim(1000, 2.0)
    # q and aux (the packed state and inputs) and the other (n,) arrays; rheo holds views of aux
    arrays = [a for a in vars(sim).values() if isinstance(a, np.ndarray) and a.shape[:1] == (sim.n,)]
    arrays += [*sim.base.values()]
    return sum(a.nbytes for a in arrays) / sim.n


def _peak_kib(n: int) -> tuple[int, int]:
    out = (
        subprocess.run(
            [sys.executable, "-c", _MEMORY_PROBE, str(n)], capture_output=True, text=True, cwd=ROOT, check=True
        )
        .stdout.strip()
        .splitlines()[-1]
        .split()
    )
    return int(out[0]), int(out[2]) - int(out[1])


def test_memory_per_particle(bench_record):
    """Peak resident memory of a prepared run plus two steps, per particle (difference of 1e5 and 1e6)."""
    n1, kib1 = _peak_kib(100_000)
    n2, kib2 = _peak_kib(1_000_000)
    per = 1024.0 * (kib2 - kib1) / (n2 - n1)
    # at least the run's own per-particle arrays, at most 3x the 343 B measured (docs/speed.md):
    # a copy of the state kept per step, or a leak, crosses the upper bound
    assert _state_bytes_per_particle() <= per <= MEMORY_MAX_B_PER_PARTICLE
    bench_record(
        "memory",
        n2,
        None,
        k=2.0,
        threads=1,
        bytes_per_particle=per,
        note=f"{per:.0f} B per particle (peak RSS, whole Python run)",
    )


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
    env = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "PATH": "/usr/bin:/bin"}
    out = (
        subprocess.run([sys.executable, "-c", _MACHINE_PROBE], capture_output=True, text=True, env=env, check=True)
        .stdout.strip()
        .splitlines()[-1]
    )
    m = json.loads(out)
    bench_record(
        "machine",
        1,
        None,
        threads=1,
        **m,
        note=f"memory {m['stream_add_GB_s']:.1f} GB/s, DGEMM {m['dgemm_GFlop_s']:.1f} GFlop/s (1 thread)",
    )


def test_diagnosis_of_one_set(benchmark, bench_record):
    """`pysph2d diagnose` with its default settings (2 workers) on the shipped control set, once:
    issue 5's target is about a minute on 2 cores. Also checks the answer (no effect named)."""
    from pysph2d.diagnose import FitSettings, diagnose
    from pysph2d.measurements import SYNTHETIC_DIR

    path = SYNTHETIC_DIR / "control_none" / "measurements.toml"
    diag = benchmark.pedantic(diagnose, args=(path,), kwargs={"settings": FitSettings()}, rounds=1, iterations=1)
    assert diag.verdict is None
    runs = sum(c.evaluations for c in diag.candidates) + diag.base.evaluations
    bench_record(
        "diagnose_set",
        1,
        None,
        wall_time_s=round(best_seconds(benchmark), 1),
        note=f"control_none, {runs} fit evaluations x {FitSettings().ensemble} lattices; target ~60 s",
    )


# The plain NumPy + cKDTree step a user writes in an afternoon (issue 12's yardstick). It is not part of
# the repository: name its script in PYSPH2D_NUMPY_YARDSTICK to time it; without it this skips.
YARDSTICK_ENV = "PYSPH2D_NUMPY_YARDSTICK"
SHARED_NUMPY = Path(os.environ.get(YARDSTICK_ENV, ""))
SHARED_SIDE = 316  # N = 99 856, the same lattice as the 10^5 step benchmark


def _shared_numpy_us(side: int, steps: int) -> float:
    """Fastest step of the shared NumPy script (its own `min=` figure), µs per particle."""
    out = subprocess.run(
        [sys.executable, str(SHARED_NUMPY), "--n-side", str(side), "--steps", str(steps)],
        capture_output=True,
        text=True,
        check=True,
        env={"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "PATH": "/usr/bin:/bin"},
    ).stdout
    match = re.search(r"N=(\d+) .* min=([0-9.eE+-]+)", out)
    assert match, out
    assert int(match.group(1)) == side * side
    return float(match.group(2))


def test_step_against_shared_numpy(benchmark, bench_record):
    """The shared NumPy step (--n-side 316) and the Fortran step on the 10^5 lattice, k = 2, one
    thread, in turns (shared, Fortran, shared): the ratio of their fastest steps under the same load.
    Reported as ratio_vs_shared_numpy on the step_fortran entry at 10^5, k = 2."""
    if not os.environ.get(YARDSTICK_ENV) or not SHARED_NUMPY.is_file():
        pytest.skip(f"{YARDSTICK_ENV} does not name the plain NumPy step script (see docs/speed.md)")
    sim = lattice_sim(SHARED_SIDE * SHARED_SIDE, 2.0, threads=1)
    first = _shared_numpy_us(SHARED_SIDE, 5)
    benchmark.pedantic(sim.step, args=(DT_S,), rounds=_rounds(sim.n), warmup_rounds=1)
    shared = min(first, _shared_numpy_us(SHARED_SIDE, 5))
    fortran_us = 1e6 * best_seconds(benchmark) / sim.n
    bench_record(
        "step_shared_numpy",
        SHARED_SIDE * SHARED_SIDE,
        1e-6 * shared * SHARED_SIDE * SHARED_SIDE,
        k=2.0,
        threads=1,
        fortran_us_beside=fortran_us,
        note=f"{SHARED_NUMPY.name} --n-side 316 (fixed h, no bed, no friction); "
        f"{shared / fortran_us:.1f}x slower than the Fortran step timed beside it "
        f"({fortran_us:.3g} µs)",
    )
