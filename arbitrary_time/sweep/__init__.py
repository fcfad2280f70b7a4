"""Sweeps: many runs over axes of the configuration, resumable, on local cores or Dask.

- :mod:`.spec`: the spec file (base configuration + axes) and its runs;
- :mod:`.runs`: run ids, the work function every executor calls, stored runs;
- :mod:`.executors`: this process, a local process pool, a Dask cluster;
- :mod:`.runner`: resume, execute, stop cleanly on a signal;
- :mod:`.summary`: ``summary.csv`` / Parquet and figures;
- :mod:`.certify`: ``atc-sim certify``, the settling-time claim over many random starts
  (shipped specs in ``specs/``).
"""

from .executors import DaskExecutor, PoolExecutor, SerialExecutor, make_executor
from .runner import SweepReport, SweepStopped, run_sweep
from .runs import RunOutcome, RunTask, execute_run, run_id
from .spec import SweepSpec, load_spec, parse_spec

__all__ = ["DaskExecutor", "PoolExecutor", "RunOutcome", "RunTask", "SerialExecutor",
           "SweepReport", "SweepSpec", "SweepStopped", "execute_run", "load_spec",
           "make_executor", "parse_spec", "run_id", "run_sweep"]
