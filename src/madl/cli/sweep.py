"""``madl sweep``: the body of the command, its progress bar and its table; ``madl show`` of a sweep folder.

Usage errors — a bad ``--vary`` path or value, a point the config schema
rejects, ``--starts 0`` — are one line on stderr and exit 2, before anything
is solved or written; an unreachable ``--scheduler`` is one line and exit 1,
before any solve. Ctrl-C cancels the pending points and keeps the finished
ones (exit 130); the same command resumes.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import List, Optional

import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn, \
    TimeRemainingColumn
from rich.table import Table
from rich.text import Text

from madl.cli.common import CompileOption, FigureFormatOption, JsonOption, ModesOption, TouchSearch, err, fail, \
    figure_formats, out, parse_link_models, say, say_error
from madl.errors import ConfigError, MadlError
from madl.io.jsonio import dumps
from madl.ocp.method import Method
from madl.payload.result import Criterion

__all__ = ["sweep_command", "sweep_table", "show_sweep", "is_sweep_folder", "usage_error", "parse_criteria",
           "check_starts"]


def usage_error(text: str) -> None:
    """One line on stderr, exit 2."""
    say_error(text)
    raise typer.Exit(code=2)


def parse_criteria(text: str) -> list[Criterion]:
    out_ = []
    for part in text.split(","):
        try:
            out_.append(Criterion(part.strip().lower()))
        except ValueError:
            usage_error(f"--criterion {part.strip()!r}: must be touch or feasible (or both, comma-separated)")
    return list(dict.fromkeys(out_))


def check_starts(starts: int, criteria) -> None:
    from madl.payload.multistart import MAX_STARTS

    if not 1 <= starts <= MAX_STARTS:
        usage_error(f"--starts {starts}: must be a whole number in 1..{MAX_STARTS}")
    if starts > 1 and Criterion.FEASIBLE not in criteria:
        usage_error(f"--starts {starts}: only the feasible criterion has several starts (add --criterion feasible)")


def _fmt(v, spec=".4g") -> str:
    return "—" if v is None else format(v, spec)


def _param(v) -> str:
    return f"{v:.6g}" if isinstance(v, float) else str(v)


def sweep_table(rows: list[dict], paths: list[str], title: str) -> Table:
    """The sweep's rows (as in sweep.json) as a Rich table."""
    table = Table("#", *paths, "links", "criterion", "MADL [kg]", "binding", "status", "time [s]", title=title)
    for r in rows:
        binding = "—" if not r.get("binding_actuator") else \
            f"{r['binding_actuator']} @ {_fmt(r.get('binding_time_s'), '.3f')} s"
        table.add_row(str(r["index"]), *[_param(r["params"].get(p)) for p in paths], r["link_model"], r["criterion"],
                      _fmt(r.get("madl_kg")), binding, Text(r["status"] if r["state"] != "failed" else
                                                            f"{r['status']} (failed)"), _fmt(r.get("time_s"), ".1f"))
    return table


class _Bar:
    """The Rich progress bar of a sweep: done / failed / running counts and an ETA over this run's points."""

    def __init__(self):
        self.progress = Progress(SpinnerColumn(), TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                 TextColumn("done {task.fields[done]} · failed {task.fields[failed]} · running "
                                            "{task.fields[running]}"), TimeElapsedColumn(), TextColumn("ETA"),
                                 TimeRemainingColumn(), console=err, transient=False)
        self.task = None
        self.queued0 = None

    def __enter__(self):
        self.progress.__enter__()
        return self

    def __exit__(self, *exc):
        self.progress.__exit__(*exc)

    def __call__(self, state) -> None:
        if self.task is None and state.queued == 0:
            return  # nothing to solve: no bar
        if self.task is None:
            self.queued0 = state.queued
            skipped = state.total - state.queued
            desc = f"sweep: {state.queued} to solve" + (f" ({skipped} already stored)" if skipped else "")
            self.task = self.progress.add_task(desc, total=max(state.queued, 1), done=state.done, failed=state.failed,
                                               running=state.running)
        self.progress.update(self.task, completed=self.queued0 - state.queued, done=state.done, failed=state.failed,
                             running=state.running)


