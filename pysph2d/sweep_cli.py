"""`pysph2d sweep SWEEP.toml --out DIR`: a case over sampled inputs, on local processes or Dask.

Everything is checked before the first run (bad input: CaseError, exit 2, nothing written); a run that
fails is a row with its reason; the command fails (exit 3) only when every run failed.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

SCHEDULER_HELP = (
    "run on Dask: the address of a running scheduler (tcp://HOST:8786), or local to start a LocalCluster "
    "of --workers processes here; default: the environment's PYSPH2D_SCHEDULER, else local processes"
)


def _cmd_sweep(args: argparse.Namespace) -> int:
    """Run a case over sampled material, effect and numerics values; write runs.csv and sweep.json (with
    saltelli sampling the Sobol indices, for a DEM case the exceedance maps)."""
    from .ensembles import open_ensemble, scheduler_address
    from .ensembles.sweep import (
        design_lines,
        failed_runs,
        load_sweep,
        previous_rows,
        run_sweep,
        set_files,
        write_sweep,
    )
    from .errors import CaseError, SimulationError
    from .guard import check_out_dir, critical, write_text_atomic
    from .output import FAILED_FILE
    from .preflight import check_resources, input_files

    if args.out is None and not args.dry_run:
        raise CaseError("--out", "is required: the output directory (new or empty); only --dry-run runs without it")
    sweep = load_sweep(args.sweep)
    inputs = [sweep.path, *map(Path, sweep.plugins), *input_files(sweep.case_file, sweep.case), *set_files(sweep)]
    if args.resume and args.overwrite:
        raise CaseError("--resume", "keeps the runs done in --out, --overwrite runs them again: give one of them")
    if args.out is None and args.resume:
        raise CaseError("--resume", "needs the --out of the earlier run, whose runs it keeps")
    out = (
        None
        if args.out is None
        else check_out_dir(args.out, "--out", inputs, overwrite=args.overwrite or args.resume, hold=True)
    )
    done = previous_rows(sweep, out) if args.resume and out is not None else {}
    check_resources(sweep.case)
    if sweep.misfit is not None and not sweep.misfit.site:  # as compare says it of the set's case
        from .compare import kernel_note

        note = kernel_note(sweep.case)
        if note:
            print(note.replace("the set's case", "the sweep's case"), file=sys.stderr, flush=True)
    with open_ensemble(args.workers, scheduler_address(args.scheduler)) as ens:
        print(f"sweep {sweep.path.name}: {sweep.runs} runs of {sweep.case.name} ({sweep.method}) on {ens.describe()}")
        if args.resume:
            print(f"  resuming: {len(done)} runs kept from {out}, {sweep.runs - len(done)} to run")
        if args.dry_run:
            print("\n".join(design_lines(sweep)))
        _print_estimate(sweep, done, ens)
        if args.dry_run:
            print("  dry run: nothing run, nothing written" + ("" if out is None else f" to {out}"))
            return 0
        assert out is not None  # --out is required without --dry-run (above)
        # a sweep writes into --out itself: made now (after every check) and held, then looked at again, so
        # that a second sweep into the same folder is refused rather than mixing its rows with this one's
        out.mkdir(parents=True, exist_ok=True)
        check_out_dir(out, "--out", inputs, overwrite=args.overwrite or args.resume, hold=True)
        started = time.perf_counter()
        try:
            rows = run_sweep(sweep, ens, sweep.reducer(), done)
        except KeyboardInterrupt as exc:  # keep the runs done, with a FAILED file saying so
            partial = getattr(exc, "rows", [])
            ran = sum(r.status != "interrupted" for r in partial)
            with critical():  # a second Ctrl-C (or timeout's signal to the group) waits for the files
                write_sweep(sweep, partial, ens, out, time.perf_counter() - started)
                text = f"interrupted after {ran} of {sweep.runs} runs; --resume runs the others\n"
                write_text_atomic(out / FAILED_FILE, text, "--out")
            raise
        with critical():  # runs.csv, the maps and sweep.json of one sweep, never some of them
            files = write_sweep(sweep, rows, ens, out, time.perf_counter() - started)
            (out / FAILED_FILE).unlink(missing_ok=True)  # a stale marker of an earlier, interrupted sweep
    bad = [r for r in rows if r.status != "ok"]
    for r in bad[:5]:
        print(f"  run {r.index} {r.status}: {r.reason}")
    names = ", ".join(f.name for f in files if f.parent == out)
    rasters = [f for f in files if f.parent != out]
    if rasters:  # a DEM case's per-cell maps (pysph2d.ensembles.sweep.write_sweep_maps)
        names += f", {len(rasters)} rasters in {rasters[0].parent.name}/"
    print(f"{len(rows) - len(bad)} of {len(rows)} runs done, {len(bad)} failed -> {names} in {out}")
    failed = failed_runs(rows)
    if rasters and failed:
        print(MAPS_WITHOUT_FAILED.format(ok=len(rows) - len(bad), failed=failed))
    if sweep.misfit is not None:  # the sweep against measurements, as write_sweep put it in sweep.json
        from .ensembles.calibrate import calibration_lines

        print("\n".join(calibration_lines(json.loads((out / "sweep.json").read_text())["calibration"])))
    if bad and len(bad) == len(rows):
        raise SimulationError(f"every run of the sweep failed; the first: {bad[0].reason}", float("nan"))
    return 0


def _print_estimate(sweep: Any, done: Mapping[int, Any], ens: Any) -> None:
    """The cost estimate of the runs to do, before they start (pysph2d.ensembles.cost); none when every
    run is done (--resume of a finished sweep)."""
    from .ensembles.cost import estimate_lines, run_pilot

    todo = [(k, values) for k, values in enumerate(sweep.design()) if k not in done]
    if not todo:
        return
    from .errors import PluginError

    try:
        pilot = run_pilot(sweep.case, todo, sweep.plugins, ens)
    except PluginError:  # a plug-in's bug: its runs would all stop on it too (exit 3, as they would)
        raise
    except Exception as exc:  # noqa: BLE001 -- an estimate that cannot be made must not stop the sweep
        print(f"  estimate: none, the pilot failed ({type(exc).__name__}: {exc})", flush=True)
        return
    print("\n".join(estimate_lines(pilot, len(todo), ens.workers)), flush=True)


# a hazard map over the runs that finished is biased where the failed ones (a run that left the DEM is the
# farthest-reaching) would have reached: said after every DEM sweep with failed runs
MAPS_WITHOUT_FAILED = (
    "  note: the maps are over the {ok} runs that finished; the {failed} that failed are not in them. A run that "
    "left the DEM reached farther than the maps show: near the DEM's edge and along its path the exceedance "
    'probabilities are lower bounds. [terrain] on_leave = "remove" keeps such runs (their lost volume logged).'
)


def add_scheduler_options(parser: argparse.ArgumentParser, workers_help: str) -> None:
    """--workers and --scheduler, as sweep and diagnose take them."""
    parser.add_argument("--workers", type=int, default=2, help=workers_help)
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS", help=SCHEDULER_HELP)


def add_subcommands(sub: argparse._SubParsersAction) -> None:
    """Register `sweep` on the main parser's subparsers."""
    sw = sub.add_parser(
        "sweep",
        help=_cmd_sweep.__doc__,
        description=f"{_cmd_sweep.__doc__} The sweep file's format is in the README (Sweeps and ensembles) and "
        "examples/sweep_cola.toml; a run that fails is a row with its reason, not the end of the sweep. Before "
        "the runs it prints their estimated cost (a run and all of them, in one worker and on the workers), from "
        "a pilot timed where the runs run: a few steps of the first run at its spacing and the first runs whole "
        "at 3x the spacing for their step counts (docs/ensembles.md, Cost estimate).",
    )
    sw.add_argument("sweep", help="sweep TOML file")
    sw.add_argument("--out", help="output directory (new or empty); required unless --dry-run")
    sw.add_argument("--overwrite", action="store_true", help="write into an existing non-empty --out")
    sw.add_argument(
        "--resume",
        action="store_true",
        help="keep the runs an earlier, interrupted run of this same sweep did in --out and run only the others "
        "(refused when the sweep file, the case or an input file changed)",
    )
    sw.add_argument(
        "--dry-run",
        action="store_true",
        help="check everything, print the design (the runs, each swept key's distribution and the values its "
        "runs take) and the cost estimate, then stop: nothing run, nothing written (exit 0)",
    )
    add_scheduler_options(sw, "local worker processes, or the LocalCluster's with --scheduler local (2)")
    sw.set_defaults(func=_cmd_sweep)
