"""Rung `cfl`: the time-step stability boundary, measured, and the paper's choice evaluated.

What it tests. The code's own limit is dt_lim = min_i (R_i/2)/(c_i + |v_i|), c = sqrt(N H)
(README "Time step"). Problem: a still, uniform layer (H = 7 cm, the flume's h_max) on
a flat frictionless bed, a periodic 16 x 16 lattice at i = 5 mm, cubic spline, k = 2.4,
with a random position perturbation of 1e-6 i (theory.md §4, test A). It is run at a
fixed dt = C dt_lim for C = 0.25 ... 4 for the same physical time, and blow-up is
detected automatically: a SimulationError (non-finite state, or speeds above the
energy bound), or growth of the perturbation amplitude (rms displacement from the
lattice; its energy grows as the square) by more than 10x ("unstable") against a
stable run, whose amplitude stays within 10x.
(A) fixed smoothing length, no artificial viscosity: the linear analysis of
    theory.md §4 (symplectic Euler, cubic spline, R/i = 2.4) predicts the threshold
    C_l = 1.31 in units of l/c = (R/2)/c, i.e. C = 1.31 in units of the code's limit.
(B) the default configuration (variable smoothing, alpha = 0.1), same sweep; plus a
    diagnostic run (no AV, C = 0.5) with and without an effect that makes the variable
    radius consistent with the current positions before each step.
(C) the paper's dt = 0.006 s with dx = 0.01 m and h_max = 7 cm against its eq. 12,
    dt <= dx/sqrt(g h_max), and against the smoothing-length limit (k i/2)/sqrt(g h_max)
    for k = 0.5, 2, 10 at i = 5 mm, plus the same lattice run at dt = 0.006 s for each k.
(D) what the code does when a user asks for an unstable dt.

Tolerances and why. (A): every C <= 1 stable and every C >= 1.5 unstable, and the
measured threshold within 10 % of 1.31 (the 16 x 16 periodic lattice resolves fewer
wavenumbers than the 41 x 41 Brillouin-zone scan of theory.md §4). (B): the default
Courant number 0.4 (what adaptive runs use) must be stable; the boundary is reported.
(D): a fixed dt above the limit at t = 0 must be refused with a CaseError naming
numerics.time_step_s, and accepted with allow_unstable_time_step = true.
"""

from __future__ import annotations

import html
import math
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from pysph2d import CaseError, SimulationError, core, prepare
from pysph2d.case import Case, case_from_dict
from pysph2d.core import RADIUS_BOUNDS
from pysph2d.solver import Simulation, periodic_of

from .common import RungResult, save_figure

NAME = "cfl"
TESTS = "time-step stability: measured boundary against the code's limit; the paper's dt = 0.006 s"
G = 9.81
H_M = 0.07  # the flume's h_max (theory.md §0)
SPACING_M = 0.005
K = 2.4
PERTURBATION = 1e-6  # of the spacing
UNSTABLE_GROWTH = 10.0
COURANTS = (0.25, 0.5, 0.75, 0.9, 1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 2.0, 3.0, 4.0)
QUICK_COURANTS = (0.25, 0.5, 1.0, 1.5, 4.0)
SMALL_COURANTS = (0.05, 0.1, 0.2)
SMALL_C_DURATION_S = 1.44
THEORY_C = 1.31  # theory.md §4 table: cubic, R/i = 2.4, C_l with l = R/2
PAPER_DT_S, PAPER_DX_M, PAPER_K = 0.006, 0.01, (0.5, 2.0, 10.0)


def lattice_case(
    k: float = K,
    smoothing: str = "fixed",
    alpha: float = 0.0,
    n: int = 16,
    time_step_s: float = 0.0,
    allow: bool = True,
) -> Case:
    """A still uniform layer of depth H_M on a flat frictionless periodic n x n lattice."""
    n = max(n, int(math.ceil(2.2 * k * (4 if smoothing == "variable" else 1))) + 1)
    L = n * SPACING_M
    return case_from_dict(
        {
            "name": f"cfl_lattice_k{k:g}",
            "terrain": {
                "kind": "plane",
                "incline_deg": 0.0,
                "length_m": 2 * L,
                "width_m": 2 * L,
                "x0_m": 0.0,
                "y0_m": 0.0,
                "grid_spacing_m": SPACING_M,
            },
            "release": {
                "kind": "box",
                "x_min_m": 0.5 * L,
                "x_max_m": 1.5 * L,
                "y_min_m": 0.5 * L,
                "y_max_m": 1.5 * L,
                "thickness_m": H_M,
            },
            "material": {"rheology": "frictionless", "density_kg_m3": 1000.0},
            "numerics": {
                "particle_spacing_m": SPACING_M,
                "smoothing_ratio": k,
                "smoothing": smoothing,
                "artificial_viscosity_alpha": alpha,
                "periodic_x_m": L,
                "periodic_x0_m": 0.5 * L,
                "periodic_y_m": L,
                "periodic_y0_m": 0.5 * L,
                "allow_unstable_time_step": allow,
                "time_step_s": time_step_s,
                "gravity_m_s2": G,
            },
        }
    )


