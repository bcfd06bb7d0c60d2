"""Ensembles: many runs of the model, on this machine or on a Dask cluster.

executor (where tasks run: local processes or Dask distributed, results in submission order, failed
tasks recorded), sobol (the Saltelli design and the Sobol indices), sweep (`pysph2d sweep`: a case
over sampled inputs), maps (the per-cell reduction of an ensemble's maps). The diagnosis
(pysph2d.diagnose.pool) and the repeat trials run on the same executor.
"""

from __future__ import annotations

from .executor import SCHEDULER_ENV, Ensemble, Outcome, ensemble, open_ensemble, scheduler_address

__all__ = ["SCHEDULER_ENV", "Ensemble", "Outcome", "ensemble", "open_ensemble", "scheduler_address"]
