"""Synthetic measurement sets made by the grid method (pysph2d.verification.gridflow), not by pysph2d.

    python -m pysph2d.verification.grid_sets --out pysph2d/data/synthetic_grid      # regenerates the shipped sets

The diagnosis must hold on data that another discretisation of the same equations made: a finite-
volume run on a 1.25 mm grid (CELL_M; `--cell-m` chooses another), observed as the lab would
(pysph2d.synthetic.observe: the clock shifted by +0.03 s, white noise of 3 mm on tip and width and
1 mm on the deposit, read to 1 mm), with the material off the stated one by the same factors as the
SPH-made sets (+6 % yield stress, -5 % viscosity). One set per built-in effect, two controls with
different materials, and three effects outside the library (entrainment, thixotropic ageing, and a
thickness-dependent yield stress that only the grid method applies). Each set's truth.json says what
it hides and records the grid run. 1.25 mm is the finest level of the grid method's own convergence
in code_to_code; until 2026-12-17 the sets came from 2.5 mm cells, whose early front is about 1.2 cm
behind the continuum at 0.15 s and whose 30 Pa control came to rest 1.4 cm short of the 1.25 mm one
(docs/continuum.md sections 10-11). A truth at 1.25 mm took 3-33 minutes on the loaded 2-core machine (the
Herschel-Bulkley set the longest).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pysph2d.compare import ModelRun
from pysph2d.effects import DEFAULT_CANDIDATES, Effect, make_effect
from pysph2d.measurements import SYNTHETIC_DIR, load_measurements
from pysph2d.synthetic import (
    LAB,
    SEED,
    SIGMA_M,
    STATED,
    TRIAL_SEED_STRIDE,
    Entrainment,
    Lab,
    ThixotropicAgeing,
    observe,
    truth_case,
    write_set,
)

from .gridflow import ThicknessYield, cached_run_grid

CELL_M = 0.00125
CELL_RANGE_M = (0.0005, 0.01)  # a truth's grid cell that --cell-m accepts, m
GRID_SEED = SEED + 500  # seeds the SPH-made sets do not use
SET_DIR = Path(__file__).resolve().parent.parent / "pysph2d" / "data" / "synthetic_grid"
SECOND_MATERIAL = {"density": 1620.0, "yield_stress": 30.0, "viscosity": 0.05}

# name -> (stated material, hidden effects, what the set is for)
GRID_SETS: dict[str, tuple[dict[str, float], Callable[[], list[Effect]], str]] = {
    "grid_control_18Pa": (STATED, lambda: [], "no hidden effect (control), 18 Pa mud"),
    "grid_control_30Pa": (SECOND_MATERIAL, lambda: [], "no hidden effect (control), 30 Pa mud"),
    "grid_coulomb_friction": (STATED, lambda: [make_effect("coulomb_friction", phi_deg=10.0)], "basal friction 10 deg"),
    "grid_gate_release": (STATED, lambda: [make_effect("gate_release", opening_time_s=0.3)], "gate lifted over 0.3 s"),
    "grid_turbulent_drag": (
        STATED,
        lambda: [make_effect("turbulent_drag", inv_xi_s2_m=0.005)],
        "Voellmy xi = 200 m/s2",
    ),
    "grid_bed_slip": (STATED, lambda: [make_effect("bed_slip", ratio=0.3)], "yield stress x 0.3 on the smooth plane"),
    "grid_herschel_bulkley": (STATED, lambda: [make_effect("herschel_bulkley", n=0.7)], "Herschel-Bulkley n = 0.7"),
    "grid_outside_entrainment": (
        STATED,
        lambda: [Entrainment(rate_per_m=0.8)],
        "outside the library: entrainment of a loose bed layer, E = 0.8 1/m",
    ),
    "grid_outside_thixotropy": (
        STATED,
        lambda: [ThixotropicAgeing(growth_time_s=0.5)],
        "outside the library: yield stress growing with time, doubled after 0.5 s",
    ),
    "grid_outside_thickness_yield": (
        STATED,
        lambda: [ThicknessYield(exponent=0.5)],
        "outside the library: yield stress x (h / 1 cm)^0.5 (thin layers weaker)",
    ),
}


def grid_made(set_name: str) -> bool:
    """Whether a set, or a trial copy of it ("<set>_trial<k>", write_sets), is one of the grid method's."""
    return set_name.rsplit("_trial", 1)[0] in GRID_SETS


def truth_runs(
    names: Sequence[str] | None = None, cell_m: float = CELL_M, lab: Lab = LAB
) -> dict[str, tuple[ModelRun, list[Effect]]]:
    """The grid method's truth run of each set at cells of cell_m, its material off the stated one by the
    lab's factors (at 1.25 mm 3-33 minutes each on a loaded 2-core machine, about half a minute at 2.5 mm;
    read back from the run cache when made before)."""
    out = {}
    for name, (stated, make, _) in GRID_SETS.items():
        if names and name not in names:
            continue
        effects = make()
        out[name] = (cached_run_grid(truth_case(stated, lab=lab), effects, cell_m), effects)
        print(f"{name}: final tip {out[name][0].tip_m[-1]:.3f} m, width {out[name][0].width_m[-1]:.3f} m", flush=True)
    return out


