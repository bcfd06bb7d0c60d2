"""Report section `paper`: the Cola et al. flume reproduced (A-W = 57 % and 67 %, k = 0.5, 2, 10).

Runs the paper's numerics (i = 5 mm, dt = 0.006 s) for k = 0.5, 2, 10 with the kernel radius
fixed (R = k i, the paper's h' = k i read literally) and variable (the code's default), the
same k at the code's stable adaptive step where 0.006 s exceeds its limit, a refinement
study until the run-out changes by < 1 cm, the G_s sensitivity, and A-W = 57 %. Writes the
figures (Figs 3, 6, 9, 10, 11), the comparison table, the mass-balance check and the
reproduction notes; summary.json gets `paper` (one entry per run) and `paper_checks`.
"""

from __future__ import annotations

import dataclasses
import html
import math
from pathlib import Path
from typing import Any

import numpy as np

from pysph2d.materials import GS_ASSUMED, mud, viscosity_pa_s, yield_stress_pa
from pysph2d.terrain import make_terrain

from . import cola, fig3_rheology, fig6_tip_width, fig9_mesh, fig10_k_effect, fig11_outlines
from .bingham_uniform import arrest_ratio
from .captions import figure_html
from .paper_runs import Run, converge, deposit_stats, execute, isolated_share
from .report import Section

FULL_SPACINGS_M = (0.005, 0.0035, 0.0025, 0.00175)
QUICK_SPACINGS_M = (0.01, 0.007)
FIXED_REFINE_M = (0.01, 0.005, 0.0035)  # fixed R refined at the paper's step (2.5 mm blows up there)
FIXED_REFINE_QUICK_M = (0.02, 0.01)
# The k = 0.5 run-outs (fixed R = i/2, adaptive step). Every particle sees only itself, so its depth is
# V W(0) = 7.3 times the true one and the yield deceleration tau_c/(rho h) 7.3 times too small: on the
# flume's 1 m plane every column slides off the end (at 0.96 s for A-W = 67 %). They come to rest
# on a run-out plane long enough (A-W = 57 %: tip 12.8 m at 9.2 s; A-W = 67 % farther), so these two
# runs get a 40 m plane and up to 30 s, ending when all is at rest (stop_at_rest). Why a long plane and
# not removing the particles that leave the DEM: a removed particle has no run-out; the tip would then
# be the end of the plane, a number about the flume, not about the model.
K05_RUNOUT_M = 40.0
K05_END_S = 30.0


def planned_steps(quick: bool) -> tuple[int, bool]:
    """The runs run_set makes (its progress steps), an upper bound: the refinement may stop early."""
    fixed = 10 + (0 if quick else 2)
    refine = len(QUICK_SPACINGS_M if quick else FULL_SPACINGS_M)
    return (
        fixed
        + refine
        + len(FIXED_REFINE_QUICK_M if quick else FIXED_REFINE_M)
        + sum(gs != GS_ASSUMED for gs in cola.GS_RANGE),
        True,
    )


def run_set(quick: bool) -> dict[str, Any]:
    """Every run of the section, keyed by role."""
    i = 0.01 if quick else cola.PAPER_SPACING_M
    dt = cola.PAPER_TIME_STEP_S
    out: dict[str, Any] = {
        "k0.5_fixed_dt": execute("k=0.5 fixed R, dt=0.006", "A-W67", 0.5, "fixed", i, dt, watch=True),
        "k2_fixed_dt": execute("k=2 fixed R, dt=0.006", "A-W67", 2.0, "fixed", i, dt),
        "k10_fixed_dt": execute("k=10 fixed R, dt=0.006", "A-W67", 10.0, "fixed", i, dt),
        "k2_var_dt": execute("k=2 variable R, dt=0.006", "A-W67", 2.0, "variable", i, dt),
        "k2_var_adapt": execute("k=2 variable R, adaptive dt", "A-W67", 2.0, "variable", i, 0.0),
        "k10_var_dt": execute("k=10 variable R, dt=0.006", "A-W67", 10.0, "variable", i, dt),
        "w57_k2_var_dt": execute("A-W57 k=2 variable R, dt=0.006", "A-W57", 2.0, "variable", i, dt),
        "w57_k10_var_dt": execute("A-W57 k=10 variable R, dt=0.006", "A-W57", 10.0, "variable", i, dt),
        "w57_k2_fixed_dt": execute("A-W57 k=2 fixed R, dt=0.006", "A-W57", 2.0, "fixed", i, dt),
        "w57_k0.5_fixed_dt": execute("A-W57 k=0.5 fixed R, dt=0.006", "A-W57", 0.5, "fixed", i, dt, watch=True),
    }
    for key, sample in (("k0.5_fixed_adapt", "A-W67"), ("w57_k0.5_fixed_adapt", "A-W57")):
        out[key] = execute(
            f"{'A-W57 ' if sample == 'A-W57' else ''}k=0.5 fixed R, adaptive dt, {K05_RUNOUT_M:g} m run-out plane",
            sample,
            0.5,
            "fixed",
            i,
            0.0,
            runout_length_m=K05_RUNOUT_M,
            end_time_s=K05_END_S,
        )
        out[key].extra.update(
            {
                "runout_length_m": K05_RUNOUT_M,
                "paper_final_tip_m": None,
                "paper_value": "not stated in the text (Fig. 10 only); the paper's trend: "
                "the run-out falls as k rises, 84 cm at k = 2",
            }
        )
    if not quick:  # the stable step of a run above the limit (slow: R/2 over a fast column is small)
        out["k2_fixed_adapt"] = execute("k=2 fixed R, adaptive dt", "A-W67", 2.0, "fixed", i, 0.0)
    out["converge"] = converge("A-W67", 2.0, QUICK_SPACINGS_M if quick else FULL_SPACINGS_M)
    out["fixed_refine"] = [
        execute(f"k=2 fixed R, dt=0.006, i={d * 1000:g} mm", "A-W67", 2.0, "fixed", d, dt)
        for d in (FIXED_REFINE_QUICK_M if quick else FIXED_REFINE_M)
    ]
    out["gs"] = [
        execute(f"k=2 variable R, adaptive, G_s={gs:g}", "A-W67", 2.0, "variable", i, 0.0, specific_gravity=gs)
        for gs in cola.GS_RANGE
        if gs != GS_ASSUMED
    ]
    return out


