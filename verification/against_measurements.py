"""Report section "measurements": the model against measurements, the error ladder (the loader of
measurement sets is pysph2d.measurements; this module only builds the report's section).

For the paper's A-W=67 % set and for the synthetic sets with a hidden effect (pysph2d.synthetic),
runs `pysph2d.diagnose` and shows the base fit, then the best candidate added: the misfit before and
after, the verdict, and whether it names the hidden effect (which the diagnosis is not told).
Quick mode: the paper set and three synthetic sets with small fit budgets.
"""

from __future__ import annotations

import html
import json
import tomllib
from collections import Counter
from pathlib import Path
from typing import Any

from pysph2d import progress
from pysph2d.compare import plot_comparison
from pysph2d.diagnose import QUICK_SETTINGS, Diagnosis, FitSettings, diagnose, ladder_comparisons
from pysph2d.diagnose.numerical import guide_spacing, level_spacings
from pysph2d.diagnose.settings import TWO_LEVEL_ORDER
from pysph2d.measurements import SYNTHETIC_DIR, shipped_sets
from pysph2d.synthetic import TRUTH_NUMERICS

from . import grid_sets
from .captions import figure_html
from .report import Section

QUICK_SETS = ("cola_A_W67", "control_none", "grid_control_18Pa", "grid_coulomb_friction")
# what the quick section's verdicts are worth: its budgets skip the judging at the fitted points
QUICK_NOTE = (
    " at quick budgets: a check that the pipeline runs, not of the verdicts. Without the judging at the fitted "
    "points (FitSettings.iterate_top) the 1 cm lattice noise stays in the χ², so a quick diagnosis names an "
    "effect only where the base fails (a drop on a base at the noise level is reported, not named: "
    "docs/continuum.md section 15) and can miss one that the full one names (section 14); the verdicts that "
    "count are those of <code>make report</code>"
)


def _truth(path: Path) -> dict[str, Any] | None:
    """What the synthetic set hides (None for real measurements)."""
    t = path.parent / "truth.json"
    return json.loads(t.read_text()) if t.is_file() else None


def _expected(truth: dict[str, Any] | None) -> str | None:
    """The verdict a correct diagnosis gives: the hidden effect if it is in the library, else none."""
    if truth is None:
        return None
    return truth["hidden_effect"] if truth.get("in_library") else None


def hidden_text(path: Path, truth: dict[str, Any] | None) -> str:
    """The table's 'hidden' cell: what a synthetic set hides and who made it, or where measured data come from."""
    if truth is None:
        described = tomllib.loads(path.read_text()).get("description", "").strip().splitlines()
        return "measured, no hidden truth" + (f": {described[0]}" if described else "")
    maker = (
        "made by pysph2d itself, the code checked"
        if path.parent.parent == SYNTHETIC_DIR
        else "made by gridflow, another method"
        if path.parent.parent == grid_sets.SET_DIR
        else "synthetic, maker not known"
    )
    return f"{truth['hidden']} ({maker})"


def _row(name: str, path: Path, diag: Diagnosis, truth: dict[str, Any] | None) -> tuple[str, dict[str, Any]]:
    js = diag.to_json()
    n = js["n_points"]
    best = diag.candidates[0] if diag.candidates else None
    expected = _expected(truth)
    correct = None if truth is None else (diag.verdict == expected)
    hidden = html.escape(hidden_text(path, truth))
    cells = [
        html.escape(name),
        hidden,
        f"{diag.base.chi2 / n:.3g}",
        html.escape(f"{best.effect} {', '.join(f'{k}={v:.3g}' for k, v in best.params.items())}") if best else "",
        f"{best.chi2 / n:.3g}" if best else "",
        html.escape(diag.verdict or "none"),
        "" if correct is None else ("<td class='pass'>yes</td>" if correct else "<td class='fail'>NO</td>"),
        f"{diag.wall_time_s:.0f}",
    ]
    row = "<tr>" + "".join(c if c.startswith("<td") else f"<td>{c}</td>" for c in cells) + "</tr>"
    summary = {
        "hidden": None if truth is None else truth.get("hidden_effect"),
        "expected_verdict": expected,
        "verdict": diag.verdict,
        "correct": correct,
        "misfit_before": js["verdict"]["misfit_before"],
        "misfit_after": js["verdict"]["misfit_after"],
        "n_points": n,
        "best_candidate": best.effect if best else None,
        "reason": diag.reason,
        "numerical_sigma_m": diag.sigma_rms(),
        "wall_time_s": round(diag.wall_time_s, 1),
        "what_it_would_take": diag.info.get("what_it_would_take"),
    }
    return row, summary