def sweep_command(
    config: str = typer.Argument(..., help="config file or bundled example name"),
    vary: List[str] = typer.Option(..., "--vary", help="PATH=VALUES: arm.links[*].EI=100,200 | task.tf=1.5:3:7 (7 "
                                   "points, ends included) | log:50:5000:8 (log-spaced); repeat for a grid"),
    zip_: bool = typer.Option(False, "--zip", help="pair the --vary lists (equal lengths) instead of a grid"),
    link_models: Optional[str] = typer.Option(None, "--link-models", help="comma-separated link models (default: the config's)"),
    criterion: str = typer.Option("touch", "--criterion", help="touch, feasible, or touch,feasible"),
    out_dir: Path = typer.Option(..., "--out", help="sweep folder (store, CSV, figures, one folder per point); rerun to resume"),
    workers: Optional[int] = typer.Option(None, "--workers", help="local cluster: worker processes (default: one per core)"),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="an existing Dask scheduler, e.g. tcp://host:8786"),
    serial: bool = typer.Option(False, "--serial", help="no Dask: solve the points one after the other in this process"),
    starts: int = typer.Option(1, "--starts", help="feasible: starts of the NLP per point (best kept, every maximum listed)"),
    retry_failed: bool = typer.Option(False, "--retry-failed", help="solve again the points stored as failed"),
    modes: ModesOption = None,
    search: TouchSearch = typer.Option(TouchSearch.BISECTION, "--search", case_sensitive=False, help="touch: the search"),
    method: Method = typer.Option(Method.INDIRECT, "--method", case_sensitive=False, help="touch: trajectory solver"),
    m_min: float = typer.Option(0.5, "--m-min", help="smallest payload tried [kg]"),
    step: float = typer.Option(1.0, "--step", help="first bracketing step [kg]"),
    accuracy: float = typer.Option(0.1, "--accuracy", help="accuracy of the touch MADL [kg]"),
    m_max: float = typer.Option(200.0, "--m-max", help="largest payload considered [kg]"),
    compile_: CompileOption = True,
    figures: bool = typer.Option(True, "--figures/--no-figures", help="draw the sweep's figures at the end"),
    figure_format: FigureFormatOption = "png",
    as_json: JsonOption = False,
) -> None:
    """The MADL over a grid of config values, on Dask (a local cluster, or --scheduler), resumable.

    Every point is one `madl payload` study, solved on a worker and written,
    as it arrives, to DIR/points/<point>/ and a row of DIR/sweep.sqlite (a
    rerun of the same command skips finished points). DIR/sweep.csv is the
    table; DIR/madl.png (one parameter) or DIR/madl-<criterion>-<links>.png
    (two) the figures. Guide: docs/sweeps.md.

    Example: madl sweep paper-case1 --vary task.tf=1.5:3:7 --link-models rigid --out results/tf-sweep
    """
    from madl.config.schema import LinkModel
    from madl.payload.result import SearchMethod
    from madl.sweeps.api import make_engine
    from madl.sweeps.engine import dask_engine
    from madl.sweeps.jobs import Case, SweepSettings
    from madl.sweeps.runner import plan_sweep, run_sweep
    from madl.sweeps.vary import parse_vary

    formats = figure_formats(figure_format)
    criteria = parse_criteria(criterion)
    check_starts(starts, criteria)
    if workers is not None and workers < 1:
        usage_error(f"--workers {workers}: must be >= 1")
    if sum(x is not None and x is not False for x in (workers, scheduler, serial or None)) > 1:
        usage_error("--workers, --scheduler and --serial: give one of them")
    try:
        varies = [parse_vary(v) for v in vary]
    except ConfigError as exc:
        usage_error(str(exc))
    try:
        from madl.config.load import load_config

        cfg = load_config(config)
    except MadlError as exc:
        fail(exc)
    models = parse_link_models(link_models) if link_models else [LinkModel(cfg.link_model)]
    settings = SweepSettings(method=method, search=SearchMethod(search.value), m_min=m_min, step=step,
                             accuracy=accuracy, m_max=m_max, starts=starts, compile=compile_)
    try:
        definition, tasks = plan_sweep(cfg, varies, [Case(lm, c) for c in criteria for lm in models], zip=zip_,
                                       settings=settings, modes=modes)
    except ConfigError as exc:
        usage_error(str(exc).replace("\n", "; "))
    except MadlError as exc:
        usage_error(str(exc))
    try:
        if scheduler is not None:
            engine = dask_engine(scheduler)  # connect now: an unreachable scheduler fails before any solve
            factory = lambda: engine  # noqa: E731
        else:
            factory = make_engine(None, workers, serial)
        with _Bar() as bar:
            result = run_sweep(definition, tasks, out_dir, engine_factory=factory, retry_failed=retry_failed,
                               progress=bar, formats=formats, figures=figures)
    except MadlError as exc:  # SchedulerError among them
        fail(exc)
    report_sweep(result, definition, f"{definition.config_name}: sweep", out_dir, as_json,
                 retry_hint="; --retry-failed solves them again")


