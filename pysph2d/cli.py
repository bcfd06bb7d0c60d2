"""Command line: `pysph2d run CASE.toml --out DIR` (one simulation), `pysph2d verify` (the
verification rungs), `pysph2d report` (the verification report), `pysph2d compare MEAS.toml` and
`pysph2d diagnose MEAS.toml` (the model against a measurement set), `pysph2d sweep SWEEP.toml` (a case
over sampled inputs, pysph2d.sweep_cli).

Bad input exits with status 2 and one line naming the field; a run that fails
(unstable, particle off the terrain) exits with status 3 and says when and where, an
interrupt with 130; every failure goes through pysph2d.guard (no traceback unless --debug).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from .errors import CaseError, SimulationError
from .guard import (
    EXIT_BAD_INPUT,
    EXIT_INTERRUPTED,
    EXIT_RUN_FAILED,
    OutputsElsewhere,
    check_out_dir,
    run_guarded,
)

__all__ = ["EXIT_BAD_INPUT", "EXIT_INTERRUPTED", "EXIT_RUN_FAILED", "build_parser", "main"]


def _cmd_run(args: argparse.Namespace) -> int:
    """Run a case (with its [[effects]]) and write series.csv, particles.npz and case.toml into --out.

    A DEM case also writes its hazard maps (GeoTIFF and ESRI ASCII), site.json, quicklook.png and the
    particles as VTU (particles.pvd)."""
    from .case import load_case
    from .effects import effects_of, load_plugin
    from .output import write_result
    from .preflight import check_resources, input_files, release_note
    from .progress import progress_bar
    from .solver import simulate

    for plugin in args.plugin or []:
        load_plugin(plugin)
    case = load_case(args.case)
    check_out_dir(args.out, "--out", input_files(args.case, case), args.overwrite, hold=True)
    check_resources(case)
    progress = _noted(progress_bar(case.name), release_note(case))
    try:
        result = simulate(case, progress=progress, peaks=case.terrain.kind == "dem_file")
    except (SimulationError, KeyboardInterrupt) as exc:
        _keep_partial(exc, args.out, args.overwrite)
        raise
    out = write_result(result, args.out, fresh=not args.overwrite)
    _print_site_summary(result)
    _say_if_moving(result, case.terrain.kind == "dem_file")
    with_effects = ", ".join(e.describe() for e in effects_of(case))
    print(
        f"{case.name}: {result.info['n_particles']} particles, {result.info['steps']} steps, "
        + (f"effects {with_effects}, " if with_effects else "")
        + (
            "maps, site.json, quicklook.png and particles.pvd written"
            if case.terrain.kind == "dem_file"
            else f"final tip {result.final_tip_m:.4f} m, width {result.final_width_m:.4f} m"
        )
        + f" -> {out}"
    )
    return 0


def _noted(progress: Callable[[float, float], None], note: str | None) -> Callable[[float, float], None]:
    """The progress callback, saying the note (stderr) at its first call: once the run has started, so that a
    case refused while it is prepared says its one error line alone."""
    if not note:
        return progress
    said: list[bool] = []

    def update(done: float, total: float) -> None:
        if not said:
            print(note, file=sys.stderr, flush=True)
            said.append(True)
        progress(done, total)

    return update


MOVING_M_S = 0.01  # a fastest particle above this at the end: the "final" values are of a moving flow


def _say_if_moving(result: Any, dem: bool) -> None:
    """A note when the run ended with the flow still moving (its final tip, width and deposit map are
    then a snapshot, not the run-out)."""
    speed, t = float(result.series["max_speed_m_s"][-1]), float(result.series["time_s"][-1])
    if speed > MOVING_M_S:
        what = "deposit map and run-out" if dem else "tip and width"
        print(
            f"note: the flow is still moving at the end (t = {t:g} s, fastest particle {speed:.3g} m/s): the final "
            f"{what} are those of a moving flow; a longer numerics.end_time_s lets it come to rest"
        )


def _print_site_summary(result: object) -> None:
    """A DEM run's released volume (against its areas'), lost volume and site observables, one line each."""
    import math

    info = getattr(result, "info", {})
    released, expected = info.get("released_volume_m3", math.nan), info.get("expected_volume_m3", math.nan)
    if math.isfinite(expected):
        print(
            f"released {released:.6g} m3 on the particles; the release areas hold {expected:.6g} m3 "
            f"({100 * (released / expected - 1):+.2f} %, the lattice's cells along the outline)"
        )
    if info.get("on_leave") == "remove":
        lost = info.get("lost_volume_m3", 0.0)
        print(
            f"lost {lost:.6g} m3 off the DEM ({100 * lost / released:.3g} % of the release; "
            "per output time: series.csv lost_volume_m3)"
        )
    for line in info.get("summary_lines", ()):
        print(line)


def _keep_partial(exc: BaseException, out_dir: str, overwrite: bool) -> None:
    """Write what a failed or interrupted run computed, marked by a FAILED file with the reason."""
    from .output import write_result

    partial = getattr(exc, "partial", None)
    if partial is None:
        return
    reason = str(exc) if isinstance(exc, SimulationError) else f"interrupted ({exc})"
    try:
        write_result(partial, out_dir, failed=reason, fresh=not overwrite)
    except OutputsElsewhere as moved:  # kept whole, in the sibling folder the message names
        print(f"pysph2d: partial outputs: {moved}", file=sys.stderr)
    except CaseError as write_error:  # the run's own failure is what the user must see
        print(f"pysph2d: could not keep the partial outputs: {write_error}", file=sys.stderr)


def _cmd_cache(args: argparse.Namespace) -> int:
    """Show (or --clear) the disk cache of model runs that diagnoses, trials and the report reuse."""
    from . import runcache

    if args.clear:
        print(f"removed {runcache.clear()} cached runs from {runcache.folder()}")
        return 0
    where, n, size = runcache.summary()
    state = "on" if runcache.enabled() else "off (PYSPH2D_CACHE=0)"
    why = _cache_unwritable(where) if runcache.enabled() else ""
    bad = f"; it cannot be written ({why}): runs are not kept (PYSPH2D_CACHE_DIR moves it)" if why else ""
    new = "" if where.exists() else " (not made yet: the first run kept makes it)"
    print(f"run cache {state}: {where}{new}, {n} runs, {size / 1e6:.1f} MB{bad}")
    return 0


def _cache_unwritable(where: Path) -> str:
    """Why the cache folder cannot take entries ('' when it can), without making it: showing the cache must
    not create it (it made ~/.cache/pysph2d/runs, or /.cache/... with HOME empty)."""
    import os

    from . import runcache

    if where.is_dir():
        return runcache.unwritable()
    above = next((p for p in (where, *where.parents) if p.exists()), Path("/"))  # where itself may be a file
    if not above.is_dir():
        return f"{above} is a file"
    return "" if os.access(above, os.W_OK | os.X_OK) else f"{above}: permission denied"


def _cmd_verify(args: argparse.Namespace) -> int:
    """Run verification rungs (all, or --rung NAME) and print each one's metrics and PASS or FAIL."""
    from .verification import registry

    for name in args.rung or []:
        registry.rung_module(name)  # an unknown name is refused before any rung runs
    out = check_report_dir(args.out, "--out", "a folder for the figures")
    results = registry.run_rungs(args.rung, quick=args.quick, out_dir=out)
    for res in results:
        print(res.summary_line())
    return 0 if all(r.passed for r in results) else 1