def _fraction(spacing_m: float, settings: FitSettings) -> str:
    """A level's spacing as a fraction of the fitting spacing i: 'i/4'."""
    return f"i/{round(settings.particle_spacing_m / spacing_m)}"


def correction_text(settings: FitSettings) -> str:
    """What the approximation-error correction is made of, at these settings' levels (quick: two)."""
    levels = [_fraction(d, settings) for d in reversed(level_spacings(settings)[:-1])]
    order = (
        ""
        if settings.continuum_levels >= 3
        else f" (two levels: order {TWO_LEVEL_ORDER:g} assumed, quick budgets; the full report uses more)"
    )
    probe = _fraction(guide_spacing(settings), settings)
    return (
        f"at the nominal material the correction is the model minus the Richardson limit of runs at "
        f"{', '.join(levels)}{order} (pysph2d.convergence; the rungs flume_convergence and code_to_code check "
        f"that limit against an independent finite-volume method); at two probe values of each candidate it is "
        f"the model minus the probe's own run at {probe} and the nominal's gap from {probe} to the limit, "
        f"interpolated along the candidate's parameter."
    )


def _set_names(quick: bool) -> list[str]:
    """The measurement sets the section diagnoses."""
    sets = shipped_sets()
    return [n for n in QUICK_SETS if n in sets] if quick else list(sets)


def planned_steps(quick: bool) -> tuple[int, bool]:
    """One progress step per diagnosed set."""
    return len(_set_names(quick)), False


