"""Shared fixtures."""
import pytest

from pysph2d.case import case_from_dict

from tests.helpers import incline_layer


@pytest.fixture
def layer_data():
    return incline_layer()


@pytest.fixture
def layer_case():
    return case_from_dict(incline_layer())


def pytest_addoption(parser):
    parser.addoption("--regen-baselines", action="store_true", default=False,
                     help="rewrite tests/regression/baselines.json from this run (regression baselines, "
                          "not verification: do it on purpose, after a deliberate change)")
    parser.addoption("--bench-save-baseline", action="store_true", default=False,
                     help="make bench: store this run as tests/benchmarks/baseline.json")
