"""The ``madl`` command line: parse -> config -> API -> Rich output -> exit code.

The commands are here; their shared options and printers are in
:mod:`madl.cli.common`, the case studies' tables in :mod:`madl.cli.studies`,
and everything they compute or write in the library (``madl.payload.study``,
``madl.studies``, ``madl.io.folders``).

Exit codes: 0 success, 1 a madl error (bad config or input, a failed solve or
search), 2 a usage error (Typer: unknown option, bad choice).
"""

from __future__ import annotations

import enum
from pathlib import Path
from typing import Optional

import numpy as np
import typer
from rich.table import Table
from rich.text import Text

from madl.cli.common import (AvoidChoice, CompileOption, FeasibleSearch, FigureFormatOption, ForceOption, JsonOption,
                             LinkModelOption, ModesOption, SeedOption, TouchSearch, apply_avoid, err, fail, figure_formats,
                             folder_config, load_model, out, out_path, parse_link_models, say, say_error,
                             trajectory_table, with_modes)
from madl.cli.guard import close_out, open_out
from madl.cli.studies import STUDIES, compare_table, extremals_table, print_obstacle_study, print_vibration_study
from madl.cli.sweep import (check_starts, is_sweep_folder, payload_extremals, payload_starts, show_sweep, starts_table,
                             sweep_command)
from madl.config.load import list_examples, load_config
from madl.errors import InputError, MadlError
from madl.io.jsonio import dumps
from madl.ocp.method import Method
from madl.payload.result import Criterion, SearchMethod
from madl.payload.switch import FoldSide

__all__ = ["app", "main"]

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help=(
        "madl: optimal motions and the maximum allowable dynamic load of mobile manipulators "
        "with flexible links.\n\nCONFIG is a TOML/YAML file or a bundled example name "
        "(see `madl examples`). Example: madl info paper-case1\n\nNew users: docs/getting-started.md "
        "(install, the paper's case, your own robot: madl examples three-link-arm --copy my-arm.toml)"
    ),
)

Study = enum.Enum("Study", {name.upper().replace("-", "_"): name for name in STUDIES})
Study.__doc__ = "The bundled case studies of ``madl run``."


def _print_json(data) -> None:
    print(dumps(data))


@app.command()
def examples(
    name: Optional[str] = typer.Argument(None, help="a bundled example: print it (or copy it with --copy)"),
    copy: Optional[str] = typer.Option(None, "--copy", help="write the example to this file, to edit as your own"),
    force: bool = typer.Option(False, "--force", help="with --copy: overwrite an existing file"),
) -> None:
    """List the bundled example configurations (usable wherever CONFIG is asked), print or copy one.

    Examples: madl examples; madl examples three-link-arm; madl examples three-link-arm --copy my-arm.toml
    """
    from madl.config.load import example_path
    from madl.errors import InputError
    from madl.io.files import write_text_file

    if name is None:
        if copy is not None:
            raise typer.BadParameter("give the example to copy, e.g. madl examples three-link-arm --copy my-arm.toml",
                                     param_hint="--copy")
        table = Table("name", "description")
        for key, text in list_examples().items():
            table.add_row(key, Text(text))
        out.print(table)
        return
    try:
        text = example_path(name).read_text(encoding="utf-8")
    except MadlError as exc:
        fail(exc)
    if copy is None:
        print(text, end="")
        return
    try:
        write_text_file(copy, text, force=force, error=InputError, suggestion=f"{name}.toml")
    except MadlError as exc:
        fail(exc)
    say(f"written {copy} (the bundled {name}; edit it, then e.g. madl info {copy})")


def _info(model) -> dict:
    lay = model.layout
    links = []
    basis_kg = model.basis_payload_kg()
    for i, link in enumerate(model.params.links):
        basis = model.basis(i)
        links.append(
            {
                "index": i,
                "length_m": link.length,
                "mass_kg": link.mass,
                "EI_Nm2": link.EI,
                "modes": basis.n,
                "mode_basis": basis.kind.value,
                "basis_tip_mass_kg": basis.tip_mass,
                "basis_tip_inertia_kgm2": basis.tip_inertia,
                "eigenvalues_betaL": basis.lambdas.tolist(),
                "frequencies_rad_s": basis.frequencies.tolist(),
                "frequencies_hz": (basis.frequencies / (2 * np.pi)).tolist(),
            }
        )
    return {
        "name": model.config.name if model.config else "",
        "link_model": model.link_model.value,
        "fixed_base": lay.fixed_base,
        "nq": lay.nq,
        "nv": lay.nv,
        "nx": lay.nx,
        "nu": lay.nu,
        "q_names": lay.q_names,
        "v_names": lay.v_names,
        "u_names": lay.u_names,
        "payload_kg": model.params.payload_mass,
        "basis_payload_kg": basis_kg,
        "basis_follows_payload": model.params.basis_follows_payload,
        "links": links,
        "build_time_s": model.build_time_s,
        "f_operations": model.functions.n_ops_f,
    }


