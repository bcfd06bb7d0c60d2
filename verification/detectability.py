"""The smallest effect the diagnosis can see on the flume: trials at shrinking effect sizes.

For each built-in effect, grid-method sets (as pysph2d.verification.grid_sets makes them: gridflow at
1.25 mm cells by default, grid_sets.CELL_M, the shipped sets'; `--cell-m` another; on the 18 Pa truth
material, the lab's observation with 3 mm noise on tip and width and 1 mm on the deposit) are made at a
ladder of sizes, from the size of the shipped sets down towards the effect's off value, and diagnosed
blind with the default settings. The smallest detectable size is the smallest on the ladder at which the
effect is named and also at every larger size (a size that is missed above a detected one counts as not
detected below it). A resumed table keeps its truths' cell (`truth_cell_m`): rows of other cells are
refused, not mixed.

    python -m pysph2d.verification.detectability --out verification/data/detectability.json   # hours on 2 cores

The report's measurements section shows the stored table with its provenance (commit, date, settings):
it is computed by this module, not in `make report` (one diagnosis per size and effect).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pysph2d.core import single_thread
from pysph2d.diagnose import FitSettings, diagnose
from pysph2d.effects import make_effect
from pysph2d.synthetic import STATED, _git_commit, observe, truth_case

from .grid_sets import CELL_M, GRID_SEED, refuse_cell_m
from .gridflow import cached_run_grid
from .trials import diagnosis_record

# effect -> (parameter, sizes from large to small); the largest is the shipped sets' size
LADDER: dict[str, tuple[str, tuple[float, ...]]] = {
    "coulomb_friction": ("phi_deg", (10.0, 5.0, 2.5)),
    "gate_release": ("opening_time_s", (0.3, 0.15, 0.075)),
    "turbulent_drag": ("inv_xi_s2_m", (0.005, 0.0025, 0.00125)),
    "bed_slip": ("ratio", (0.3, 0.6, 0.8)),
    "herschel_bulkley": ("n", (0.7, 0.8, 0.9)),
}
STORED = Path(__file__).resolve().parent / "data" / "detectability.json"


def trial(
    effect: str, param: str, value: float, seed: int, work: Path, settings: FitSettings, cell_m: float
) -> dict[str, Any]:
    """One grid-made set with the effect at `value` (truth on cells of cell_m), diagnosed; the row of the table."""
    from pysph2d.synthetic import write_set

    eff = make_effect(effect, **{param: value})
    run = cached_run_grid(truth_case(STATED), [eff], cell_m)
    name = f"{effect}_{value:g}"
    data = observe(run, np.random.default_rng(seed))
    write_set(
        work / name,
        name,
        eff.describe(),
        data,
        {"hidden_effect": effect, "in_library": True, "seed": seed},
        STATED,
        "pysph2d.verification.detectability",
    )
    diag = diagnose(work / name / "measurements.toml", settings=settings)
    return {
        "effect": effect,
        "param": param,
        "value": value,
        "seed": seed,
        "verdict": diag.verdict,
        "detected": diag.verdict == effect,
        "trades": settings.trades,  # the decision's rule for a trading candidate (rows before 2026-12-18: caution)
        "guide_shape": settings.guide_shape,  # the refit's guide correction (rows before 2026-12-18: flat)
        # the trials' record (candidates best first with their chi2, each one's rise per observable, thresholds)
        **diagnosis_record(diag.to_json()),
    }


def smallest_detected(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Per effect: the smallest ladder size detected together with every larger one (None if the largest is missed)."""
    out: dict[str, Any] = {}
    for effect, (param, sizes) in LADDER.items():
        seen = {r["value"]: r["detected"] for r in rows if r["effect"] == effect}
        smallest = None
        for v in sizes:
            if v not in seen or not seen[v]:
                break
            smallest = v
        out[effect] = {"param": param, "smallest_detected": smallest, "sizes_tried": [v for v in sizes if v in seen]}
    return out


def _table(
    rows: list[dict[str, Any]],
    settings: FitSettings,
    started: float,
    complete: bool,
    commit: str,
    note: str,
    cell_m: float,
) -> dict[str, Any]:
    """The stored table; git_commit is the code's at the start of this run (each row keeps its own), and a
    resumed table keeps the provenance note stored with its rows."""
    return {
        **({"provenance_note": note} if note else {}),
        "rows": rows,
        "smallest": smallest_detected(rows),
        "complete": complete,
        "git_commit": commit,
        "date": time.strftime("%Y-%m-%d"),
        "settings": settings.__dict__,
        "truth": f"gridflow at {cell_m * 1000:g} mm",
        "truth_cell_m": cell_m,
        "wall_time_s": round(time.perf_counter() - started, 1),
        "row_commits": row_commits(rows),
    }


def stored_cell_m(table: dict[str, Any]) -> float:
    """The truths' grid cell of a stored table, m (tables made before `truth_cell_m` was stored: 2.5 mm)."""
    return float(table.get("truth_cell_m", 0.0025))


def row_commits(rows: Sequence[dict[str, Any]]) -> dict[str, int]:
    """How many rows each commit made (a resumed table mixes the rows of several runs)."""
    return dict(Counter(str(r.get("git_commit", "unknown")) for r in rows))


