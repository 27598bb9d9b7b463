"""Design studies at scale: sweeps of config parameters and multi-start maximum payloads, on Dask.

The pieces, one concept a module: :mod:`~madl.sweeps.vary` (``--vary``
paths and values, grid or zip, validation), :mod:`~madl.sweeps.jobs` (the
point, its key, the plain function a worker runs), :mod:`~madl.sweeps.engine`
(this process or Dask distributed), :mod:`~madl.sweeps.store` (SQLite, one row
per point), :mod:`~madl.sweeps.points` (atomic point folders),
:mod:`~madl.sweeps.runner` (plan, skip, solve, record) and
:mod:`~madl.sweeps.api` (:func:`sweep`, :func:`run_starts`). docs/sweeps.md
is the user's guide.
"""

from madl.sweeps.api import run_starts, sweep
from madl.sweeps.engine import SchedulerError, SerialEngine, dask_engine
from madl.sweeps.jobs import Case, PointTask, SweepSettings, point_key, run_job
from madl.sweeps.runner import SweepDefinition, SweepResult, SweepRow, plan_sweep, run_sweep
from madl.sweeps.store import SweepStore
from madl.sweeps.vary import Vary, expand_points, parse_values, parse_vary

__all__ = ["sweep", "run_starts", "SchedulerError", "SerialEngine", "dask_engine", "Case", "PointTask",
           "SweepSettings", "point_key", "run_job", "SweepDefinition", "SweepResult", "SweepRow", "plan_sweep",
           "run_sweep", "SweepStore", "Vary", "expand_points", "parse_values", "parse_vary"]