@app.command()
def info(
    config: str = typer.Argument(..., help="config file or bundled example name"),
    link_model: LinkModelOption = None,
    modes: ModesOption = None,
    as_json: JsonOption = False,
) -> None:
    """Describe the model: sizes nq, nv, nx, nu, state and control names, each link's modes.

    Example: madl info paper-case1 --link-model linear
    """
    try:
        _, model = load_model(config, link_model, modes)
    except MadlError as exc:
        fail(exc)
    data = _info(model)
    if as_json:
        _print_json(data)
        return
    basis = ("" if data["basis_payload_kg"] is None else
             f"; clamped-mass modes built for {data['basis_payload_kg']:g} kg"
             + (" (they follow the payload solved)" if data["basis_follows_payload"] else " (frozen: arm.basis_payload)"))
    say(f"{data['name']} — link model {data['link_model']}, {'fixed base' if data['fixed_base'] else 'mobile base'}, "
        f"payload {data['payload_kg']:g} kg{basis}")
    say(f"nq = {data['nq']}, nv = {data['nv']}, nx = {data['nx']}, nu = {data['nu']}  "
        f"(model built in {data['build_time_s']:.2f} s, f has {data['f_operations']} operations)")
    for key in ("q", "v", "u"):
        say(f"{key} = [" + ", ".join(data[f"{key}_names"]) + "]")
    table = Table("link", "L [m]", "m [kg]", "EI [N·m²]", "modes", "basis", "frequencies [Hz]")
    for link in data["links"]:
        table.add_row(
            str(link["index"] + 1), f"{link['length_m']:g}", f"{link['mass_kg']:g}", f"{link['EI_Nm2']:g}",
            str(link["modes"]), link["mode_basis"], ", ".join(f"{f:.2f}" for f in link["frequencies_hz"]) or "—",
        )
    out.print(table)


@app.command()
def modes(
    config: str = typer.Argument(..., help="config file or bundled example name"),
    link_model: LinkModelOption = None,
    modes: ModesOption = None,
    as_json: bool = typer.Option(False, "--json", help='print {"links": [{"frequencies_hz": [...]}, ...]}'),
) -> None:
    """Each link's assumed-mode frequencies (ascending), from its Euler–Bernoulli frequency equation.

    Example: madl modes paper-case1 --json
    """
    try:
        _, model = load_model(config, link_model, modes)
    except MadlError as exc:
        fail(exc)
    data = _info(model)
    links = data["links"]
    if as_json:
        keep = ("index", "modes", "mode_basis", "eigenvalues_betaL", "frequencies_rad_s", "frequencies_hz")
        _print_json({"basis_payload_kg": data["basis_payload_kg"], "links": [{k: link[k] for k in keep} for link in links]})
        return
    table = Table("link", "basis", "beta·L", "omega [rad/s]", "f [Hz]")
    for link in links:
        for lam, w, f in zip(link["eigenvalues_betaL"], link["frequencies_rad_s"], link["frequencies_hz"]):
            table.add_row(str(link["index"] + 1), link["mode_basis"], f"{lam:.6f}", f"{w:.3f}", f"{f:.3f}")
    out.print(table)


