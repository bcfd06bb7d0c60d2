"""How hard a diagnosis fits: the model resolution, the evaluation budgets and the level ratio of the
approximation-error model."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

SigmaMap = dict[str, np.ndarray]  # observable kind -> numerical sigma per observation point, m


@dataclass(frozen=True)
class FitSettings:
    """How hard to fit: model resolution and evaluation budgets."""

    particle_spacing_m: float = 0.01
    base_evals: int = 24
    candidate_evals: int = 24
    probes: int = 4
    workers: int = 2
    numerical_points: str = "all"  # "all": nominal + each candidate's probe; "nominal": nominal only
    # levels i/2, i/4, ... of the Richardson limit at the nominal material: down to 0.625 mm at i = 1 cm, the
    # first level at which the flume's width is in its asymptotic range (docs/continuum.md section 8)
    continuum_levels: int = 4
    ensemble: int = 3  # lattices averaged per model evaluation (run_ensemble)
    # lattices at the finest level: it costs about 8 times the next one, and its lattice noise is the smallest
    finest_ensemble: int = 1
    refine_top: int = 2  # the best candidates get a second, finer local fit (theory.md 5.3 step 4)
    refine_evals: int = 16
    # the base and this many leading candidates are refitted under a guide correction at their own first-stage
    # point (numerical.point_error: the level i/4 there plus the nominal's gap from it to the limit), then
    # judged at the refitted point itself (numerical.continuum_at_point: the level i/8 there plus the
    # nominal's gap), with no run at i in the judged chi2; 0 switches it off (as does continuum_levels < 3)
    iterate_top: int = 3
    # the guide correction's shape along a candidate's parameters in that refit (numerical.point_error):
    # "probes", the probes' interpolated error shifted to the point's own error there (the default since
    # 2026-12-18: right on the ten sets of its check); "flat", the point's error held for every value (before:
    # the refit then followed the model at i alone and, on the other lab's bed slip, wandered to a ratio whose
    # judged chi2 was 74 above the truth's material's best, docs/continuum.md 22)
    guide_shape: str = "probes"
    # lattices of the judge level's runs at a fitted point: all five of compare.LATTICE_FACTORS (spacing factors
    # symmetric about 1, so the spacing's first-order error averages out); with three, the judged chi2 of one
    # point jumped by up to 56 between points 2.5 ms of gate opening time apart (docs/continuum.md section 12)
    judge_ensemble: int = 5
    # how a drop in chi2 is counted against its threshold (theory.md 5.4 (i)): "pooled", times one n_eff/n of
    # all the base residuals; "own", each observable's term times that observable's own n_eff/n (one pooled
    # factor over-counts a drop that lies in one strongly correlated observable; not adopted: on the second
    # draws it lost a right verdict, docs/continuum.md 19)
    drop_factors: str = "pooled"
    # a best candidate that explains the data but fits an observable worse than the base by more than the
    # threshold of a drop (evidence.trade): "veto", no explanation, and the verdict goes to the best candidate
    # without such a trade (adopted on the second draws, docs/continuum.md 19), where the fits are judged at
    # their own point (iterate_top > 0; without it, as --quick, a caution: the first stage's correction moves
    # an observable's misfit by more than the threshold); "caution", named with a caution
    trades: str = "veto"
    # where the runs execute: None for `workers` local processes, else a Dask scheduler address
    # ("local": a LocalCluster of `workers` processes started by the diagnosis); pysph2d.ensembles
    scheduler: str | None = None


DROP_FACTORS = ("pooled", "own")
GUIDE_SHAPES = ("probes", "flat")
TRADES = ("caution", "veto")
DEFAULT_SETTINGS = FitSettings()
# `--quick`, the tests, the quick report
QUICK_SETTINGS = FitSettings(
    base_evals=10,
    candidate_evals=12,
    probes=3,
    refine_top=1,
    refine_evals=8,
    continuum_levels=2,
    iterate_top=0,
    finest_ensemble=3,
)


LEVEL_RATIO = 2.0  # spacing ratio between the levels of the approximation-error model
TWO_LEVEL_ORDER = 1.0  # the order assumed when the limit comes from two levels (quick: i/4 and i/2), theory.md 3


def num_or_none(v: float) -> float | None:
    """v, or None when it is not finite (JSON has no inf or NaN)."""
    return v if math.isfinite(v) else None
