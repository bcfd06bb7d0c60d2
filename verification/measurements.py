"""Report section: the model against measurements, the error ladder.

For the paper's A-W=67 % set and for the synthetic sets with a hidden effect (pysph2d.synthetic),
runs `pysph2d.diagnose` and shows the base fit, then the best candidate added: the misfit before and
after, the verdict, and whether it names the hidden effect (which the diagnosis is not told).
Quick mode: the paper set and three synthetic sets with small fit budgets.
"""
from __future__ import annotations

import html
import json
from pathlib import Path
from typing import Any

from pysph2d.compare import plot_comparison
from pysph2d.diagnose import QUICK_SETTINGS, Diagnosis, FitSettings, diagnose, ladder_comparisons
from pysph2d.measurements import shipped_sets

from .report import Section

QUICK_SETS = ("cola_A_W67", "control_none", "hidden_coulomb_friction", "outside_thixotropy")


def _truth(path: Path) -> dict[str, Any] | None:
    """What the synthetic set hides (None for real measurements)."""
    t = path.parent / "truth.json"
    return json.loads(t.read_text()) if t.is_file() else None


def _expected(truth: dict[str, Any] | None) -> str | None:
    """The verdict a correct diagnosis gives: the hidden effect if it is in the library, else none."""
    if truth is None:
        return None
    return truth["hidden_effect"] if truth.get("in_library") else None


def _row(name: str, diag: Diagnosis, truth: dict[str, Any] | None) -> tuple[str, dict[str, Any]]:
    js = diag.to_json()
    n = js["n_points"]
    best = diag.candidates[0] if diag.candidates else None
    expected = _expected(truth)
    correct = None if truth is None else (diag.verdict == expected)
    hidden = "real data" if truth is None else html.escape(truth["hidden"])
    cells = [html.escape(name), hidden, f"{diag.base.chi2 / n:.3g}",
             html.escape(f"{best.effect} {', '.join(f'{k}={v:.3g}' for k, v in best.params.items())}") if best else "",
             f"{best.chi2 / n:.3g}" if best else "", html.escape(diag.verdict or "none"),
             "" if correct is None else ("<td class='pass'>yes</td>" if correct else "<td class='fail'>NO</td>"),
             f"{diag.wall_time_s:.0f}"]
    row = "<tr>" + "".join(c if c.startswith("<td") else f"<td>{c}</td>" for c in cells) + "</tr>"
    summary = {"hidden": None if truth is None else truth.get("hidden_effect"), "expected_verdict": expected,
               "verdict": diag.verdict, "correct": correct, "misfit_before": js["verdict"]["misfit_before"],
               "misfit_after": js["verdict"]["misfit_after"], "n_points": n,
               "best_candidate": best.effect if best else None, "reason": diag.reason,
               "numerical_sigma_m": diag.sigma_rms(), "wall_time_s": round(diag.wall_time_s, 1),
               "what_it_would_take": diag.info.get("what_it_would_take")}
    return row, summary


