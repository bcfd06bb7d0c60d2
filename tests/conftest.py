"""Shared fixtures."""

import os

import pytest

from pysph2d import core
from pysph2d.case import case_from_dict
from tests.helpers import incline_layer

# the disk cache of runs (pysph2d.runcache) stays off in the tests, worker processes included: a test
# must run what it checks; tests/test_runcache.py switches it on in a folder of its own
os.environ["PYSPH2D_CACHE"] = "0"


@pytest.fixture(autouse=True)
def _thread_state_restored():
    """Whatever a test does to the core's thread count (diagnose() and the CLI commands call
    core.single_thread, process-wide on purpose), the next test starts from the same state:
    tests/test_threads.py needs the default thread count, which a leak had made it skip."""
    count, env = core.openmp_threads(), os.environ.get("OMP_NUM_THREADS")
    yield
    core.restore_threads(count, env)


@pytest.fixture(scope="module")
def one_thread():
    """One OpenMP thread for a module of many small runs (threads only cost time there), given
    back at the module's end."""
    with core.threads_limited(1):
        yield


@pytest.fixture
def layer_data():
    return incline_layer()


@pytest.fixture
def layer_case():
    return case_from_dict(incline_layer())


def pytest_addoption(parser):
    parser.addoption(
        "--regen-baselines",
        action="store_true",
        default=False,
        help="rewrite tests/regression/baselines.json from this run (regression baselines, "
        "not verification: do it on purpose, after a deliberate change)",
    )
    parser.addoption(
        "--bench-save-baseline",
        action="store_true",
        default=False,
        help="make bench: store this run as tests/benchmarks/baseline.json",
    )
