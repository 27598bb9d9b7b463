"""The bundled sweep studies of ``madl run``: the MADL against link flexibility, and against the manoeuvre time.

Each is a :func:`madl.sweeps.plan_sweep` of the paper's case 1; ``madl run
NAME`` solves it as ``madl sweep`` does (resumable, on a local Dask cluster).

* ``flexibility``: EI of both links log-spaced from 50 to 5000 N·m² (8
  points); the touch MADL for every link model, the feasible MADL for those
  asked (``--feasible``, rigid by default).
* ``payload-time``: tf from 1.2 to 4.0 s (8 points, 0.4 s apart), the same criteria.
"""

from __future__ import annotations

from madl.config.load import load_config
from madl.config.schema import LinkModel
from madl.payload.result import Criterion
from madl.sweeps.jobs import Case, SweepSettings
from madl.sweeps.runner import plan_sweep
from madl.sweeps.vary import parse_vary

__all__ = ["SWEEP_STUDIES", "plan_study"]

SWEEP_STUDIES = {
    "flexibility": ("paper-case1", "arm.links[*].EI=log:50:5000:8",
                    "case 1: touch and feasible MADL against the links' EI, 50..5000 N·m² log-spaced"),
    "payload-time": ("paper-case1", "task.tf=1.2:4.0:8", "case 1: touch and feasible MADL against tf, 1.2..4 s"),
}


def plan_study(name: str, link_models: list[LinkModel], feasible: list[LinkModel], *, modes: int | None = None,
               accuracy: float = 0.1, compile: bool = True):
    """The sweep definition and points of a bundled study (touch for every model, feasible for ``feasible``)."""
    config, vary, _ = SWEEP_STUDIES[name]
    cases = [Case(lm, Criterion.TOUCH) for lm in link_models]
    cases += [Case(lm, Criterion.FEASIBLE) for lm in feasible]
    return plan_sweep(load_config(config), [parse_vary(vary)], cases,
                      settings=SweepSettings(accuracy=accuracy, compile=compile), modes=modes)
