"""Instruction counts of the step and the neighbour build (callgrind, x86-64-v3 build), 10^4
particles, k = 2 and 3, and of one step of the measurement sets' flume (k = 4.5, walls, open grid:
the case the diagnosis runs), against tests/benchmarks/callgrind_baseline.json: fails above +10 %.
Deterministic, so unlike the wall times it can fail on a regression and never on machine load.
`make bench BENCH_ARGS=--bench-save-baseline` stores the counts of this run as the new baseline.
"""

from __future__ import annotations

import json
import time

import pytest

from tests.benchmarks import callgrind
from tests.regression.provenance import provenance

pytestmark = pytest.mark.benchmark
N = 10_000


@pytest.fixture(scope="module")
def valgrind_ready() -> None:
    """Skip with what to install when valgrind is missing (make bench installs it as root)."""
    missing = callgrind.valgrind_missing()
    if missing:
        pytest.skip(missing)


def _save(key: str, per_particle: float) -> None:
    """Store one count in the baseline file (make bench --bench-save-baseline)."""
    data = callgrind.load_baseline()
    data["what"] = (
        "instructions per particle of one call of the core (callgrind, -march="
        + callgrind.MARCH
        + " build in build/callgrind, one thread); make bench fails above "
        + f"{callgrind.LIMIT:.2f} x these"
    )
    data["provenance"] = provenance()
    data.setdefault("entries", {})[key] = per_particle
    callgrind.BASELINE.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")


@pytest.mark.parametrize(
    ("what", "k"), [("step", 2.0), ("step", 3.0), ("neighbours", 2.0), ("neighbours", 3.0), ("flume_step", 4.5)]
)
def test_instruction_count_within_baseline(valgrind_ready, bench_record, request, what, k):
    """One step (or one neighbour build and count) under callgrind: at most +10 % of the baseline."""
    t0 = time.perf_counter()
    total, n = callgrind.count(what, N, k)
    key = callgrind.key(what, n, k)
    per = total / n
    if request.config.getoption("--bench-save-baseline"):
        _save(key, per)
    (check,) = callgrind.compare({key: per}, callgrind.load_baseline())
    bench_record(
        f"callgrind_{what}",
        n,
        None,
        k=k,
        threads=1,
        instructions_per_particle=round(per, 1),
        callgrind_ratio_vs_baseline=check.ratio,
        note=f"{per:.0f} instructions per particle ({callgrind.MARCH} build; "
        f"{'no baseline' if check.ratio is None else f'{check.ratio:.3f} x baseline'}; "
        f"{time.perf_counter() - t0:.0f} s under valgrind)",
    )
    assert not check.failed, (
        f"instruction count regression: {key} executes {per:.0f} instructions per "
        f"particle, {check.ratio:.3f} x the baseline {check.baseline:.0f} "
        f"(limit {callgrind.LIMIT}); if intended, store a new baseline with "
        "make bench BENCH_ARGS=--bench-save-baseline"
    )


def test_check_fails_when_extra_work_is_injected(valgrind_ready):
    """The check is not blind: two steps counted against the baseline of one fail it."""
    total, n = callgrind.count("step", N, 2.0, repeat=2)
    key = callgrind.key("step", n, 2.0)
    baseline = callgrind.load_baseline()
    if key not in baseline.get("entries", {}):
        pytest.skip(f"no stored baseline for {key} yet")
    (check,) = callgrind.compare({key: total / n}, baseline)
    assert check.failed and check.ratio is not None and 1.8 < check.ratio < 2.2, check