def grid_truth(
    run: ModelRun,
    effects: Sequence[Effect],
    stated: dict[str, float],
    seed: int,
    cell_m: float,
    trial: int = 0,
    lab: Lab = LAB,
) -> dict[str, Any]:
    """The truth.json of a grid-made set: what it hides (in the library: a default candidate of the
    diagnosis), the material, clock and noise it was made with, and the grid run's cell and final tip and width."""
    hidden = effects[0].name if effects else None
    return {
        "effects": [e.describe() for e in effects],
        "hidden_effect": hidden,
        "in_library": hidden in DEFAULT_CANDIDATES,
        **lab.record(),
        "stated_material": stated,
        "numerics": {"solver": "pysph2d.verification.gridflow", "cell_m": cell_m},
        "noise_sigma_m": SIGMA_M,
        "seed": seed,
        "trial": trial,
        "final_tip_m": float(run.tip_m[-1]),
        "final_width_m": float(run.width_m[-1]),
    }


def write_sets(
    out_dir: Path,
    runs: dict[str, tuple[ModelRun, list[Effect]]],
    trials: Sequence[int] = (0,),
    cell_m: float = CELL_M,
    lab: Lab = LAB,
) -> list[Path]:
    """Observe each truth run once per trial (trial 0: the shipped set) with the lab's clock and write the sets."""
    written = []
    order = list(GRID_SETS)
    for name, (run, effects) in runs.items():
        stated, _, description = GRID_SETS[name]
        k = order.index(name)
        for t in trials:
            seed = GRID_SEED + TRIAL_SEED_STRIDE * t + k
            data = observe(run, np.random.default_rng(seed), lab)
            truth = grid_truth(run, effects, stated, seed, cell_m, t, lab)
            set_name = name if t == 0 else f"{name}_trial{t}"
            write_set(out_dir / set_name, set_name, description, data, truth, stated, "pysph2d.verification.grid_sets")
            written.append(out_dir / set_name)
    return written


def generate(
    out_dir: Path,
    names: Sequence[str] | None = None,
    trials: Sequence[int] = (0,),
    cell_m: float = CELL_M,
    lab: Lab = LAB,
) -> list[Path]:
    """Run the truth of each named set at cells of cell_m (material off the stated one by the lab's factors)
    and write it once per trial."""
    return write_sets(out_dir, truth_runs(names, cell_m, lab), trials, cell_m, lab)


def same_truth_pairs(sph_dir: Path = SYNTHETIC_DIR, grid_dir: Path = SET_DIR) -> list[tuple[str, str]]:
    """(SPH-made set, grid-made set) pairs that hide the same effects in the same stated material: the same
    physical truth made by the two methods (their noise draws differ)."""

    def truths(folder: Path) -> dict[str, dict[str, Any]]:
        return {p.parent.name: json.loads(p.read_text()) for p in sorted(folder.glob("*/truth.json"))}

    grids = truths(grid_dir)
    return [
        (sph, grid)
        for sph, a in truths(sph_dir).items()
        for grid, b in grids.items()
        if a["effects"] == b["effects"] and b.get("stated_material", STATED) == STATED
    ]


def makers_apart(sph_set: Path, grid_set: Path) -> dict[str, Any]:
    """How far apart two makers' sets of one truth are: per observable and in all, the chi2 of their
    difference with sigma sqrt(2) (two independent noise draws), about n if the two truths were the same
    (a little more on the deposit, whose 1 mm reading adds 1/6 mm^2 to the 2 mm^2 of the two draws), and the
    mean difference (SPH minus grid); with each truth's final tip and width."""
    a, b = load_measurements(sph_set), load_measurements(grid_set)
    out: dict[str, Any] = {"observables": {}}
    for oa in a.observables:
        ob = b.observable(oa.kind)
        if ob is None or not np.array_equal(oa.axis, ob.axis):
            raise ValueError(f"{sph_set} and {grid_set} do not observe {oa.kind} at the same points")
        d = oa.value_m - ob.value_m
        out["observables"][oa.kind] = {
            "chi2": float(np.sum((d / (np.sqrt(2.0) * oa.sigma_m)) ** 2)),
            "n": int(d.size),
            "mean_difference_m": float(np.mean(d)),
        }
    out["chi2"] = sum(v["chi2"] for v in out["observables"].values())
    out["n"] = sum(v["n"] for v in out["observables"].values())
    ta, tb = (json.loads((p.parent / "truth.json").read_text()) for p in (Path(a.path), Path(b.path)))
    for key in ("final_tip_m", "final_width_m"):
        out[key] = {"sph": ta[key], "grid": tb[key]}
    return out


def refuse_cell_m(parser: argparse.ArgumentParser, cell_m: float) -> None:
    """Exit (status 2, one line naming --cell-m and CELL_RANGE_M) when a truth's grid cell is outside its range."""
    lo, hi = CELL_RANGE_M
    if not lo <= cell_m <= hi:
        parser.exit(2, f"--cell-m: {cell_m:g} m is outside the allowed range [{lo:g}, {hi:g}] m\n")


def main(argv: list[str] | None = None) -> int:
    """Command line: regenerate the grid-made sets."""
    parser = argparse.ArgumentParser(
        prog="python -m pysph2d.verification.grid_sets", description=__doc__.split("\n")[0]
    )
    parser.add_argument(
        "--out", default=str(SET_DIR), help=f"folder for the sets (default {SET_DIR}: the shipped sets are replaced)"
    )
    parser.add_argument("--only", action="append", choices=list(GRID_SETS), help="set name (repeatable)")
    parser.add_argument("--cell-m", type=float, default=CELL_M, help=f"the truth's grid cell, m (default {CELL_M:g})")
    args = parser.parse_args(argv)
    refuse_cell_m(parser, args.cell_m)
    paths = generate(Path(args.out), args.only, cell_m=args.cell_m)
    print(json.dumps([str(p) for p in paths], indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
