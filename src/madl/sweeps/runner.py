"""A sweep from start to finish: plan (every point validated), skip what the store holds, solve the rest, record.

:func:`plan_sweep` turns a config, its ``--vary`` entries and the cases (link
model × criterion) into :class:`~madl.sweeps.jobs.PointTask` objects, before
anything is solved. :func:`run_sweep` opens the folder's store, adopts
orphaned point folders, submits the points the store does not hold (or holds
as failed, with ``retry_failed``) to an engine, and writes each result —
folder first, then its row — as it arrives, in this process only. A feasible
point with ``starts`` > 1 is K jobs (one per start), combined here when the
last arrives. Ctrl-C cancels what has not finished and keeps what has.

Warm starts: none. Every point starts as ``madl payload`` does (the touch
search from the default seed, the feasible NLP from the unbounded optimum at
the configured payload), so a point's result does not depend on which other
points ran, in which order, or on which worker: a rerun, a resumed run and a
serial run give the same numbers.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from madl.config.load import config_to_dict, load_config
from madl.config.schema import LinkModel, RobotConfig
from madl.errors import InputError
from madl.io.jsonio import jsonable, write_json
from madl.payload.result import Criterion
from madl.sweeps.jobs import Case, Job, PointOutcome, PointTask, SweepSettings, error_outcome, outcome_of_study, \
    point_key, run_job
from madl.sweeps.points import adopt_orphans, write_point_folder
from madl.sweeps.store import STORE_NAME, StoredPoint, SweepStore, export_csv
from madl.sweeps.vary import Vary, expand_points

__all__ = ["SweepDefinition", "SweepRow", "SweepResult", "Progress", "plan_sweep", "run_sweep", "load_sweep_rows",
           "SWEEP_JSON", "SWEEP_CSV"]

SWEEP_JSON = "sweep.json"
SWEEP_CSV = "sweep.csv"


@dataclass(frozen=True)
class SweepDefinition:
    """What a sweep is: the config's name, the varied paths and values, grid or zip, the cases, the settings."""

    config_name: str
    varies: tuple[Vary, ...]
    zip: bool
    cases: tuple[Case, ...]
    settings: SweepSettings
    modes: int | None = None

    @property
    def param_paths(self) -> list[str]:
        return [v.path for v in self.varies]

    def summary(self) -> dict:
        return jsonable({"config": self.config_name, "vary": {v.path: list(v.values) for v in self.varies},
                         "zip": self.zip, "cases": [{"link_model": c.link_model, "criterion": c.criterion}
                                                    for c in self.cases],
                         "settings": {**self.settings.key_data(), "compile": self.settings.compile},
                         "modes": self.modes})


@dataclass(frozen=True)
class SweepRow:
    """One point of a sweep as stored: its parameters, case, outcome and folder (SI units)."""

    index: int
    params: dict
    link_model: LinkModel
    criterion: Criterion
    state: str  # "done" (a bound, or m_max, set the MADL), "failed", or "pending" (not solved yet)
    status: str  # PayloadStatus value, "error" or "pending"
    madl_kg: float | None
    binding_actuator: str | None
    binding_time_s: float | None
    time_s: float | None
    message: str
    folder: Path | None
    key: str
    n_solved: int = 0

    @property
    def success(self) -> bool:
        return self.state == "done"

    @classmethod
    def of(cls, task: PointTask, row: StoredPoint | None, root: Path) -> "SweepRow":
        if row is None:
            return cls(task.index, task.params, task.case.link_model, task.case.criterion, "pending", "pending", None,
                       None, None, None, "not solved yet", None, task.key)
        return cls(task.index, task.params, task.case.link_model, task.case.criterion, row.state, row.status,
                   row.madl_kg, row.binding_actuator, row.binding_time_s, row.time_s, row.message,
                   None if row.folder is None else root / row.folder, task.key, row.n_solved)

    def summary(self) -> dict:
        return jsonable({"index": self.index, "params": self.params, "link_model": self.link_model,
                         "criterion": self.criterion, "state": self.state, "status": self.status,
                         "madl_kg": self.madl_kg, "binding_actuator": self.binding_actuator,
                         "binding_time_s": self.binding_time_s, "time_s": self.time_s, "message": self.message,
                         "folder": self.folder, "key": self.key, "n_solved": self.n_solved})