def report_sweep(result, definition, title: str, out_dir: Path, as_json: bool, retry_hint: str = "") -> None:
    """The sweep's table (or JSON) and its exit: 130 when interrupted, 1 when jobs were lost or points failed."""
    summary = result.summary()
    if as_json:
        print(dumps(summary))
    else:
        out.print(sweep_table(summary["rows"], definition.param_paths, title))
        say(f"{summary['done']} done, {summary['failed']} failed, {summary['pending']} pending of {summary['points']} "
            f"points; solved now {result.solved}, already stored {result.skipped}; {result.wall_time_s:.1f} s on "
            f"{result.engine}; written to {out_dir}/")
    if result.interrupted:
        say_error(f"interrupted: {result.solved} point(s) solved in this run are stored; rerun the same command to "
                  "solve the rest")
        raise typer.Exit(code=130)
    if result.lost:
        say_error(f"{result.lost} job(s) lost with their worker (not recorded as failed); rerun the same command to "
                  "solve them")
        raise typer.Exit(code=1)
    if result.failed:
        say_error(f"{result.failed} point(s) failed (see the table and {out_dir}/sweep.csv{retry_hint})")
        raise typer.Exit(code=1)


def is_sweep_folder(folder: Path) -> bool:
    from madl.sweeps.store import STORE_NAME

    return (Path(folder) / STORE_NAME).is_file()


def show_sweep(folder: Path, as_json: bool, figures: bool, formats) -> None:
    """``madl show DIR`` of a sweep folder: its table (from the store), figures redrawn; nothing solved."""
    import json

    from madl.sweeps.runner import SWEEP_JSON

    path = Path(folder) / SWEEP_JSON
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        say_error(f"{path}: cannot read it ({exc})")
        raise typer.Exit(code=1)
    rows, names = _stored_rows(Path(folder), record, figures, formats)
    paths = list(record["sweep"]["vary"])
    if as_json:
        print(dumps({**record, "rows": rows, "figures": names}))
        return
    out.print(sweep_table(rows, paths, f"{folder}: sweep of {record['sweep']['config']}"))
    n_done = sum(r["state"] == "done" for r in rows)
    n_failed = sum(r["state"] == "failed" for r in rows)
    say(f"{n_done} done, {n_failed} failed, {len(rows) - n_done - n_failed} pending of {len(rows)} points")
    if names:
        say("figures regenerated: " + ", ".join(names))


def _stored_rows(folder: Path, record: dict, figures: bool, formats):
    """The rows of sweep.json's points, read from the store now (so a running or killed sweep shows what it has)."""
    from madl.config.schema import LinkModel
    from madl.sweeps.jobs import Case
    from madl.sweeps.runner import SweepDefinition, SweepRow
    from madl.sweeps.store import SweepStore
    from madl.sweeps.vary import Vary

    with SweepStore(folder) as store:
        rows = []
        for p in record["points"]:
            row = store.get(p["key"])
            if row is None:
                rows.append({"index": p["index"], "params": p["params"], "link_model": p["link_model"],
                             "criterion": p["criterion"], "state": "pending", "status": "pending"})
            else:
                rows.append({"index": row.grid_index, "params": row.params, "link_model": row.link_model,
                             "criterion": row.criterion, "state": row.state, "status": row.status,
                             "madl_kg": row.madl_kg, "binding_actuator": row.binding_actuator,
                             "binding_time_s": row.binding_time_s, "time_s": row.time_s, "folder": row.folder,
                             "message": row.message})
    names: list[str] = []
    if figures:
        from madl.io.folders import write_figure
        from madl.plots.sweep import sweep_figures

        sw = record["sweep"]
        definition = SweepDefinition(sw["config"], tuple(Vary(k, tuple(v)) for k, v in sw["vary"].items()), sw["zip"],
                                     tuple(Case(LinkModel(c["link_model"]), Criterion(c["criterion"]))
                                           for c in sw["cases"]), None)
        typed = [SweepRow(r["index"], r["params"], LinkModel(r["link_model"]), Criterion(r["criterion"]), r["state"],
                          r["status"], r.get("madl_kg"), r.get("binding_actuator"), r.get("binding_time_s"),
                          r.get("time_s"), r.get("message", ""), None, "") for r in rows]
        for stem, fig in sweep_figures(definition, typed).items():
            names += write_figure(fig, folder, stem, formats)
    return rows, names


