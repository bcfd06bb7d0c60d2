"""Diagnose the missing effect: base fit, then each candidate fitted, ranked with a BIC penalty.

The package, one concept per module: settings (how hard to fit), pool (the worker processes),
numerical (the approximation-error model), fitting (objective and fits), evidence (thresholds and the
decision), report (the Diagnosis and how it is shown) and runner (diagnose(): the whole sequence).

1. The model's own error, as an approximation-error model (theory.md 5.1) towards the continuum, not
   towards a finer run of the same code: each evaluation is the mean of `ensemble` runs on different
   initial lattices (their lattice noise averages out); at the nominal material the error is the model
   minus the Richardson limit of runs at i/2 ... i/16 (pysph2d.convergence, observed order, checked
   against an independent finite-volume method by the rungs flume_convergence and code_to_code); at two
   probe values of each candidate the error is the model minus the probe's own run at i/4 and the
   nominal's gap from i/4 to the limit (in --quick, the two-level estimate 2 (f_i - f_i/2)).
   The error is (a) subtracted from every run, interpolated along the candidate's parameter
   (NumericalError), and (b) what the correction cannot remove, the limit's GCI and the spread of the
   error over the points, per observation point, is added to the measurement sigma in quadrature.
2. Base fit: yield stress and viscosity multipliers, each within the set's uncertainty
   (default +-10 %), and the time origin t0 within +-1 frame (profiled, no rerun needed); a grid
   over the yield factor, then a local search.
3. Each candidate: its parameter(s) fitted together with the base ones, over the parameter's
   effective range for this material (search_params), from a grid over it and three yield factors
   at the nominal material, then a bounded 1-D search and Nelder-Mead (scipy); the candidates run
   beside the base fit, one process each. The base and the two best candidates are then refined
   (theory.md 5.3 step 4), and the base becomes the best effect-off run of any fit.
   Then the iterated approximation-error model (FitSettings.iterate_top, off in --quick): the base and
   the leading candidates are refitted under a guide correction taken at their own fitted point (the
   level i/4 there plus the nominal's gap to the limit), then judged at the refitted point itself: the
   level i/8 run there plus the nominal's gap, with no run at i in the judged chi2 and none of its
   lattice noise in the sigma. Each is so judged against the continuum at its own parameters, not the
   nominal error plus a first-order change that large effects outrun.
4. Ranking by BIC = chi2 + p ln n. A candidate is *significant* if its chi2 drop, counted with
   n_eff = n (1 - rho)/(1 + rho) from the lag-1 correlation of the base residuals, exceeds the 99 %
   quantile of chi2_q for the best of the m candidates tried (theory.md 5.4 (i): 6.6 for q = 1 and one
   candidate; 9.5 for five: Sidak), lowers the BIC, and beats the luck a fit
   has on the misfit's measured roughness (roughness_allowance); it *explains* the data if its chi2
   after the fit is at the noise level (noise_level: the 99 % quantile, widened for the same
   correlation). Verdict: the best candidate if it is significant and explains the data (with a caution
   when it leaves one observable's diagonal chi2 worse than the base's by more than that threshold:
   worsened, trade, theory.md 5.4 (v)); else none,
   saying whether the base model fits at the noise level or fails with no candidate explaining it,
   and, when it fails, whether the model's own numerical uncertainty is comparable with the misfit
   (numerical_dominance: then the spacing that would settle it is named).
   A best candidate fitted at the edge of its searched range is said to be (search_edge: the misfit asks
   for more of it than the range allows, the sign of a stand-in); no verdict changes by it.
"""

from __future__ import annotations

from .evidence import Thresholds, decide, evidence, noise_level, numerical_dominance, thresholds
from .fitting import Fit, Objective
from .numerical import NumericalError, numerical_error, probe_points, search_params
from .report import Diagnosis, ladder_comparisons, summary_lines, write_json
from .runner import diagnose
from .settings import LEVEL_RATIO, QUICK_SETTINGS, FitSettings

__all__ = [
    "LEVEL_RATIO",
    "QUICK_SETTINGS",
    "Diagnosis",
    "Fit",
    "FitSettings",
    "NumericalError",
    "Objective",
    "Thresholds",
    "decide",
    "diagnose",
    "evidence",
    "ladder_comparisons",
    "noise_level",
    "numerical_dominance",
    "numerical_error",
    "probe_points",
    "search_params",
    "summary_lines",
    "thresholds",
    "write_json",
]