def _cmd_report(args: argparse.Namespace) -> int:
    """Write the verification report (index.html, summary.json, figures) into --out."""
    from .verification import report

    out = check_report_dir(args.out, "--out", "a report folder")
    report.build_report(out, quick=args.quick)
    return 0


QUICK_HELP = (
    "each rung runs at its own coarse spacings (those the tests use) instead of the full ones, "
    "and is judged by the tolerances its own code applies at that resolution (the output lists "
    "them beside each metric)"
)


class _Version(argparse.Action):
    """--version: the package version, and the git commit when run from a checkout (asked only then)."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kwargs: object) -> None:
        super().__init__(
            option_strings,
            dest,
            nargs=0,
            default=argparse.SUPPRESS,
            help="print the version (and the git commit of a checkout) and exit",
        )

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: object,
        option_string: str | None = None,
    ) -> None:
        print(version_text())
        parser.exit()


def version_text() -> str:
    """`pysph2d 0.1.0`, with ` (git <commit>[, uncommitted changes])` when the package is a git checkout."""
    from . import __version__

    commit = _git_commit(Path(__file__).resolve().parent.parent)
    return f"pysph2d {__version__}" + (f" (git {commit})" if commit else "")


def _git_commit(root: Path) -> str:
    """The checkout's short commit, or "" when root is no git checkout or git is missing."""
    import subprocess

    if not (root / ".git").exists():
        return ""

    def git(*cmd: str) -> subprocess.CompletedProcess[str] | None:
        try:
            return subprocess.run(
                ["git", "-C", str(root), *cmd], capture_output=True, text=True, timeout=5, check=False
            )
        except (OSError, subprocess.SubprocessError):
            return None

    head = git("rev-parse", "--short=12", "HEAD")
    if head is None or head.returncode or not head.stdout.strip():
        return ""
    status = git("status", "--porcelain", "--untracked-files=no")
    dirty = status is not None and bool(status.stdout.strip())
    return head.stdout.strip() + (", uncommitted changes" if dirty else "")