def _runs_flat(runs: dict[str, Any]) -> list[Run]:
    flat: list[Run] = []
    for value in runs.values():
        flat.extend(value if isinstance(value, list) else [value])
    return flat


def _cm(v: float | None, digits: int = 1) -> str:
    return "n/a" if v is None or not math.isfinite(v) else f"{100 * v:.{digits}f}"


def _s(v: float | None) -> str:
    return "n/a" if v is None or not math.isfinite(v) else f"{v:.2f}"


def _tip_text(run: Run) -> str:
    """Final tip in cm, or what happened instead."""
    if run.ok:
        return _cm(run.result.final_tip_m)
    return f"failed at t = {run.failure_time_s:.2f} s"


def _tip_cm(run: Run) -> str:
    """Final tip with its unit ('123.4 cm'), or what happened instead."""
    return f"{_tip_text(run)} cm" if run.ok else _tip_text(run)


def checks(runs: dict[str, Any], quick: bool) -> dict[str, Any]:
    """The mass-balance check, the depth bias at t = 0 and the fixed-R decoupling, in numbers."""
    m67 = mud(0.67)
    hc = cola.arrest_thickness_m(m67)
    wedge = cola.wedge_from_bed(0.07, 0.14, 0.15)
    out: dict[str, Any] = {
        "h_c_m": hc,
        "deposit_length_at_h_c_over_24cm_m": cola.deposit_length_at_arrest_m(wedge.volume_m3, hc, 0.24),
        "area_at_h_c_m2": wedge.volume_m3 / hc,
        "wedge_volume_m3": wedge.volume_m3,
        "arrest_ratio_bingham_uniform": arrest_ratio(
            0.02 if quick else 0.01,
            {
                "density_kg_m3": m67.density_kg_m3,
                "yield_stress_pa": m67.yield_stress_pa,
                "viscosity_pa_s": m67.viscosity_pa_s,
            },
        ),
    }
    best = runs["converge"][-1]
    if best.ok:
        out.update({f"converged_{k}": v for k, v in deposit_stats(best.result, hc).items()})
    fixed = runs["k2_fixed_dt"]
    if fixed.ok:
        out["k2_fixed_isolated_share_end"] = isolated_share(fixed.result)
        f = fixed.result.snapshots
        far = f["x_m"][-1] > cola.paper()["flume"]["plane_length_m"] * math.cos(math.radians(30.0)) * 0.5
        vol = f["volume_m3"][-1]
        out["k2_fixed_volume_share_beyond_half_incline"] = float(vol[far].sum() / vol.sum())
        out["k2_fixed_h_max_isolated_m"] = float(f["h_m"][-1][far].max()) if far.any() else math.nan
    for key in ("k2_var_dt", "k10_var_dt"):
        run = runs[key]
        if run.ok:
            out[f"{key}_gate_corner_depth_ratio_t0"] = _rim_ratio(run)
    return out


def _rim_ratio(run: Run) -> float:
    """SPH bed-normal thickness over the exact box thickness at t = 0, at the gate-corner particle
    (the most downslope column, outermost row): the kernel's depth bias at the rim."""
    s = run.result.snapshots
    x, y, h = s["x_m"][0], s["y_m"][0], s["h_m"][0]
    rim = np.flatnonzero((np.abs(x - x.max()) < 1e-9) & (np.abs(np.abs(y) - np.abs(y).max()) < 1e-9))
    p = int(rim[0])
    rel, theta = run.case.release, math.radians(30.0)
    gate = rel.along_bed_length_m * math.cos(theta)  # back wall at x = 0
    exact = (rel.gate_height_m - (gate - x[p]) * math.tan(theta)) * math.cos(theta)
    return float(h[p] / exact)