class ConsistentRadius:
    """Diagnostic effect (not the model): before each step, make the variable radius consistent
    with the current positions by fixed-point sweeps R_i = k sqrt(V_i/H_i(R)), on top of the one
    sweep the code's step makes (it was found, with the code's earlier one-step-lagged update, to
    locate the cause of (B)); used only as a diagnostic."""

    def __init__(self, sweeps: int = 5) -> None:
        self.sweeps = sweeps

    def before_step(self, sim: Simulation, t_s: float, dt_s: float) -> None:
        """Iterate the radius to the depth of the current positions."""
        nm = sim.case.numerics
        for _ in range(self.sweeps):
            depth = core.depth_sum(
                x=sim.x, y=sim.y, volume=sim.volume, radius=sim.radius, kernel=nm.kernel, periodic=periodic_of(sim.case)
            )
            sim.radius[:] = np.clip(
                nm.smoothing_ratio * np.sqrt(sim.volume / depth),
                RADIUS_BOUNDS[0] * sim.radius0,
                RADIUS_BOUNDS[1] * sim.radius0,
            )


def perturbation_growth(
    case: Case,
    dt_s: float | None,
    courant: float,
    duration_s: float,
    seed: int = 0,
    effect: ConsistentRadius | None = None,
) -> dict[str, Any]:
    """Run the perturbed lattice at dt = dt_s (or courant x the code's limit) for duration_s;
    the largest growth of the rms displacement, and whether the run failed (SimulationError)."""
    sim = prepare(case)
    limit = sim.dt_limit_s
    dt = dt_s if dt_s is not None else courant * limit
    L = case.numerics.periodic_x_m
    x0, y0 = sim.x.copy(), sim.y.copy()
    rng = np.random.default_rng(seed)
    sim.x += rng.normal(0.0, PERTURBATION * SPACING_M, sim.n)
    sim.y += rng.normal(0.0, PERTURBATION * SPACING_M, sim.n)

    def amplitude() -> float:
        dx = (sim.x - x0 + 0.5 * L) % L - 0.5 * L
        dy = (sim.y - y0 + 0.5 * L) % L - 0.5 * L
        return math.sqrt(np.mean((dx - dx.mean()) ** 2 + (dy - dy.mean()) ** 2))

    a0, top, failed, steps = amplitude(), 0.0, "", max(1, int(round(duration_s / dt)))
    try:
        for _ in range(steps):
            if effect is not None:
                effect.before_step(sim, sim.t_s, dt)
            sim.step(dt)
            top = max(top, amplitude())
            if top > 1e6 * a0:  # far past the threshold: no need to wait for a NaN
                break
    except SimulationError as err:
        failed = err.quantity or "state"
    growth = math.inf if failed else top / a0
    return {"limit_s": limit, "dt_s": dt, "ratio": dt / limit, "growth": growth, "failed": failed, "steps": steps}


def sweep(case: Case, courants: tuple[float, ...], duration_s: float) -> list[dict[str, Any]]:
    """The perturbed lattice at each Courant number for the same physical time."""
    return [{"courant": c, **perturbation_growth(case, None, c, duration_s)} for c in courants]


def threshold(case: Case, lo: float, hi: float, duration_s: float, iterations: int) -> float:
    """Bisect the Courant number between a stable lo and an unstable hi."""
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if perturbation_growth(case, None, mid, duration_s)["growth"] > UNSTABLE_GROWTH:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


def boundary(rows: list[dict[str, Any]]) -> tuple[float, float]:
    """Largest stable Courant number below the first unstable one, and that first unstable one."""
    stable, unstable = 0.0, math.inf
    for r in rows:
        if r["growth"] > UNSTABLE_GROWTH:
            unstable = r["courant"]
            break
        stable = r["courant"]
    return stable, unstable


