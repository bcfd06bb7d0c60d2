"""Synthetic measurement sets with a hidden effect, to show that the diagnosis works.

    python -m pysph2d.synthetic --out pysph2d/data/synthetic     # regenerates the shipped sets

Truth runs differ from the diagnosis model (inverse crime, theory.md 5.5): particle spacing
i = 0.4375 mm (the diagnosis fits at 1 cm), Wendland C2 kernel (the diagnosis: cubic spline); and from
the levels of the diagnosis's continuum limit (cubic, 5, 2.5, 1.25 and 0.625 mm), so that the correction
is not learnt from the truth's own discretisation. The truth must stand for the continuum within the
noise, since the diagnosis corrects towards the continuum and rightly sees the truth's own error as a
misfit: until 2026-12-16 it ran at 3.5 mm, whose final width was 4.6 cm too wide against the grid method
(pysph2d.verification.gridflow); then at 1.75 mm, whose Herschel-Bulkley truth still ended 0.8 cm short
and 0.5 cm wider than at 0.875 mm (docs/continuum.md section 10); then at 0.875 mm, whose control was
chi2 410 over 152 points from the grid-made control of the same truth (about 152 if the truths were the
same; 214 at 0.4375 mm, final tip 97.33 cm against the grid's 97.34 cm: docs/continuum.md section 14,
verification.grid_sets.makers_apart). A truth at 0.4375 mm takes 13-15 minutes on one core. Sets made by an
independent method are in pysph2d.verification.grid_sets. The truth material is off the stated one
(yield stress +6 %, viscosity
-5 %, within the +-10 % the set states), the time origin is shifted by +0.03 s (within +-1 frame),
and the data carry white Gaussian noise (tip and width sigma 3 mm, deposit 1 mm) and are read to
1 mm. One set per built-in effect, a control with none, and one whose effect is outside the
library: entrainment of a loose bed layer, and a thixotropic yield stress that grows with the
time since the gate opened (a known aliasing case: Coulomb friction mimics it within the model's
numerical uncertainty). (No set
for `deposition`: it is not a default candidate, see its docstring.)
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .case import Case, load_case
from .compare import DEPOSIT_GRID_M, ModelRun, reduce_result
from .effects import DEFAULT_CANDIDATES, Effect, Param, ParticleState, make_effect
from .measurements import DEFAULT_CASE
from .progress import progress_bar
from .solver import simulate

STATED = {"density": 1605.0, "yield_stress": 18.0, "viscosity": 0.04}


@dataclass(frozen=True)
class Lab:
    """How a synthetic truth differs from what its set states: the true material's factors on the stated
    yield stress and viscosity (the rheometer's error; within the +-10 % a set states) and the clock's
    offset, the set's time at the truth's t = 0 (within the +-0.05 s of the fitted time origin)."""

    yield_factor: float = 1.06
    viscosity_factor: float = 0.95
    t0_s: float = 0.03

    def record(self) -> dict[str, Any]:
        """As truth.json keeps it: material_factors and t0_s."""
        return {
            "material_factors": {"yield_stress": self.yield_factor, "viscosity": self.viscosity_factor},
            "t0_s": self.t0_s,
        }


LAB = Lab()  # the shipped sets' (every set and draw until 2026-12-18)
FACTOR_RANGE = (0.9, 1.1)  # a Lab's material factors: the stated +-10 %
T0_RANGE_S = (-0.05, 0.05)  # a Lab's clock offset: the default time_origin_uncertainty_s
SIGMA_M = {"tip": 0.003, "width": 0.003, "deposit": 0.001}
TIMES_S = np.round(np.arange(0.0, 2.0 + 1e-9, 0.05), 3)  # 20 fps
DEPOSIT_S_M = np.round(np.arange(0.02, 1.40 + 1e-9, 0.02), 3)
TRUTH_NUMERICS = {"particle_spacing_m": 0.0004375, "kernel": "wendland_c2", "smoothing_ratio": 4.5, "end_time_s": 2.6}
SEED = 20261213


class ThixotropicAgeing(Effect):
    """Outside the library: structural build-up of the mud after the gate opens. The yield stress grows
    with time, tau_y(t) = tau_y (1 + t / growth_time_s), everywhere: the fast early flow hardly feels it,
    the slow late flow stiffens and stops early, on a deposit thicker than the measured yield stress allows."""

    name = "thixotropic_ageing"
    doc = "yield stress growing linearly with the time since the gate opened"
    params = (Param("growth_time_s", "s", 0.01, 100.0, 100.0, "time for the yield stress to double"),)

    def before_step(self, sim: ParticleState, t_s: float, dt_s: float) -> None:
        """Multiply the yield-stress factor by the ageing."""
        sim.tau_y_factor[:] *= 1.0 + t_s / self["growth_time_s"]


class Entrainment(Effect):
    """Outside the library: entrainment of bed material at rest (Hungr's law with E_s > 0): the volume
    grows as dV/dt = E |v| V and the entrained mass, picked up at rest, slows the column,
    dv/dt = -E |v| v. It lengthens the run-out AND thickens the deposit, which no library effect does."""

    name = "entrainment"
    doc = "entrainment of a loose bed layer at rate E per metre travelled"
    params = (Param("rate_per_m", "1/m", 0.0, 3.0, 0.0, "E_s, volume gained per metre travelled"),)

    def before_step(self, sim: ParticleState, t_s: float, dt_s: float) -> None:
        """Scale the volumes by the entrainment and add its momentum sink."""
        speed = sim.speed_along_bed()
        sim.volume *= np.exp(self["rate_per_m"] * speed * dt_s)
        sim.ax_extra -= self["rate_per_m"] * speed * sim.u
        sim.ay_extra -= self["rate_per_m"] * speed * sim.v


# name -> (hidden effect, what the set is for)
HIDDEN: dict[str, tuple[Callable[[], list[Effect]], str]] = {
    "hidden_coulomb_friction": (lambda: [make_effect("coulomb_friction", phi_deg=10.0)], "basal friction 10 deg"),
    "hidden_gate_release": (lambda: [make_effect("gate_release", opening_time_s=0.3)], "gate lifted over 0.3 s"),
    "hidden_turbulent_drag": (lambda: [make_effect("turbulent_drag", inv_xi_s2_m=0.005)], "Voellmy xi = 200 m/s2"),
    "hidden_bed_slip": (lambda: [make_effect("bed_slip", ratio=0.3)], "yield stress x 0.3 on the smooth plane"),
    "hidden_herschel_bulkley": (lambda: [make_effect("herschel_bulkley", n=0.7)], "Herschel-Bulkley n = 0.7"),
    "control_none": (lambda: [], "no hidden effect (control)"),
    "outside_entrainment": (
        lambda: [Entrainment(rate_per_m=0.8)],
        "outside the library: entrainment of a loose bed layer, E = 0.8 1/m",
    ),
    "outside_thixotropy": (
        lambda: [ThixotropicAgeing(growth_time_s=0.5)],
        "outside the library: yield stress growing with time, doubled after 0.5 s",
    ),
    # added after n = 0.7 was found below the detectable size at i = 1 cm: where detection starts
    "hidden_herschel_bulkley_n05": (lambda: [make_effect("herschel_bulkley", n=0.5)], "Herschel-Bulkley n = 0.5"),
}


def truth_case(stated: dict[str, float] = STATED, numerics: dict[str, Any] | None = None, lab: Lab = LAB) -> Case:
    """The truth run's case: the paper's flume at the truth resolution (or `numerics`, for a quick look),
    the material off the stated one by the lab's factors."""
    base = load_case(DEFAULT_CASE)
    return base.replace(
        material={
            "density_kg_m3": stated["density"],
            "yield_stress_pa": stated["yield_stress"] * lab.yield_factor,
            "viscosity_pa_s": stated["viscosity"] * lab.viscosity_factor,
        },
        numerics=numerics or TRUTH_NUMERICS,
        output={"interval_s": 0.05, "grid_spacing_m": DEPOSIT_GRID_M},
    )


def observe(run: ModelRun, rng: np.random.Generator, lab: Lab = LAB) -> dict[str, np.ndarray]:
    """The lab's observation: its shifted clock, noise, 1 mm reading."""
    t_model = TIMES_S - lab.t0_s
    clean = {
        "tip": np.interp(t_model, run.time_s, run.tip_m),
        "width": np.interp(t_model, run.time_s, run.width_m),
        "deposit": np.interp(DEPOSIT_S_M, run.deposit_s_m, run.deposit_h_m, left=0.0, right=0.0),
    }
    return {k: np.round(v + rng.normal(0.0, SIGMA_M[k], v.size), 3) for k, v in clean.items()}


def _git_commit() -> str:
    """The commit the truth was generated with (the solver may change later: regenerate then)."""
    import subprocess

    try:
        return (
            subprocess.run(
                ["git", "rev-parse", "HEAD"],
                capture_output=True,
                text=True,
                check=False,
                cwd=Path(__file__).resolve().parent,
            ).stdout.strip()
            or "unknown"
        )
    except OSError:
        return "unknown"


def write_set(
    out: Path,
    name: str,
    description: str,
    data: dict[str, np.ndarray],
    truth: dict[str, Any],
    stated: dict[str, float] = STATED,
    generator: str = "pysph2d.synthetic",
) -> None:
    """measurements.toml + tip.csv, width.csv, deposit.csv + truth.json (what the diagnosis is not told)."""
    out.mkdir(parents=True, exist_ok=True)
    for kind, values in data.items():
        axis, col = (DEPOSIT_S_M, "distance_m") if kind == "deposit" else (TIMES_S, "time_s")
        rows = [f"{col},value_m,sigma_m"] + [f"{a:.3f},{v:.3f},{SIGMA_M[kind]:g}" for a, v in zip(axis, values)]
        (out / f"{kind}.csv").write_text("\n".join(rows) + "\n")
    toml = [
        f'name = "{name}"',
        f'description = "Synthetic set generated by {generator} (hidden: see truth.json; {len(TIMES_S)} '
        f'frames at 20 fps, deposit every 2 cm)."',
        "[material]",
        f"density_kg_m3 = {stated['density']}",
        f"yield_stress_pa = {stated['yield_stress']}",
        f"viscosity_pa_s = {stated['viscosity']}",
    ]
    for kind in data:
        toml += ["[[observable]]", f'kind = "{kind}"', f'file = "{kind}.csv"']
    (out / "measurements.toml").write_text("\n".join(toml) + "\n")
    (out / "truth.json").write_text(json.dumps({"hidden": description, **truth}, indent=1) + "\n")


TRIAL_SEED_STRIDE = 1000  # trial t > 0 of set k draws its noise with seed SEED + 1000 t + k


def generate(
    out_dir: Path,
    names: list[str] | None = None,
    trials: Sequence[int] = (0,),
    numerics: dict[str, Any] | None = None,
    lab: Lab = LAB,
) -> list[Path]:
    """Run the truth model for each set and write it once per trial; returns the set directories.
    Trial 0 is the shipped set (seed SEED + k, directory `name`); trial t > 0 is the same truth
    run observed with fresh noise (seed SEED + 1000 t + k, directory `name_trial{t}`). `numerics`
    replaces the truth's (the tests' coarse runs of the pipeline; truth.json records what ran); `lab`
    the material's and the clock's offsets from what the set states."""
    numerics = {**TRUTH_NUMERICS, **(numerics or {})}
    case = truth_case(numerics=numerics, lab=lab)
    written = []
    for k, (name, (make, description)) in enumerate(HIDDEN.items()):
        if names and name not in names:
            continue
        effects = make()
        run = reduce_result(simulate(case, effects=effects, progress=progress_bar(f"truth {name}")))
        for t in trials:
            seed = SEED + TRIAL_SEED_STRIDE * t + k
            data = observe(run, np.random.default_rng(seed), lab)
            truth = {
                "effects": [e.describe() for e in effects],
                "hidden_effect": effects[0].name if effects else None,
                "in_library": bool(effects) and effects[0].name in DEFAULT_CANDIDATES,
                **lab.record(),
                "numerics": numerics,
                "noise_sigma_m": SIGMA_M,
                "seed": seed,
                "trial": t,
                "git_commit": _git_commit(),
                "final_tip_m": float(run.tip_m[-1]),
                "final_width_m": float(run.width_m[-1]),
            }
            set_name = name if t == 0 else f"{name}_trial{t}"
            write_set(out_dir / set_name, set_name, description, data, truth)
            written.append(out_dir / set_name)
        print(f"{name}: final tip {run.tip_m[-1]:.3f} m, width {run.width_m[-1]:.3f} m")
    return written


def main(argv: list[str] | None = None) -> int:
    """Command line: regenerate the synthetic sets."""
    from .core import single_thread

    parser = argparse.ArgumentParser(prog="python -m pysph2d.synthetic", description=__doc__.split("\n")[0])
    shipped = Path(__file__).resolve().parent / "data" / "synthetic"
    parser.add_argument(
        "--out", default=str(shipped), help=f"folder for the sets (default {shipped}: the shipped sets are replaced)"
    )
    parser.add_argument("--only", action="append", choices=list(HIDDEN), help="set name (repeatable; default: all)")
    args = parser.parse_args(argv)
    single_thread()
    generate(Path(args.out), args.only)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
