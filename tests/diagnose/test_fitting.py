"""pysph2d.diagnose.fitting: the lattice noise of a judged chi2 (judged_chi2_sd), the grid a candidate starts from."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pysph2d.compare import ModelRun
from pysph2d.diagnose import NumericalError
from pysph2d.measurements import SYNTHETIC_DIR, load_measurements


@pytest.fixture(scope="module", autouse=True)
def _one_thread(one_thread):
    """Many tiny runs: OpenMP threads only cost time here (conftest.one_thread)."""


def _tip_run(offset_m: float) -> ModelRun:
    """A run whose tip is a straight line shifted by offset_m (made here, not by a model)."""
    t = np.linspace(0.0, 2.5, 51)
    s = np.linspace(0.0, 1.2, 241)
    return ModelRun(t, 0.4 * t + offset_m, np.full_like(t, 0.2), np.zeros_like(t), s, np.zeros_like(s), 1.0)


def test_the_judged_chi2_lattice_noise_is_the_jackknife_over_its_runs():
    """Identical lattice runs give no lattice noise; runs whose tips differ (offsets made here, a zero gap to
    the limit) give the jackknife standard deviation sqrt((m-1)/m sum (c_k - mean c)^2) of the leave-one-out
    chi2 c_k (the formula checked here; the chi2 itself is compare's)."""
    from pysph2d.diagnose.fitting import judged_chi2_sd

    mset = load_measurements(SYNTHETIC_DIR / "control_none" / "measurements.toml")
    zero = _tip_run(0.0)
    gap = zero.minus(zero)
    num = NumericalError({}, gap=gap)
    assert judged_chi2_sd([zero] * 5, num, mset, {}) == 0.0
    offsets = np.array([0.0, 0.004, -0.003, 0.002, 0.006])
    runs = [_tip_run(float(e)) for e in offsets]
    sd = judged_chi2_sd(runs, num, mset, {})
    assert sd > 0.0
    from pysph2d.compare import best_t0, mean_run

    loo = np.array([best_t0(mean_run([r for j, r in enumerate(runs) if j != k]), mset, {})[1] for k in range(5)])
    assert sd == pytest.approx(math.sqrt(4 / 5 * np.sum((loo - loo.mean()) ** 2)), rel=1e-12)
    assert judged_chi2_sd(runs[:1], num, mset, {}) == 0.0  # one lattice: no spread to measure


def test_a_signed_parameter_is_fitted_from_the_better_side(monkeypatch):
    """fit_candidate's grid covers both sides of a signed parameter's off (quadratically spaced towards each
    bound) and starts the local fit from the best point with a bracket of its neighbours in value order; a
    truth on the side away from the probe is found. Before, the grid ran towards the probe's bound only."""
    from pysph2d.diagnose import fitting
    from pysph2d.diagnose.settings import QUICK_SETTINGS
    from pysph2d.effects import Param

    seen: list[float] = []

    class Fake:
        params = (Param("beta_deg", "deg", -5.0, 5.0, 0.0, probe=1.0),)
        unc = (0.1,)
        evaluations = 0
        best_null = None

        def __init__(self, *args, **kwargs):
            pass

        def __call__(self, x):
            seen.append(x[2])
            return (x[0] - 1.0) ** 2 + (x[2] + 1.3) ** 2  # truth beta = -1.3 deg

        def fit(self, x0, evals, key, bracket):
            return (x0, bracket)

    monkeypatch.setattr(fitting, "Objective", Fake)
    (x0, bracket), _ = fitting.fit_candidate(None, None, None, "any", QUICK_SETTINGS)
    k = QUICK_SETTINGS.probes
    side = [5.0 * (j / k) ** 2 for j in range(1, k + 1)]
    assert sorted(set(seen)) == sorted([-s for s in side] + side)  # both sides, off itself not evaluated
    assert x0[2] == pytest.approx(-5.0 / k**2) and x0[0] == 1.0  # -0.556 of -0.556, -2.22, -5: nearest -1.3
    assert bracket == pytest.approx((-4.0 * 5.0 / k**2, 0.0))


@pytest.mark.parametrize("lower", [0.0, -5.0])
def test_a_signed_parameter_keeps_the_local_fit_of_a_one_sided_one(monkeypatch, lower):
    """The other side's grid runs come on top of candidate_evals: the local fit after the grid gets as many
    runs for a signed parameter as for a one-sided one. They were counted against it, so at the default
    settings (24 runs, 4 probes x 3 yield factors a side) a signed candidate's local fit got none."""
    from pysph2d.diagnose import fitting
    from pysph2d.diagnose.settings import DEFAULT_SETTINGS
    from pysph2d.effects import Param

    got: list[int] = []

    class Counting:
        params = (Param("beta_deg", "deg", lower, 5.0, 0.0, probe=1.0),)
        unc = (0.1,)
        best_null = None

        def __init__(self, *args, **kwargs):
            self.evaluations = 0

        def __call__(self, x):
            self.evaluations += 1
            return (x[2] - 0.7) ** 2

        def fit(self, x0, evals, key, bracket):
            got.append(evals)
            return x0

    monkeypatch.setattr(fitting, "Objective", Counting)
    fitting.fit_candidate(None, None, None, "any", DEFAULT_SETTINGS)
    assert got == [DEFAULT_SETTINGS.candidate_evals - 3 * DEFAULT_SETTINGS.probes]
