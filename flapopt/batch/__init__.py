"""Batch optimisation runs and design-trade studies.

``flapopt.batch`` consumes the rest of the library (it solves problems built from it and
stores their results); no lower layer imports it.  Submodules, one concept each:

:mod:`~flapopt.batch.spec`
    TOML batch specs, sweep expansion and stable case hashes.
:mod:`~flapopt.batch.problem`
    Problem references and the problem protocol.
:mod:`~flapopt.batch.worker`
    Solver sandbox processes (build once, solve many; time limits; crash isolation).
:mod:`~flapopt.batch.backends`
    Local process pool and Dask distributed backends.
:mod:`~flapopt.batch.runner`
    The coordinator: validation of every case, leases, resume, retries, progress, summary.
:mod:`~flapopt.batch.store`
    The SQLite results store (identity checks, leases for several runners) and its export.
:mod:`~flapopt.batch.trade`
    Continuation sweeps and epsilon-constraint Pareto fronts.
:mod:`~flapopt.plotting.batch`
    Plots from a store.

See ``docs/batch.md``.
"""

from __future__ import annotations

from flapopt.batch.runner import BatchFault, BatchSummary, format_summary, plan, prepare, run_batch
from flapopt.batch.spec import BatchSpec, Case, load_spec, parse_spec
from flapopt.batch.store import ResultsStore, StoreError, load_results

__all__ = ["BatchFault", "BatchSpec", "BatchSummary", "Case", "ResultsStore", "StoreError", "format_summary",
           "load_results", "load_spec", "parse_spec", "plan", "prepare", "run_batch"]
