"""`pysph2d compare` and `pysph2d diagnose`: the model against a measurement set.

    pysph2d compare MEAS.toml [--effect NAME=VALUE ...] [--plugin FILE] [--out DIR]
    pysph2d diagnose MEAS.toml [--effects all|NAME,...] [--plugin FILE] [--json OUT.json] [--out DIR]

Everything is validated and computed before anything is written (bad input: CaseError, exit 2); the
output places are checked writable first, and a model run that fails is exit 3 (SimulationError).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")


def spacing_m(text: str) -> float:
    """--particle-spacing: a finite spacing > 0 m (argparse's type; its error is the option's one line)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a spacing in m, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a spacing > 0 m, got {text}")
    return value


def _cmd_compare(args: argparse.Namespace) -> int:
    """Run the model for a measurement set's material and write figures, metrics and where it fails."""
    import sys

    from .compare import compare, fits_time_origin, kernel_note, model_case, plot_comparison, time_note
    from .core import single_thread
    from .effects import load_plugin, parse_effect_args
    from .measurements import load_measurements

    for plugin in args.plugin or []:
        load_plugin(plugin)
    effects = parse_effect_args(args.effect)
    mset = load_measurements(args.measurements)
    if mset.maps:  # a real site's outline and rasters (pysph2d.site_compare)
        return _compare_site(args, mset, effects)
    case = model_case(mset, args.particle_spacing)
    note = time_note(mset)
    if note:  # before the model runs that long, so that the user can stop and rename the column
        print(note, file=sys.stderr, flush=True)
    single_thread()
    out, comps = _comparisons(args, mset, case, effects, compare, plot_comparison)
    for label, c in comps:
        n = mset.n_points
        t0 = f", t0 = {c.t0_s:+.3f} s" if fits_time_origin(mset) else ""  # a deposit alone has no time origin
        print(f"{mset.name} [{label}]: chi2/n = {c.chi2 / n:.3g} (n = {n}{t0})")
        for m in c.metrics:
            print(metric_line(m))
        print(f"  {c.sentence}")
        note = c.run.moving_note() if mset.observable("deposit") is not None else None
        if note:
            print(f"  {note}")
    note = kernel_note(case)
    if note:
        print(note)
    print(f"-> {out}")
    return 0


def metric_line(m: Any) -> str:
    """compare's line of one observable (an ObservableMetrics): a deposit's last station is no final value, so
    its line gives the share of the measured deposit the model's profile holds instead."""
    from .compare import content_text

    if m.kind == "deposit":
        tail = f", its profile holds {content_text(m.content_ratio)}" if math.isfinite(m.content_ratio) else ""
    else:
        tail = f", final error {m.final_error_m:+.4f} m"
        tail += f", stop-time error {m.stop_time_error_s:+.2f} s" if m.kind == "tip" else ""
    return f"  {m.kind:8s} RMSE {m.rmse_m:.4f} m, chi2/n {m.chi2_per_n:.3g}{tail}"


def _comparisons(
    args: argparse.Namespace, mset: Any, case: Any, effects: list[Any], compare_fn: Any, plot_fn: Any
) -> tuple[Path, list[tuple[str, Any]]]:
    """compare's common part (a flume's observables or a site's maps): the --out check, the model with and
    without the effects, the figures and metrics.json; returns the folder and the labelled comparisons."""
    from .case import to_toml
    from .guard import check_out_dir, check_out_file, staged, write_text_atomic
    from .preflight import check_resources

    if args.json:
        check_out_file(args.json, "--json", _inputs(args, mset))
    out = check_out_dir(
        args.out or f"compare-{mset.name}", "--out", _set_files(mset), overwrite=args.overwrite, hold=True
    )
    check_resources(case)
    comps = [("model", compare_fn(mset, [], case))]
    if effects:
        comps.append(("model + " + ", ".join(e.describe() for e in effects), compare_fn(mset, effects, case)))
    _fail_if_failed(comps)
    with staged(out, "--out", fresh=not args.overwrite) as stage:  # all of its files, or none
        figures = plot_fn(comps, stage, mset.name)
        report = {
            "measurements": str(args.measurements),
            "particle_spacing_m": case.numerics.particle_spacing_m,
            "runs": [{"label": label, **c.to_json()} for label, c in comps],
            "figures": [f.name for f in figures],
        }
        text = json.dumps(report, indent=2) + "\n"
        write_text_atomic(stage / "metrics.json", text, "--out")
        # the resolved model case, every default written out (the kernel, k and spacing the runs used):
        # `pysph2d run case.toml` reruns the base model
        write_text_atomic(stage / "case.toml", to_toml(case), "--out")
    if args.json:  # the same metrics where a script wants them, as diagnose --json
        write_text_atomic(Path(args.json), text, "--json")
    return out, comps


