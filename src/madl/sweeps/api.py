"""The Python entry points: :func:`sweep` (``madl sweep``), :func:`run_starts` (``madl payload --starts K``) and
:func:`run_extremals` (``madl payload --compare-extremals``)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping

from madl.config.schema import LinkModel, RobotConfig
from madl.errors import InputError, MadlError
from madl.ocp.method import Method
from madl.payload.result import Criterion, SearchMethod
from madl.sweeps.jobs import Case, Job, PointTask, SweepSettings, run_job
from madl.sweeps.runner import Progress, SweepResult, plan_sweep, run_sweep
from madl.sweeps.vary import Vary, parse_path, parse_values

__all__ = ["sweep", "run_starts", "run_extremals", "make_engine", "ExtremalJob", "search_extremal"]


def make_engine(scheduler: str | None = None, workers: int | None = None, serial: bool = False):
    """An engine factory: this process (``serial``), an existing Dask cluster, or a LocalCluster."""
    from madl.sweeps.engine import SerialEngine, dask_engine

    if serial:
        if scheduler is not None:
            raise InputError("serial = True and a scheduler: choose one")
        return SerialEngine
    return lambda: dask_engine(scheduler, workers)


def _varies(vary) -> list[Vary]:
    if isinstance(vary, Mapping):
        items = list(vary.items())
    else:
        items = list(vary)
    out = []
    for item in items:
        if isinstance(item, Vary):
            out.append(item)
            continue
        path, values = item
        parse_path(path)
        if isinstance(values, str):
            out.append(Vary(path, parse_values(values, f"{path}={values}")))
        else:
            vals = tuple(float(v) if hasattr(v, "dtype") else v for v in values)
            if not vals:
                raise InputError(f"vary {path}: no values")
            out.append(Vary(path, vals))
    return out


def sweep(
    config: RobotConfig | str | Path,
    vary: Mapping[str, object] | list,
    *,
    out: str | Path,
    link_models=(LinkModel.RIGID,),
    criteria=(Criterion.TOUCH,),
    zip: bool = False,
    modes: int | None = None,
    starts: int = 1,
    accuracy: float = 0.1,
    m_min: float = 0.5,
    step: float = 1.0,
    m_max: float = 200.0,
    search: SearchMethod = SearchMethod.BISECTION,
    method: Method = Method.INDIRECT,
    max_jump: float | None = None,
    compile: bool = True,
    workers: int | None = None,
    scheduler: str | None = None,
    serial: bool = False,
    retry_failed: bool = False,
    figures: bool = True,
    formats=("png",),
    progress: Callable[[Progress], None] | None = None,
) -> SweepResult:
    """The MADL at every point of a grid (or zip) of config values, for each link model and criterion.

    Parameters
    ----------
    config
        A RobotConfig, a config file or a bundled example name.
    vary
        ``{path: values}``: a dotted config path (``"arm.links[*].EI"``, ``"task.tf"``) and a list of
        values or a string ``"a,b,c"``, ``"a:b:n"`` or ``"log:a:b:n"`` (see :mod:`madl.sweeps.vary`).
    out
        The sweep folder: ``sweep.sqlite`` (the store), ``sweep.csv``, ``sweep.json``, the figures and
        ``points/<name>/`` per point. Points already in its store are not solved again.
    link_models, criteria
        Every point is solved for each link model and each criterion (LinkModel / Criterion or their values).
    starts
        Feasible criterion: this many starts of the NLP per point (jobs of their own on the cluster).
    workers, scheduler, serial
        A LocalCluster of ``workers`` processes (default: one per core), an existing Dask scheduler
        (``"tcp://host:8786"``), or this process alone (``serial=True``).
    retry_failed
        Solve again the points the store holds as failed.

    Returns
    -------
    SweepResult
        ``rows``: one :class:`~madl.sweeps.runner.SweepRow` per point and case (status, MADL [kg],
        binding actuator and time [s], criterion, the point's parameters, its folder).

    Raises
    ------
    ConfigError
        A bad path or value (before anything is solved).
    SchedulerError
        The scheduler does not answer.
    """
    cases = [Case(LinkModel(lm), Criterion(c)) for c in criteria for lm in link_models]
    settings = SweepSettings(method=Method(method), search=SearchMethod(search), m_min=m_min, step=step,
                             accuracy=accuracy, m_max=m_max, max_jump=max_jump, starts=starts, compile=compile)
    definition, tasks = plan_sweep(config, _varies(vary), cases, zip=zip, settings=settings, modes=modes)
    return run_sweep(definition, tasks, out, engine_factory=make_engine(scheduler, workers, serial),
                     retry_failed=retry_failed, progress=progress, formats=formats, figures=figures)


def run_starts(config: dict, link_model: LinkModel, starts: int, engine, *, m_max: float = 200.0,
               compile: bool = True, progress: Callable[[str], None] | None = None):
    """``starts`` starts of the feasible NLP of one config, as jobs on ``engine``; the PayloadStudy of the best.

    ``config`` is the config mapping as solved (its payload is where each NLP starts).
    """
    from madl.payload.multistart import combine_starts, feasible_starts
    from madl.payload.study import study_of_starts
    from madl.sweeps.runner import _failed_start

    settings = SweepSettings(starts=starts, m_max=m_max, compile=compile)
    task = PointTask("", 0, {}, Case(link_model, Criterion.FEASIBLE), config, settings)
    spec = task.spec()  # built here first: a bad config fails before any job is sent
    handles = {engine.submit(run_job, Job(task, s)): s for s in feasible_starts(float(spec.payload[0]), starts)}
    outcomes = []
    try:
        for h, value, exc in engine.results(list(handles)):
            outcomes.append(_failed_start(handles[h], exc) if exc is not None else value)
            if progress:
                o = outcomes[-1]
                progress(f"feasible: {len(outcomes)} of {starts} starts done; start {o.start.index}: "
                         + (f"{o.payload_kg:.4g} kg" if o.payload_kg is not None else o.result.status.value))
    except KeyboardInterrupt:
        engine.cancel(list(handles))
        raise
    return study_of_starts(spec, combine_starts(outcomes))


@dataclass(frozen=True)
class ExtremalJob:
    """One of the two touch searches of ``madl payload --compare-extremals``, as a worker runs it: the config as
    solved, the link model, the side of the fold to switch at (None: the extremal the first solve lands on), and
    :func:`~madl.payload.study.find_madl`'s other arguments."""

    config: dict
    link_model: LinkModel
    side: object = None  # madl.payload.switch.FoldSide, or None
    search: dict = field(default_factory=dict)

    def spec(self):
        from madl.config.load import parse_config
        from madl.model.model import build_model
        from madl.ocp.problem import build_spec

        return build_spec(build_model(parse_config(self.config), self.link_model), impose_bounds=False)


def search_extremal(job: ExtremalJob):
    """The touch search of ``job`` (a worker's job): its PayloadResult, every attempt with its trajectory (the
    comparison continues each extremal from them). A switch that reaches no other extremal raises its
    :class:`~madl.payload.switch.SwitchError`, which the client turns into the comparison's reason."""
    from madl.payload.study import find_madl

    return find_madl(job.spec(), Criterion.TOUCH, switch_at_fold=job.side, **job.search).result


def run_extremals(config: dict, link_model: LinkModel, side, engine, *, progress: Callable[[str], None] | None = None,
                  **search):
    """``madl payload --compare-extremals``: the searches on the start's extremal and across its fold on ``side``
    as two jobs on ``engine`` (at the same time where it has two workers), then each extremal solved here where the
    other's verdict is decided (:func:`madl.payload.study.compare_searches`); the PayloadStudy.

    ``config`` is the config mapping as solved; ``search`` holds :func:`~madl.payload.study.find_madl`'s touch
    arguments (m_min, step, e, m_max, search, max_jump, past_failures, compile, intervals, seed, arclength_steps,
    arclength_budget_s). The switched search solves the first payload itself (the two run apart), one solve more
    than in one process.
    """
    import time

    from madl.ocp.solve import options_for
    from madl.payload.extremals import Side
    from madl.payload.study import check_switch, compare_searches
    from madl.payload.switch import SwitchError

    check_switch(Criterion.TOUCH, search.get("method", Method.INDIRECT), side, True)
    say = progress or (lambda text: None)
    started = time.perf_counter()
    jobs = {Side.START: ExtremalJob(config, link_model, None, dict(search)),
            Side.OTHER: ExtremalJob(config, link_model, side, dict(search))}
    spec = jobs[Side.START].spec()  # built here first: a bad config fails before any job is sent
    handles = {engine.submit(search_extremal, job): k for k, job in jobs.items()}
    found, why = {}, ""
    name = {Side.START: "on the extremal the first solve lands on", Side.OTHER: "across the fold"}
    try:
        for h, value, exc in engine.results(list(handles)):
            k = handles[h]
            if exc is not None and not (k is Side.OTHER and isinstance(exc, SwitchError)):
                engine.cancel(list(handles))
                if isinstance(exc, MadlError):
                    raise exc
                what = ("its worker died or the job was cancelled" if engine.lost(exc)
                        else "it raised an error that is not madl's (a bug: please report it)")
                text = f"{type(exc).__name__}: {exc}".splitlines()[0]
                raise MadlError(f"compare_extremals: the touch search {name[k]} did not finish on {engine.description}: "
                                f"{what} ({text})") from exc
            found[k] = value
            why = str(exc) if exc is not None else why
            say(f"touch: the search {name[k]} is done" + ("" if value is None else f": {value.status.value}"))
    except KeyboardInterrupt:
        engine.cancel(list(handles))
        raise
    except MadlError:
        raise
    except Exception as exc:  # the engine itself failed (a lost connection to the scheduler)
        engine.cancel(list(handles))
        text = f"{type(exc).__name__}: {exc}".splitlines()[0]
        raise MadlError(f"compare_extremals: the touch searches did not finish on {engine.description}: the engine "
                        f"failed ({text})") from exc
    for k in Side:
        if k not in found:  # a job the engine dropped (cancelled, e.g. by a scheduler's restart)
            raise MadlError(f"compare_extremals: the touch search {name[k]} did not finish on {engine.description}: "
                            f"its job was cancelled")
    seeded = {} if search.get("seed") is None else {"seed": search["seed"]}
    options = options_for(Method.INDIRECT, compile=search.get("compile", True), intervals=search.get("intervals"),
                          **seeded)
    limits = {k: search[k] for k in ("arclength_steps", "arclength_budget_s") if search.get(k) is not None}
    return compare_searches(spec, found[Side.START], found[Side.OTHER], why, solve_options=options, limits=limits,
                            progress=say, started_s=started)
