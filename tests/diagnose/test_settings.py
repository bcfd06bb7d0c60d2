"""pysph2d.diagnose.settings: the quick settings against the defaults, and num_or_none."""

import dataclasses
import math

import numpy as np
import pytest

from pysph2d.compare import LATTICE_FACTORS
from pysph2d.diagnose.settings import DEFAULT_SETTINGS, LEVEL_RATIO, QUICK_SETTINGS, FitSettings, num_or_none

BUDGETS = ("base_evals", "candidate_evals", "probes", "refine_top", "refine_evals", "continuum_levels", "iterate_top")


def test_the_defaults_are_what_their_comments_say():
    """Levels down to 0.625 mm at i = 1 cm (1 cm / 2^4); all five lattice factors at the judge level;
    runs in local processes unless a scheduler is named."""
    assert DEFAULT_SETTINGS == FitSettings()
    d = FitSettings()
    assert d.particle_spacing_m / LEVEL_RATIO**d.continuum_levels == pytest.approx(0.000625, rel=1e-12)
    assert d.judge_ensemble == len(LATTICE_FACTORS) == 5
    assert d.scheduler is None and d.numerical_points == "all"
    assert d.iterate_top > 0 and d.continuum_levels >= 3  # the iterated error model is on


def test_quick_switches_the_iteration_off_and_cuts_budgets_not_resolution():
    """--quick: iterate_top = 0 (and continuum_levels < 3, which also switches it off); every budget at most
    the default's, most of them smaller; the model resolution and the judge's lattices unchanged."""
    q, d = QUICK_SETTINGS, FitSettings()
    assert q.iterate_top == 0 and q.continuum_levels < 3
    assert q.continuum_levels >= 2  # two finer levels still give a limit (TWO_LEVEL_ORDER)
    for name in BUDGETS:
        assert getattr(q, name) <= getattr(d, name), name
    assert sum(getattr(q, name) < getattr(d, name) for name in BUDGETS) >= 5
    for name in ("particle_spacing_m", "ensemble", "judge_ensemble", "workers", "numerical_points", "scheduler"):
        assert getattr(q, name) == getattr(d, name), name


def test_settings_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        QUICK_SETTINGS.iterate_top = 3  # type: ignore[misc]


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, float(np.float64("nan")), np.inf])
def test_num_or_none_drops_what_json_cannot_hold(value):
    assert num_or_none(value) is None


@pytest.mark.parametrize("value", [0.0, -2.5, 1e308, 5e-324, 7])
def test_num_or_none_keeps_finite_values(value):
    assert num_or_none(value) == value