def effect_names(text: str, registry: Any) -> list[str]:
    """The --effects list: known names, each once, in the order given; an empty list is refused."""
    from .errors import CaseError

    names = list(dict.fromkeys(n.strip() for n in text.split(",") if n.strip()))
    if not names:
        raise CaseError("--effects", f"give at least one effect name, or all; known: {', '.join(sorted(registry))}")
    for n in names:
        if n not in registry:
            raise CaseError("--effects", f"unknown effect {n!r}; known: {', '.join(sorted(registry))} (or all)")
    return names


def check_spacings(mset: Any, settings: Any) -> None:
    """The spacings a diagnosis will run, checked before its minutes of fits: its own (the release must tile
    the set's case) and the finest of its continuum levels and lattices (the runs must fit in memory)."""
    from .compare import LATTICE_FACTORS, model_case
    from .diagnose.numerical import level_spacings
    from .errors import CaseError
    from .preflight import check_resources
    from .release import make_release
    from .terrain import make_terrain

    given = f"{settings.particle_spacing_m:g} m"
    case = model_case(mset, settings.particle_spacing_m)
    try:
        make_release(case, make_terrain(case.terrain, case.base_dir))
    except CaseError as exc:
        raise CaseError("--particle-spacing", f"{given}: {exc}") from None
    finest = min([settings.particle_spacing_m, *level_spacings(settings)]) * min(LATTICE_FACTORS)
    try:
        check_resources(model_case(mset, finest))
    except CaseError as exc:
        why = f"{given}: the diagnosis runs down to {finest:.3g} m, and {exc}"
        raise CaseError("--particle-spacing", why) from None


def _inputs(args: argparse.Namespace, mset: Any) -> list[Path]:
    """What diagnose reads: the set's files and the plug-ins (its outputs must not replace them)."""
    return [*_set_files(mset), *(Path(p) for p in args.plugin or ())]


def _set_files(mset: Any) -> list[Path]:
    """The files a measurement set reads (outputs must not land among them): measurements.files_read."""
    from .measurements import files_read

    return files_read(mset)


def _compare_site(args: argparse.Namespace, mset: Any, effects: list[Any]) -> int:
    """compare on a site's [[map]] observables: misfit terms with their sigmas, the outlines figure."""
    from .site_compare import compare_site, plot_site_comparison, site_case

    case = site_case(mset, args.particle_spacing)
    out, comps = _comparisons(args, mset, case, effects, compare_site, plot_site_comparison)
    for label, c in comps:
        print(f"{mset.name} [{label}]: chi2 = {c.chi2:.3g} (n = {len(c.terms)} terms)")
        for t in c.terms:
            j = t.to_json()
            print(f"  {j['name']:16s} {t.value:.4g} {j['unit']} (sigma {t.sigma:g}, z {t.z:+.3g})")
        print(f"  {c.sentence}")
    print(f"-> {out}")
    return 0


def _diagnose_site(args: argparse.Namespace, mset: Any, plugin_names: list[str]) -> int:
    """diagnose on a site's [[map]] observables (pysph2d.site_compare.diagnose_site); `--effects all` is
    the site's candidates and the plug-ins', as on a flume."""
    import sys

    from .effects import REGISTRY
    from .guard import check_out_dir, check_out_file, staged, write_text_atomic
    from .site_compare import SITE_CANDIDATES, diagnose_site, plot_site_comparison

    if args.json:
        check_out_file(args.json, "--json", _inputs(args, mset))
    out = check_out_dir(args.out, "--out", _set_files(mset), overwrite=args.overwrite, hold=True) if args.out else None
    if args.effects in (None, "all"):
        names = list(dict.fromkeys([*SITE_CANDIDATES, *plugin_names]))
    else:
        names = effect_names(args.effects, REGISTRY)
    diag = diagnose_site(
        mset, names, args.particle_spacing, budget=6 if args.quick else 9,
        progress=lambda what: print(f"  fit: {what}", file=sys.stderr, flush=True),
    )  # fmt: skip
    for line in diag.lines():
        print(line)
    text = json.dumps(diag.to_json(), indent=2) + "\n"
    if out is not None:  # before --json, which may lie inside it: a fresh --out is claimed only while empty
        comps = [("base", diag.base.comparison), *((f.name, f.comparison) for f in diag.candidates)]
        with staged(out, "--out", fresh=not args.overwrite) as stage:
            plot_site_comparison(comps, stage, mset.name)
            write_text_atomic(stage / "diagnosis.json", text, "--out")
        print(f"-> {out}")
    if args.json:
        write_text_atomic(Path(args.json), text, "--json")
        print(f"-> {args.json}")
    return 0


