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