@app.command()
def simulate(
    config: str = typer.Argument(..., help="config file or bundled example name"),
    torques: Optional[Path] = typer.Option(None, "--torques", help="CSV: t, then one column per u name (N·m)"),
    prescribed: Optional[str] = typer.Option(
        None, "--prescribed",
        help="CSV of rigid-coordinate histories (t, theta_1.., and theta_r, theta_l or X_F, Y_F, phi), "
        "or 'task' for a smooth rest-to-rest motion of the config's task",
    ),
    out_dir: Path = typer.Option(..., "--out", parser=out_path, help="folder for simulation.csv, summary.json and simulation.png"),
    force: ForceOption = False,
    link_model: LinkModelOption = None,
    modes: ModesOption = None,
    payload: Optional[float] = typer.Option(None, "--payload", help="payload mass [kg] (default: the config's)"),
    t_final: Optional[float] = typer.Option(None, "--t-final", help="end time [s] for --torques (default: the table's last time)"),
    figure_format: FigureFormatOption = "png",
    as_json: bool = typer.Option(False, "--json", help="print the summary as JSON on stdout"),
) -> None:
    """Simulate the robot under given torques, or under a prescribed rigid motion.

    --torques integrates the full dynamics from the task's start (rest);
    --prescribed integrates the link vibration and returns the torques the
    motion needs. Writes simulation.csv (columns documented in docs/conventions.md),
    summary.json and simulation.png.

    Example: madl simulate paper-case1 --prescribed task --out results/case1-sim
    """
    from madl.io.folders import write_simulation_folder
    from madl.sim.run import run_simulation

    formats = figure_formats(figure_format)
    if (torques is None) == (prescribed is None):
        raise typer.BadParameter("give exactly one of --torques CSV and --prescribed CSV|task", param_hint="--torques")
    try:
        _, model = load_model(config, link_model, modes)
        folder = open_out(out_dir, "simulate", force)
        with err.status("simulating …"):
            run = run_simulation(model, torques=torques, prescribed=prescribed, payload_mass=payload, t_final=t_final)
        summary = write_simulation_folder(out_dir, model, run, formats)
        close_out(folder)
    except MadlError as exc:
        fail(exc)
    if as_json:
        _print_json(summary)
    else:
        _print_simulation(summary)
    if not run.result.success:
        say_error(run.result.message)
        raise typer.Exit(code=1)


def _print_simulation(summary: dict) -> None:
    table = Table("quantity", "value")
    for key in ("config", "kind", "link_model", "payload_kg", "success", "status", "t_final_s", "end_effector_final_m",
                "max_abs_torque_Nm", "max_abs_tip_deflection_m", "max_tip_deviation_m",
                "max_energy_balance_J", "max_constraint_residual_m_s", "wall_time_s", "out_dir"):
        if key in summary:
            value = summary[key]
            if isinstance(value, dict):
                value = ", ".join(f"{k} {v:.4g}" for k, v in value.items())
            elif isinstance(value, list):
                value = ", ".join(f"{v:.4g}" for v in value)
            elif isinstance(value, float):
                value = f"{value:.4g}"
            table.add_row(key, Text(str(value)))
    out.print(table)


@app.command()
def solve(
    config: str = typer.Argument(..., help="config file or bundled example name"),
    method: Method = typer.Option(Method.INDIRECT, "--method", case_sensitive=False,
                                  help="indirect (Pontryagin, the paper's method) or direct (collocation + IPOPT)"),
    link_model: LinkModelOption = None,
    modes: ModesOption = None,
    payload: Optional[float] = typer.Option(None, "--payload", help="payload mass [kg] (default: the config's)"),
    bounds: bool = typer.Option(True, "--bounds/--no-bounds", help="enforce the motor envelopes (eq. 3.6) or only report them"),
    intervals: Optional[int] = typer.Option(None, "--intervals", min=1, help="mesh intervals (default: from the highest modal frequency)"),
    avoid: Optional[AvoidChoice] = typer.Option(None, "--avoid", case_sensitive=False,
                                                help="obstacles: potential (cost term, eq. 3.11), constraint (hard "
                                                     "clearance, direct solver) or none (ignore them); default: the "
                                                     "config's task.avoidance"),
    compile_: CompileOption = True,
    seed: SeedOption = None,
    out_dir: Optional[Path] = typer.Option(None, "--out", parser=out_path, help="folder for summary.json, trajectory.csv and figures"),
    force: ForceOption = False,
    figure_format: FigureFormatOption = "png",
    as_json: JsonOption = False,
) -> None:
    """Optimal point-to-point motion of the config's task (eq. 3.1 cost, eq. 3.6 bounds).

    Every solution is replayed through the forward simulation; a solve that did
    not converge, or whose replay misses the goal by more than epsilon, prints
    why and exits 1.

    Example: madl solve paper-case1 --link-model rigid --out results/case1-rigid
    """
    from madl.io.folders import write_solve_folder
    from madl.ocp.problem import build_spec
    from madl.ocp.solve import options_for
    from madl.ocp.solve import solve as solve_ocp

    formats = figure_formats(figure_format)
    try:
        cfg, model = load_model(config, link_model, modes)
        spec = apply_avoid(build_spec(model, payload_mass=payload, impose_bounds=bounds), avoid)
        if seed is not None and method is not Method.INDIRECT:
            raise InputError(f"--seed {seed.value}: seeds the indirect solver; --method {method.value} starts from its "
                             f"own guess")
        options = options_for(method, intervals=intervals, compile=compile_,
                              **({} if seed is None else {"seed": seed.seed()}))
        folder = open_out(out_dir, "solve", force)
        with err.status(f"solving ({method.value}, {model.link_model.value}, {spec.payload[0]:g} kg) …") as status:
            traj = solve_ocp(spec, options, raise_on_failure=False,
                             progress=lambda text: status.update(f"{method.value}: {text} …"))
        summary = traj.summary()
        summary["config"] = cfg.name
        if out_dir is not None:
            summary["files"] = write_solve_folder(out_dir, spec, traj, formats)
            summary["figures"] = [name for name in summary["files"] if not name.endswith((".json", ".csv"))]
            summary["out_dir"] = str(out_dir)
        close_out(folder)
    except MadlError as exc:
        fail(exc)
    if as_json:
        _print_json(summary)
    else:
        out.print(trajectory_table(summary, f"{summary['config']}: optimal trajectory"))
    if not traj.success:
        say_error(traj.message)
        raise typer.Exit(code=1)


