"""The unit of work of a sweep: one point (a config, a link model, a criterion), and the function that solves it.

:func:`run_job` is a plain function of a picklable :class:`Job`; the engines
(:mod:`madl.sweeps.engine`) only call it, in this process or on a Dask worker.
It rebuilds the model and the spec from the job's config, so nothing
compiled crosses a process boundary (the compiled functions come from the
worker's cache, ``$MADL_CACHE_DIR``).

A point's key (:func:`point_key`) is the SHA-256 of the config as solved, the
link model, the criterion and the solver settings; the store skips a point
whose key it holds. ``compile`` is not part of it (it changes how f is
evaluated, not the problem).
"""

from __future__ import annotations

import hashlib
import json
import os
import socket
import time
from dataclasses import dataclass, field

from madl.config.schema import LinkModel
from madl.errors import MadlError
from madl.io.jsonio import jsonable
from madl.ocp.method import Method
from madl.payload.multistart import FeasibleStart, StartOutcome
from madl.payload.result import Attempt, Criterion, SearchMethod

__all__ = ["SweepSettings", "Case", "PointTask", "Job", "PointOutcome", "point_key", "run_job", "outcome_of_study",
           "worker_name"]


@dataclass(frozen=True)
class SweepSettings:
    """How every point of a sweep is searched (the arguments of :func:`madl.payload.study.find_madl`)."""

    method: Method = Method.INDIRECT
    search: SearchMethod = SearchMethod.BISECTION
    m_min: float = 0.5
    step: float = 1.0
    accuracy: float = 0.1
    m_max: float = 200.0
    max_jump: float | None = None
    starts: int = 1
    compile: bool = True

    def key_data(self) -> dict:
        """Everything that changes the answer (not ``compile``)."""
        return jsonable({"method": self.method, "search": self.search, "m_min": self.m_min, "step": self.step,
                         "accuracy_kg": self.accuracy, "m_max": self.m_max, "max_jump": self.max_jump,
                         "starts": self.starts})


@dataclass(frozen=True)
class Case:
    """A link model and a criterion: what is solved at each point of the grid."""

    link_model: LinkModel
    criterion: Criterion

    @property
    def label(self) -> str:
        return f"{self.criterion.value}-{self.link_model.value}"


def point_key(config: dict, case: Case, settings: SweepSettings) -> str:
    """SHA-256 (hex) of the config as solved, the case and the settings, as canonical JSON."""
    data = {"config": config, "link_model": case.link_model.value, "criterion": case.criterion.value,
            "settings": settings.key_data()}
    text = json.dumps(jsonable(data), sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


@dataclass(frozen=True)
class PointTask:
    """One point to solve: its key, grid index, varied parameters, case, config (as solved) and settings."""

    key: str
    index: int
    params: dict
    case: Case
    config: dict
    settings: SweepSettings

    @property
    def starts(self) -> int:
        return self.settings.starts if self.case.criterion is Criterion.FEASIBLE else 1

    def spec(self):
        """The problem of this point (bounds not imposed, as ``madl payload`` builds it)."""
        from madl.config.load import parse_config
        from madl.model.model import build_model
        from madl.ocp.problem import build_spec

        return build_spec(build_model(parse_config(self.config), self.case.link_model), impose_bounds=False)


@dataclass(frozen=True)
class Job:
    """What a worker runs: a whole point, or one start of a point's feasible multi-start."""

    task: PointTask
    start: FeasibleStart | None = None


@dataclass(frozen=True)
class PointOutcome:
    """A point's result as it reaches the client: the study's summary, its attempts and the trajectory at the MADL.

    ``status`` is the search's :class:`~madl.payload.result.PayloadStatus` value, or ``"error"`` when
    the point raised (``message`` says what); ``success`` only for a bound (or m_max).
    """

    key: str
    success: bool
    status: str
    message: str
    summary: dict
    attempts: tuple = ()
    trajectory: object = field(default=None, repr=False)
    time_s: float = 0.0
    worker: str = ""


def worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def outcome_of_study(task: PointTask, study, wall_s: float) -> PointOutcome:
    """The outcome of a finished :class:`~madl.payload.study.PayloadStudy` (attempts kept without their trajectories)."""
    import dataclasses

    res = study.result
    attempts = tuple(dataclasses.replace(a, trajectory=None) for a in res.attempts)
    return PointOutcome(task.key, res.success, res.status.value, res.message, study.summary(), attempts,
                        res.trajectory, wall_s, worker_name())


def error_outcome(task: PointTask, exc: BaseException, wall_s: float = 0.0) -> PointOutcome:
    message = f"{type(exc).__name__}: {exc}".splitlines()[0] if str(exc) else type(exc).__name__
    return PointOutcome(task.key, False, "error", message, {"status": "error", "message": message}, (), None, wall_s,
                        worker_name())


def run_job(job: Job) -> PointOutcome | StartOutcome:
    """Solve a job: the whole point (a :class:`PointOutcome`) or one feasible start (a StartOutcome).

    A madl error of the point (a bad input found late, a solver refusing the
    problem) is a failed outcome with status ``error``; anything else raises
    (a bug: the engine reports it, and the point is stored as failed).
    """
    from madl.payload.multistart import solve_start
    from madl.payload.study import find_madl

    task, s = job.task, job.task.settings
    t0 = time.perf_counter()
    try:
        spec = task.spec()
        if job.start is not None:
            return solve_start(spec, job.start, compile=s.compile, m_max=s.m_max)
        study = find_madl(spec, task.case.criterion, search=s.search, method=s.method, m_min=s.m_min, step=s.step,
                          e=s.accuracy, m_max=s.m_max, max_jump=s.max_jump, compile=s.compile, starts=task.starts)
    except MadlError as exc:
        if job.start is not None:
            raise
        return error_outcome(task, exc, time.perf_counter() - t0)
    return outcome_of_study(task, study, time.perf_counter() - t0)


def attempts_of(outcome: PointOutcome) -> list[Attempt]:
    return list(outcome.attempts)
