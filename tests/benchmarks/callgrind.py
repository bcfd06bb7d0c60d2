"""Deterministic speed check: instruction counts of the core under valgrind's callgrind.

Wall times on a shared machine move by 2x with other load; the number of instructions a step
executes does not. The core is built a second time in build/callgrind with -march=x86-64-v3
(AVX2 + FMA: valgrind 3.19 cannot run AVX-512, which -march=native emits here, and the fixed ISA
makes the counts the same on every x86-64 machine with this compiler). tests/benchmarks/
callgrind_probe.py runs one call of an entry point under callgrind, counting only inside it;
counts per particle are compared with tests/benchmarks/callgrind_baseline.json and fail above
LIMIT (+10 %).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
BUILD = ROOT / "build" / "callgrind"
BASELINE = Path(__file__).resolve().parent / "callgrind_baseline.json"
MARCH = "x86-64-v3"
LIMIT = 1.10  # fail above +10 % of the stored count
ENTRY = {"step": "sph_step_", "flume_step": "sph_step_", "neighbours": "neighbour_counts_"}  # symbols counted


def valgrind_missing() -> str | None:
    """None when valgrind is on PATH, else what to install (scripts/bench_setup.sh installs it as root)."""
    if shutil.which("valgrind"):
        return None
    return "valgrind is missing: install it with `sudo apt-get install valgrind` (make bench does it as root)"


def ensure_build() -> Path:
    """Configure (once) and compile (incrementally) the x86-64-v3 core in build/callgrind; the module path."""
    meson = str(Path(sys.executable).with_name("meson"))
    if not (BUILD / "build.ninja").exists():
        subprocess.run(
            [meson, "setup", str(BUILD), f"-Dmarch={MARCH}", "--buildtype=release"],
            cwd=ROOT,
            check=True,
            capture_output=True,
        )
    subprocess.run([meson, "compile", "-C", str(BUILD)], cwd=ROOT, check=True, capture_output=True)
    found = sorted(BUILD.glob("_core*.so"))
    if not found:
        raise RuntimeError(f"no _core extension in {BUILD}")
    return found[0]


def count(what: str, n: int, k: float, repeat: int = 1) -> tuple[int, int]:
    """(instructions, particles) of `repeat` calls of the entry point `what` (ENTRY) on the benchmark
    lattice of about n particles, radius k spacings, one thread, under callgrind."""
    module = ensure_build()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "callgrind.out"
        # every call of the entry point (set-up and warm-up steps too) is collected; --dump-after
        # writes one file per call, and the last `repeat` of them are the calls measured
        # OMP_NUM_THREADS=1: with a pool of 2 threads part of the work ran uncounted on the idle one
        env = dict(os.environ, PYSPH2D_CORE=str(module), OMP_NUM_THREADS="1", PYSPH2D_THREADS="1")
        proc = subprocess.run(  # the return code is checked below, with the stderr
            [
                "valgrind",
                "--tool=callgrind",
                "--collect-atstart=no",
                f"--toggle-collect={ENTRY[what]}",
                f"--dump-after={ENTRY[what]}",
                f"--callgrind-out-file={out}",
                sys.executable,
                "-m",
                "tests.benchmarks.callgrind_probe",
                what,
                str(n),
                f"{k:g}",
                str(repeat),
            ],
            cwd=ROOT,
            env=env,
            capture_output=True,
            text=True,
            check=False,
        )
        if proc.returncode != 0:
            raise RuntimeError(f"callgrind probe failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
        particles = int(re.search(r"probe \S+ n=(\d+)", proc.stdout).group(1))
        dumps = sorted(Path(tmp).glob("callgrind.out.*"), key=lambda p: int(p.name.rsplit(".", 1)[1]))
        if len(dumps) < repeat:
            raise RuntimeError(f"{len(dumps)} callgrind dumps for {repeat} calls")
        total = 0
        for dump in dumps[-repeat:]:
            found = re.search(r"^summary:\s+(\d+)", dump.read_text(), re.MULTILINE)
            if found is None:
                raise RuntimeError(f"no summary line in {dump.name}")
            total += int(found.group(1))
        return total, particles


def key(what: str, n: int, k: float) -> str:
    """Baseline key of one count."""
    return f"{what}|n={n}|k={k:g}"


@dataclass
class Check:
    """One count against its baseline: ratio = measured / stored (instructions per particle)."""

    key: str
    per_particle: float
    baseline: float | None

    @property
    def ratio(self) -> float | None:
        return None if self.baseline is None else self.per_particle / self.baseline

    @property
    def failed(self) -> bool:
        return self.ratio is not None and self.ratio > LIMIT


def compare(measured: dict[str, float], baseline: dict[str, Any]) -> list[Check]:
    """Checks of measured instructions per particle against the stored baseline entries (a key absent
    from the baseline is reported, not failed)."""
    stored = baseline.get("entries", {})
    return [Check(name, value, stored.get(name)) for name, value in measured.items()]


def load_baseline() -> dict[str, Any]:
    """The stored baseline ({} when there is none yet)."""
    return json.loads(BASELINE.read_text()) if BASELINE.exists() else {}
