"""Benchmark bookkeeping: each benchmark records its time per step; at the end of
the session the results go to report/bench.json (a list of entries: name,
n_particles, us_per_particle_step, ratio_vs_numpy where measured, ...) and a short
table to report/bench.md and the terminal.

Regression check against the stored baseline (tests/benchmarks/baseline.json):
absolute times depend on the machine and its load, so every entry is expressed
in "NumPy units", its cost per particle-step divided by that of the NumPy twin's
step at 10^4 particles, k = 2, measured in the same run. ratio_vs_baseline is
that figure over the stored one (> 1: slower than the baseline); beyond
REGRESSION_LIMIT the session fails, for the product's entries only (never the yardsticks').
The instruction counts (test_callgrind.py) are the deterministic check. `make bench BENCH_ARGS=--bench-save-baseline`
(pytest --bench-save-baseline) stores the current run as the new baseline.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from tests.regression.provenance import provenance

ROOT = Path(__file__).resolve().parents[2]
BASELINE = Path(__file__).resolve().parent / "baseline.json"
REPORT_DIR = ROOT / "report"
REFERENCE = ("step_numpy", 10_000, 2.0, 1)  # (name, n, k, threads) of the yardstick entry
# Fail when an entry is 2x slower in NumPy units. Entries measured beside the NumPy twin (the
# step) are stable to ~10 %; the others are timed minutes apart, and on a shared 2-core machine
# other load moved such timings by up to 2x between runs (seen while writing this).
REGRESSION_LIMIT = 2.0
# Yardsticks (the NumPy twin, the shared plain-NumPy step): timed for the ratios, never failed on; the
# issue saw `REGRESSION: step_numpy ... 2.06x` from machine noise alone. The deterministic check is
# the instruction count (tests/benchmarks/test_callgrind.py).
YARDSTICKS = ("step_numpy", "step_shared_numpy")

_ENTRIES: list[dict[str, Any]] = []


def _key(e: dict[str, Any]) -> str:
    return f"{e['name']}|n={e['n_particles']}|k={e.get('k', 0):g}|threads={e.get('threads', 1)}"


@pytest.fixture
def bench_record():
    """record(name, n_particles, seconds_per_step, **extra): store one benchmark result."""

    def record(name: str, n_particles: int, seconds_per_step: float | None, **extra: Any) -> dict[str, Any]:
        us = None if seconds_per_step is None else 1e6 * seconds_per_step / n_particles
        entry = {"name": name, "n_particles": int(n_particles), "us_per_particle_step": us, **extra}
        _ENTRIES.append(entry)
        return entry

    return record


def best_seconds(benchmark) -> float:
    """Fastest round of a pedantic benchmark (the least disturbed by other load), s."""
    return float(benchmark.stats.stats.min)


def _derive(entries: list[dict[str, Any]]) -> None:
    """ratio_vs_numpy, NumPy units and ratio_vs_baseline, in place."""
    by = {(e["name"], e["n_particles"], e.get("k", 0.0), e.get("threads", 1)): e for e in entries}
    for e in entries:
        if e["name"] == "step_fortran":
            twin = by.get(("step_numpy", e["n_particles"], e.get("k", 0.0), 1))
            if twin:
                e["ratio_vs_numpy"] = twin["us_per_particle_step"] / e["us_per_particle_step"]
            shared = by.get(("step_shared_numpy", e["n_particles"], 2.0, 1))
            if shared and e.get("k") == 2.0 and e.get("threads", 1) == 1 and e["n_particles"] >= 100_000 - 200:
                # against the Fortran step timed in turns with the shared script (same load)
                beside = shared.get("fortran_us_beside", e["us_per_particle_step"])
                e["ratio_vs_shared_numpy"] = shared["us_per_particle_step"] / beside
    ref = by.get(REFERENCE)
    if ref is None:
        return
    base = json.loads(BASELINE.read_text())["entries"] if BASELINE.exists() else {}
    for e in entries:
        if e["us_per_particle_step"] is None:
            continue
        e["numpy_units"] = e["us_per_particle_step"] / ref["us_per_particle_step"]
        if _key(e) in base:
            e["ratio_vs_baseline"] = e["numpy_units"] / base[_key(e)]


def _fmt(v: Any, spec: str = ".3g") -> str:
    return "" if v is None else format(v, spec)


def table(entries: list[dict[str, Any]]) -> str:
    """The Markdown table of make bench."""
    lines = [
        (
            "| benchmark | N | k | threads | µs / particle / step | ratio vs NumPy twin | ratio vs shared NumPy | "
            "instructions / particle | NumPy units | ratio vs baseline | note |"
        ),
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for e in entries:
        base = e.get("callgrind_ratio_vs_baseline", e.get("ratio_vs_baseline"))
        lines.append(
            f"| {e['name']} | {e['n_particles']} | {_fmt(e.get('k'), 'g')} | {e.get('threads', 1)} | "
            f"{_fmt(e['us_per_particle_step'], '.4g')} | {_fmt(e.get('ratio_vs_numpy'))} | "
            f"{_fmt(e.get('ratio_vs_shared_numpy'))} | {_fmt(e.get('instructions_per_particle'), '.0f')} | "
            f"{_fmt(e.get('numpy_units'))} | {_fmt(base)} | {e.get('note', '')} |"
        )
    return "\n".join(lines)


def regressions(entries: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The product's entries slower than REGRESSION_LIMIT x their baseline (yardsticks never count)."""
    return [e for e in entries if e["name"] not in YARDSTICKS and e.get("ratio_vs_baseline", 0.0) > REGRESSION_LIMIT]


def pytest_sessionfinish(session, exitstatus):
    if not _ENTRIES:
        return
    _derive(_ENTRIES)
    REPORT_DIR.mkdir(exist_ok=True)
    prov = provenance()
    (REPORT_DIR / "bench.json").write_text(json.dumps(_ENTRIES, indent=1) + "\n")
    text = table(_ENTRIES)
    (REPORT_DIR / "bench.md").write_text(f"# make bench\n\n{text}\n\nProvenance: {json.dumps(prov)}\n")
    slow = regressions(_ENTRIES)
    session.config._bench_summary = (text, slow)
    if session.config.getoption("--bench-save-baseline") and any("numpy_units" in e for e in _ENTRIES):
        BASELINE.write_text(
            json.dumps(
                {
                    "what": "regression baseline of make bench (not a verification result): cost per particle-step of "
                    "each benchmark in NumPy units (divided by the NumPy twin's step, 1e4 particles, k = 2, "
                    "same run)",
                    "provenance": prov,
                    # merged into the stored entries, so a partial run (-k) updates only what it measured
                    "entries": {
                        **(json.loads(BASELINE.read_text())["entries"] if BASELINE.exists() else {}),
                        **{_key(e): e["numpy_units"] for e in _ENTRIES if "numpy_units" in e},
                    },
                },
                indent=1,
            )
            + "\n"
        )
    elif slow and not session.config.getoption("--bench-save-baseline"):
        session.exitstatus = 1


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    summary = getattr(config, "_bench_summary", None)
    if summary is None:
        return
    text, slow = summary
    terminalreporter.write_line("")
    terminalreporter.write_line(text)
    terminalreporter.write_line(f"written: {REPORT_DIR / 'bench.json'}, {REPORT_DIR / 'bench.md'}")
    for e in slow:
        terminalreporter.write_line(
            f"REGRESSION: {_key(e)} is {e['ratio_vs_baseline']:.2f}x the baseline "
            f"(limit {REGRESSION_LIMIT}x, in NumPy units)"
        )
