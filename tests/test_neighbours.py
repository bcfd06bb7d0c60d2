"""Cell-linked neighbour search against a k-d tree, with and without periodic axes."""

import subprocess
import sys
import textwrap

import numpy as np
import pytest
from scipy.spatial import cKDTree

from pysph2d import core
from pysph2d.core import Periodic


@pytest.mark.parametrize("periodic", [False, True])
def test_counts_match_kdtree(periodic):
    rng = np.random.default_rng(3)
    n, lx, ly, radius = 2000, 1.0, 0.3, 0.045
    x, y = rng.uniform(0, lx, n), rng.uniform(0, ly, n)
    plx, ply = (lx, ly) if periodic else (0.0, 0.0)
    counts, ierr = core.neighbour_counts(x=x, y=y, radius=radius, periodic=Periodic(lx=plx, ly=ply))
    assert ierr == 0
    tree = cKDTree(np.column_stack([x, y]), boxsize=[lx, ly] if periodic else None)
    expected = np.array([len(v) for v in tree.query_ball_point(np.column_stack([x, y]), radius * (1 - 1e-12))])
    assert np.array_equal(counts, expected)


def test_short_periodic_axis_with_two_cells():
    rng = np.random.default_rng(4)
    x, y = rng.uniform(0, 1, 500), rng.uniform(0, 0.1, 500)
    counts, ierr = core.neighbour_counts(x=x, y=y, radius=0.05, periodic=Periodic(ly=0.1))
    pts = np.column_stack([x, y])
    tree = cKDTree(pts, boxsize=[1e6, 0.1])
    expected = np.array([len(v) for v in tree.query_ball_point(pts, 0.05 * (1 - 1e-12))])
    assert ierr == 0 and np.array_equal(counts, expected)


def test_periodic_length_below_twice_radius_is_refused():
    _, ierr = core.neighbour_counts(x=np.zeros(3), y=np.zeros(3), radius=0.1, periodic=Periodic(lx=0.15))
    assert ierr == 1


def test_sparse_wide_set_keeps_cell_count_bounded():
    # two clusters 1 km apart: the grid grows its cells instead of allocating ~1e10 cells
    x = np.concatenate([np.zeros(10), np.full(10, 1000.0)]) + np.arange(20) * 1e-3
    counts, ierr = core.neighbour_counts(x=x, y=np.zeros(20), radius=0.0015, periodic=Periodic())
    assert ierr == 0 and counts.min() >= 2


@pytest.mark.parametrize(
    "x, radius, expected",
    [
        ([0.0, 0.0005, 3.0e6], 1e-3, [2, 2, 1]),  # a span of 3e9 cells: the count wrapped to -2^31 (a crash)
        ([0.0, 0.5, 1.0], 0.0, [0, 0, 0]),  # zero radius: cells of zero width never grew (a hang)
    ],
)
def test_degenerate_cell_counts_neither_crash_nor_hang(x, radius, expected):
    # in a child process: the old core wrote outside grid%start (SIGSEGV) or looped for ever
    code = textwrap.dedent(f"""
        import numpy as np
        from pysph2d import core
        c = core.neighbour_counts(x=np.array({x!r}), y=np.zeros(3), radius={radius!r}, periodic=core.Periodic())
        print(c.ierr, *c.counts)
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.split() == [str(v) for v in [0, *expected]]