def _write(path: Path, table: dict[str, Any]) -> None:
    """The table so far, replaced whole (a half-written file is never left: write, then rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.part")
    tmp.write_text(json.dumps(table, indent=1) + "\n")
    tmp.replace(path)


def parse_sizes(parser: argparse.ArgumentParser, given: Sequence[str]) -> list[tuple[str, float]]:
    """--size EFFECT=VALUE items as (effect, size), each on the effect's ladder (its seed is its place there);
    anything else is refused in one line naming the field and what is allowed."""
    out = []
    for item in given:
        effect, _, text = item.partition("=")
        if effect not in LADDER:
            parser.error(f"--size {item}: unknown effect {effect!r}; known: {', '.join(LADDER)}")
        sizes = LADDER[effect][1]
        try:
            value = float(text)
        except ValueError:
            value = float("nan")
        if value not in sizes:
            parser.error(
                f"--size {item}: the size must be one on {effect}'s ladder: {', '.join(f'{v:g}' for v in sizes)}"
            )
        out.append((effect, value))
    return out


def _seed(effect: str, value: float) -> int:
    """The trial's noise seed: the effect's place in LADDER and the size's on its ladder, whichever trials a
    run was asked for."""
    return GRID_SEED + 7000 + 10 * list(LADDER).index(effect) + LADDER[effect][1].index(value)


def main(argv: list[str] | None = None) -> int:
    """Command line: run the ladder (all effects or --effects a,b) and store the table as JSON after every
    trial (`complete` false until the end; --resume keeps the stored rows and runs the rest). Down each
    effect's ladder the trials stop at the first miss: smaller sizes count as not detected anyway. --size
    runs exactly the trials named, again, keeping every other stored row (to check a row under a new rule)."""
    parser = argparse.ArgumentParser(
        prog="python -m pysph2d.verification.detectability", description=__doc__.split("\n")[0]
    )
    parser.add_argument(
        "--out", default=str(STORED), help=f"the table's JSON file (default {STORED}: the stored table is replaced)"
    )
    parser.add_argument(
        "--effects", default=",".join(LADDER), help=f"comma-separated effects (default all: {','.join(LADDER)})"
    )
    parser.add_argument("--resume", action="store_true", help="keep the rows stored in --out and run the rest")
    parser.add_argument(
        "--redo", action="store_true", help="with --resume: run the --effects again, keeping the other effects' rows"
    )
    parser.add_argument(
        "--size",
        action="append",
        default=[],
        metavar="EFFECT=VALUE",
        help="run this trial again (repeatable; a size on the effect's ladder) and keep every other stored row",
    )
    parser.add_argument("--cell-m", type=float, default=CELL_M, help=f"the truths' grid cell, m (default {CELL_M:g})")
    args = parser.parse_args(argv)
    refuse_cell_m(parser, args.cell_m)
    names = [e for e in args.effects.split(",") if e]
    unknown = [e for e in names if e not in LADDER]
    if unknown:
        parser.error(f"--effects: unknown {', '.join(unknown)}; known: {', '.join(LADDER)}")
    chosen = parse_sizes(parser, args.size)
    out = Path(args.out)
    stored = json.loads(out.read_text()) if (args.resume or chosen) and out.is_file() else {}
    if stored and (kept := stored_cell_m(stored)) != args.cell_m:
        parser.exit(
            2,
            f"--cell-m: {args.cell_m:g} m, but the rows in {out} have truths on {kept:g} m cells; "
            "resume with that --cell-m or write a new table\n",
        )
    single_thread()
    rows: list[dict[str, Any]] = stored.get("rows", [])
    note = str(stored.get("provenance_note", ""))
    if args.redo and not chosen:
        rows = [r for r in rows if r["effect"] not in names]
    rows = [r for r in rows if (r["effect"], r["value"]) not in chosen]
    started = time.perf_counter()
    commit = _git_commit()  # the code this run imported (the tree may move on while it runs)
    settings = FitSettings()

    def one(effect: str, value: float, work: Path) -> dict[str, Any]:
        """The stored row of this trial, else the trial run now and the table written."""
        done = [r for r in rows if r["effect"] == effect and r["value"] == value]
        row = (
            done[0]
            if done
            else trial(effect, LADDER[effect][0], value, _seed(effect, value), work, settings, args.cell_m)
        )
        if not done:
            row["git_commit"] = commit
            rows.append(row)
            _write(out, _table(rows, settings, started, False, commit, note, args.cell_m))
        verdict = row["verdict"] or "none"
        print(f"{effect} {LADDER[effect][0]} = {value:g}: verdict {verdict} [{row['wall_time_s']:.0f} s]", flush=True)
        return row

    with tempfile.TemporaryDirectory() as tmp:
        for effect, value in chosen:
            one(effect, value, Path(tmp))
        for effect in [] if chosen else names:
            for value in LADDER[effect][1]:
                if not one(effect, value, Path(tmp))["detected"]:
                    break
    result = _table(rows, settings, started, True, commit, note, args.cell_m)
    _write(out, result)
    print(json.dumps(result["smallest"], indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
