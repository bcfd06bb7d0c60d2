"""Command line: `pysph2d run CASE.toml --out DIR`, `pysph2d verify`, `pysph2d report`,
`pysph2d compare MEAS.toml`, `pysph2d diagnose MEAS.toml`.

Bad input exits with status 2 and one line naming the field; a run that fails
(unstable, particle off the terrain) exits with status 3 and says when and where, an
interrupt with 130; every failure goes through pysph2d.guard (no traceback unless --debug).
"""
from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from .errors import CaseError, SimulationError
from .guard import (
    EXIT_BAD_INPUT,
    EXIT_INTERRUPTED,
    EXIT_RUN_FAILED,
    check_out_dir,
    run_guarded,
)

__all__ = ["EXIT_BAD_INPUT", "EXIT_INTERRUPTED", "EXIT_RUN_FAILED", "build_parser", "main"]


def _cmd_run(args: argparse.Namespace) -> int:
    """Run a case (with its [[effects]]) and write series.csv, particles.npz and case.toml into --out."""
    from .case import load_case
    from .effects import effects_of, load_plugin
    from .output import write_result
    from .preflight import check_resources, input_files
    from .progress import progress_bar
    from .solver import simulate

    for plugin in args.plugin or []:
        load_plugin(plugin)
    case = load_case(args.case)
    check_out_dir(args.out, "--out", input_files(args.case, case), args.overwrite)
    check_resources(case)
    try:
        result = simulate(case, progress=progress_bar(case.name))
    except (SimulationError, KeyboardInterrupt) as exc:
        _keep_partial(exc, args.out)
        raise
    out = write_result(result, args.out)
    with_effects = ", ".join(e.describe() for e in effects_of(case))
    print(f"{case.name}: {result.info['n_particles']} particles, {result.info['steps']} steps, "
          + (f"effects {with_effects}, " if with_effects else "")
          + f"final tip {result.final_tip_m:.4f} m, width {result.final_width_m:.4f} m -> {out}")
    return 0


def _keep_partial(exc: BaseException, out_dir: str) -> None:
    """Write what a failed or interrupted run computed, marked by a FAILED file with the reason."""
    from .output import write_result

    partial = getattr(exc, "partial", None)
    if partial is None:
        return
    reason = str(exc) if isinstance(exc, SimulationError) else f"interrupted ({exc})"
    try:
        write_result(partial, out_dir, failed=reason)
    except CaseError as write_error:   # the run's own failure is what the user must see
        print(f"pysph2d: could not keep the partial outputs: {write_error}", file=sys.stderr)


def _cmd_verify(args: argparse.Namespace) -> int:
    """Run verification rungs (all, or --rung NAME) and print their metrics."""
    from .verification import registry

    results = registry.run_rungs(args.rung, quick=args.quick, out_dir=Path(args.out))
    for res in results:
        print(res.summary_line())
    return 0 if all(r.passed for r in results) else 1


def _cmd_report(args: argparse.Namespace) -> int:
    """Write the verification report (index.html, summary.json, figures) into --out."""
    from .verification import report

    report.build_report(Path(args.out), quick=args.quick)
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (one subcommand per job)."""
    parser = argparse.ArgumentParser(prog="pysph2d", description=__doc__.split("\n")[0])
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error (or PYSPH2D_DEBUG=1)")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help=_cmd_run.__doc__)
    run.add_argument("case", help="case TOML file")
    run.add_argument("--out", required=True, help="output directory (new or empty)")
    run.add_argument("--overwrite", action="store_true", help="write into an existing non-empty --out")
    run.add_argument("--plugin", action="append", metavar="FILE",
                     help="Python file defining Effect subclasses the case's [[effects]] name (repeatable)")
    run.set_defaults(func=_cmd_run)
    ver = sub.add_parser("verify", help=_cmd_verify.__doc__)
    ver.add_argument("--rung", action="append", help="rung name (repeatable); default: all")
    ver.add_argument("--quick", action="store_true", help="small resolution (as in the tests)")
    ver.add_argument("--out", default="verify-out", help="directory for figures")
    ver.set_defaults(func=_cmd_verify)
    rep = sub.add_parser("report", help=_cmd_report.__doc__)
    rep.add_argument("--out", default="report", help="report directory")
    rep.add_argument("--quick", action="store_true", help="small resolution, for a fast look")
    rep.set_defaults(func=_cmd_report)
    from .measure_cli import (
        add_subcommands,  # compare, diagnose (model against measurements)
    )
    add_subcommands(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    args = build_parser().parse_args(argv)
    func: Callable[[argparse.Namespace], int] = args.func
    return run_guarded(lambda: func(args), args.debug)


if __name__ == "__main__":
    sys.exit(main())
