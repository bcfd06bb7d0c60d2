"""Variance-based sensitivity: the Saltelli design on a scrambled Sobol sequence and the first-order and
total Sobol indices from it (Saltelli et al. 2010, Comput. Phys. Commun. 181: the first-order estimator
of their Table 2 (b), Jansen's for the total index (f)), with bootstrap confidence intervals.

Written here (scipy.stats.qmc and NumPy, ~60 lines) rather than taken from SALib: SALib would add pandas
and its own plotting stack as run-time dependencies for the two formulas below, and its samplers would
not share the sweep's own quasi-random design. tests/ensembles/test_sobol.py checks the estimator on
the Ishigami function against its exact indices (an analytical result, not this code's output)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import qmc


def saltelli_design(d: int, n: int, seed: int) -> np.ndarray:
    """The N (d + 2) points of the Saltelli design in the unit cube, as rows: A (n rows), B (n rows),
    then AB_1 ... AB_d (A with column i taken from B), n rows each. A and B are the two halves of one
    scrambled Sobol sequence of dimension 2d (n a power of 2 keeps its balance)."""
    base = qmc.Sobol(2 * d, scramble=True, seed=seed).random(n)
    a, b = base[:, :d], base[:, d:]
    blocks = [a, b]
    for i in range(d):
        ab = a.copy()
        ab[:, i] = b[:, i]
        blocks.append(ab)
    return np.vstack(blocks)


@dataclass(frozen=True)
class Indices:
    """First-order and total indices per input, with their 95 % bootstrap intervals; `used` of the n
    groups (A, B, AB_i rows of one base point) had every run finite."""

    first: np.ndarray
    total: np.ndarray
    first_ci: np.ndarray  # (d, 2)
    total_ci: np.ndarray  # (d, 2)
    used: int


def _estimate(fa: np.ndarray, fb: np.ndarray, fab: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """S_i = mean(f_B (f_AB_i - f_A)) / V and ST_i = mean((f_A - f_AB_i)^2) / (2 V), V the variance of
    f over A and B together; fab is (n, d). f is first centred on its mean over A and B: the estimators
    are unchanged in expectation (E[f_AB_i - f_A] = 0) but the first-order one's variance grows with the
    squared mean (a run-out of 0.9 +- 0.05 m gave S1 intervals several units wide uncentred)."""
    both = np.concatenate([fa, fb])
    centre = np.mean(both)
    fa, fb, fab = fa - centre, fb - centre, fab - centre
    var = np.var(both)
    if not var > 0.0:
        nan = np.full(fab.shape[1], np.nan)
        return nan, nan
    first = np.mean(fb[:, None] * (fab - fa[:, None]), axis=0) / var
    total = 0.5 * np.mean((fa[:, None] - fab) ** 2, axis=0) / var
    return first, total


def sobol_indices(values: np.ndarray, d: int, bootstrap: int = 200, seed: int = 0) -> Indices:
    """The indices of one observable from its values over saltelli_design(d, n, .) (in that row order);
    a group with a non-finite value (a failed run) is left out of the estimate."""
    values = np.asarray(values, float)
    n = values.size // (d + 2)
    if n * (d + 2) != values.size:
        raise ValueError(f"{values.size} values are not N (d + 2) for d = {d}")
    groups = values.reshape(d + 2, n).T  # row k: f_A, f_B, f_AB_1 .. f_AB_d of base point k
    groups = groups[np.all(np.isfinite(groups), axis=1)]
    if len(groups) < 2:
        nan = np.full(d, np.nan)
        return Indices(nan, nan, np.full((d, 2), np.nan), np.full((d, 2), np.nan), len(groups))
    fa, fb, fab = groups[:, 0], groups[:, 1], groups[:, 2:]
    first, total = _estimate(fa, fb, fab)
    rng = np.random.default_rng(seed)
    draws = [_estimate(fa[k], fb[k], fab[k]) for k in rng.integers(0, len(groups), (bootstrap, len(groups)))]
    boot_first = np.array([f for f, _ in draws])
    boot_total = np.array([t for _, t in draws])
    return Indices(first, total, _interval(boot_first), _interval(boot_total), len(groups))


def _interval(draws: np.ndarray) -> np.ndarray:
    """The 95 % percentile interval of bootstrap draws (draws x d) -> (d, 2)."""
    return np.asarray(np.nanpercentile(draws, [2.5, 97.5], axis=0)).T