def comparison_table(runs: dict[str, Any]) -> str:
    """quantity / paper experiment / paper SPH / this code (k = 0.5, 2, 10, converged) / difference."""
    ref = cola.paper()
    exp, sph = ref["experiment_A_W67"], ref["sph_A_W67"]
    cols = [
        runs.get("k0.5_fixed_adapt", runs["k0.5_fixed_dt"]),
        runs["k2_fixed_dt"],
        runs["k2_var_dt"],
        runs["k10_fixed_dt"],
        runs["k10_var_dt"],
        runs["converge"][-1],
    ]
    head = "".join(f"<th>{html.escape(r.label)}</th>" for r in cols)
    conv = runs["converge"][-1]

    def val(r: Run, key: str) -> str:
        if not r.ok:
            return html.escape(f"left the flume / failed at t = {r.failure_time_s:.2f} s")
        s = r.result.series
        return {
            "max_tip": _cm(float(np.nanmax(s["tip_m"]))),
            "final_tip": _cm(r.result.final_tip_m),
            "stop": _s(r.result.stop_time_s),
            "width": _cm(r.result.final_width_m),
        }[key]

    def diff(key: str, paper_value: float) -> str:
        if not conv.ok:
            return "n/a"
        mine = {
            "max_tip": float(np.nanmax(conv.result.series["tip_m"])),
            "final_tip": conv.result.final_tip_m,
            "stop": conv.result.stop_time_s,
            "width": conv.result.final_width_m,
        }[key]
        scale, unit = (1.0, "s") if key == "stop" else (100.0, "cm")
        return f"{scale * (mine - paper_value):+.1f} {unit} (converged − experiment)"

    sph_tip = f"{100 * sph['max_tip_displacement_k2_m']:g} (k = {sph['best_k']:g})"
    rows = [
        ("maximum tip displacement (cm)", "77.2", sph_tip, "max_tip", exp["max_tip_displacement_m"]),
        ("final tip displacement (cm)", "77.2 (max)", sph_tip, "final_tip", exp["max_tip_displacement_m"]),
        (
            "stop time (s)",
            "about 1 (Exp. Results); about 2 (Num. Tests)",
            f"about {sph['stop_time_k2_s']:g} (k = {sph['best_k']:g})",
            "stop",
            1.5,
        ),
        ("final tongue width (cm)", "24–25 (from 15)", "not stated", "width", 0.245),
    ]
    body = "".join(
        f"<tr><td>{q}</td><td>{e}</td><td>{p}</td>"
        + "".join(f"<td>{val(r, key)}</td>" for r in cols)
        + f"<td>{diff(key, pv)}</td></tr>"
        for q, e, p, key, pv in rows
    )
    return (
        f"<table><tr><th>quantity</th><th>paper: experiment A-W=67 %</th><th>paper: SPH</th>{head}"
        f"<th>difference</th></tr>{body}</table>"
        f"<p>Paper values: {html.escape(exp['quote_stop_2'])} (Numerical Tests); "
        f"{html.escape(exp['quote_width'])} (Experimental Results). The stop time difference is taken "
        f"against the middle of the paper's two statements (1.5 s). The k = 0.5 column: on a "
        f"{K05_RUNOUT_M:g} m run-out plane (the flume's is 1 m, off whose end every k = 0.5 column slides); "
        f"{_k05_text(runs)}.</p>"
    )


def runs_table(runs: list[Run]) -> str:
    """Every run: its numerics and outcome."""
    rows = []
    for r in runs:
        sm = r.summary()
        ratio, vol = sm["max_dt_over_limit"], sm["volume_m3_final"]
        ratio_text = "" if ratio is None else f"{ratio:.2f}"
        vol_text = "" if vol is None else f"{vol * 1e6:.2f}"
        rows.append(
            f"<tr><td>{html.escape(r.label)}</td><td>{r.sample}</td><td>{r.k:g}</td><td>{r.smoothing}</td>"
            f"<td>{r.spacing_m * 1000:g}</td><td>{sm['time_step_s']}</td><td>{sm['n_particles'] or ''}</td>"
            f"<td>{_tip_text(r)}</td><td>{_cm(sm['final_width_m'])}</td><td>{_s(sm['stop_time_s'])}</td>"
            f"<td>{ratio_text}</td><td>{vol_text}</td>"
            f"<td>{html.escape(r.failure[:320])}</td></tr>"
        )
    return (
        "<table><tr><th>run</th><th>sample</th><th>k</th><th>R</th><th>i (mm)</th><th>dt (s)</th><th>N</th>"
        "<th>final tip (cm)</th><th>width (cm)</th><th>stop (s)</th><th>max dt/limit</th><th>volume (cm³)</th>"
        "<th>failure</th></tr>" + "".join(rows) + "</table>"
    )


