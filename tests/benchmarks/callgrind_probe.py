"""Run one benchmark call of the core under callgrind: the thing measured is the inclusive
instruction count of one Fortran entry point (sph_step_ or neighbour_counts_), collected only
inside it, so Python, imports and the set-up add nothing. `flume_step` is one step of the
measurement sets' flume (pysph2d/data/cola_flume.toml: box walls, open grid, variable R, k the
argument; 720 particles at its 5 mm) after FLUME_WARMUP steps of the release.

    valgrind --tool=callgrind --collect-atstart=no --toggle-collect=sph_step_ \
        python -m tests.benchmarks.callgrind_probe step 10000 2 [repeat]

`repeat` calls the measured routine that many times (2: the extra work the regression check
must catch, tests/benchmarks/test_callgrind.py).
"""

from __future__ import annotations

import importlib.util
import os
import sys


def _use_core(path: str) -> None:
    """Make `pysph2d._core` the extension at path (the x86-64-v3 build) before pysph2d imports it."""
    spec = importlib.util.spec_from_file_location("pysph2d._core", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    sys.modules["pysph2d._core"] = module


if os.environ.get("PYSPH2D_CORE"):
    _use_core(os.environ["PYSPH2D_CORE"])

# after _use_core, on purpose: pysph2d must load the extension chosen above
from pysph2d import core, prepare  # noqa: E402
from pysph2d.case import load_case  # noqa: E402
from pysph2d.core import Periodic  # noqa: E402
from pysph2d.measurements import DEFAULT_CASE  # noqa: E402
from tests.benchmarks.lattice import DT_S, SPACING_M, lattice_sim  # noqa: E402

WARMUP = 3
FLUME_WARMUP, FLUME_DT_S = 20, 2.0e-3  # 40 ms after the gate: the front is moving, R varied


def main(argv: list[str]) -> None:
    """Prepare the lattice outside the collected region, then call the routine `repeat` times."""
    what, n, k = argv[0], int(argv[1]), float(argv[2])
    repeat = int(argv[3]) if len(argv) > 3 else 1
    if what == "flume_step":  # the sets' own case: n is its particle count at 5 mm
        sim = prepare(load_case(DEFAULT_CASE).replace(numerics={"smoothing_ratio": k}))
        sim.threads = 1
        for _ in range(FLUME_WARMUP):
            sim.step(FLUME_DT_S)
        for _ in range(repeat):
            sim.step(FLUME_DT_S)
        print(f"probe {what} n={sim.n} k={k:g} repeat={repeat} core={core._core.__file__}")
        return
    sim = lattice_sim(n, k, threads=1)
    for _ in range(WARMUP):  # outside the count: R settled on its cells, the layer moving
        sim.step(DT_S)
    per = sim.case.numerics
    for _ in range(repeat):
        if what == "step":
            sim.step(DT_S)
        elif what == "neighbours":
            core.neighbour_counts(
                x=sim.x, y=sim.y, radius=k * SPACING_M, periodic=Periodic(lx=per.periodic_x_m, ly=per.periodic_y_m)
            )
        else:
            raise SystemExit(f"unknown probe {what!r}")
    print(f"probe {what} n={sim.n} k={k:g} repeat={repeat} core={core._core.__file__}")


if __name__ == "__main__":
    main(sys.argv[1:])
