"""The ``madl`` command line: parse -> config -> API -> Rich output -> exit code.

The commands are here; their shared pieces (option help, parsing, figure and
table writers) are in :mod:`madl.cli.common`, the case studies' bodies in
:mod:`madl.cli.studies`.

Exit codes: 0 success, 1 a madl error (bad config or input, failed
simulation), 2 a usage error (Typer).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Optional

import numpy as np
import typer
from rich.table import Table

from madl.cli.common import (AVOID_HELP, FIGURE_FORMAT_HELP, LINK_MODEL_HELP, METHOD_HELP, apply_avoid, build_from_config,
                             drawn_obstacles, err, fail, figure_formats, folder_config, out, parse_link_models, save_figures,
                             scan_figure, solve_spec, solver_options, trajectory_table, with_modes, write_attempts,
                             write_figure)
from madl.cli.studies import (DEFAULT_LINK_MODELS, STUDIES, compare_output, compare_table, run_obstacle_study,
                              run_vibration_study)
from madl.config.load import list_examples, load_config
from madl.errors import MadlError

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


@app.command()
def examples(
    name: Optional[str] = typer.Argument(None, help="a bundled example: print it (or copy it with --copy)"),
    copy: Optional[Path] = typer.Option(None, "--copy", help="write the example to this file, to edit as your own"),
    force: bool = typer.Option(False, "--force", help="with --copy: overwrite an existing file"),
) -> None:
    """List the bundled example configurations (usable wherever CONFIG is asked), print or copy one.

    Examples: madl examples; madl examples three-link-arm; madl examples three-link-arm --copy my-arm.toml
    """
    from madl.config.load import example_path

    if name is None:
        if copy is not None:
            raise typer.BadParameter("give the example to copy, e.g. madl examples three-link-arm --copy my-arm.toml",
                                     param_hint="--copy")
        table = Table("name", "description")
        for key, text in list_examples().items():
            table.add_row(key, text)
        out.print(table)
        return
    try:
        text = example_path(name).read_text(encoding="utf-8")
    except MadlError as exc:
        fail(exc)
    if copy is None:
        print(text, end="")
        return
    if copy.exists() and not force:
        err.print(f"[bold red]error:[/] {copy}: already exists (use --force to overwrite)", highlight=False)
        raise typer.Exit(code=1)
    if copy.parent != Path("") and not copy.parent.is_dir():
        err.print(f"[bold red]error:[/] {copy.parent}: no such folder", highlight=False)
        raise typer.Exit(code=1)
    copy.write_text(text, encoding="utf-8")
    out.print(f"written {copy} (the bundled {name}; edit it, then e.g. madl info {copy})", markup=False, highlight=False)


def _info(model) -> dict:
    L = model.layout
    links = []
    for i, link in enumerate(model.params.links):
        links.append(
            {
                "index": i,
                "length_m": link.length,
                "mass_kg": link.mass,
                "EI_Nm2": link.EI,
                "modes": link.n_modes,
                "mode_basis": link.basis.kind.value,
                "basis_tip_mass_kg": link.basis.tip_mass,
                "basis_tip_inertia_kgm2": link.basis.tip_inertia,
                "eigenvalues_betaL": link.basis.lambdas.tolist(),
                "frequencies_rad_s": link.basis.frequencies.tolist(),
                "frequencies_hz": (link.basis.frequencies / (2 * np.pi)).tolist(),
            }
        )
    return {
        "name": model.config.name if model.config else "",
        "link_model": model.link_model.value,
        "fixed_base": L.fixed_base,
        "nq": L.nq,
        "nv": L.nv,
        "nx": L.nx,
        "nu": L.nu,
        "q_names": L.q_names,
        "v_names": L.v_names,
        "u_names": L.u_names,
        "payload_kg": model.params.payload_mass,
        "links": links,
        "build_time_s": model.build_time_s,
        "f_operations": model.functions.n_ops_f,
    }


@app.command()
def info(
    config: str = typer.Argument(..., help="config file or bundled example name"),
    link_model: Optional[str] = typer.Option(None, "--link-model", help=LINK_MODEL_HELP),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object on stdout"),
) -> None:
    """Describe the model: sizes nq, nv, nx, nu, state and control names, each link's modes.

    Example: madl info paper-case1 --link-model linear
    """
    try:
        model = build_from_config(config, link_model)
    except MadlError as exc:
        fail(exc)
    data = _info(model)
    if as_json:
        print(json.dumps(data, indent=2))
        return
    out.print(f"[bold]{data['name']}[/] — link model [cyan]{data['link_model']}[/], "
              f"{'fixed base' if data['fixed_base'] else 'mobile base'}, payload {data['payload_kg']} kg")
    out.print(f"nq = {data['nq']}, nv = {data['nv']}, nx = {data['nx']}, nu = {data['nu']}  "
              f"(model built in {data['build_time_s']:.2f} s, f has {data['f_operations']} operations)")
    for key in ("q", "v", "u"):
        out.print(f"{key} = [" + ", ".join(data[f"{key}_names"]) + "]", markup=False, highlight=False)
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
    link_model: Optional[str] = typer.Option(None, "--link-model", help=LINK_MODEL_HELP),
    as_json: bool = typer.Option(False, "--json", help='print {"links": [{"frequencies_hz": [...]}, ...]}'),
) -> None:
    """Each link's assumed-mode frequencies (ascending), from its Euler–Bernoulli frequency equation.

    Example: madl modes paper-case1 --json
    """
    try:
        model = build_from_config(config, link_model)
    except MadlError as exc:
        fail(exc)
    links = _info(model)["links"]
    if as_json:
        keep = ("index", "modes", "mode_basis", "eigenvalues_betaL", "frequencies_rad_s", "frequencies_hz")
        print(json.dumps({"links": [{k: link[k] for k in keep} for link in links]}, indent=2))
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
    out_dir: Path = typer.Option(..., "--out", help="folder for simulation.csv, summary.json and simulation.png"),
    link_model: Optional[str] = typer.Option(None, "--link-model", help=LINK_MODEL_HELP),
    payload: Optional[float] = typer.Option(None, "--payload", help="payload mass [kg] (default: the config's)"),
    t_final: Optional[float] = typer.Option(None, "--t-final", help="end time [s] for --torques (default: the table's last time)"),
    figure_format: str = typer.Option("png", "--figure-format", help=FIGURE_FORMAT_HELP),
    as_json: bool = typer.Option(False, "--json", help="print the summary as JSON on stdout"),
) -> None:
    """Simulate the robot under given torques, or under a prescribed rigid motion.

    --torques integrates the full dynamics from the task's start (rest);
    --prescribed integrates the link vibration and returns the torques the
    motion needs. Writes simulation.csv (columns documented in docs/conventions.md),
    summary.json and simulation.png.

    Example: madl simulate paper-case1 --prescribed task --out results/case1-sim
    """
    from madl.model.task import task_states
    from madl.sim.motion import task_reference_motion
    from madl.sim.prescribed import PrescribedMotion, simulate_prescribed
    from madl.sim.simulate import TorqueTable
    from madl.sim.simulate import simulate as run_sim

    formats = figure_formats(figure_format)
    if (torques is None) == (prescribed is None):
        err.print("[bold red]error:[/] give exactly one of --torques CSV and --prescribed CSV|task")
        raise typer.Exit(code=2)
    try:
        model = build_from_config(config, link_model)
        p = model.payload_vector(payload)
        out_dir.mkdir(parents=True, exist_ok=True)
        L = model.layout
        with err.status("simulating …"):
            if prescribed is not None:
                if prescribed == "task":
                    motion = task_reference_motion(model)
                    motion.to_csv(out_dir / "prescribed_motion.csv")
                else:
                    motion = PrescribedMotion.from_csv(prescribed, model)
                start_pose = None
                if not L.fixed_base and model.config is not None and model.config.task is not None:
                    start_pose = tuple(task_states(model)[0].q[:3])
                res = simulate_prescribed(model, motion, payload=p, base_start=start_pose)
                kind, defl = "prescribed", res.tip_deflection
            else:
                table = TorqueTable.from_csv(torques, L.u_names)
                x0 = task_states(model)[0].x(L.nv) if (model.config and model.config.task) else np.zeros(L.nx)
                tf = float(table.t[-1]) if t_final is None else t_final
                res = run_sim(model, x0, table, tf, payload=p)
                kind, defl = "torques", None
    except MadlError as exc:
        fail(exc)
    summary = _write_simulation(model, res, kind, out_dir, defl, formats)
    if as_json:
        print(json.dumps(summary, indent=2))
    else:
        _print_summary(summary)
    if not res.success:
        err.print(f"[bold red]error:[/] {res.message}")
        raise typer.Exit(code=1)


def _write_simulation(model, res, kind: str, out_dir: Path, defl, formats=("png",)) -> dict:
    from madl import __version__
    from madl.io.timeseries import write_timeseries
    from madl.plots.robot import simulation_figure

    L = model.layout
    units = L.q_units() + L.v_units()
    cols = [("t", "s", res.t)]
    cols += [(name, unit, res.x[k]) for k, (name, unit) in enumerate(zip(L.x_names, units))]
    cols += [(name, "N*m", res.u[k]) for k, name in enumerate(L.u_names)]
    tip = model.tip(res.x[: L.nq]) if res.t.size else np.zeros((2, 0))
    cols += [("x_e", "m", tip[0]), ("y_e", "m", tip[1])]
    if kind == "prescribed":
        cols += [(f"tip_deflection_{i + 1}", "m", defl[i]) for i in range(L.n_links)]
        cols += [("tip_deviation", "m", res.tip_deviation)]
    else:
        cols += [("energy", "J", res.energy), ("work", "J", res.work),
                 ("constraint_residual", "m/s", res.constraint_residual)]
    write_timeseries(out_dir / "simulation.csv", cols)
    fig = simulation_figure(model, res.t, res.x, res.u, defl, title=f"{model.config.name if model.config else ''} ({model.link_model.value}, {kind})")
    figure_names = write_figure(fig, out_dir, "simulation", formats)
    summary = {
        "madl_version": __version__,
        "config": model.config.name if model.config else "",
        "kind": kind,
        "link_model": model.link_model.value,
        "payload_kg": float(res.payload[0]),
        "success": bool(res.success),
        "message": res.message,
        "t_final_s": float(res.t[-1]) if res.t.size else 0.0,
        "samples": int(res.t.size),
        "final_state": dict(zip(L.x_names, [float(v) for v in res.x[:, -1]])) if res.t.size else {},
        "end_effector_final_m": [float(tip[0, -1]), float(tip[1, -1])] if res.t.size else [],
        "max_abs_torque_Nm": dict(zip(L.u_names, [float(v) for v in np.max(np.abs(res.u), axis=1)])) if res.t.size else {},
        "wall_time_s": res.wall_time_s,
        "files": ["simulation.csv", *figure_names, "summary.json"],
    }
    if kind == "prescribed":
        summary["max_abs_tip_deflection_m"] = [float(v) for v in np.max(np.abs(defl), axis=1)] if res.t.size else []
        summary["max_tip_deviation_m"] = float(np.max(res.tip_deviation)) if res.t.size else 0.0
    else:
        summary["max_energy_balance_J"] = float(np.max(np.abs(res.energy_balance))) if res.t.size else 0.0
        summary["max_constraint_residual_m_s"] = float(np.max(res.constraint_residual)) if res.t.size else 0.0
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2), encoding="utf-8")
    summary["out_dir"] = str(out_dir)
    return summary


def _print_summary(summary: dict) -> None:
    table = Table("quantity", "value")
    for key in ("config", "kind", "link_model", "payload_kg", "success", "t_final_s", "end_effector_final_m",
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
            table.add_row(key, str(value))
    out.print(table)


@app.command()
def solve(
    config: str = typer.Argument(..., help="config file or bundled example name"),
    method: str = typer.Option("indirect", "--method", help=METHOD_HELP),
    link_model: Optional[str] = typer.Option(None, "--link-model", help=LINK_MODEL_HELP),
    payload: Optional[float] = typer.Option(None, "--payload", help="payload mass [kg] (default: the config's)"),
    bounds: bool = typer.Option(True, "--bounds/--no-bounds", help="enforce the motor envelopes (eq. 3.6) or only report them"),
    intervals: Optional[int] = typer.Option(None, "--intervals", help="mesh intervals (default: from the highest modal frequency)"),
    avoid: Optional[str] = typer.Option(None, "--avoid", help=AVOID_HELP),
    compile_: bool = typer.Option(True, "--compile/--no-compile", help="compile the CasADi functions with gcc -O1 (cached)"),
    out_dir: Optional[Path] = typer.Option(None, "--out", help="folder for summary.json, trajectory.csv and figures"),
    figure_format: str = typer.Option("png", "--figure-format", help=FIGURE_FORMAT_HELP),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object on stdout"),
) -> None:
    """Optimal point-to-point motion of the config's task (eq. 3.1 cost, eq. 3.6 bounds).

    Every solution is replayed through the forward simulation; a solve that did
    not converge, or whose replay misses the goal by more than epsilon, prints
    why and exits 1.

    Example: madl solve paper-case1 --link-model rigid --out results/case1-rigid
    """
    from madl.ocp.problem import build_spec

    formats = figure_formats(figure_format)
    if method not in ("indirect", "direct"):
        err.print(f"[bold red]error:[/] --method {method!r}: must be indirect or direct")
        raise typer.Exit(code=2)
    try:
        model = build_from_config(config, link_model)
        spec = apply_avoid(build_spec(model, payload_mass=payload, impose_bounds=bounds), avoid)
        options = solver_options(method, intervals, compile_)
        with err.status(f"solving ({method}, {model.link_model.value}, {spec.payload[0]:g} kg) …") as status:
            traj = solve_spec(spec, method, options, status=status)
    except MadlError as exc:
        fail(exc)
    summary = traj.summary()
    summary["config"] = model.config.name if model.config else config
    if out_dir is not None:
        from madl.ocp.solution import save_trajectory

        save_trajectory(traj, out_dir, extra={"config": model.config.name if model.config else config}, config=model.config)
        summary["figures"] = save_figures(model, traj, out_dir, f"{summary['config']} ({model.link_model.value}, {method})",
                                           drawn_obstacles(spec), formats)
        summary["out_dir"] = str(out_dir)
    if as_json:
        print(json.dumps(summary, indent=2))
    else:
        out.print(trajectory_table(summary, f"{summary['config']}: optimal trajectory"))
    if not traj.success:
        err.print(f"[bold red]error:[/] {traj.message}", markup=True, highlight=False)
        raise typer.Exit(code=1)


@app.command()
def payload(
    config: str = typer.Argument(..., help="config file or bundled example name"),
    criterion: str = typer.Option("touch", "--criterion", help="touch (the paper's: unbounded optimum stays inside the envelopes) or feasible (some trajectory does)"),
    search: str = typer.Option("bisection", "--search", help="two-stage (the paper's Fig. 3) or bisection (for touch)"),
    method: str = typer.Option("indirect", "--method", help="trajectory solver of the touch searches: indirect or direct"),
    link_model: Optional[str] = typer.Option(None, "--link-model", help=LINK_MODEL_HELP),
    m_min: float = typer.Option(0.5, "--m-min", help="smallest payload tried [kg] (the paper's mp_min)"),
    step: float = typer.Option(1.0, "--step", help="first-stage / bracketing step [kg]"),
    accuracy: float = typer.Option(0.1, "--accuracy", help="accuracy e of the maximum payload [kg] (the paper's e)"),
    m_max: float = typer.Option(200.0, "--m-max", help="largest payload considered [kg]"),
    max_jump: Optional[float] = typer.Option(
        None, "--max-jump", help="touch: largest payload change of a warm start [kg]; farther payloads are reached by "
        "continuation (default: none for rigid links, 0.5 for flexible ones)"),
    avoid: Optional[str] = typer.Option(None, "--avoid", help=AVOID_HELP),
    scan: bool = typer.Option(False, "--scan", help="first solve a grid of payloads and plot the largest torque ratio against payload"),
    scan_max: float = typer.Option(10.0, "--scan-max", help="largest payload of the --scan grid [kg]"),
    compile_: bool = typer.Option(True, "--compile/--no-compile", help="compile the CasADi functions with gcc -O1 (cached)"),
    out_dir: Optional[Path] = typer.Option(None, "--out", help="folder for summary.json, payload_attempts.csv, the trajectory at the maximum and figures"),
    figure_format: str = typer.Option("png", "--figure-format", help=FIGURE_FORMAT_HELP),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object on stdout"),
) -> None:
    """Maximum allowable dynamic load of the config's task.

    touch: the largest payload whose optimal trajectory (bounds not imposed)
    keeps every motor inside U± = ±K1 − K2·ω and reaches the goal; it depends
    on the cost weights. feasible: the largest payload some trajectory can
    carry inside the envelopes (one NLP with the payload as a variable).

    Example: madl payload paper-case1 --link-model rigid --criterion touch --search bisection --json
    """
    from madl.ocp.problem import build_spec
    from madl.payload import (Criterion, default_max_jump, max_feasible_payload, search_bisection,
                              search_two_stage, touch_evaluator)

    formats = figure_formats(figure_format)

    try:
        crit = Criterion(criterion)
    except ValueError:
        err.print(f"[bold red]error:[/] --criterion {criterion!r}: must be touch or feasible")
        raise typer.Exit(code=2)
    if search not in ("two-stage", "bisection"):
        err.print(f"[bold red]error:[/] --search {search!r}: must be two-stage or bisection")
        raise typer.Exit(code=2)
    if method not in ("indirect", "direct"):
        err.print(f"[bold red]error:[/] --method {method!r}: must be indirect or direct")
        raise typer.Exit(code=2)
    try:
        model = build_from_config(config, link_model)
        spec = apply_avoid(build_spec(model, impose_bounds=False), avoid)
        scan_attempts = []
        with err.status("MADL …") as status:
            def progress(attempt, n):
                status.update(f"{crit.value}: {n} solves; last {attempt.payload_kg:.4g} kg, "
                              f"torque ratio {attempt.max_torque_ratio:.3f}" + ("" if attempt.converged else " (not converged)"))

            if crit is Criterion.TOUCH:
                evaluate = touch_evaluator(spec, method, solver_options(method, None, compile_))
                if scan:
                    if not scan_max > m_min:
                        from madl.errors import InputError

                        raise InputError(f"--scan-max = {scan_max} kg: must be > --m-min = {m_min} kg")
                    for m in np.linspace(m_min, scan_max, 8):
                        attempt = evaluate(float(m), scan_attempts[-1] if scan_attempts else None)
                        scan_attempts.append(attempt)
                        progress(attempt, len(scan_attempts))
                runner = search_two_stage if search == "two-stage" else search_bisection
                jump = default_max_jump(model) if max_jump is None else max_jump
                result = runner(evaluate, m_min=m_min, step=step, e=accuracy, m_max=m_max, max_jump=jump,
                                progress=progress)
            else:
                from madl.ocp.direct import DirectOptions
                from madl.ocp.indirect import IndirectOptions, solve_indirect

                status.update("feasible: seeding from the unbounded optimum at the configured payload …")
                from madl.ocp.direct import solve_direct

                if spec.avoidance is not None and not spec.potential_active:  # hard clearance: direct seed
                    seed = solve_direct(spec, DirectOptions(compile=compile_))
                else:
                    seed = solve_indirect(spec, IndirectOptions(compile=compile_))
                seed_note = (f"unbounded {seed.method} optimum at {spec.payload[0]:g} kg" if seed.success
                             else f"straight line (the unbounded {seed.method} solve did not converge: {seed.status.value})")
                status.update("feasible: maximising the payload in one NLP …")
                result = max_feasible_payload(spec, DirectOptions(compile=compile_), m_max=m_max,
                                              guess=seed if seed.success else None)
    except MadlError as exc:
        fail(exc)
    summary = result.summary()
    summary["config"] = model.config.name if model.config else config
    summary["link_model"] = model.link_model.value
    summary["cost_preset"] = spec.weights.preset
    if spec.avoidance is not None:
        summary["avoidance"] = spec.avoidance.method.value
        clear = None if result.trajectory is None else result.trajectory.clearance
        summary["min_clearance_m"] = None if clear is None else clear["min_clearance_m"]
        summary["clearance"] = clear
    if crit is Criterion.FEASIBLE:
        summary["nlp_seed"] = seed_note
    if crit is Criterion.TOUCH:
        summary["note"] = ("touch depends on the cost weights: the optimal trajectory of this cost, solved without "
                           "the bounds, is what must stay inside them")
    if scan_attempts:
        summary["scan"] = [{"payload_kg": a.payload_kg, "max_torque_ratio": a.max_torque_ratio, "converged": a.converged}
                           for a in scan_attempts]
    if out_dir is not None:
        from madl.ocp.solution import save_trajectory

        out_dir.mkdir(parents=True, exist_ok=True)
        rows = result.attempts
        files = ["summary.json", write_attempts(out_dir / "payload_attempts.csv", rows)]
        if scan_attempts:
            files += scan_figure(scan_attempts + list(rows), out_dir, formats)
        if result.trajectory is not None:
            save_trajectory(result.trajectory, out_dir, extra={"payload_study": summary}, config=model.config)
            files += ["trajectory.csv"] + save_figures(model, result.trajectory, out_dir,
                                                        f"{summary['config']} at {summary['payload_max_kg']:.4g} kg ({crit.value})",
                                                        drawn_obstacles(spec), formats)
        else:
            (out_dir / "summary.json").write_text(json.dumps({"payload_study": summary}, indent=2, default=str) + "\n")
        summary["files"] = files
        summary["out_dir"] = str(out_dir)
    if as_json:
        print(json.dumps(summary, indent=2, default=str))
    else:
        table = Table("quantity", "value", title=f"{summary['config']}: maximum allowable dynamic load")
        for key in ("payload_max_kg", "criterion", "search", "accuracy_kg", "binding_actuator", "binding_time_s",
                    "max_torque_ratio", "solves", "time_s", "success"):
            value = summary.get(key)
            table.add_row(key, f"{value:.4g}" if isinstance(value, float) else str(value))
        out.print(table)
        out.print(summary["message"], markup=False, highlight=False)
    if not result.success:
        err.print(f"[bold red]error:[/] {result.message}", markup=True, highlight=False)
        raise typer.Exit(code=1)


@app.command()
def compare(
    config: str = typer.Argument(..., help="config file or bundled example name"),
    link_models: str = typer.Option("rigid,linear,nonlinear", "--link-models", help="comma-separated link models"),
    feasible: bool = typer.Option(False, "--feasible/--no-feasible", help="also the feasible MADL (one direct NLP per model; slow for flexible links)"),
    accuracy: float = typer.Option(0.1, "--accuracy", help="accuracy e of the touch MADL [kg]"),
    modes: Optional[int] = typer.Option(None, "--modes", help="override the assumed modes per link (e.g. 1 for a quick study)"),
    compile_: bool = typer.Option(True, "--compile/--no-compile", help="compile the CasADi functions with gcc -O1 (cached)"),
    out_dir: Optional[Path] = typer.Option(None, "--out", help="folder for summary.json, overlaid figures, the payload tables and each model's trajectory"),
    figure_format: str = typer.Option("png", "--figure-format", help=FIGURE_FORMAT_HELP),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object on stdout"),
) -> None:
    """The MADL of one task for several link models, in one table with overlaid figures.

    Example: madl compare paper-case1 --link-models rigid,nonlinear --modes 1 --out results/compare
    """
    from madl.studies import compare_link_models

    formats = figure_formats(figure_format)
    models = parse_link_models(link_models)
    try:
        cfg = with_modes(load_config(config), modes)
        with err.status("comparing …") as status:
            rows = compare_link_models(cfg, models, feasible=feasible, e=accuracy, compile=compile_,
                                       progress=lambda text: status.update(text + " …"))
    except MadlError as exc:
        fail(exc)
    summary = compare_output(cfg, rows, out_dir, f"{cfg.name}: touch MADL per link model", formats)
    if as_json:
        print(json.dumps(summary, indent=2, default=str))
    else:
        out.print(compare_table(summary, f"{cfg.name}: maximum allowable dynamic load"))
    if not all(r["success"] for r in summary["rows"]):
        err.print("[bold red]error:[/] at least one study failed (see the table)")
        raise typer.Exit(code=1)


@app.command()
def show(
    folder: Path = typer.Argument(..., help="a trajectory folder (summary.json + trajectory.csv) written with --out"),
    config: Optional[str] = typer.Option(None, "--config", help="the config, if the folder holds none"),
    figures: bool = typer.Option(True, "--figures/--no-figures", help="regenerate the figures into the folder"),
    figure_format: str = typer.Option("png", "--figure-format", help=FIGURE_FORMAT_HELP),
    as_json: bool = typer.Option(False, "--json", help="print the saved summary as one JSON object"),
) -> None:
    """Re-print a saved trajectory's summary and regenerate its figures, without solving anything.

    Example: madl show results/paper-case1/touch-rigid
    """
    from madl.config.schema import LinkModel
    from madl.model.model import build_model
    from madl.ocp.solution import load_trajectory

    formats = figure_formats(figure_format)
    try:
        traj = load_trajectory(folder)
        record = json.loads((folder / "summary.json").read_text())
        summary = traj.summary()
        names = []
        if figures:
            cfg = folder_config(folder, config, None)
            model = build_model(cfg, LinkModel(traj.link_model))
            obstacles = [(tuple(o.centre), o.radius) for o in cfg.obstacles]
            names = save_figures(model, traj, folder, f"{cfg.name} ({traj.link_model}, {traj.method})", obstacles, formats)
    except MadlError as exc:
        fail(exc)
    if as_json:
        print(json.dumps({**record, "figures": names}, indent=2, default=str))
        return
    out.print(trajectory_table(summary, f"{folder}: saved trajectory"))
    prov = record.get("provenance") or {}
    if prov:
        out.print(f"madl {prov.get('madl_version')}, commit {prov.get('git_commit')}, {prov.get('machine')}, "
                  f"written {prov.get('written_utc')}", markup=False, highlight=False)
    if names:
        out.print("figures regenerated: " + ", ".join(names), markup=False, highlight=False)


@app.command()
def animate(
    folder: Path = typer.Argument(..., help="a trajectory folder (summary.json + trajectory.csv) written with --out"),
    config: Optional[str] = typer.Option(None, "--config", help="the config (file or bundled name) the trajectory was solved for (default: the one saved in the folder)"),
    modes: Optional[int] = typer.Option(None, "--modes", help="modes per link, if the solve overrode them (--modes)"),
    fmt: str = typer.Option("gif", "--format", help="gif (Pillow) or mp4 (needs ffmpeg)"),
    deflection_scale: float = typer.Option(1.0, "--deflection-scale", help="exaggerate the link deflection by this factor"),
    frames: int = typer.Option(60, "--frames", help="number of frames"),
    fps: int = typer.Option(15, "--fps", help="frames per second"),
    out_file: Optional[Path] = typer.Option(None, "--out", help="animation file (default FOLDER/animation.FORMAT)"),
) -> None:
    """Animate a saved trajectory: the base moving, the links deflected, obstacles, torque ratios.

    Example: madl animate results/paper-case1/touch-nonlinear --deflection-scale 10
    """
    from madl.config.schema import LinkModel
    from madl.model.model import build_model
    from madl.ocp.solution import load_trajectory
    from madl.plots.animation import animate_trajectory

    try:
        traj = load_trajectory(folder)
        cfg = folder_config(folder, config, modes)
        model = build_model(cfg, LinkModel(traj.link_model))
        obstacles = [(tuple(o.centre), o.radius) for o in cfg.obstacles]
        influence = cfg.task.avoidance.rho0 if cfg.task is not None and cfg.obstacles else None
        target = out_file or folder / f"animation.{fmt}"
        with err.status(f"rendering {frames} frames …"):
            path = animate_trajectory(model, traj, target, fmt=fmt, frames=frames, fps=fps,
                                      deflection_scale=deflection_scale, obstacles=obstacles, influence=influence)
    except MadlError as exc:
        fail(exc)
    out.print(f"written {path}", markup=False, highlight=False)


@app.command()
def run(
    name: str = typer.Argument(..., help="a bundled case study: " + ", ".join(STUDIES)),
    link_models: Optional[str] = typer.Option(
        None, "--link-models", help="comma-separated link models (default: rigid,linear,nonlinear for case 1; linear,nonlinear for case 2)"),
    modes: Optional[int] = typer.Option(None, "--modes", help="override the assumed modes per link (1: minutes; the bundled 2: much longer)"),
    feasible: str = typer.Option("rigid", "--feasible", help="case 1: link models that also get the feasible MADL (comma-separated, 'all' or 'none')"),
    accuracy: float = typer.Option(0.1, "--accuracy", help="case 1: accuracy e of the touch MADL [kg] (the paper's e = 0.1)"),
    after: float = typer.Option(0.5, "--after", help="case 2: length of the free response after tf for the residual vibration [s]"),
    sweep: bool = typer.Option(True, "--sweep/--no-sweep", help="case 3: also the rigid MADL over eta, rho0 and both base readings"),
    compile_: bool = typer.Option(True, "--compile/--no-compile", help="compile the CasADi functions with gcc -O1 (cached)"),
    out_dir: Optional[Path] = typer.Option(None, "--out", help="result folder (default results/NAME)"),
    figure_format: str = typer.Option("png", "--figure-format", help=FIGURE_FORMAT_HELP),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object on stdout"),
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

    Example: madl run paper-case1 --modes 1 --out results/paper-case1
    """
    if name not in STUDIES:
        err.print(f"[bold red]error:[/] {name!r}: no bundled study; available: " + ", ".join(STUDIES))
        raise typer.Exit(code=1)
    formats = figure_formats(figure_format)
    models = parse_link_models(link_models or DEFAULT_LINK_MODELS[name])
    out_dir = out_dir or Path("results") / name
    if name == "paper-case2":
        run_vibration_study(name, models, modes, after, compile_, out_dir, as_json, formats)
        return
    if name == "paper-case3":
        run_obstacle_study(name, models, modes, accuracy, sweep, compile_, out_dir, as_json, formats)
        return
    if feasible == "all":
        feas = list(models)
    elif feasible == "none":
        feas = []
    else:
        feas = parse_link_models(feasible)
    from madl.studies import compare_link_models

    try:
        cfg = with_modes(load_config(name), modes)
        with err.status(f"{name} …") as status:
            rows = compare_link_models(cfg, models, feasible=feas, e=accuracy, compile=compile_,
                                       progress=lambda text: status.update(text + " …"))
    except MadlError as exc:
        fail(exc)
    summary = compare_output(cfg, rows, out_dir, f"{name}: trajectories at the touch MADL", formats)
    summary["study"] = STUDIES[name]
    summary["modes_per_link"] = [link.modes for link in cfg.arm.links]
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    if as_json:
        print(json.dumps(summary, indent=2, default=str))
    else:
        out.print(compare_table(summary, f"{name}: maximum allowable dynamic load"))
        out.print(f"written to {out_dir}/", markup=False, highlight=False)
    if not all(r["success"] for r in summary["rows"]):
        err.print("[bold red]error:[/] at least one study failed (see the table)")
        raise typer.Exit(code=1)


def main() -> None:
    """Console-script entry point."""
    try:
        app()
    except MadlError as exc:  # pragma: no cover - commands catch their own
        for line in str(exc).splitlines():
            err.print(f"error: {line}")
        sys.exit(1)