def build(out_dir: Path, quick: bool) -> Section:
    """Run everything, write the figures, return the section."""
    runs = run_set(quick)
    flat = _runs_flat(runs)
    chk = checks(runs, quick)
    k_runs = [
        runs[k]
        for k in (
            "k0.5_fixed_dt",
            "k0.5_fixed_adapt",
            "k2_fixed_dt",
            "k2_fixed_adapt",
            "k10_fixed_dt",
            "k2_var_dt",
            "k2_var_adapt",
            "k10_var_dt",
        )
        if k in runs
    ]
    figs = [
        fig3_rheology.plot(out_dir),
        fig9_mesh.plot(out_dir),
        fig6_tip_width.plot(
            [
                runs["k2_var_dt"],
                runs["k2_fixed_dt"],
                dataclasses.replace(runs["converge"][-1], label=f"converged: {runs['converge'][-1].label}"),
            ],
            out_dir,
        ),
        fig10_k_effect.plot(k_runs, out_dir),
        fig11_outlines.plot(
            [runs["w57_k2_var_dt"], runs["k2_var_dt"], runs["w57_k2_fixed_dt"], runs["k2_fixed_dt"]], out_dir
        ),
    ]
    body = (
        _intro(quick)
        + "<h3>Paper against this code (A-W = 67 %)</h3>"
        + comparison_table(runs)
        + _mass_balance(runs, chk)
        + _k_trend(runs, chk)
        + _convergence(runs)
        + _sensitivity(runs)
        + "<h3>All runs</h3>"
        + runs_table(flat)
        + _notes(runs, chk)
        + "".join(figure_html(f) for f in figs)
    )
    summary = {
        "paper": [r.summary() for r in flat],
        "paper_checks": {
            k: (float(v) if isinstance(v, (int, float)) and math.isfinite(v) else None) for k, v in chk.items()
        },
    }
    return Section("Paper reproduction: Cola et al. flume, A-W = 57 % and 67 %", body, summary)


def _intro(quick: bool) -> str:
    m = mud(0.67)
    return (
        f"<p>Set-up (verification/cola.py): flume 30° incline 1 m then 1 m horizontal, 0.5 m wide, DEM on a "
        f"0.01 m grid; release box = right triangle 14 cm on the bed, 7 cm vertical gate, 12.12 cm horizontal "
        f"free surface, 15 cm wide, filled exactly (636.5 cm³, cells tile the box); sample A from eqs (1)–(3) "
        f"with G<sub>s</sub> = {GS_ASSUMED} (assumed): A-W=67 %: c<sub>v</sub> = {m.solid_fraction:.4f}, "
        f"ρ = {m.density_kg_m3:.1f} kg/m³, τ<sub>c</sub> = {m.yield_stress_pa:.1f} Pa, μ<sub>b</sub> = "
        f"{m.viscosity_pa_s:.4f} Pa s. Numerics: cubic spline, i = {0.01 if quick else 0.005:g} m"
        f"{' (quick resolution)' if quick else ' (the paper’s)'}, dt = 0.006 s (the paper’s; run with "
        f"allow_unstable_time_step where it exceeds the code’s limit, the column ‘max dt/limit’ says by how "
        f"much) and the code’s adaptive step (0.4 of its limit). ‘fixed R’: kernel radius R = k i for the "
        f"whole run (the paper’s h' = k i read literally; the only choice at k = 0.5); ‘variable R’: "
        f"R = k √(V/H), the code’s default.</p>"
    )


def _mass_balance(runs: dict[str, Any], chk: dict[str, Any]) -> str:
    conv = runs["converge"][-1]
    return (
        "<h3>The mass-balance check (the most important finding)</h3>"
        f"<p>With the paper’s own rheology (eqs 1–3, G<sub>s</sub> = 2.70) A-W = 67 % has τ<sub>c</sub> = "
        f"{mud(0.67).yield_stress_pa:.1f} Pa, ρ = {mud(0.67).density_kg_m3:.0f} kg/m³, so a uniform layer on "
        f"the 30° incline cannot move thinner than h<sub>c</sub> = τ<sub>c</sub>/(ρ g sin30°) = "
        f"{chk['h_c_m'] * 100:.2f} cm, and a flow that thins to about h<sub>c</sub> stops (only its front, pushed by "
        f"the thicker mud behind, moves thinner). The code’s discrete arrest thickness for this mud (the "
        f"<code>bingham_uniform</code> rung’s bisection) is {chk['arrest_ratio_bingham_uniform']:.4f} "
        f"h<sub>c</sub>. "
        f"So h<sub>c</sub> sets the deposit’s scale (an estimate, not a strict bound: a deposit at rest is at most "
        f"h<sub>c</sub> thick, so it covers at least V/h<sub>c</sub>, and the dynamics stop it near that): "
        f"636.5 cm³ at h<sub>c</sub> covers {chk['area_at_h_c_m2'] * 1e4:.0f} cm², i.e. "
        f"{chk['deposit_length_at_h_c_over_24cm_m'] * 100:.1f} cm of a 24 cm wide tongue. The converged run "
        f"(variable R) confirms the scale: it stops with its tip {_tip_text(conv)} cm from the gate, with the "
        f"deposit’s particle thickness at most "
        f"{_cm(chk.get('converged_deposit_h_max_m'), 2)} cm, volume-weighted mean "
        f"{_cm(chk.get('converged_deposit_h_mean_m'), 2)} cm, share of the volume thicker than h<sub>c</sub> "
        f"{chk.get('converged_deposit_volume_share_above_hc', math.nan):.3f}. A Bingham mud with the FANN "
        f"rheometer’s τ<sub>c</sub> cannot run out 77.2 cm on this flume: the measured run-out asks for an "
        f"effective basal yield stress several times lower (docs/theory.md §0; the measurement comparison, "
        f"issue 5, "
        f"is where that is worked out). The paper’s 84 cm at k = 2 is not evidence against this: a "
        f"run-out of that order appears here only with a fixed kernel radius ({_fixed_k2_text(runs)}), by numerical "
        f"decoupling (next paragraph).</p>"
    )