@app.command()
def payload(
    config: str = typer.Argument(..., help="config file or bundled example name"),
    criterion: Criterion = typer.Option(Criterion.TOUCH, "--criterion", case_sensitive=False,
                                        help="touch (the paper's: the unbounded optimum stays inside the envelopes) "
                                             "or feasible (some trajectory does)"),
    search: TouchSearch = typer.Option(TouchSearch.BISECTION, "--search", case_sensitive=False,
                                       help="touch: two-stage (the paper's Fig. 3) or bisection"),
    method: Method = typer.Option(Method.INDIRECT, "--method", case_sensitive=False,
                                  help="trajectory solver of the touch searches"),
    feasible_search: Optional[FeasibleSearch] = typer.Option(
        None, "--feasible-search", case_sensitive=False,
        help="feasible: nlp (the default: one NLP, the payload a variable) or continuation (bounded indirect "
             "solves from --m-min to the fold of their branch; much faster on flexible links)"),
    link_model: LinkModelOption = None,
    modes: ModesOption = None,
    m_min: float = typer.Option(0.5, "--m-min", help="smallest payload tried [kg] (the paper's mp_min)"),
    step: float = typer.Option(1.0, "--step", help="first-stage / bracketing step [kg]"),
    accuracy: float = typer.Option(0.1, "--accuracy", help="accuracy e of the maximum payload [kg] (the paper's e)"),
    m_max: float = typer.Option(200.0, "--m-max", help="largest payload considered [kg]"),
    max_jump: Optional[float] = typer.Option(
        None, "--max-jump", help="touch: largest payload change of a warm start [kg]; farther payloads are reached by "
        "continuation (default: none for rigid links, 0.5 for flexible ones)"),
    avoid: Optional[AvoidChoice] = typer.Option(None, "--avoid", case_sensitive=False,
                                                help="obstacles: potential, constraint or none (default: the config's)"),
    scan: bool = typer.Option(False, "--scan", help="first solve 8 payloads up to --scan-max and plot the largest torque ratio"),
    scan_max: float = typer.Option(10.0, "--scan-max", help="largest payload of the --scan grid [kg]"),
    starts: int = typer.Option(1, "--starts", help="feasible: solve the NLP from this many starts in parallel (Dask) "
                                                  "and report the best and every distinct maximum"),
    workers: Optional[int] = typer.Option(None, "--workers", help="--starts, --compare-extremals: local cluster worker processes (default: one per core, at most --starts; two for --compare-extremals)"),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="--starts, --compare-extremals: an existing Dask scheduler, e.g. tcp://host:8786"),
    compile_: CompileOption = True,
    seed: SeedOption = None,
    damping_homotopy: Optional[float] = typer.Option(
        None, "--damping-homotopy", help="touch: reach each payload from the links with this Kelvin–Voigt β [s] "
        "added (e.g. 1.2e-4), their branch continued in the payload, the added damping then taken to zero; for "
        "undamped links whose own branch moves too fast with the payload (two modes per link)"),
    past_failures: int = typer.Option(
        0, "--past-failures", help="touch, bisection: step over at most this many payloads whose solves fail while "
        "bracketing, and go on to a bound above them (the result then names them and exits 1); 0, the paper's: a "
        "failed solve ends the search"),
    switch_at_fold: Optional[FoldSide] = typer.Option(
        None, "--switch-at-fold", case_sensitive=False, help="touch: start on another extremal: the --m-min "
        "solution's branch followed lighter (or heavier) past its first fold and back to --m-min on the far side; "
        "the result compares the two extremals there (indirect; not with --scan or --damping-homotopy; case 1 at "
        "two modes per link, --m-min 1.5, lighter: about 20 min to switch)"),
    compare_extremals: bool = typer.Option(
        False, "--compare-extremals", help="touch, with --switch-at-fold: run the search on the extremal the first "
        "solve lands on too, solve each extremal where the other's MADL is decided, and report the MADL of the one "
        "that is the cheaper at every payload compared (the paper's optimal motion) beside the other's; exits 1 "
        "unless one is the cheaper everywhere, was compared where its own MADL is decided, and its search ends on a "
        "bound (the two searches run as Dask jobs: --workers, --scheduler)"),
    arclength_steps: Optional[int] = typer.Option(
        None, "--arclength-steps", help="touch, indirect: most steps of each pseudo-arclength continuation in the "
        "payload (default 60); raise it, with --arclength-budget, for a branch that needs many points"),
    arclength_budget: Optional[float] = typer.Option(
        None, "--arclength-budget", help="touch, indirect: seconds of Newton matrices each pseudo-arclength "
        "continuation may spend, by the reference machine's count, not the clock (default 180)"),
    out_dir: Optional[Path] = typer.Option(None, "--out", parser=out_path, help="folder for summary.json, payload_attempts.csv, the trajectory at the maximum and figures"),
    force: ForceOption = False,
    figure_format: FigureFormatOption = "png",
    as_json: JsonOption = False,
) -> None:
    """Maximum allowable dynamic load of the config's task.

    touch: the largest payload whose optimal trajectory (bounds not imposed)
    keeps every motor inside U± = ±K1 − K2·ω and reaches the goal; it depends
    on the cost weights. feasible: the largest payload some trajectory can
    carry inside the envelopes (one NLP with the payload as a variable).
    Exits 1 unless a motor bound (or --m-max) ends the search.

    Example: madl payload paper-case1 --link-model rigid --criterion touch --search bisection --json
    """
    from madl.io.folders import write_payload_folder
    from madl.ocp.problem import build_spec
    from madl.payload.study import check_switch, find_madl

    formats = figure_formats(figure_format)
    check_starts(starts, [criterion])
    if feasible_search is not None and criterion is not Criterion.FEASIBLE:
        fail(InputError(f"--feasible-search {feasible_search.value}: a search of the feasible criterion; add "
                        f"--criterion feasible (touch searches are chosen by --search)"))
    if starts > 1 and seed is not None:
        fail(InputError(f"--seed {seed.value}: seeds indirect solves; --starts {starts} solves the feasible NLP"))
    touch_only = ([f"--past-failures {past_failures}"] if past_failures else []) + [
        f"{flag} {getattr(value, 'value', value)}" for flag, value in (
            ("--damping-homotopy", damping_homotopy), ("--switch-at-fold", switch_at_fold),
            ("--arclength-steps", arclength_steps), ("--arclength-budget", arclength_budget)) if value is not None] + (
        ["--compare-extremals"] if compare_extremals else [])
    if starts > 1 and touch_only:
        fail(InputError(f"{touch_only[0]}: a choice of the touch search; --starts {starts} solves the feasible NLP"))
    if starts > 1 and feasible_search is FeasibleSearch.CONTINUATION:
        fail(InputError(f"--starts {starts}: the continuation has one start (--m-min); starts are of the feasible NLP "
                        f"(--feasible-search nlp)"))
    try:
        cfg, model = load_model(config, link_model, modes)
        spec = apply_avoid(build_spec(model, impose_bounds=False), avoid)
        folder = open_out(out_dir, "payload", force)
        if starts > 1:
            study = payload_starts(cfg, model.link_model, avoid, starts, workers, scheduler, m_max, compile_)
        elif compare_extremals:
            check_switch(criterion, method, switch_at_fold, True, damping_homotopy, 8 if scan else 0)
            study = payload_extremals(cfg, model.link_model, avoid, switch_at_fold, workers, scheduler, dict(
                search=SearchMethod(search.value), method=method, m_min=m_min, step=step, e=accuracy, m_max=m_max,
                max_jump=max_jump, past_failures=past_failures, compile=compile_, intervals=None,
                seed=None if seed is None else seed.seed(), arclength_steps=arclength_steps,
                arclength_budget_s=arclength_budget))
        else:
            with err.status("MADL …") as status:
                chosen = (SearchMethod.CONTINUATION if criterion is Criterion.FEASIBLE
                          and feasible_search is FeasibleSearch.CONTINUATION else SearchMethod(search.value))
                study = find_madl(spec, criterion, search=chosen, method=method, m_min=m_min,
                                  step=step, e=accuracy, m_max=m_max, max_jump=max_jump, scan=8 if scan else 0,
                                  scan_max=scan_max, compile=compile_, seed=None if seed is None else seed.seed(),
                                  damping_homotopy=damping_homotopy, past_failures=past_failures,
                                  switch_at_fold=switch_at_fold, compare_extremals=compare_extremals,
                                  arclength_steps=arclength_steps,
                                  arclength_budget_s=arclength_budget, progress=lambda text: status.update(text + " …"))
        summary = study.summary()
        if out_dir is not None:
            summary["files"] = write_payload_folder(out_dir, study, formats)
            summary["out_dir"] = str(out_dir)
        close_out(folder)
    except MadlError as exc:
        fail(exc)
    if as_json:
        _print_json(summary)
    else:
        table = Table("quantity", "value", title=f"{summary['config']}: maximum allowable dynamic load")
        for key in ("payload_max_kg", "status", "criterion", "search", "accuracy_kg", "binding_actuator",
                    "binding_time_s", "max_torque_ratio", "basis_payload_kg", "solves", "time_s"):
            value = summary.get(key)
            table.add_row(key, f"{value:.4g}" if isinstance(value, float) else Text(str(value)))
        out.print(table)
        if study.starts is not None:
            out.print(starts_table(study.starts))
        if study.extremals is not None:
            out.print(extremals_table(study.extremals))
        say(summary["message"])
    if not study.success:
        say_error(study.result.message)
        raise typer.Exit(code=1)