def refusal() -> dict[str, Any]:
    """Ask for dt = 0.006 s where it is above the t = 0 limit (k = 0.5): refused, then allowed."""
    out: dict[str, Any] = {}
    try:
        prepare(lattice_case(0.5, "fixed", time_step_s=PAPER_DT_S, allow=False))
        out["refused"], out["message"] = 0.0, "accepted"
    except CaseError as err:
        out["refused"], out["message"], out["field"] = 1.0, str(err), err.field
    sim = prepare(lattice_case(0.5, "fixed", time_step_s=PAPER_DT_S, allow=True))
    out["allowed_runs"] = 1.0 if sim.n > 0 else 0.0
    return out


def paper_numbers() -> dict[str, float]:
    """The paper's dt against its eq. 12 and against the smoothing-length limit for k = 0.5, 2, 10."""
    c = math.sqrt(G * H_M)
    m = {"paper_eq12_limit_s": PAPER_DX_M / c, "paper_dt_over_eq12": PAPER_DT_S / (PAPER_DX_M / c)}
    for k in PAPER_K:
        lim = 0.5 * k * SPACING_M / c
        m[f"smoothing_limit_k{k:g}_s"] = lim
        m[f"paper_dt_over_smoothing_limit_k{k:g}"] = PAPER_DT_S / lim
    return m


def run(quick: bool = False, out_dir: Path = Path(".")) -> RungResult:
    """Sweeps (A) and (B), threshold bisection, the paper's dt, the refusal; one figure."""
    courants = QUICK_COURANTS if quick else COURANTS
    duration = 0.15 if quick else 0.72  # 100 code-limit time steps at C = 1 (the limit is 7.2 ms)
    fixed, default = lattice_case(), lattice_case(K, "variable", 0.1)
    rows_a, rows_b = sweep(fixed, courants, duration), sweep(default, courants, duration)
    stable_a, unstable_a = boundary(rows_a)
    iterations = 2 if quick else 6
    crit = threshold(fixed, stable_a, unstable_a, duration, iterations) if math.isfinite(unstable_a) else math.nan
    half_bracket = 0.5 * (unstable_a - stable_a) / 2**iterations  # the bisection's last bracket, +-
    stable_b, unstable_b = boundary(rows_b)
    at_default = perturbation_growth(default, None, 0.4, duration)["growth"]
    no_av = lattice_case(K, "variable", 0.0)
    lagged = perturbation_growth(no_av, None, 0.5, duration)["growth"]
    consistent = perturbation_growth(no_av, None, 0.5, duration, effect=ConsistentRadius())["growth"]
    small = (
        {} if quick else {c: perturbation_growth(no_av, None, c, SMALL_C_DURATION_S)["growth"] for c in SMALL_COURANTS}
    )
    metrics: dict[str, float] = {
        "A_unstable_runs_at_C_le_1": float(sum(r["growth"] > UNSTABLE_GROWTH for r in rows_a if r["courant"] <= 1)),
        "A_stable_runs_at_C_ge_1.5": float(sum(r["growth"] <= UNSTABLE_GROWTH for r in rows_a if r["courant"] >= 1.5)),
        "A_threshold_courant": crit,
        "A_threshold_over_theory": crit / THEORY_C,
        "A_threshold_half_bracket": half_bracket,
        "B_largest_stable_courant": stable_b,
        "B_first_unstable_courant": unstable_b,
        "B_growth_at_default_courant_0.4": at_default,
        "B_diag_growth_C0.5_no_AV_lagged_R": lagged,
        "B_diag_growth_C0.5_no_AV_consistent_R": consistent,
    }
    for c, g in small.items():
        metrics[f"B_no_AV_growth_C{c:g}"] = g
    for r in rows_a:
        metrics[f"A_growth_C{r['courant']:g}"] = r["growth"]
    for r in rows_b:
        metrics[f"B_growth_C{r['courant']:g}"] = r["growth"]
    metrics.update(paper_numbers())
    paper_runs = {}
    for k in PAPER_K:
        case = lattice_case(k, "fixed", 0.1, n=16)
        paper_runs[k] = perturbation_growth(case, PAPER_DT_S, 0.0, 0.15 if quick else 1.2)
        metrics[f"paper_dt_growth_k{k:g}"] = paper_runs[k]["growth"]
        metrics[f"paper_dt_over_code_limit_k{k:g}"] = paper_runs[k]["ratio"]
    k2 = perturbation_growth(lattice_case(2.0, "fixed", 0.1, n=16), None, 0.1, 0.15 if quick else 1.2)
    metrics["k2_growth_at_C0.1"] = k2["growth"]  # the k = 2 lattice at a tenth of the limit
    ref = refusal()
    metrics["unstable_dt_refused"] = ref["refused"]
    metrics["unstable_dt_allowed_with_flag"] = ref["allowed_runs"]
    tolerances = {
        "A_unstable_runs_at_C_le_1": {"max": 0.0},
        "A_stable_runs_at_C_ge_1.5": {"max": 0.0},
        "A_threshold_over_theory": {"min": 0.9, "max": 1.1},
        "B_growth_at_default_courant_0.4": {"max": UNSTABLE_GROWTH},
        "unstable_dt_refused": {"min": 1.0},
        "unstable_dt_allowed_with_flag": {"min": 1.0},
    }
    fig = _figure(rows_a, rows_b, out_dir)
    notes = _notes(metrics, rows_a, rows_b, duration, ref)
    return RungResult(NAME, TESTS, metrics, tolerances, [fig], notes, "A_threshold_courant", "")