def _fixed_k2_text(runs: dict[str, Any]) -> str:
    """The fixed-R k = 2 run-out at the paper's step, beside the paper's 84 cm (which it need not match)."""
    run = runs["k2_fixed_dt"]
    return f"k = 2, i = {run.spacing_m * 1000:g} mm: {_tip_cm(run)}, against the paper’s 84 cm"


def _k_trend(runs: dict[str, Any], chk: dict[str, Any]) -> str:
    f05, f2, f10 = runs.get("k0.5_fixed_adapt", runs["k0.5_fixed_dt"]), runs["k2_fixed_dt"], runs["k10_fixed_dt"]
    v2, v10 = runs["k2_var_dt"], runs["k10_var_dt"]
    return (
        "<h3>The k-trend, and why it is numerical</h3>"
        f"<p>Fixed R = k i (the paper’s definition): k = 0.5 → {_tip_text(f05)}, k = 2 → {_tip_text(f2)} cm, "
        f"k = 10 → {_tip_text(f10)} cm: run-out falls steeply as k rises, as in the paper’s Fig. 10. "
        f"Variable R: k = 2 → {_tip_text(v2)} cm, k = 10 → {_tip_text(v10)} cm: almost no k effect, both "
        f"at the h<sub>c</sub> bound. The mechanism is a depth error, not physics (docs/theory.md §1.8). "
        f"(i) k = 0.5: R = i/2 is smaller than the spacing, every particle sees only itself, its depth is "
        f"V W(0) = {cola.lone_depth_ratio(0.5):.2f} times the true depth, so the yield deceleration "
        f"τ<sub>c</sub>/(ρh) is {cola.lone_depth_ratio(0.5):.2f} times too "
        f"small and every column slides alone off the end of the flume’s 1 m plane; on a "
        f"{K05_RUNOUT_M:g} m plane {_k05_text(runs)}. (ii) k = 2 with fixed R = "
        f"{2 * f2.spacing_m * 100:g} cm: once "
        f"the tongue stretches, the particles drift further apart than R; at the end "
        f"{100 * chk.get('k2_fixed_isolated_share_end', math.nan):.0f} % of them have no neighbour within R. "
        f"A lone particle keeps the depth V W(0) = {cola.lone_depth_ratio(2.0):.3f} H<sub>0</sub> of its initial "
        f"column however thin the "
        f"mass really is; the thick columns from near the gate (H<sub>0</sub> up to 7 cm) then stay above "
        f"h<sub>c</sub> and slide on; {100 * chk.get('k2_fixed_volume_share_beyond_half_incline', math.nan):.0f} % "
        f"of the volume ends beyond the middle of the incline, the thickest such particle at "
        f"{_cm(chk.get('k2_fixed_h_max_isolated_m'), 2)} cm. "
        f"{_fixed_adapt_text(runs)} (iii) k = 10: R = {10 * runs['k10_var_dt'].spacing_m * 100:g} cm against "
        f"a 15 cm wide box, "
        f"underestimates the rim depth: at t = 0 the gate-corner particle’s thickness is "
        f"{chk.get('k10_var_dt_gate_corner_depth_ratio_t0', math.nan):.2f} of the true box thickness "
        f"(k = 2: {chk.get('k2_var_dt_gate_corner_depth_ratio_t0', math.nan):.2f}), so the rim feels a larger "
        f"yield deceleration and stops earlier. With a variable R the support follows the spreading, no "
        f"particle decouples, and run-out is set by τ<sub>c</sub> (the physics), not by k. Calibrating k on "
        f"run-out, as the paper does, tunes a numerical error.</p>"
    )


def _fixed_adapt_text(runs: dict[str, Any]) -> str:
    """The fixed-R k = 2 run at the stable adaptive step, against the paper's step."""
    run = runs.get("k2_fixed_adapt")
    if run is None:
        return (
            "Whether the time step is the cause is not tested here: the stable-step fixed-R run is made at full "
            "resolution only."
        )
    decoupled = run.ok and runs["k2_var_dt"].ok and run.result.final_tip_m > 2 * runs["k2_var_dt"].result.final_tip_m
    verdict = "The time step is not the cause" if decoupled else "The time step matters"
    return (
        f"{verdict}: at the stable adaptive step the fixed-R k = 2 run ends at {_tip_text(run)} cm, against "
        f"{_tip_text(runs['k2_fixed_dt'])} cm at dt = 0.006 s (max dt/limit "
        f"{runs['k2_fixed_dt'].summary()['max_dt_over_limit'] or math.nan:.1f})."
    )