@app.command()
def compare(
    config: str = typer.Argument(..., help="config file or bundled example name"),
    link_models: str = typer.Option("rigid,linear,nonlinear", "--link-models", help="comma-separated link models"),
    feasible: bool = typer.Option(False, "--feasible/--no-feasible", help="also the feasible MADL (one direct NLP per model; slow for flexible links)"),
    feasible_search: FeasibleSearch = typer.Option(
        FeasibleSearch.NLP, "--feasible-search", case_sensitive=False,
        help="with --feasible: nlp (one NLP, the payload a variable) or continuation (bounded indirect solves to "
             "the fold of their branch; much faster on flexible links)"),
    accuracy: float = typer.Option(0.1, "--accuracy", help="accuracy e of the touch MADL [kg]"),
    modes: ModesOption = None,
    compile_: CompileOption = True,
    out_dir: Optional[Path] = typer.Option(None, "--out", parser=out_path, help="folder for summary.json, overlaid figures, the payload tables and each model's trajectory"),
    force: ForceOption = False,
    figure_format: FigureFormatOption = "png",
    as_json: JsonOption = False,
) -> None:
    """The MADL of one task for several link models, in one table with overlaid figures.

    Example: madl compare paper-case1 --link-models rigid,nonlinear --modes 1 --out results/compare
    """
    from madl.io.folders import write_compare_folder
    from madl.studies import compare_link_models

    formats = figure_formats(figure_format)
    models = parse_link_models(link_models)
    if feasible_search is FeasibleSearch.CONTINUATION and not feasible:
        fail(InputError("--feasible-search continuation: a search of the feasible MADL; add --feasible"))
    try:
        cfg = with_modes(load_config(config), modes)
        folder = open_out(out_dir, "compare", force)
        with err.status("comparing …") as status:
            rows = compare_link_models(cfg, models, feasible=feasible, e=accuracy, compile=compile_,
                                       feasible_search=SearchMethod(feasible_search.value),
                                       progress=lambda text: status.update(text + " …"))
        summary = {"config": cfg.name, "rows": [r.summary() for r in rows]}
        if out_dir is not None:
            summary.update(write_compare_folder(out_dir, cfg, rows, summary, f"{cfg.name}: touch MADL per link model",
                                                formats))
        close_out(folder)
    except MadlError as exc:
        fail(exc)
    if as_json:
        _print_json(summary)
    else:
        out.print(compare_table(summary, f"{cfg.name}: maximum allowable dynamic load"))
    if not all(r["success"] for r in summary["rows"]):
        say_error("at least one study failed (see the table)")
        raise typer.Exit(code=1)


