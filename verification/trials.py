"""Repeat trials of the diagnosis (theory.md 5.5 step 5): the synthetic sets observed again, diagnosed blind.

Each shipped synthetic set's truth run, observed again with fresh noise seeds and diagnosed blind; a table
of right and wrong verdicts.

One noise draw per set says little about how often the verdict holds. This regenerates the truth
runs (pysph2d.synthetic for the SPH-made sets, pysph2d.verification.grid_sets for the grid-made ones, whose
minutes-long truths are read back from the run cache when the same code made them before),
observes each `--trials` times with seeds that the shipped sets do not use, runs `diagnose` on every
copy and writes trials.json and trials.md. Two to three minutes per diagnosis on 2 cores. The truth runs
and the diagnoses are tasks of an ensemble (pysph2d.ensembles: `--workers` local processes, or Dask with
`--scheduler`), each diagnosis in one worker; the sets travel as data, so the workers share no folder.

    python -m pysph2d.verification.trials --sets control_none,hidden_herschel_bulkley --trials 3 --out report/trials

With --store the table also replaces the stored one (verification/data/trials.json, with its commit, date
and settings), which the report's measurements section shows: the repeat trials of the code that made them.

Every shipped set's truth is off what the set states by one lab's offsets (synthetic.LAB: yield stress
x 1.06, viscosity x 0.95, the clock +0.03 s). `--lab YIELD,VISCOSITY,T0_S` makes the truths with other ones
(factors within the stated +-10 %, the offset within the fitted origin's +-0.05 s), observed with the same
seeds; with --store they go to verification/data/trials_other_lab.json, which the report shows beside.

An interrupt (Ctrl-C) during the diagnoses writes the copies diagnosed so far to --out (trials.json,
trials.md; the others as rows marked interrupted), stores nothing and exits with 130; the truth runs and
the diagnoses' longer runs are in the run cache, so running the same command again repeats little.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from pysph2d.core import single_thread
from pysph2d.diagnose import QUICK_SETTINGS, FitSettings, diagnose
from pysph2d.diagnose.evidence import trade
from pysph2d.ensembles import Ensemble, Outcome, open_ensemble, scheduler_address
from pysph2d.errors import CaseError
from pysph2d.synthetic import FACTOR_RANGE, HIDDEN, LAB, T0_RANGE_S, Lab, _git_commit, generate

from . import grid_sets

# set name -> the generator that makes it and its trial copies: pysph2d's own, or the grid method's
GENERATORS = {**dict.fromkeys(HIDDEN, generate), **dict.fromkeys(grid_sets.GRID_SETS, grid_sets.generate)}


STORED = Path(__file__).resolve().parent / "data" / "trials.json"
# the trials of truths made with another lab than the shipped sets' (--lab with --store): one such table
OTHER_LAB_STORED = STORED.with_name("trials_other_lab.json")


def stored_path(lab: Lab) -> Path:
    """Where --store writes: the repeat trials of the shipped sets' lab, or the table of another lab's."""
    return STORED if lab == LAB else OTHER_LAB_STORED


def verdict_without_trades(row: dict[str, Any]) -> str | None:
    """A trial row's verdict with a trading candidate taken for no explanation (settings.trades = "veto"),
    read from its record (each candidate's `explains` and its rise per observable, evidence.trade): for rows
    diagnosed with the trade a caution. The best candidate that explains without a trade, else None."""
    rises = row.get("worsens_effective") or {}
    for c in row.get("candidates", []):
        if c.get("explains") and trade(rises.get(str(c["effect"])), row["lrt_threshold"]) is None:
            return c["effect"]
    return None


def stored_table(
    rows: list[dict[str, Any]], settings: FitSettings, commit: str, note: str = "", lab: Lab = LAB
) -> dict[str, Any]:
    """The stored form of a trials run: its rows with the commit, settings and lab that made them (and a note
    on their provenance when the tree was not one commit's)."""
    return {
        **({"provenance_note": note} if note else {}),
        "git_commit": commit,
        "date": time.strftime("%Y-%m-%d"),
        "settings": settings.__dict__,
        "lab": lab.record(),
        "right": sum(bool(r["right"]) for r in rows),
        "rows": rows,
    }


def expected_verdict(truth: dict[str, Any]) -> str | None:
    """What a right diagnosis names: the hidden effect if it is in the library, else nothing."""
    return truth["hidden_effect"] if truth["in_library"] else None


def _files_of(root: Path) -> dict[str, bytes]:
    """Every file under root, by its path relative to root's parent (a set folder, carried as data)."""
    return {str(f.relative_to(root.parent)): f.read_bytes() for f in sorted(root.rglob("*")) if f.is_file()}


def _truth_task(arg: tuple[str, int, Lab]) -> dict[str, dict[str, bytes]]:
    """Task: one set's truth run (its material and clock off the stated by the lab's), observed `trials`
    times (seeds 1..trials), in a folder of the worker's own; the trial sets come back as their files (no
    folder is shared with the caller)."""
    name, trials, lab = arg
    single_thread()
    with tempfile.TemporaryDirectory() as tmp:
        paths = GENERATORS[name](Path(tmp), [name], trials=range(1, trials + 1), lab=lab)
        return {p.name: _files_of(p) for p in paths}


def _trial_task(arg: tuple[str, dict[str, bytes], FitSettings]) -> dict[str, Any]:
    """Task: diagnose one trial copy (its files written into a folder of its own) and give its row."""
    set_name, files, settings = arg
    single_thread()
    with tempfile.TemporaryDirectory() as tmp:
        for rel, data in files.items():
            (Path(tmp) / rel).parent.mkdir(parents=True, exist_ok=True)
            (Path(tmp) / rel).write_bytes(data)
        path = Path(tmp) / set_name
        truth = json.loads((path / "truth.json").read_text())
        diag = diagnose(path / "measurements.toml", settings=settings)
    want = expected_verdict(truth)
    return {
        "set": set_name,
        "hidden": truth["hidden"],
        "seed": truth["seed"],
        # the truth's material factors and clock offset (synthetic.Lab); the shipped sets' unless --lab
        "lab": {k: truth.get(k) for k in ("material_factors", "t0_s")},
        "expected": want,
        "verdict": diag.verdict,
        "right": diag.verdict == want,
        # the refit's guide correction at the fitted point (rows without it: "flat", before 2026-12-18)
        "guide_shape": settings.guide_shape,
        **diagnosis_record(diag.to_json()),
    }


def diagnosis_record(out: dict[str, Any]) -> dict[str, Any]:
    """What a trial row keeps of a diagnosis (its `diagnose --json` form, numbers as given there): the best
    two candidates, the thresholds, each observable's terms, every candidate's rise per observable and
    whether it explains, and the verdict's sentence; enough to judge other decision rules from the record
    (verdict_without_trades; docs/continuum.md 19). The repeat trials and the detectability table share it."""
    cands, verdict = out["candidates"], out["verdict"]
    best, second = (cands + [{}, {}])[:2]
    return {
        "best_candidate": best.get("effect"),
        "misfit_before": verdict["misfit_before"],
        "misfit_after": best.get("misfit"),
        "runner_up": second.get("effect"),
        "runner_up_misfit": second.get("misfit"),
        "flagged_tie": verdict["indistinguishable_from"],
        "drop_effective": best.get("delta_chi2_effective"),
        "roughness_allowance": best.get("roughness_allowance"),
        "noise_level": out["thresholds"].get("noise_q1"),
        "lrt_threshold": out["thresholds"].get("lrt_q1"),
        # each observable's correlation and chi2 terms (theory.md 5.4 (i)): the rules not adopted, read from here
        "per_observable": out["info"].get("per_observable"),
        # each candidate's rise per observable, whether it explains, and the verdict's sentence (docs/continuum.md 19)
        "worsens_effective": out["info"].get("worsens_effective"),
        "candidates": [{k: c.get(k) for k in ("effect", "misfit", "explains", "significant")} for c in cands],
        "reason": verdict["reason"],
        "wall_time_s": out["wall_time_s"],
    }


def run_trials(
    names: list[str], trials: int, settings: FitSettings, ens: Ensemble | None = None, lab: Lab = LAB
) -> list[dict[str, Any]]:
    """The truth runs (one task per set, with the lab's material and clock offsets), then one diagnosis per
    (set, trial) copy (one task each), on the ensemble (default: settings.workers local processes); with
    fewer copies than workers, the diagnoses run in turn, each on all the workers. One row per copy; a
    diagnosis that failed is a row with its reason (right = False), not the end of the trials."""
    own = ens is None
    ens = ens or open_ensemble(settings.workers, settings.scheduler)
    copies: list[tuple[str, dict[str, bytes]]] = []
    try:
        truths = ens.map([(_truth_task, (n, trials, lab)) for n in names], label="trials (truth runs)")
        copies = [(set_name, files) for sets in truths for set_name, files in sets.items()]
        if len(copies) >= ens.workers:  # one diagnosis per worker, each in one process
            inner = dataclasses.replace(settings, workers=1, scheduler=None)
            calls = [(_trial_task, (n, f, inner)) for n, f in copies]
            done = ens.outcomes(calls, label="trials (diagnoses)")
        else:  # fewer copies than workers: one after the other here, each spread over the workers
            inner = dataclasses.replace(settings, workers=ens.workers, scheduler=ens.address)
            with open_ensemble(1) as here:
                done = here.outcomes([(_trial_task, (n, f, inner)) for n, f in copies])
    except KeyboardInterrupt as exc:  # the copies diagnosed so far come along, for main to keep
        finished = getattr(exc, "outcomes", None)
        exc.rows = None if finished is None else _rows(copies, finished)  # type: ignore[attr-defined]
        raise
    finally:
        if own:
            ens.shutdown()
    return _rows(copies, done)


def _rows(copies: list[tuple[str, dict[str, bytes]]], done: list[Outcome]) -> list[dict[str, Any]]:
    """One row per copy from its diagnosis's outcome: the task's row, or one with the reason it failed
    (right = False; "interrupted" for a copy not diagnosed before an interrupt)."""
    rows = []
    for (set_name, _), o in zip(copies, done):
        if not o.ok:
            rows.append({"set": set_name, "right": False, "error": o.error})
            print(f"{set_name}: error: {o.error}", flush=True)
            continue
        r = o.value
        rows.append(r)
        print(
            f"{set_name}: verdict {r['verdict'] or 'none'} (expected {r['expected'] or 'none'}) "
            f"[{r['wall_time_s']:.0f} s]",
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
        if "error" in r:  # a diagnosis that failed: its reason, in the verdict column
            out.append(f"| {r['set']} | | | error: {r['error']} |" + " |" * 8)
            continue
        f = lambda v: "" if v is None else f"{v:.1f}"  # noqa: E731
        out.append(
            f"| {r['set']} | {r['seed']} | {r['expected'] or 'none'} | {r['verdict'] or 'none'} | "
            f"{r['best_candidate']} | {f(r['misfit_before'])} | {f(r['misfit_after'])} | "
            f"{r.get('runner_up') or ''} ({f(r.get('runner_up_misfit'))}) | "
            f"{', '.join(r.get('flagged_tie') or []) or '-'} | "
            f"{f(r['drop_effective'])} | {f(r['roughness_allowance'])} | {r['wall_time_s']} |"
        )
    return "\n".join(out) + "\n"


def write_rows(out: Path, rows: list[dict[str, Any]]) -> None:
    """A trials run's rows into --out: trials.json and the table trials.md."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "trials.json").write_text(json.dumps(rows, indent=1) + "\n")
    (out / "trials.md").write_text(table(rows))


def parse_lab(text: str | None) -> Lab:
    """--lab YIELD,VISCOSITY,T0_S as a synthetic.Lab (None: the shipped sets'); factors within the stated
    +-10 % and the offset within the fitted time origin's +-0.05 s, else a CaseError naming --lab."""
    if text is None:
        return LAB
    try:
        yf, vf, t0 = (float(v) for v in text.split(","))
    except ValueError:
        raise CaseError("--lab", f"must be three numbers YIELD,VISCOSITY,T0_S, got {text!r}") from None
    lo, hi = FACTOR_RANGE
    if not (lo <= yf <= hi and lo <= vf <= hi):
        raise CaseError("--lab", f"material factors must lie in [{lo:g}, {hi:g}] (the stated +-10 %), got {text}")
    if not T0_RANGE_S[0] <= t0 <= T0_RANGE_S[1]:
        raise CaseError("--lab", f"the clock offset must lie in [{T0_RANGE_S[0]:g}, {T0_RANGE_S[1]:g}] s, got {t0:g}")
    return Lab(yf, vf, t0)


def main(argv: list[str] | None = None) -> int:
    """Command line (see the module docstring)."""
    parser = argparse.ArgumentParser(prog="python -m pysph2d.verification.trials", description=__doc__.split("\n")[0])
    parser.add_argument("--sets", default="all", help="comma-separated set names, or all (default)")
    parser.add_argument("--trials", type=int, default=3, help="noise draws per set, 1-20 (default 3)")
    parser.add_argument("--quick", action="store_true", help="the quick fit budgets (as the tests use)")
    parser.add_argument("--out", default="report/trials", help="directory for trials.json and trials.md")
    parser.add_argument("--workers", type=int, default=2, help="diagnoses run side by side, one process each (2)")
    parser.add_argument(
        "--store",
        action="store_true",
        help=f"also replace the stored table ({STORED.name}; with another --lab, {OTHER_LAB_STORED.name})",
    )
    parser.add_argument(
        "--lab",
        default=None,
        metavar="YIELD,VISCOSITY,T0_S",
        help="the truths' material factors on the stated yield stress and viscosity and the clock offset, s "
        f"(default the shipped sets': {LAB.yield_factor:g},{LAB.viscosity_factor:g},{LAB.t0_s:g})",
    )
    parser.add_argument(
        "--scheduler",
        default=None,
        help="run on Dask: a scheduler address, or local (a LocalCluster of --workers); default PYSPH2D_SCHEDULER",
    )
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
        if args.workers < 1:
            raise CaseError("--workers", f"must be an integer >= 1, got {args.workers}")
        lab = parse_lab(args.lab)
        settings = dataclasses.replace(
            QUICK_SETTINGS if args.quick else FitSettings(),
            workers=args.workers,
            scheduler=scheduler_address(args.scheduler),
        )
        ens = open_ensemble(settings.workers, settings.scheduler)
    except CaseError as exc:
        print(f"trials: error: {exc}", file=sys.stderr)
        return 2
    single_thread()
    commit = _git_commit()  # the code this run imported (the tree may move on while it runs)
    out = Path(args.out)
    try:
        with ens:
            rows = run_trials(names, args.trials, settings, ens, lab)
    except KeyboardInterrupt as exc:  # keep the copies diagnosed so far; store nothing
        partial = getattr(exc, "rows", None) or []
        ran = sum(r.get("error") != "interrupted" for r in partial)  # diagnosed, or failed with a reason
        if not ran:
            print("trials: interrupted before any copy was diagnosed; nothing written", file=sys.stderr)
            return 130
        write_rows(out, partial)
        print(
            f"trials: interrupted after {ran} of {len(partial)} copies; their rows are in {out / 'trials.json'}"
            f"{' (the stored table is unchanged)' if args.store else ''}",
            file=sys.stderr,
        )
        return 130
    write_rows(out, rows)
    if args.store:
        stored_path(lab).write_text(json.dumps(stored_table(rows, settings, commit, lab=lab), indent=1) + "\n")
    print(table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