@dataclass(frozen=True)
class SweepResult:
    """A sweep's rows (grid order, then case order) and what this run did."""

    out: Path
    definition: SweepDefinition
    rows: tuple[SweepRow, ...]
    solved: int
    skipped: int
    adopted: int
    interrupted: bool
    wall_time_s: float
    engine: str
    figures: tuple[str, ...] = field(default=())
    lost: int = 0  # jobs whose worker died (or that were cancelled): not recorded, solved by the next run

    @property
    def success(self) -> bool:
        return not self.interrupted and all(r.success for r in self.rows)

    @property
    def failed(self) -> int:
        return sum(r.state == "failed" for r in self.rows)

    def summary(self) -> dict:
        return jsonable({"out_dir": self.out, "sweep": self.definition.summary(), "points": len(self.rows),
                         "done": sum(r.success for r in self.rows), "failed": self.failed,
                         "pending": sum(r.state == "pending" for r in self.rows), "solved_now": self.solved,
                         "skipped": self.skipped, "adopted": self.adopted, "lost": self.lost,
                         "interrupted": self.interrupted,
                         "wall_time_s": self.wall_time_s, "engine": self.engine, "figures": list(self.figures),
                         "rows": [r.summary() for r in self.rows]})


@dataclass
class Progress:
    """Counts for a progress display: points done, failed, running, and in this run's queue."""

    total: int
    done: int = 0
    failed: int = 0
    running: int = 0
    queued: int = 0
    last: SweepRow | None = None


def plan_sweep(config: RobotConfig | str, varies: list[Vary], cases: list[Case], *, zip: bool = False,
               settings: SweepSettings = SweepSettings(), modes: int | None = None
               ) -> tuple[SweepDefinition, list[PointTask]]:
    """Every point of the sweep, validated (ConfigError naming the path or value, before any work)."""
    from madl.payload.multistart import MAX_STARTS

    cfg = load_config(config) if isinstance(config, (str, Path)) else config
    if not cases:
        raise InputError("a sweep needs at least one link model and criterion")
    if not isinstance(settings.starts, int) or not 1 <= settings.starts <= MAX_STARTS:
        raise InputError(f"--starts {settings.starts}: must be a whole number in 1..{MAX_STARTS}")
    if settings.starts > 1 and not any(c.criterion is Criterion.FEASIBLE for c in cases):
        raise InputError(f"--starts {settings.starts}: only the feasible criterion has several starts")
    if modes is not None:
        data = config_to_dict(cfg)
        for link in data["arm"]["links"]:
            link["modes"] = modes
        from madl.config.load import parse_config

        cfg = parse_config(data)
    points = expand_points(cfg, list(varies), zip=zip)
    tasks = []
    for p in points:
        for case in cases:
            data = config_to_dict(p.config)
            data["link_model"] = case.link_model.value
            s = settings if case.criterion is Criterion.FEASIBLE else dataclasses.replace(settings, starts=1)
            tasks.append(PointTask(point_key(data, case, s), p.index, p.params, case, data, s))
    keys = [t.key for t in tasks]
    if len(set(keys)) != len(keys):
        raise InputError("--vary: two points of the sweep are the same problem (a value repeated?)")
    definition = SweepDefinition(cfg.name, tuple(varies), zip, tuple(cases), settings, modes)
    return definition, tasks


@contextlib.contextmanager
def _locked(folder: Path):
    """Only one client writes a sweep folder at a time (released by the OS when the client dies)."""
    fh = open(folder / ".sweep.lock", "w")
    try:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise InputError(f"{folder}: another madl sweep is writing this folder") from None
        yield
    finally:
        fh.close()