def _convergence(runs: dict[str, Any]) -> str:
    rows = "".join(
        f"<tr><td>{r.spacing_m * 1000:g}</td><td>{r.result.info['n_particles'] if r.ok else ''}</td>"
        f"<td>{_tip_text(r)}</td><td>{_cm(r.result.final_width_m) if r.ok else ''}</td>"
        f"<td>{_s(r.result.stop_time_s) if r.ok else ''}</td></tr>"
        for r in runs["converge"]
    )
    fixed = ", ".join(f"i = {r.spacing_m * 1000:g} mm → {_tip_text(r)}" for r in runs["fixed_refine"])
    return (
        "<h3>Converged run</h3><p>A-W = 67 %, k = 2, variable R, adaptive step; the particle spacing is "
        f"refined until the final tip moves by less than 1 cm. {_refinement_text(runs['converge'])}</p>"
        "<table><tr><th>i (mm)</th><th>N</th><th>final tip (cm)</th><th>width (cm)</th>"
        f"<th>stop (s)</th></tr>{rows}</table>"
        f"<p>The fixed-R run at k = 2 (dt = 0.006 s) refined the same way: {fixed} (cm). At fixed k the "
        "decoupling does not go away with resolution: the fixed-R run-out does not approach the converged "
        "variable-R value.</p>"
    )


def _refinement_text(levels: list[Run], tolerance_m: float = 0.01) -> str:
    """How many spacings the refinement ran, its last change and whether that met the criterion."""
    tips = [r.result.final_tip_m for r in levels if r.result is not None]
    spacings = ", ".join(f"{r.spacing_m * 1000:g}" for r in levels)
    if len(tips) < 2:
        return f"Ran {len(levels)} level(s) (i = {spacings} mm): no change to judge, not converged."
    change = abs(tips[-1] - tips[-2])
    met = "below" if change < tolerance_m else "not below"
    return (
        f"Ran {len(levels)} levels (i = {spacings} mm); last change {change * 100:.2f} cm, {met} "
        f"{tolerance_m * 100:g} cm{'' if len(levels) >= 3 else ' (two levels only: the quick spacings)'}."
    )


def _k05_text(runs: dict[str, Any]) -> str:
    """The k = 0.5 run-outs beside the paper's (which states none for k = 0.5)."""
    bits = []
    for key, name in (("k0.5_fixed_adapt", "A-W = 67 %"), ("w57_k0.5_fixed_adapt", "A-W = 57 %")):
        run = runs.get(key)
        if run is None:
            continue
        if run.result is not None:
            bits.append(
                f"{name} comes to rest with its tip {_cm(run.result.final_tip_m)} cm from the gate "
                f"at {_s(run.result.stop_time_s)} s"
            )
        else:
            bits.append(f"{name} {html.escape(_first_clause(run.failure))}")
    return (
        "; ".join(bits) + ". The paper states no k = 0.5 run-out in its text (Fig. 10 only), only that the "
        "run-out falls as k rises (84 cm at k = 2): these agree in the direction of the trend and exceed "
        "the paper’s k = 2 and experimental values many times over, the lone-particle depth error at work"
    )


def _first_clause(message: str) -> str:
    """A failure message up to its first '; ' (what happened, without the advice that follows)."""
    return message.split("; ", 1)[0]


def _k05_tips(runs: dict[str, Any]) -> str:
    """The k = 0.5 adaptive runs' final tips on the long plane, or 'n/a'."""
    keys = (("k0.5_fixed_adapt", "A-W = 67 %"), ("w57_k0.5_fixed_adapt", "A-W = 57 %"))
    tips = [f"{name} {_tip_cm(runs[key])}" for key, name in keys if key in runs]
    return ", ".join(tips) or "n/a"


def _sensitivity(runs: dict[str, Any]) -> str:
    rows = []
    for run in [runs["k2_var_adapt"], *runs["gs"]]:
        gs = run.case.material
        cv_gs = _gs_of(run)
        rows.append(
            f"<tr><td>{cv_gs:g}</td><td>{gs.yield_stress_pa:.1f}</td><td>{gs.viscosity_pa_s:.4f}</td>"
            f"<td>{gs.density_kg_m3:.1f}</td><td>{_tip_text(run)}</td>"
            f"<td>{_cm(run.result.final_width_m) if run.ok else ''}</td></tr>"
        )
    w57 = "".join(
        f"<tr><td>{html.escape(runs[k].label)}</td><td>{_tip_text(runs[k])}</td>"
        f"<td>{_cm(runs[k].result.final_width_m) if runs[k].ok else ''}</td>"
        f"<td>{_s(runs[k].result.stop_time_s) if runs[k].ok else ''}</td></tr>"
        for k in ("w57_k0.5_fixed_dt", "w57_k0.5_fixed_adapt", "w57_k2_fixed_dt", "w57_k2_var_dt", "w57_k10_var_dt")
    )
    hc57 = cola.arrest_thickness_m(mud(0.57))
    return (
        "<h3>Sensitivity to G<sub>s</sub> (A-W = 67 %, k = 2, variable R, adaptive)</h3>"
        "<table><tr><th>G<sub>s</sub></th><th>τ<sub>c</sub> (Pa)</th><th>μ<sub>b</sub> (Pa s)</th>"
        f"<th>ρ (kg/m³)</th><th>final tip (cm)</th><th>width (cm)</th></tr>{''.join(rows)}</table>"
        f"<h3>A-W = 57 %</h3><p>τ<sub>c</sub> = {mud(0.57).yield_stress_pa:.0f} Pa, h<sub>c</sub> = "
        f"{hc57 * 100:.2f} cm. The paper gives no number for this test (only Figs 7 and 11).</p>"
        f"<table><tr><th>run</th><th>final tip (cm)</th><th>width (cm)</th><th>stop (s)</th></tr>{w57}</table>"
    )