@app.command()
def show(
    folder: Path = typer.Argument(..., help="a result folder written with --out (summary.json + trajectory.csv)"),
    config: Optional[str] = typer.Option(None, "--config", help="the config, if the folder holds none"),
    figures: bool = typer.Option(True, "--figures/--no-figures", help="regenerate the figures into the folder"),
    figure_format: FigureFormatOption = "png",
    as_json: bool = typer.Option(False, "--json", help="print the saved summary as one JSON object"),
) -> None:
    """Re-print a saved trajectory's summary (or a sweep folder's table) and regenerate its figures, without solving anything.

    Example: madl show results/paper-case1/touch-rigid
    """
    from madl.io.folders import config_obstacles, trajectory_figure_files
    from madl.io.trajectory import load_trajectory, read_summary
    from madl.model.model import build_model

    formats = figure_formats(figure_format)
    if is_sweep_folder(folder):
        show_sweep(folder, as_json, figures, formats)
        return
    try:
        record = read_summary(folder)
        traj = load_trajectory(folder)
        summary = traj.summary()
        names = []
        if figures:
            cfg = folder_config(folder, config, None)
            model = build_model(cfg, traj.link_model)
            names = trajectory_figure_files(model, traj, folder, f"{cfg.name} ({traj.link_model.value}, "
                                            f"{traj.method.value})", config_obstacles(cfg), formats)
    except MadlError as exc:
        fail(exc)
    if as_json:
        _print_json({**record, "figures": names})
        return
    out.print(trajectory_table(summary, f"{folder}: saved trajectory"))
    prov = record.get("provenance") or {}
    if prov:
        say(f"madl {prov.get('madl_version')}, commit {prov.get('git_commit')}, {prov.get('machine')}, "
            f"written {prov.get('written_utc')}")
    if names:
        say("figures regenerated: " + ", ".join(names))