def _fail_if_failed(comps: list[tuple[str, Any]]) -> None:
    """A model run that failed (left the DEM, went unstable) is a failed command: exit 3, nothing written."""
    from .errors import SimulationError

    for label, comp in comps:
        if comp.run.failed:
            raise SimulationError(f"the {label} run failed: {comp.run.failed}", math.nan)


def _guard_write(write: Callable[[], T], out: Path) -> T:
    """Run a writer; an OSError (disk full, permissions changed) is a CaseError on --out."""
    from .errors import CaseError

    try:
        return write()
    except OSError as exc:
        raise CaseError("--out", f"cannot write into {out}: {exc.strerror or exc}") from None


def _cmd_diagnose(args: argparse.Namespace) -> int:
    """Fit the base model and each candidate effect; name the missing effect or say none is found."""
    import sys

    from .compare import kernel_note, plot_comparison, time_note
    from .diagnose import (
        QUICK_SETTINGS,
        FitSettings,
        diagnose,
        ladder_comparisons,
        summary_lines,
        write_json,
    )
    from .effects import DEFAULT_CANDIDATES, REGISTRY, load_plugin
    from .guard import check_out_dir, check_out_file, staged
    from .measurements import load_measurements

    plugin_names = [cls.name for p in (args.plugin or []) for cls in load_plugin(p)]
    mset = load_measurements(args.measurements)  # validate before the long part
    if mset.maps:
        return _diagnose_site(args, mset, plugin_names)
    if args.particle_spacing is None:
        args.particle_spacing = 0.01
    if args.json:
        check_out_file(args.json, "--json", _inputs(args, mset))
    if args.out:
        check_out_dir(args.out, "--out", _set_files(mset), overwrite=args.overwrite, hold=True)
    if args.effects in (None, "all"):
        names = list(DEFAULT_CANDIDATES) + [n for n in plugin_names if n not in DEFAULT_CANDIDATES]
    else:
        names = effect_names(args.effects, REGISTRY)
    from .ensembles import scheduler_address

    settings = dataclasses.replace(
        QUICK_SETTINGS if args.quick else FitSettings(),
        particle_spacing_m=args.particle_spacing,
        workers=args.workers,
        scheduler=scheduler_address(args.scheduler),
    )
    check_spacings(mset, settings)
    for note in (kernel_note(mset.case), time_note(mset)):
        if note:  # before the minutes of fits, so that the user can stop and set k; again with the verdict
            print(note, file=sys.stderr, flush=True)
    # absolute paths: the workers (Dask's may have another working folder) read the set and the plug-ins
    plugins = [str(Path(p).resolve()) for p in args.plugin or ()]
    diag = diagnose(Path(mset.path).resolve(), names, settings, plugins=plugins)
    for line in summary_lines(diag):
        print(line)
    if args.quick:
        print(QUICK_WARNING)
    if note:
        print(note)
    if args.out:  # before --json, which may lie inside it: a fresh --out is claimed only while empty
        out = Path(args.out)
        with staged(out, "--out", fresh=not args.overwrite) as stage:
            plot_comparison(ladder_comparisons(diag), stage, diag.mset.name, diag.sigma_num)
            write_json(diag, stage / "diagnosis.json")
        print(f"-> {out}")
    if args.json:
        print(f"-> {_guard_write(lambda: write_json(diag, args.json), Path(args.json))}")
    return 0


QUICK_WARNING = (
    "note: --quick (small fit budgets, no judging at the fitted points) is a preview; its verdict can be "
    "wrong where the full diagnosis is right (run it again without --quick)"
)