def _gs_of(run: Run) -> float:
    """The G_s a run was built with (recovered from its density, rho = rho_w (1 + c_v (G_s - 1)))."""
    for gs in cola.GS_RANGE:
        if abs(mud(cola.WATER_CONTENTS[run.sample], gs).density_kg_m3 - run.case.material.density_kg_m3) < 1e-6:
            return gs
    return math.nan


def _notes(runs: dict[str, Any], chk: dict[str, Any]) -> str:
    """Every ambiguity or inconsistency found in the paper, and what was assumed."""
    ref = cola.paper()
    w_bed, w_legs = cola.wedge_from_bed(0.07, 0.14, 0.15), cola.wedge_from_legs(0.07, 0.12, 0.15)
    m57, m67 = mud(0.57), mud(0.67)
    dt_f05 = runs["k0.5_fixed_dt"]
    v2 = runs["k2_var_dt"].summary()
    dem = make_terrain(runs["k2_var_dt"].case.terrain)
    limit0 = f"{runs['k2_var_dt'].result.info['dt_limit_initial_s']:.4f} s" if runs["k2_var_dt"].ok else "n/a"
    items = [
        "Eq. (3) writes c<sub>v</sub> = V<sub>S</sub>/V<sub>T</sub>·100 = 1/(1 + G<sub>s</sub>W). The right-hand "
        "side is a fraction; in eqs (1)–(2) c<sub>v</sub> must be a fraction too (in percent, e<sup>17.5·35.6</sup> "
        "overflows). Assumed: c<sub>v</sub> as a fraction.",
        f"G<sub>s</sub> is not given. Assumed 2.70; G<sub>s</sub> = 2.65 … 2.75 moves τ<sub>c</sub> of A-W=67 % from "
        f"{mud(0.67, 2.65).yield_stress_pa:.0f} to {mud(0.67, 2.75).yield_stress_pa:.0f} Pa (table above).",
        f"Eqs (1)–(2) were fitted for c<sub>v</sub> = 20–35 %, but both tests lie outside: A-W=67 % has "
        f"c<sub>v</sub> = {m67.solid_fraction:.3f}, A-W=57 % {m57.solid_fraction:.3f}; A-W=57 %’s τ<sub>c</sub> = "
        f"{m57.yield_stress_pa:.0f} Pa is far above the stated maximum of 140 Pa. Over 20–35 % the equations give "
        f"τ<sub>c</sub> = {cola_law(0.20, 'tau'):.1f}–{cola_law(0.35, 'tau'):.0f} Pa and μ<sub>b</sub> = "
        f"{cola_law(0.20, 'mu'):.4f}–{cola_law(0.35, 'mu'):.3f} Pa s, not the stated 10–140 Pa and "
        f"0.002–0.08 Pa s (the stated ranges are presumably those of the data of two soils, Fig. 3).",
        f"Box: ‘two triangular sides (7 × 14 × 12 cm)’. Read as a right triangle with the 14 cm hypotenuse on the "
        f"bed and the 7 cm gate vertical: the bed angle is asin(7/14) = {w_bed.bed_angle_deg:.1f}° (the incline), "
        f"the horizontal free surface {w_bed.free_surface_m * 100:.2f} cm (the paper’s ‘12’) and the volume "
        f"{w_bed.volume_m3 * 1e6:.1f} cm³ — exactly the stated 636.5 cm³. Taking 12 cm literally gives "
        f"{w_legs.volume_m3 * 1e6:.1f} cm³ and a {w_legs.bed_angle_deg:.2f}° hypotenuse. The first reading is used; "
        f"the lattice of cells tiles the box exactly (a square lattice with rounded counts holds "
        f"{cola.square_lattice_volume_m3(w_bed, 0.005) * 1e6:.1f} cm³ at i = 5 mm and "
        f"{cola.square_lattice_volume_m3(w_bed, 0.0035) * 1e6:.1f} cm³ at 3.5 mm, where its cells stick out of the "
        f"gate).",
        f"‘A grid with 10,547 nodes spaced of 0.1 m’: a 0.1 m grid over 0.5 × 2 m has only "
        f"{cola.grid_nodes(0.5, 2.0, 0.1)} nodes. "
        f"10,547 = {' = '.join(f'{a} × {b}' for a, b in cola.factor_pairs(10547))} "
        f"(its only factorisation), which is a 0.01 m grid over 0.52 × 1.98 m "
        f"({cola.grid_nodes(0.52, 1.98, 0.01)} nodes), i.e. the flume measured along the bed with ~1 cm margins. "
        f"Used: a 0.01 m grid in plan, x spacing {dem.dx * 100:.3f} cm so that the slope break is a node, "
        f"{dem.nx} × {dem.ny} = {dem.nx * dem.ny} nodes.",
        f"‘2,601 particles with an initial spacing i = 0.005 m’: the box’s plan area at i = 5 mm holds "
        f"{cola.lattice_count(w_bed.free_surface_m, 0.15, 0.005)} particles ("
        f"{round(w_bed.free_surface_m / 0.005)} × {round(0.15 / 0.005)}; "
        f"{cola.lattice_count(0.14, 0.15, 0.005)} on an along-bed lattice). 2601 = 51², e.g. a 51 × 51 node patch "
        f"of 25 × 25 cm at 5 mm, or 51 × 51 nodes over the box ({140 / 50:g} mm × {150 / 50:g} mm along the bed). "
        f"No reading fits both numbers and "
        f"the box; i = 5 mm is used.",
        f"Eq. (12), Δt ≤ Δx/√(g h<sub>max</sub>) with h<sub>max</sub> = 7 cm: Δx = 0.1 m (the DEM) gives "
        f"{cola.eq12_time_step_s(0.1, 0.07):.3f} s, Δx = 0.01 m {cola.eq12_time_step_s(0.01, 0.07):.4f} s, Δx = i = "
        f"5 mm {cola.eq12_time_step_s(0.005, 0.07):.4f} s — the paper’s 0.006 s matches the last. For SPH the "
        f"limit scales with the kernel radius, not Δx (docs/theory.md §4): the code’s limit is {limit0} at t = 0 for "
        f"k = 2, and the limit falls as the flow speeds up: max dt/limit = "
        f"{'n/a' if v2['max_dt_over_limit'] is None else format(v2['max_dt_over_limit'], '.3f')} at k = 2, variable R "
        f"(above 1 means the paper's step exceeded the limit). "
        "The run at dt = 0.006 s and the adaptive run differ by "
        f"{_diff_cm(runs['k2_var_dt'], runs['k2_var_adapt'])} cm. "
        f"At k = 0.5 dt = 0.006 s "
        f"{'fails: ' + html.escape(_first_clause(dt_f05.failure)) if not dt_f05.ok else 'runs'}; "
        f"at the adaptive (stable) step the columns do not blow up but run out beyond the flume's 1 m horizontal "
        f"plane (on the {K05_RUNOUT_M:g} m plane above: {_k05_tips(runs)}).",
        "h<sub>max</sub> = 7 cm is the vertical depth at the gate; the bed-normal thickness there is "
        f"{w_bed.gate_normal_thickness_m * 100:.2f} cm.",
        f"Mass balance: h<sub>c</sub> = {chk['h_c_m'] * 100:.2f} cm sets the deposit’s scale, ~"
        f"{chk['deposit_length_at_h_c_over_24cm_m'] * 100:.0f} cm of a 24 cm wide tongue, against the measured "
        "77.2 cm: the paper’s rheology and its experiment are inconsistent for a Bingham model (see above).",
        "Stop time: ‘it came to a halt in about 1 s’ (Experimental Results) against ‘both the curves reach the "
        'complete stop in about 2 s’ (Numerical Tests); also ‘after only 10–30" the material reduced '
        'significantly its displacement rate’ (the " reads as seconds, inconsistent with both; perhaps frames or '
        "hundredths). The table shows both.",
        "‘The flow reached the end of the inclined plane and continued on the horizontal plane’ (highest sample "
        f"A test, Fig. 6) cannot be A-W=67 %: the slope break is "
        f"{(ref['flume']['plane_length_m'] - w_bed.along_bed_m) * 100:.0f} cm below the gate and its tip stopped at "
        "77.2 cm. It must be a wetter test (W up to 70 %), not given.",
        "Tip displacement origin and threshold are not defined. Used: along the bed from the gate, where the "
        "bed-normal thickness exceeds 1 mm (pysph2d.observables).",
        "The paper does not say whether h' evolves. Both readings are run (fixed and variable R); at k = 2 "
        f"their run-outs are {_tip_text(runs['k2_fixed_dt'])} and {_tip_text(runs['k2_var_dt'])} cm.",
        "Roughness (‘medium-fine sand glued’) and the smooth horizontal plane enter no equation of the paper; "
        "the model uses the same Bingham law on both planes.",
        "The box walls (back and triangular sides, Teflon-lubricated) stay in place after the gate is lifted and "
        "are modelled as frictionless walls; the gate is lifted instantly (the paper: ‘manual lifting’).",
    ]
    return "<h3>Reproduction notes</h3><ol>" + "".join(f"<li>{t}</li>" for t in items) + "</ol>"


def cola_law(cv: float, which: str) -> float:
    """eq. (1) (which='tau') or eq. (2) (which='mu') at a solid fraction."""
    return yield_stress_pa(cv) if which == "tau" else viscosity_pa_s(cv)


def _diff_cm(a: Run, b: Run) -> str:
    if not (a.ok and b.ok):
        return "n/a"
    return f"{100 * abs(a.result.final_tip_m - b.result.final_tip_m):.1f}"