def _solved_config(cfg, link_model, avoid) -> dict:
    """The config mapping as ``madl payload`` solves it (--link-model, --avoid applied), for workers to build the
    same problem."""
    from madl.config.load import config_to_dict

    data = config_to_dict(cfg)
    data["link_model"] = link_model.value
    if avoid is not None:  # --avoid as the config says it, so that the workers build the same problem
        if avoid.value == "none":
            data["obstacles"] = []
        elif data.get("task") is not None:
            data["task"].setdefault("avoidance", {})["method"] = avoid.value
    return data


def payload_starts(cfg, link_model, avoid, starts: int, workers, scheduler, m_max: float, compile_: bool):
    """``madl payload --criterion feasible --starts K``: the K starts as jobs on a cluster; the PayloadStudy."""
    from madl.sweeps.api import run_starts
    from madl.sweeps.engine import dask_engine

    data = _solved_config(cfg, link_model, avoid)
    engine = dask_engine(scheduler, None if scheduler else (workers or min(starts, os.cpu_count() or 1)))
    try:
        with err.status(f"feasible: {starts} starts on {engine.description} …") as status:
            return run_starts(data, link_model, starts, engine, m_max=m_max, compile=compile_,
                              progress=lambda text: status.update(text + " …"))
    finally:
        engine.close()


def payload_extremals(cfg, link_model, avoid, side, workers, scheduler, search: dict):
    """``madl payload --switch-at-fold SIDE --compare-extremals``: the two touch searches as jobs on a cluster
    (two workers by default, one per search), then the comparison here; the PayloadStudy."""
    from madl.sweeps.api import run_extremals
    from madl.sweeps.engine import dask_engine

    data = _solved_config(cfg, link_model, avoid)
    engine = dask_engine(scheduler, None if scheduler else (workers or 2))
    try:
        with err.status(f"touch: two extremals' searches on {engine.description} …") as status:
            return run_extremals(data, link_model, side, engine, progress=lambda text: status.update(text + " …"),
                                 **search)
    finally:
        engine.close()


def starts_table(multi) -> Table:
    """Every start of a multi-start and the maximum it reached."""
    table = Table("start", "seed", "mesh", "payload [kg]", "binding", "status", "time [s]",
                  title=f"feasible NLP from {len(multi.outcomes)} starts: {len(multi.maxima)} distinct maxima "
                        + ", ".join(f"{m.payload_kg:.4g} kg" for m in multi.maxima))
    for o in multi.outcomes:
        s = o.summary()
        binding = "—" if not s["binding_actuator"] else f"{s['binding_actuator']} @ {s['binding_time_s']:.3f} s"
        table.add_row(str(s["start"]) + (" (best)" if multi.best is o else ""), Text(s["description"]),
                      _fmt(s["mesh_intervals"], "d"), _fmt(s["payload_kg"]), binding, s["status"],
                      f"{s['time_s']:.1f}")
    return table


def run_sweep_study(study: str, models, feasible, modes, accuracy: float, compile_: bool, workers, out_dir: Path,
                    formats, as_json: bool) -> None:
    """``madl run flexibility|payload-time``: the bundled sweep, as ``madl sweep`` runs it."""
    from madl.studies.sweeps import plan_study
    from madl.sweeps.api import make_engine
    from madl.sweeps.runner import run_sweep

    try:
        definition, tasks = plan_study(study, models, feasible, modes=modes, accuracy=accuracy, compile=compile_)
        with _Bar() as bar:
            result = run_sweep(definition, tasks, out_dir, engine_factory=make_engine(None, workers), progress=bar,
                               formats=formats)
    except MadlError as exc:
        fail(exc)
    report_sweep(result, definition, f"{study}: {definition.config_name}", out_dir, as_json)