def _notes(m: dict[str, float], rows_a: list, rows_b: list, duration: float, ref: dict[str, Any]) -> str:
    def table(rows: list) -> str:
        return "".join(f"<td>{r['courant']:g}: {r['growth']:.3g}</td>" for r in rows)

    k_rows = "".join(
        f"<tr><td>{k:g}</td><td>{m[f'smoothing_limit_k{k:g}_s'] * 1000:.3g}</td>"
        f"<td>{m[f'paper_dt_over_smoothing_limit_k{k:g}']:.3g}</td><td>{m[f'paper_dt_over_code_limit_k{k:g}']:.3g}</td>"
        f"<td>{m[f'paper_dt_growth_k{k:g}']:.3g}</td></tr>"
        for k in PAPER_K
    )
    return (
        f"<p>Still layer H = {H_M * 100:g} cm, flat frictionless periodic lattice, i = {SPACING_M * 1000:g} mm, "
        f"cubic spline, k = {K}, perturbation {PERTURBATION:g} i, each run {duration:g} s of physical time "
        f"(the code's limit is {rows_a[0]['limit_s'] * 1000:.3g} ms). Growth = largest rms displacement over "
        f"the initial one (inf: the run stopped with a SimulationError); unstable if &gt; {UNSTABLE_GROWTH:g}.</p>"
        f"<p>(A) fixed smoothing, no AV, growth by Courant number:</p><table><tr>{table(rows_a)}</tr></table>"
        f"<p>Measured threshold C = {m['A_threshold_courant']:.3f} ± {m['A_threshold_half_bracket']:.3f} (the "
        f"bisection's last bracket) of the code's limit, against "
        f"{THEORY_C} from the linear analysis (docs/theory.md §4): the code's limit is safe by that factor, and "
        f"runs well above it fail.</p>"
        f"<p>(B) the default configuration (variable smoothing, alpha = 0.1):</p><table><tr>{table(rows_b)}</tr>"
        f"</table><p>Largest stable C = {m['B_largest_stable_courant']:g}, first unstable "
        f"{m['B_first_unstable_courant']:g}; growth at the default Courant 0.4: "
        f"{m['B_growth_at_default_courant_0.4']:.3g}. {_small_courant_text(m)}; at "
        f"C = 0.5 without AV by {m['B_diag_growth_C0.5_no_AV_lagged_R']:.3g} with the code's radius update and by "
        f"{m['B_diag_growth_C0.5_no_AV_consistent_R']:.3g} when an effect adds five sweeps of "
        f"R = k sqrt(V/H(R)) at the current positions before each step (a diagnostic, not the model).</p>"
        f"{_history_note(m)}"
        f"<p>(C) The paper: dt = {PAPER_DT_S} s, dx = {PAPER_DX_M} m, h_max = {H_M} m. Its eq. 12 gives "
        f"dx/sqrt(g h_max) = {m['paper_eq12_limit_s'] * 1000:.3g} ms, so dt is {m['paper_dt_over_eq12']:.3g} of "
        f"that bound. The SPH limit scales with the smoothing length R = k i, not with dx:</p>"
        f"<table><tr><th>k</th><th>(k i/2)/sqrt(g h_max) (ms)</th><th>0.006 s / that</th>"
        f"<th>0.006 s / code limit at t = 0</th><th>growth of the lattice run at 0.006 s (fixed R, AV 0.1)</th>"
        f"</tr>{k_rows}</table><p>At k = 0.5 a particle sees only itself: there is no coupling and no "
        f"wave, so 0.006 s 'runs' although it is four times the formal limit. At k = 2 the paper's step is "
        f"the limit itself at rest, and the lattice run grows even at a tenth of the limit "
        f"(growth {m['k2_growth_at_C0.1']:.3g} at C = 0.1): docs/theory.md §4 finds omega^2 &lt; 0 modes of the "
        f"square lattice at R/i = 2 (a pairing instability no dt cures). The flow's speed |v| lowers the "
        f"limit during a run "
        f"(the code then stops a fixed-step run). At k = 10 the step is a fifth of the limit; the lattice "
        f"run's growth there ({m['paper_dt_growth_k10']:.3g}) is of the order docs/theory.md §4 allows for the weak "
        f"omega^2 &lt; 0 rearrangement modes at large R/i (|omega^2| &lt; 0.01 g h0/i^2), whose growth does not "
        f"depend on dt (not separately checked here).</p>"
        f"<p>(D) {_refusal_text(m, ref['message'])}; with numerics.allow_unstable_time_step = true the case is "
        f"accepted and runs. During a run, a fixed step that the flow makes unstable stops with a SimulationError "
        f"unless the same flag is set.</p>"
    )