@app.command()
def animate(
    folder: Path = typer.Argument(..., help="a trajectory folder (summary.json + trajectory.csv) written with --out"),
    config: Optional[str] = typer.Option(None, "--config", help="the config (file or bundled name) the trajectory was solved for (default: the one saved in the folder)"),
    modes: ModesOption = None,
    fmt: str = typer.Option("gif", "--format", help="gif (Pillow) or mp4 (needs ffmpeg)"),
    deflection_scale: float = typer.Option(1.0, "--deflection-scale", help="exaggerate the link deflection by this factor"),
    frames: int = typer.Option(60, "--frames", min=2, help="number of frames"),
    fps: int = typer.Option(15, "--fps", min=1, help="frames per second"),
    out_file: Optional[Path] = typer.Option(None, "--out", parser=out_path, help="animation file (default FOLDER/animation.FORMAT)"),
) -> None:
    """Animate a saved trajectory: the base moving, the links deflected, obstacles, torque ratios.

    Example: madl animate results/paper-case1/touch-nonlinear --deflection-scale 10
    """
    from madl.errors import InputError
    from madl.io.files import check_file_target
    from madl.io.folders import config_obstacles
    from madl.io.trajectory import load_trajectory
    from madl.model.model import build_model
    from madl.plots.animation import animate_trajectory

    try:
        traj = load_trajectory(folder)
        cfg = folder_config(folder, config, modes)
        model = build_model(cfg, traj.link_model)
        influence = cfg.task.avoidance.rho0 if cfg.task is not None and cfg.obstacles else None
        target = check_file_target(out_file or folder / f"animation.{fmt}", force=True, error=InputError,
                                   suggestion=f"animation.{fmt}")
        with err.status(f"rendering {frames} frames …"):
            path = animate_trajectory(model, traj, target, fmt=fmt, frames=frames, fps=fps,
                                      deflection_scale=deflection_scale, obstacles=config_obstacles(cfg),
                                      influence=influence)
    except MadlError as exc:
        fail(exc)
    say(f"written {path}")