def _check_folder(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: is a file, not a folder")
    if out.is_dir() and any(out.iterdir()) and not (out / STORE_NAME).is_file():
        raise InputError(f"--out {out}: a non-empty folder that is not a sweep folder (no {STORE_NAME}); "
                         "give a new or empty folder, or the folder of the sweep to resume")
    out.mkdir(parents=True, exist_ok=True)


def load_sweep_rows(out: Path, tasks: list[PointTask]) -> list[SweepRow]:
    with SweepStore(out) as store:
        return [SweepRow.of(t, store.get(t.key), out) for t in tasks]


def _combine(task: PointTask, starts: list) -> PointOutcome:
    """A multi-start point: its K start outcomes into the point's outcome (the best of them, every maximum listed)."""
    from madl.payload.multistart import combine_starts
    from madl.payload.study import study_of_starts

    wall = sum(o.result.time_s for o in starts)
    return outcome_of_study(task, study_of_starts(task.spec(), combine_starts(starts)), wall)


def run_sweep(definition: SweepDefinition, tasks: list[PointTask], out: str | Path, *,
              engine_factory: Callable[[], object] | None = None, retry_failed: bool = False,
              progress: Callable[[Progress], None] | None = None, formats=("png",),
              figures: bool = True) -> SweepResult:
    """Solve the points the store of ``out`` does not hold yet, recording each as it arrives.

    ``engine_factory`` makes the engine (default: a LocalCluster of one worker
    per core); it is not called when nothing is left to solve. Returns the
    rows of every point of ``tasks``, finished now or earlier.
    """
    from madl.payload.multistart import feasible_starts
    from madl.sweeps.engine import dask_engine

    t0 = time.perf_counter()
    out = Path(out)
    _check_folder(out)
    with _locked(out), SweepStore(out) as store:
        adopted = adopt_orphans(out, store)
        store.set_meta("definition", definition.summary())
        write_json(out / SWEEP_JSON, {"sweep": definition.summary(), "points": _point_list(tasks)})
        todo = []
        for t in tasks:
            row = store.get(t.key)
            if row is None or (retry_failed and not row.done):
                todo.append(t)
        state = Progress(total=len(tasks))
        for t in tasks:
            row = store.get(t.key)
            if row is not None and t not in todo:
                state.done += row.done
                state.failed += not row.done
        state.queued = len(todo)
        skipped = len(tasks) - len(todo)
        solved, lost, interrupted, engine_text = 0, 0, False, "none (nothing to solve)"
        if progress:
            progress(state)
        if todo:
            engine = (engine_factory or dask_engine)()
            engine_text = engine.description
            handles: dict = {}
            partial: dict[str, list] = {}
            try:
                for t in todo:
                    if t.starts > 1:
                        for s in feasible_starts(float(t.config["payload"]["mass"]), t.starts):
                            handles[engine.submit(run_job, Job(t, s))] = (t, s)
                    else:
                        handles[engine.submit(run_job, Job(t))] = (t, None)
                jobs_left = len(handles)
                state.running = min(engine.n_workers, jobs_left)
                if progress:
                    progress(state)
                for h, value, exc in engine.results(list(handles)):
                    t, start = handles[h]
                    jobs_left -= 1
                    if exc is not None and engine.lost(exc):  # not the point's failure: left for the next run
                        lost += 1
                        partial.pop(t.key, None)
                        continue
                    if start is not None:
                        if exc is not None:
                            value = _failed_start(start, exc)
                        partial.setdefault(t.key, []).append(value)
                        if len(partial[t.key]) < t.starts:
                            state.running = min(engine.n_workers, jobs_left)
                            if progress:
                                progress(state)
                            continue
                        try:
                            outcome = _combine(t, partial.pop(t.key))
                        except Exception as err:  # a bug in combining: the point is failed, and says why
                            outcome = error_outcome(t, err)
                    else:
                        outcome = value if exc is None else error_outcome(t, exc)
                    old = store.get(t.key)
                    folder, fields = write_point_folder(out, t, outcome, 1 + (old.n_solved if old else 0))
                    row = store.record(**fields)
                    if old is not None and old.folder and old.folder != folder:
                        shutil.rmtree(out / old.folder, ignore_errors=True)
                    solved += 1
                    state.done += row.done
                    state.failed += not row.done
                    state.queued -= 1
                    state.running = min(engine.n_workers, jobs_left)
                    state.last = SweepRow.of(t, row, out)
                    if progress:
                        progress(state)
            except KeyboardInterrupt:
                interrupted = True
                engine.cancel(list(handles))
            finally:
                engine.close()
        rows = [SweepRow.of(t, store.get(t.key), out) for t in tasks]
        export_csv(out / SWEEP_CSV, [store.get(t.key) for t in tasks if store.get(t.key) is not None],
                   definition.param_paths)
    names: tuple[str, ...] = ()
    if figures:
        from madl.io.folders import write_figure
        from madl.plots.sweep import sweep_figures

        names = tuple(n for stem, fig in sweep_figures(definition, rows).items()
                      for n in write_figure(fig, out, stem, formats))
    result = SweepResult(out, definition, tuple(rows), solved, skipped, adopted, interrupted,
                         time.perf_counter() - t0, engine_text, names, lost)
    write_json(out / SWEEP_JSON, {**result.summary(), "points": _point_list(tasks)})
    return result


def _point_list(tasks: list[PointTask]) -> list[dict]:
    return jsonable([{"key": t.key, "index": t.index, "params": t.params, "link_model": t.case.link_model,
                      "criterion": t.case.criterion} for t in tasks])


def _failed_start(start, exc: BaseException):
    from madl.payload.multistart import StartOutcome
    from madl.payload.result import Criterion as C
    from madl.payload.result import PayloadResult, PayloadStatus, SearchMethod

    msg = f"start {start.index} raised {type(exc).__name__}: {exc}".splitlines()[0]
    return StartOutcome(start, None, "", PayloadResult(None, C.FEASIBLE, SearchMethod.NLP, 0.0, [], 0.0,
                                                       PayloadStatus.NLP_FAILED, msg))