def build(out_dir: Path, quick: bool) -> Section:
    """Diagnose each shipped set; the table, the ladder figures and summary["measurements"]."""
    sets = shipped_sets()
    names = _set_names(quick)
    settings = QUICK_SETTINGS if quick else FitSettings()
    rows, summary, figs = [], {}, []
    for name in names:
        path = sets[name]
        diag = diagnose(path, settings=settings)
        progress.step(f"set {name}: verdict {diag.verdict or 'none'}, {progress.elapsed_text(diag.wall_time_s)}")
        row, summ = _row(name, path, diag, _truth(path))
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
        "spacing i, 1.05 i and 0.95 i (i = 1 cm, cubic spline, k = 4.5), corrected by an approximation-error model "
        "towards the <b>continuum</b> (docs/theory.md 5.1): "
        + correction_text(settings)
        + " Then the base and the three "
        "leading candidates are refitted under that kind of correction taken at their own first-stage point, and "
        "judged at the refitted point itself: the point's own runs at i/8 plus the nominal's gap from i/8 to the "
        "limit, so that no run at i and none of its lattice noise enters the judged χ² "
        "(<code>FitSettings.iterate_top</code>, off at quick budgets); only fits judged so are compared with "
        "each other. What the correction cannot remove (the limit's GCI as a correlated profile and the lattice "
        "noise, per observation point) is added to the measurement σ. "
        "A candidate is accepted only if its χ² drop, counted with n_eff = n(1−ρ)/(1+ρ) from the "
        "lag-1 correlation of the base residuals, beats the 99 % quantile of the best of the m candidates' χ²_q "
        "drops (Šidák; 9.5 for five one-parameter candidates), lowers the BIC, beats the luck a fit has on the "
        "misfit's roughness (SPH particle paths depend chaotically on the parameters), and leaves the misfit at "
        "the noise level; a candidate that buys its drop by fitting one observable worse than the base model "
        "(its χ² there rising by more than the threshold of a drop) is taken for no explanation where the fits "
        "are judged at their own point, and named with a caution at quick budgets (theory.md 5.4 (v)). "
        "When the base fails and the numerical σ is comparable with the misfit, the verdict says "
        "so and names the spacing that would settle it.</p>",
        "<p>Two families of synthetic sets. <code>pysph2d/data/synthetic</code> was made by pysph2d itself "
        f"(<code>pysph2d.synthetic</code>: i = {1000 * TRUTH_NUMERICS['particle_spacing_m']:g} mm, Wendland C2, "
        f"k = {TRUTH_NUMERICS['smoothing_ratio']:g}; another resolution and kernel than the "
        "fits and than the levels of the limit). <code>pysph2d/data/synthetic_grid</code> was made by another "
        "method of the same equations (<code>pysph2d.verification.grid_sets</code>: the staggered-grid finite-volume "
        "solver pysph2d.verification.gridflow on a "
        f"{1000 * grid_sets.CELL_M:g} mm grid), with two controls of different materials, the five "
        "library effects and three effects outside the library, one of which (a thickness-dependent yield stress) "
        "only the grid method applies. In both the material is 6 % / −5 % off the stated values, t0 = +0.03 s, "
        "and the data carry 3 mm (tip, width) and 1 mm (deposit) noise, read to 1 mm; the diagnosis is not told "
        "the hidden effect. <code>deposition</code> is registered but not a default candidate (its deposited "
        "film leaves the model instead of lying on the bed).</p>",
        f"<p><b>{n_ok} of {len(synthetic)}</b> synthetic sets get the right verdict "
        f"(the hidden effect if it is in the library, none for the control and for the effect outside it)"
        f"{QUICK_NOTE if quick else ''}.</p>",
        "<table><tr><th>set</th><th>hidden</th><th>base χ²/n</th><th>best candidate</th><th>its χ²/n</th>"
        "<th>verdict</th><th>right?</th><th>time (s)</th></tr>" + "".join(rows) + "</table>",
    ]
    for name, summ, files in figs:
        free = summ.get("what_it_would_take")
        extra = (
            f" What it would take: a free yield stress of {free['yield_stress_pa']:.3g} Pa "
            f"({free['yield_stress_factor']:.2g} × the measured value, outside its uncertainty) gives "
            f"χ² = {free['misfit']:.1f}"
            f"{' (at the noise level)' if free['at_noise_level'] else ' (still above the noise level)'}."
            if free
            else ""
        )
        body.append(f"<h3>{html.escape(name)}</h3><p>{html.escape(summ['reason'])}.{html.escape(extra)}</p>")
        body += [figure_html(f.name) for f in files]
    makers, makers_data = makers_html()
    body.append(makers)
    body.append(detectability_html())
    trials_text, trials_data = trials_html()
    body.append(trials_text)
    lab_text, lab_data = trials_html(other_lab=True)
    body.append(lab_text)
    independent = [
        {
            "set": n,
            "truth": s["hidden"],
            "expected": s["expected_verdict"],
            "verdict": s["verdict"],
            "right": s["correct"],
        }
        for n, s in summary.items()
        if grid_sets.grid_made(n)
    ]
    return Section(
        "Model against measurements: the error ladder",
        "".join(body),
        {
            "measurements": {"quick": quick, "correct": n_ok, "synthetic_sets": len(synthetic), "sets": summary},
            "independent_sets": independent,
            "makers_apart": makers_data,
            "repeat_trials": trials_data,
            "other_lab_trials": lab_data,
        },
        anchor="measurements",
    )