@app.command()
def run(
    name: Study = typer.Argument(..., help="a bundled case study"),
    link_models: Optional[str] = typer.Option(
        None, "--link-models", help="comma-separated link models (default: rigid,linear,nonlinear for cases 1 and 3; linear,nonlinear for case 2)"),
    modes: ModesOption = None,
    feasible: str = typer.Option("rigid", "--feasible", help="case 1: link models that also get the feasible MADL (comma-separated, 'all' or 'none')"),
    feasible_search: FeasibleSearch = typer.Option(
        FeasibleSearch.NLP, "--feasible-search", case_sensitive=False,
        help="case 1: the feasible MADL's search, nlp (one NLP, the payload a variable) or continuation (bounded "
             "indirect solves to the fold of their branch; much faster on flexible links)"),
    accuracy: float = typer.Option(0.1, "--accuracy", help="cases 1 and 3: accuracy e of the touch MADL [kg] (the paper's e = 0.1)"),
    after: float = typer.Option(0.5, "--after", help="case 2: length of the free response after tf for the residual vibration [s]"),
    sweep: bool = typer.Option(True, "--sweep/--no-sweep", help="case 3: also the rigid MADL over eta, rho0 and both base readings"),
    workers: Optional[int] = typer.Option(None, "--workers", help="flexibility, payload-time: local Dask worker processes (default: one per core)"),
    compile_: CompileOption = True,
    out_dir: Optional[Path] = typer.Option(None, "--out", parser=out_path, help="result folder (default results/NAME)"),
    force: ForceOption = False,
    figure_format: FigureFormatOption = "png",
    as_json: JsonOption = False,
) -> None:
    """Run one of the paper's case studies and write its table and figures.

    paper-case1: the touch MADL (bisection) of the minimum-effort task for each
    link model, the feasible MADL where asked, and figures like the paper's
    Fig. 5a/b (paths), 6 (angles) and 7 (torques at the maximum payload against
    their bounds).

    paper-case2: the minimum-vibration and the minimum-effort trajectory (bounds
    not imposed, configured payload) for each link model, their vibration
    measures (peak and RMS tip deflection, flexural energy during and after),
    and figures like Fig. 8 (paths) and 9 (flexural deflections).

    paper-case3: the touch MADL with and without the obstacle for each link
    model, figures like Fig. 10a/b (paths around the obstacle, torques), and
    a sweep of the rigid MADL over the potential's eta and rho0 and the two
    readings of the base (centre point, footprint).

    flexibility, payload-time: sweeps of case 1 (madl sweep, resumable):
    the MADL against the links' EI (log-spaced, 50..5000 N·m²) or against tf
    (1.2..4 s), touch for every link model, feasible for --feasible.

    Example: madl run paper-case1 --modes 1 --out results/paper-case1
    """
    from madl.cli.studies import DEFAULT_LINK_MODELS
    from madl.io.folders import write_compare_folder, write_obstacle_folder, write_vibration_folder

    study = name.value
    formats = figure_formats(figure_format)
    models = parse_link_models(link_models or DEFAULT_LINK_MODELS[study])
    out_dir = out_dir or Path("results") / study
    if not np.isfinite(after) or after <= 0:
        raise typer.BadParameter(f"{after} s: must be > 0", param_hint="--after")
    feas = list(models) if feasible == "all" else [] if feasible == "none" else parse_link_models(feasible, "--feasible")
    if feasible_search is FeasibleSearch.CONTINUATION and (study != "paper-case1" or not feas):
        fail(InputError(f"--feasible-search continuation: the search of case 1's feasible MADL (madl run paper-case1 "
                        f"with --feasible other than none); here: {study}, --feasible {feasible}"))
    if study in ("flexibility", "payload-time"):
        from madl.cli.sweep import run_sweep_study

        run_sweep_study(study, models, feas, modes, accuracy, compile_, workers, out_dir, formats, as_json)
        return
    try:
        cfg = with_modes(load_config(f"example:{study}"), modes)
        folder = open_out(out_dir, f"run {study}", force)
        with err.status(f"{study} …") as status:
            progress = lambda text: status.update(text + " …")  # noqa: E731
            if study == "paper-case2":
                from madl.studies.vibration import vibration_study

                rows = vibration_study(cfg, models, after_s=after, compile=compile_, progress=progress)
                summary = write_vibration_folder(out_dir, cfg, rows, STUDIES[study], formats)
            elif study == "paper-case3":
                from madl.studies.obstacle import obstacle_study, potential_sweep

                rows = obstacle_study(cfg, models, e=accuracy, compile=compile_, progress=progress)
                sweep_rows = potential_sweep(cfg, e=accuracy, compile=compile_, progress=progress) if sweep else []
                summary = write_obstacle_folder(out_dir, cfg, rows, sweep_rows, STUDIES[study], formats)
            else:
                from madl.studies import compare_link_models

                rows = compare_link_models(cfg, models, feasible=feas, e=accuracy, compile=compile_,
                                           feasible_search=SearchMethod(feasible_search.value), progress=progress)
                summary = {"config": cfg.name, "study": STUDIES[study],
                           "modes_per_link": [link.modes for link in cfg.arm.links],
                           "rows": [r.summary() for r in rows]}
                summary.update(write_compare_folder(out_dir, cfg, rows, summary,
                                                    f"{study}: trajectories at the touch MADL", formats))
        close_out(folder)
    except MadlError as exc:
        fail(exc)
    if as_json:
        _print_json(summary)
    elif study == "paper-case2":
        print_vibration_study(summary, cfg)
    elif study == "paper-case3":
        print_obstacle_study(summary, cfg)
    else:
        out.print(compare_table(summary, f"{study}: maximum allowable dynamic load"))
    if not as_json:
        say(f"written to {out_dir}/")
    failed = [r for r in summary["rows"] if not r["success"]]
    if failed:
        say_error("at least one study failed (see the table)" if study == "paper-case1" else
                  "; ".join(f"{r['link_model']}: {r.get('message') or r.get('message_with')}" for r in failed))
        raise typer.Exit(code=1)


app.command("sweep")(sweep_command)


def main() -> None:
    """Console-script entry point (an older install's ``madl`` script calls this): see :mod:`madl.cli.guard`."""
    from madl.cli.guard import main as guarded_main

    guarded_main()