def _first_sentence(func: Callable[..., object]) -> str:
    """A command's one-line help: the first line of its docstring (written as one full sentence)."""
    return (func.__doc__ or "").strip().splitlines()[0]


def _wrap(text: str) -> str:
    """A paragraph of an epilog, wrapped as argparse wraps the rest (the raw formatter keeps it)."""
    import textwrap

    return textwrap.fill(text, width=88)


def _rung_list() -> str:
    from .verification.registry import RUNGS

    return ", ".join(RUNGS)


def check_report_dir(path: str, field: str, what: str) -> Path:
    """An output folder of verify/report: new, or an existing folder whose files are replaced (never a
    file, nor a place that cannot be written); checked before any rung runs, and nothing is written."""
    from .errors import CaseError

    try:
        return check_out_dir(path, field, overwrite=True, hold=True)
    except CaseError as exc:
        reason = str(exc).removeprefix(f"{field}: ")
        raise CaseError(
            field,
            f"{reason} (allowed: {what}, new or existing, in a place that can be written; its files are replaced)",
        ) from None


class _Parser(argparse.ArgumentParser):
    """argparse with the house's one-line errors (argparse prints its usage above the message)."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (`{self.prog} --help` lists the options)\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (one subcommand per job)."""
    raw = argparse.RawDescriptionHelpFormatter
    parser = _Parser(
        prog="pysph2d",
        formatter_class=raw,
        description="pysph2d: depth-integrated SPH for mudflow run-out (a Fortran core run from Python).\n"
        "One subcommand per job; `pysph2d COMMAND --help` describes its options.",
        epilog="exit status: 0 done, 1 a verification rung failed (verify), 2 bad input (one line naming\n"
        "the field, nothing written), 3 a run that failed (unstable, particle off the terrain),\n"
        "130 / 143 interrupted (Ctrl-C / SIGTERM), 70 an internal error (a bug: --debug shows the traceback).",
    )
    parser.add_argument("--version", action=_Version)
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error (or PYSPH2D_DEBUG=1)")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    run = sub.add_parser(
        "run",
        help=_first_sentence(_cmd_run),
        description=_first_sentence(_cmd_run)
        + " A DEM case also writes its hazard maps (peak thickness, speed, pressure, deposit, arrival "
        "time; GeoTIFF and ESRI ASCII on the DEM grid), site.json, quicklook.png and particles.pvd (VTU)."
        " The output folder is checked before the run; a run that fails keeps what it "
        "computed, marked by a FAILED file.",
    )
    run.add_argument("case", help="case TOML file")
    run.add_argument("--out", required=True, help="output directory (new or empty)")
    run.add_argument("--overwrite", action="store_true", help="write into an existing non-empty --out")
    run.add_argument(
        "--plugin",
        action="append",
        metavar="FILE",
        help="Python file defining Effect subclasses the case's [[effects]] name (repeatable)",
    )
    run.set_defaults(func=_cmd_run)
    ver = sub.add_parser(
        "verify",
        help=_first_sentence(_cmd_verify),
        formatter_class=raw,
        description=_first_sentence(_cmd_verify)
        + "\nExit status 0 when every rung run passes its tolerances, 1 when one fails.",
        epilog=_wrap("rungs, in the report's order: " + _rung_list() + ".")
        + "\n\n"
        + _wrap("--quick: " + QUICK_HELP + "."),
    )
    ver.add_argument(
        "--rung",
        action="append",
        metavar="NAME",
        help="run only this rung (repeatable; the names are listed below); default: all",
    )
    ver.add_argument("--quick", action="store_true", help="quick resolution (see below)")
    ver.add_argument(
        "--out",
        default="verify-out",
        help="folder for the figures (new, or an existing one whose figures are replaced); default verify-out",
    )
    ver.set_defaults(func=_cmd_verify)
    rep = sub.add_parser(
        "report",
        help=_first_sentence(_cmd_report),
        formatter_class=raw,
        description=_first_sentence(_cmd_report)
        + "\n"
        + _wrap(
            "Runs every rung, the paper reproduction, the measurement diagnoses and the example site "
            "(several hours on 2 cores at full resolution: 20 diagnoses; --quick about 5 minutes), printing a progress "
            "line as each part starts and ends; the Speed section shows the last "
            "`make bench` results (report/bench.json) and does not run the "
            "benchmarks."
        ),
        epilog=_wrap(
            "--quick: " + QUICK_HELP + "; the paper and measurement sections "
            "use coarser spacings and smaller fit budgets."
        ),
    )
    rep.add_argument(
        "--out",
        default="report",
        help="report folder (new, or an existing report folder whose files are replaced, and those of the earlier "
        "report that this one does not write removed; others, e.g. make bench's, kept); default report",
    )
    rep.add_argument("--quick", action="store_true", help="quick resolution, for a fast look (see below)")
    rep.set_defaults(func=_cmd_report)
    cache = sub.add_parser(
        "cache",
        help=_first_sentence(_cmd_cache),
        formatter_class=raw,
        description=_first_sentence(_cmd_cache)
        + "\n"
        + _wrap(
            "A run is named by its resolved case, its built-in effects with their exact values and a hash of "
            "this build of pysph2d, so an entry of other code never matches. PYSPH2D_CACHE=0 switches the "
            "cache off; PYSPH2D_CACHE_DIR sets its folder (default $XDG_CACHE_HOME/pysph2d/runs, else "
            "~/.cache/pysph2d/runs)."
        ),
    )
    cache.add_argument("--clear", action="store_true", help="remove every cached run")
    cache.set_defaults(func=_cmd_cache)
    from .measure_cli import (
        add_subcommands,  # compare, diagnose (model against measurements)
    )

    add_subcommands(sub)
    from .sweep_cli import add_subcommands as add_sweep

    add_sweep(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    args = build_parser().parse_args(argv)
    func: Callable[[argparse.Namespace], int] = args.func
    return run_guarded(lambda: func(args), args.debug)


if __name__ == "__main__":
    sys.exit(main())