def makers_html() -> tuple[str, list[dict[str, Any]]]:
    """The two makers side by side on each truth they share (grid_sets.makers_apart): the table and its rows."""
    rows, data = [], []
    for sph, grid in grid_sets.same_truth_pairs():
        r = grid_sets.makers_apart(SYNTHETIC_DIR / sph, grid_sets.SET_DIR / grid)
        data.append({"sph_set": sph, "grid_set": grid, **r})
        obs = r["observables"]
        cells = [
            html.escape(sph),
            html.escape(grid),
            f"{r['chi2']:.1f} / {r['n']}",
            *(
                f"{obs[k]['chi2']:.1f} / {obs[k]['n']} ({1000 * obs[k]['mean_difference_m']:+.1f})"
                for k in ("tip", "width", "deposit")
                if k in obs
            ),
            f"{100 * r['final_tip_m']['sph']:.1f} / {100 * r['final_tip_m']['grid']:.1f}",
            f"{100 * r['final_width_m']['sph']:.1f} / {100 * r['final_width_m']['grid']:.1f}",
        ]
        rows.append("<tr>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
    if not rows:
        return "", data
    table = (
        "<h3>The two makers on the same truth</h3><p>Where an SPH-made and a grid-made set hide the same effect in "
        "the same stated material, they are two methods' pictures of one physical truth with two noise draws. "
        "χ² of their difference with σ√2, about n if the two truths were the same (a little more on the deposit, "
        "read to 1 mm); in brackets the mean difference, SPH minus grid, mm; final tip and width of the two "
        "truth runs, cm (<code>grid_sets.makers_apart</code>, from the shipped files, no run).</p>"
        "<table><tr><th>SPH-made</th><th>grid-made</th><th>χ² / n</th><th>tip</th><th>width</th><th>deposit</th>"
        "<th>final tip SPH / grid</th><th>final width SPH / grid</th></tr>" + "".join(rows) + "</table>"
    )
    return table, data


def other_lab_sentence(lab: dict[str, Any]) -> str:
    """What the other-lab trials are, with their lab's offsets against the shipped sets' (synthetic.LAB)."""
    from pysph2d.synthetic import LAB

    f = lab.get("material_factors", {})
    return (
        "Every shipped set's truth is off what the set states by one lab's offsets (yield stress × "
        f"{LAB.yield_factor:g}, viscosity × {LAB.viscosity_factor:g}, the clock {LAB.t0_s:+g} s), on which the "
        f"diagnosis's rules were chosen. Here the truths were made again with yield stress × "
        f"{f.get('yield_stress', float('nan')):g}, viscosity × {f.get('viscosity', float('nan')):g} and the clock "
        f"{lab.get('t0_s', float('nan')):+g} s, observed with the noise seeds of the repeat trials, each copy "
        "diagnosed blind (<code>python -m pysph2d.verification.trials --lab</code>, default settings):"
    )


def trade_rules(rows: list[dict[str, Any]]) -> str:
    """How the table's rows decided a trading candidate, when not all alike: "; the trade a veto in 6 rows, a
    caution in 8" (rows without the field predate the veto, 2026-12-18)."""
    rules = Counter(str(r.get("trades", "caution")) for r in rows)
    if len(rules) < 2:
        return f"; the trade a {next(iter(rules))}" if rules else ""
    return "; the trade " + ", ".join(
        f"a {rule} in {n} row{'s' * (n != 1)}" for rule, n in sorted(rules.items(), reverse=True)
    )


def mixed_commits(data: dict[str, Any]) -> str:
    """The commits of a resumed table's rows, when they are not all the table's own: ", rows: 7 at a, 4 at b"."""
    commits = data.get("row_commits") or {}
    if set(commits) <= {data.get("git_commit")}:
        return ""
    return ", rows: " + ", ".join(f"{n} at <code>{html.escape(c[:10])}</code>" for c, n in commits.items())


def guide_rules(rows: list[dict[str, Any]], key: str = "right") -> str:
    """How many rows were right (or `key`: "detected") per guide shape of the refit at the fitted point, when
    the rows are not all alike: " By the guide correction of the refit at the fitted point (theory.md 5.3 step
    5): probes 2 of 2, flat 14 of 16." (rows without the field predate the probes' shape, 2026-12-18)."""
    shapes = sorted({str(r.get("guide_shape", "flat")) for r in rows}, reverse=True)
    if len(shapes) < 2:
        return ""
    parts = []
    for shape in shapes:
        mine = [r for r in rows if str(r.get("guide_shape", "flat")) == shape]
        parts.append(f"{shape} {sum(bool(r.get(key)) for r in mine)} of {len(mine)}")
    return " By the guide correction of the refit at the fitted point (theory.md 5.3 step 5): " + ", ".join(parts) + "."


def by_maker(rows: list[dict[str, Any]]) -> dict[str, dict[str, int]]:
    """Right and tried per maker of the copies' truths: "grid" for the grid method's sets, "sph" for pysph2d's."""
    out: dict[str, dict[str, int]] = {}
    for r in rows:
        maker = "grid" if grid_sets.grid_made(r["set"]) else "sph"
        n = out.setdefault(maker, {"right": 0, "trials": 0})
        n["right"] += bool(r["right"])
        n["trials"] += 1
    return out


def maker_counts(rows: list[dict[str, Any]]) -> str:
    """ " (grid-made 9 of 10, SPH-made 9 of 9)": the rows' right count per maker (by_maker)."""
    names = {"grid": "grid-made", "sph": "SPH-made"}
    parts = [f"{names[m]} {n['right']} of {n['trials']}" for m, n in sorted(by_maker(rows).items())]
    return f" ({', '.join(parts)})" if parts else ""


def trials_html(other_lab: bool = False) -> tuple[str, dict[str, Any] | None]:
    """The stored repeat trials (pysph2d.verification.trials --store) with their provenance: the table, and
    summary["repeat_trials"] (None when none are stored); other_lab: the trials of truths made with another
    lab's offsets (--lab, summary["other_lab_trials"]; nothing when none are stored). Rows diagnosed with the
    trade a caution (before 2026-12-18's veto) also get the verdict the veto gives, read from their records
    (verdict_without_trades)."""
    from .trials import OTHER_LAB_STORED, STORED, verdict_without_trades

    stored = OTHER_LAB_STORED if other_lab else STORED
    if not stored.is_file():
        if other_lab:
            return "", None
        return (
            "<h3>Repeat trials</h3><p>Not stored yet: run <code>python -m pysph2d.verification.trials --store"
            "</code> (one fresh noise draw per set and trial, each diagnosed blind; minutes per set).</p>",
            None,
        )
    data = json.loads(stored.read_text())
    rows = data["rows"]
    vetoed = data["settings"].get("trades", "caution") == "caution" and all(
        "worsens_effective" in r for r in rows if "error" not in r
    )
    cells, right_vetoed = [], 0
    by_guide = guide_rules(rows)  # empty unless the rows mix guide shapes
    mixed = bool(by_guide)
    for r in rows:
        verdict = f"error: {r['error']}" if "error" in r else (r["verdict"] or "none")
        before, after = r.get("misfit_before"), r.get("misfit_after")
        row = [r["set"], str(r.get("seed", "")), r.get("expected") or "none", verdict, "yes" if r["right"] else "no"]
        if mixed:
            row.insert(2, str(r.get("guide_shape", "flat")))
        if vetoed:
            v = None if "error" in r else verdict_without_trades(r)
            ok = "error" not in r and v == r.get("expected")
            right_vetoed += ok
            row += [v or "none", "yes" if ok else "no"]
        row.append(f"{before:.1f} → {after:.1f}" if before is not None and after is not None else "")
        cells.append("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>")
    note = data.get("provenance_note", "")
    extra = (
        f" With a trading candidate taken for no explanation (the default since 2026-12-18, theory.md 5.4 (v)), "
        f"read from each copy's record: <b>{right_vetoed} of {len(rows)}</b>."
        if vetoed
        else ""
    )
    head = (
        "<th>verdict, trade a caution</th><th>right?</th><th>trade a veto</th><th>right?</th>"
        if vetoed
        else ("<th>verdict</th><th>right?</th>")
    )
    intro = (
        "<h3>Repeat trials</h3><p>The truths of the sets observed again with noise seeds the shipped sets do not "
        "use, each copy diagnosed blind (<code>python -m pysph2d.verification.trials</code>, default settings): "
    )
    if other_lab:
        intro = f"<h3>Another lab</h3><p>{other_lab_sentence(data.get('lab', {}))} "
    text = (
        intro
        + f"<b>{data['right']} of {len(rows)}</b> right as diagnosed{maker_counts(rows)}.{extra}{by_guide} Code of "
        f"<code>{html.escape(data['git_commit'][:10])}</code>{mixed_commits(data)}, {html.escape(data['date'])}"
        f"{'; ' + html.escape(note) if note else ''}.</p>"
        f"<table><tr><th>copy</th><th>seed</th>{'<th>guide</th>' if mixed else ''}<th>expected</th>{head}"
        "<th>χ² base → best</th></tr>" + "".join(cells) + "</table>"
    )
    summary = {
        "right": data["right"],
        "trials": len(rows),
        "git_commit": data["git_commit"],
        "by_maker": by_maker(rows),
        "rows": [{k: r.get(k) for k in ("set", "seed", "expected", "verdict", "right")} for r in rows],
    }
    if vetoed:
        summary["right_with_trades_vetoed"] = right_vetoed
    return text, summary


def detectability_html() -> str:
    """The stored minimum-detectable-effect table (pysph2d.verification.detectability) with its provenance."""
    from .detectability import LADDER, STORED

    if not STORED.is_file():
        return (
            "<h3>The smallest effect it can see</h3><p>Not computed yet: run "
            "<code>python -m pysph2d.verification.detectability</code> (one diagnosis per size and effect, "
            "several hours).</p>"
        )
    data = json.loads(STORED.read_text())
    rows = []
    for effect, (param, sizes) in LADDER.items():
        tried = {r["value"]: r for r in data["rows"] if r["effect"] == effect}
        cells = "".join(
            f"<td>{v:g}: {'seen' if tried[v]['detected'] else html.escape(tried[v]['verdict'] or 'none')}</td>"
            if v in tried
            else "<td>–</td>"
            for v in sizes
        )
        small = data["smallest"].get(effect, {}).get("smallest_detected")
        rows.append(
            f"<tr><td>{html.escape(effect)}</td><td>{html.escape(param)}</td>{cells}"
            f"<td>{'none on the ladder' if small is None else f'{small:g}'}</td></tr>"
        )
    return (
        f"<h3>The smallest effect it can see</h3><p>Grid-made sets ({html.escape(data.get('truth', 'gridflow'))}, "
        "18 Pa mud, the same noise) "
        "with each effect at a ladder of sizes, diagnosed blind; a size counts as detected when the effect is "
        "named "
        f"there and at every larger size. Stored by <code>python -m pysph2d.verification.detectability</code> on "
        f"{html.escape(data['date'])} at commit <code>{html.escape(data['git_commit'][:10])}</code> "
        f"({data['wall_time_s']:.0f} s){mixed_commits(data)}{trade_rules(data['rows'])}; not recomputed by the report."
        f"{guide_rules(data['rows'], 'detected')} "
        "Down each ladder the trials stop at the first miss (–: not tried, counted as not detected)."
        + ("" if data.get("complete", True) else " <b>Incomplete</b>: the run stopped before the last trial.")
        + (f" {html.escape(data['provenance_note'])}" if data.get("provenance_note") else "")
        + "</p>"
        "<table><tr><th>effect</th><th>parameter</th>"
        "<th colspan=3>sizes tried (large to small): verdict</th><th>smallest detected</th></tr>"
        + "".join(rows)
        + "</table>"
    )