def build(out_dir: Path, quick: bool) -> Section:
    """Diagnose each shipped set; the table, the ladder figures and summary["measurements"]."""
    sets = shipped_sets()
    names = [n for n in QUICK_SETS if n in sets] if quick else list(sets)
    settings = QUICK_SETTINGS if quick else FitSettings()
    rows, summary, figs = [], {}, []
    for name in names:
        path = sets[name]
        diag = diagnose(path, settings=settings)
        row, summ = _row(name, diag, _truth(path))
        rows.append(row)
        summary[name] = summ
        files = plot_comparison(ladder_comparisons(diag), out_dir, f"measurements_{name}", diag.sigma_num)
        figs.append((name, summ, files))
    synthetic = [s for s in summary.values() if s["correct"] is not None]
    n_ok = sum(bool(s["correct"]) for s in synthetic)
    body = [
        "<p>Each measurement set is diagnosed as a user would (<code>pysph2d diagnose</code>): the base model "
        "(yield stress and viscosity within the set's ±10 %, time origin within ±1 frame) is fitted, then each "
        "candidate effect with it. Every model evaluation is the mean of three runs on initial lattices of "
        "spacing i, 1.05 i and 0.95 i (i = 1 cm, cubic spline, k = 2), and is corrected by an approximation-error "
        "model (docs/theory.md 5.1): the difference from a reference discretisation (i/2, Wendland C2, k = 3) at the "
        "nominal material and at two probe values of each candidate, interpolated along the candidate's "
        "parameter, is subtracted; what the correction cannot remove (the spread of that difference over the "
        "points and the reference's own lattice noise, per observation point) is added to the measurement σ in "
        "quadrature. A candidate is accepted only if its χ² drop, counted with n_eff = n(1−ρ)/(1+ρ) from the "
        "lag-1 correlation of the base residuals, beats the 99 % quantile of the best of the m candidates' χ²_q drops (Šidák; 9.5 for five one-parameter "
        "candidates: repeat trials on fresh noise draws of the control named an effect 2 times in 3 at the "
        "single-test 6.6), lowers the BIC, beats "
        "the luck a fit has on the misfit's roughness (χ² jitters under 0.05–0.3 % steps of the yield stress, "
        "because SPH particle paths depend chaotically on the parameters, so every fit is the minimum of a "
        "jittering function; the allowance is the 99 % extreme-value luck of the candidate's minimum over the "
        "base's, from the robust standard deviation of that jitter), and the misfit after is at the noise level. "
        "Each candidate is searched only where it changes the flow for the set's material "
        "(<code>search_params</code>).</p>",
        "<p>The synthetic sets were generated by <code>pysph2d/synthetic.py</code> at i = 3.5 mm, Wendland C2, "
        "k = 3: another resolution, kernel and k than the fits, and another resolution than the reference, so the "
        "correction is not learnt from the truth's own discretisation. The material is 6 % / −5 % off the stated "
        "values, t0 = +0.03 s, and the data carry 3 mm (tip, width) and 1 mm (deposit) noise, read to 1 mm; the "
        "diagnosis is not told the hidden effect. <code>deposition</code> is registered but not a default "
        "candidate (its deposited film leaves the model instead of lying on the bed, so its deposit signature is "
        "wrong). <code>hidden_herschel_bulkley_n05</code> was added after the n = 0.7 set, generated first, was "
        "attributed to bed slip. The cause was found later: the Herschel–Bulkley probe of the approximation-error "
        "model sat at n = 0.6, below n_min ≈ 0.61 where this 18 Pa mud's curve through both FANN points loses its "
        "yield stress (n is held there), so the error of a yield-free flow was interpolated onto n = 0.7–0.9 and "
        "the fit stalled near n = 1. The search range is now [n_min, 1] and the probe moved into it. For the same "
        "reason the n = 0.5 truth is itself held at n_min ≈ 0.59 of its material. Both sets are shown, with "
        "whatever verdict this build computes.</p>",
        f"<p><b>{n_ok} of {len(synthetic)}</b> synthetic sets get the right verdict "
        f"(the hidden effect if it is in the library, none for the control and for the effect outside it)"
        f"{' (quick budgets)' if quick else ''}.</p>",
        "<table><tr><th>set</th><th>hidden</th><th>base χ²/n</th><th>best candidate</th><th>χ²/n after</th>"
        "<th>verdict</th><th>right?</th><th>time (s)</th></tr>" + "".join(rows) + "</table>",
    ]
    for name, summ, files in figs:
        free = summ.get("what_it_would_take")
        extra = (f" What it would take: a free yield stress of {free['yield_stress_pa']:.3g} Pa "
                 f"({free['yield_stress_factor']:.2g} × the measured value, outside its uncertainty) gives "
                 f"χ² = {free['misfit']:.1f}{' (at the noise level)' if free['at_noise_level'] else ' (still above the noise level)'}."
                 if free else "")
        body.append(f"<h3>{html.escape(name)}</h3><p>{html.escape(summ['reason'])}.{html.escape(extra)}</p>")
        body += [f"<figure><img src='{html.escape(f.name)}' alt='{html.escape(f.name)}'></figure>" for f in files]
    return Section("Model against measurements: the error ladder", "".join(body),
                   {"measurements": {"quick": quick, "correct": n_ok, "synthetic_sets": len(synthetic),
                                     "sets": summary}})
