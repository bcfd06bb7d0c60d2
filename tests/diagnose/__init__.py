"""Tests of pysph2d.diagnose, one module per module of the subpackage."""