def effects_epilog() -> str:
    """The library's effects for a help text: each parameter with its SI unit, bounds and off value, and
    what `--effects all` tries (wrapped as argparse wraps the rest; the raw formatter keeps the lines)."""
    import textwrap

    from .effects import BUILT_IN, DEFAULT_CANDIDATES, REGISTRY

    lines = ["effects (parameter unit [lower, upper], off value; a plug-in's are added by --plugin):"]
    for name in BUILT_IN:
        pars = "; ".join(
            f"{p.name} {p.unit or '(no unit)'} [{p.lower:g}, {p.upper:g}], off {p.off:g}" for p in REGISTRY[name].params
        )
        lines.append(textwrap.fill(f"{name}: {pars}", width=88, initial_indent="  ", subsequent_indent="    "))
    left = [n for n in BUILT_IN if n not in DEFAULT_CANDIDATES]
    from .site_compare import SITE_CANDIDATES

    lines.append(
        textwrap.fill(
            f"--effects all tries every one but {', '.join(left)}, and the plug-ins' effects; on a site's set "
            f"([[map]] observables) {', '.join(SITE_CANDIDATES)}.",
            88,
        )
    )
    return "\n".join(lines)


def add_subcommands(sub: argparse._SubParsersAction) -> None:
    """Register `compare` and `diagnose` on the main parser's subparsers."""
    raw = argparse.RawDescriptionHelpFormatter
    cmp_ = sub.add_parser(
        "compare",
        help=_cmd_compare.__doc__,
        description=f"{_cmd_compare.__doc__} Bad input is refused before the model runs; "
        "a model run that fails is exit status 3, with nothing written.",
        formatter_class=raw,
        epilog=effects_epilog(),
    )
    cmp_.add_argument("measurements", help="measurement set: its TOML file, or a folder holding measurements.toml")
    cmp_.add_argument(
        "--effect",
        action="append",
        metavar="NAME=VALUE",
        help="add an effect (NAME=VALUE sets its first parameter, NAME.PARAM=VALUE any); repeatable",
    )
    cmp_.add_argument(
        "--plugin", action="append", metavar="FILE", help="Python file defining Effect subclasses (repeatable)"
    )
    cmp_.add_argument(
        "--particle-spacing", type=spacing_m, default=None, help="particle spacing i, m (default: the set's case)"
    )
    cmp_.add_argument("--json", help="also write the metrics JSON (the --out folder's metrics.json) here")
    cmp_.add_argument("--out", help="output directory (default compare-<set name>; new or empty)")
    cmp_.add_argument("--overwrite", action="store_true", help="write into an existing non-empty --out")
    cmp_.set_defaults(func=_cmd_compare)
    dia = sub.add_parser(
        "diagnose",
        help=_cmd_diagnose.__doc__,
        description=f"{_cmd_diagnose.__doc__} The output places are checked writable before "
        "the fits start (a diagnosis takes minutes).",
        formatter_class=raw,
        epilog=effects_epilog(),
    )
    dia.add_argument("measurements", help="measurement set: its TOML file, or a folder holding measurements.toml")
    dia.add_argument(
        "--effects", default="all", help="all (default; see below) or a comma-separated list of effect names"
    )
    dia.add_argument(
        "--plugin", action="append", metavar="FILE", help="Python file defining Effect subclasses (repeatable)"
    )
    dia.add_argument("--json", help="write the diagnosis JSON here (its folder made if missing)")
    dia.add_argument(
        "--out",
        help="directory for the error-ladder figures and diagnosis.json (new or empty); without --out and "
        "--json the verdict is only printed",
    )
    dia.add_argument("--overwrite", action="store_true", help="write into an existing non-empty --out")
    dia.add_argument(
        "--particle-spacing",
        type=spacing_m,
        default=None,
        help="model spacing for the fits, m (0.01; a site set ([[map]]): its case's)",
    )
    from .sweep_cli import add_scheduler_options

    add_scheduler_options(dia, "processes fitting candidates in parallel, or the LocalCluster's (2)")
    dia.add_argument(
        "--quick",
        action="store_true",
        help="smaller fit budgets and no judging at the fitted points (the tests' settings): a preview, "
        "whose verdict can be wrong; it names an effect only where the base model fails",
    )
    dia.set_defaults(func=_cmd_diagnose)