def _small_courant_text(m: dict[str, float]) -> str:
    """The growth without AV at the small Courant numbers, or that they were not run (quick)."""
    courants = ", ".join(f"{c:g}" for c in SMALL_COURANTS)
    growth = [m[f"B_no_AV_growth_C{c:g}"] for c in SMALL_COURANTS if f"B_no_AV_growth_C{c:g}" in m]
    if not growth:
        return f"Without AV, the growth over {SMALL_C_DURATION_S:g} s at C = {courants} is run at full resolution only"
    return (
        f"Without AV the perturbation grows over {SMALL_C_DURATION_S:g} s by "
        f"{', '.join(f'{g:.3g}' for g in growth)} at C = {courants}"
    )


def _refusal_text(m: dict[str, float], message: str) -> str:
    """Part (D): the code's t = 0 limit at k = 0.5 against the formula of (C), and its refusal, escaped."""
    formula, code = m["smoothing_limit_k0.5_s"], PAPER_DT_S / m["paper_dt_over_code_limit_k0.5"]
    return (
        f"Asking for dt = 0.006 s at k = 0.5: the code's limit at t = 0 is {code * 1000:.3g} ms, not the "
        f"{formula * 1000:.3g} ms of (C), because it takes each particle's SPH depth, here "
        f"{(formula / code) ** 2:.2f} times h_max (a lone particle's V W(0)): <code>{html.escape(message)}</code>"
    )


def _history_note(m: dict[str, float]) -> str:
    """What this part found in an earlier version of the code, and whether it still holds."""
    fixed = m["B_growth_at_default_courant_0.4"] <= UNSTABLE_GROWTH
    now = (
        "Now the default configuration is stable at its Courant number 0.4, and one more consistent "
        "sweep changes little, so the fix holds."
        if fixed
        else "<b>It is still unstable at the default Courant number 0.4</b>: reported to the lead; the tolerance "
        "is not relaxed."
    )
    return (
        "<p>History: this part found that an earlier version, which updated the variable radius R_i "
        "only from the depth of the step before (one step lagged), was weakly unstable below the code's "
        "limit: with the default AV a still lattice grew 192-fold at C = 0.4 and 1763-fold at C = 0.5 "
        "over 0.72 s, and without AV 3.5, 40, 500 and 6000-fold over 1.44 s at C = 0.05, 0.1, 0.15, 0.2, a "
        "growth rate proportional to dt, the signature of a non-symplectic part (measured by this rung at "
        "commit 3917b87); and that making R consistent with "
        "the current positions removed it; the code now does that at the start of every step "
        f"(a depth-only sweep in the core's step, fortran/sph2d_step.f90). {now}</p>"
    )


def _figure(rows_a: list, rows_b: list, out_dir: Path) -> str:
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for rows, label in ((rows_a, "(A) fixed R, no AV"), (rows_b, "(B) variable R, AV 0.1 (default)")):
        c = [r["courant"] for r in rows]
        g = [min(r["growth"], 1e7) for r in rows]
        ax.semilogy(c, g, "o-", label=label)
    ax.axhline(UNSTABLE_GROWTH, color="k", ls=":", lw=1, label="unstable above")
    ax.axvline(THEORY_C, color="C3", ls="--", lw=1, label=f"linear theory C = {THEORY_C}")
    ax.axvline(1.0, color="gray", lw=0.8)
    ax.set_xlabel("dt / code's stability limit")
    ax.set_ylabel("perturbation growth (capped at 1e7)")
    ax.legend(fontsize=8)
    ax.set_title("Stability boundary of a still periodic layer")
    return save_figure(fig, out_dir, "cfl_boundary.png")
