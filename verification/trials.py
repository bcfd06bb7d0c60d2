"""Repeat trials of the diagnosis (theory.md 5.5 step 5): each shipped synthetic set's truth run,
observed again with fresh noise seeds, diagnosed blind; a table of right and wrong verdicts.

One noise draw per set says little about how often the verdict holds. This regenerates the truth
runs (pysph2d.synthetic for the SPH-made sets, pysph2d.verification.grid_sets for the grid-made ones),
observes each `--trials` times with seeds that the shipped sets do not use, runs `diagnose` on every
copy and writes trials.json and trials.md. Two to three minutes per diagnosis on 2 cores.

    python -m pysph2d.verification.trials --sets control_none,hidden_herschel_bulkley --trials 3 --out report/trials
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path
from typing import Any

from pysph2d.core import single_thread
from pysph2d.diagnose import QUICK_SETTINGS, FitSettings, diagnose
from pysph2d.errors import CaseError
from pysph2d.synthetic import HIDDEN, generate

from . import grid_sets

# set name -> the generator that makes it and its trial copies: pysph2d's own, or the grid method's
GENERATORS = {**dict.fromkeys(HIDDEN, generate), **dict.fromkeys(grid_sets.GRID_SETS, grid_sets.generate)}


def expected_verdict(truth: dict[str, Any]) -> str | None:
    """What a right diagnosis names: the hidden effect if it is in the library, else nothing."""
    return truth["hidden_effect"] if truth["in_library"] else None


def run_trials(names: list[str], trials: int, settings: FitSettings, work: Path) -> list[dict[str, Any]]:
    """Generate the trial sets in `work` and diagnose each; one row per (set, trial)."""
    rows = []
    paths = [
        p
        for gen in dict.fromkeys(GENERATORS[n] for n in names)
        for p in gen(work, [n for n in names if GENERATORS[n] is gen], trials=range(1, trials + 1))
    ]
    for path in paths:
        truth = json.loads((path / "truth.json").read_text())
        diag = diagnose(path / "measurements.toml", settings=settings)
        out = diag.to_json()  # the numbers exactly as `diagnose --json` gives them
        cands, verdict = out["candidates"], out["verdict"]
        best, second = (cands + [{}, {}])[:2]
        want = expected_verdict(truth)
        rows.append(
            {
                "set": path.name,
                "hidden": truth["hidden"],
                "seed": truth["seed"],
                "expected": want,
                "verdict": diag.verdict,
                "right": diag.verdict == want,
                "best_candidate": best.get("effect"),
                "misfit_before": verdict["misfit_before"],
                "misfit_after": best.get("misfit"),
                "runner_up": second.get("effect"),
                "runner_up_misfit": second.get("misfit"),
                "flagged_tie": verdict["indistinguishable_from"],
                "drop_effective": best.get("delta_chi2_effective"),
                "roughness_allowance": best.get("roughness_allowance"),
                "noise_level": out["thresholds"].get("noise_q1"),
                "wall_time_s": out["wall_time_s"],
            }
        )
        print(
            f"{path.name}: verdict {diag.verdict or 'none'} (expected {want or 'none'}) [{diag.wall_time_s:.0f} s]",
            flush=True,
        )
    return rows


def table(rows: list[dict[str, Any]]) -> str:
    """The trials as a Markdown table with the count of right verdicts."""
    ok = sum(r["right"] for r in rows)
    out = [
        f"{ok} of {len(rows)} trial verdicts right.",
        "",
        "| set | seed | expected | verdict | best | chi2 before | chi2 after | runner-up (chi2) | tie flagged "
        "| effective drop | roughness | time (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        f = lambda v: "" if v is None else f"{v:.1f}"  # noqa: E731
        out.append(
            f"| {r['set']} | {r['seed']} | {r['expected'] or 'none'} | {r['verdict'] or 'none'} | "
            f"{r['best_candidate']} | {f(r['misfit_before'])} | {f(r['misfit_after'])} | "
            f"{r.get('runner_up') or ''} ({f(r.get('runner_up_misfit'))}) | "
            f"{', '.join(r.get('flagged_tie') or []) or '-'} | "
            f"{f(r['drop_effective'])} | {f(r['roughness_allowance'])} | {r['wall_time_s']} |"
        )
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Command line (see the module docstring)."""
    parser = argparse.ArgumentParser(prog="python -m pysph2d.verification.trials", description=__doc__.split("\n")[0])
    parser.add_argument("--sets", default="all", help="comma-separated set names, or all (default)")
    parser.add_argument("--trials", type=int, default=3, help="noise draws per set, 1-20 (default 3)")
    parser.add_argument("--quick", action="store_true", help="the quick fit budgets (as the tests use)")
    parser.add_argument("--out", default="report/trials", help="directory for trials.json and trials.md")
    args = parser.parse_args(argv)
    try:
        names = list(GENERATORS) if args.sets == "all" else [s.strip() for s in args.sets.split(",") if s.strip()]
        unknown = [s for s in names if s not in GENERATORS]
        if unknown or not names:
            raise CaseError(
                "--sets", f"unknown set(s) {', '.join(unknown) or '(none)'}; known: {', '.join(GENERATORS)}"
            )
        if not 1 <= args.trials <= 20:
            raise CaseError("--trials", f"must be an integer in [1, 20], got {args.trials}")
    except CaseError as exc:
        print(f"trials: error: {exc}", file=sys.stderr)
        return 2
    single_thread()
    with tempfile.TemporaryDirectory() as tmp:
        rows = run_trials(names, args.trials, QUICK_SETTINGS if args.quick else FitSettings(), Path(tmp))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "trials.json").write_text(json.dumps(rows, indent=1) + "\n")
    (out / "trials.md").write_text(table(rows))
    print(table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
