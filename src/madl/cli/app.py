"""The ``madl`` command line: parse -> config -> API -> Rich output -> exit code.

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
from rich.console import Console
from rich.table import Table

from madl.config.load import list_examples, load_config
from madl.config.schema import LinkModel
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
out = Console()
err = Console(stderr=True)

LINK_MODEL_HELP = "override the config's link model: rigid, linear or nonlinear"
FIGURE_FORMATS = ("png", "svg", "pdf")
FIGURE_FORMAT_HELP = "figure file formats, comma-separated: png, svg, pdf (e.g. png,pdf for a paper)"


def _link_model(value: Optional[str]) -> Optional[LinkModel]:
    if value is None:
        return None
    try:
        return LinkModel(value)
    except ValueError:
        raise typer.BadParameter(f"{value!r}: must be rigid, linear or nonlinear", param_hint="--link-model")


def _fail(exc: MadlError) -> None:
    for line in str(exc).splitlines():
        err.print(f"[bold red]error:[/] {line}", highlight=False, markup=True)
    raise typer.Exit(code=1)


def _build(config: str, link_model: Optional[str]):
    from madl.model.model import build_model

    cfg = load_config(config)
    return build_model(cfg, _link_model(link_model))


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
        _fail(exc)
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
        model = _build(config, link_model)
    except MadlError as exc:
        _fail(exc)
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
        model = _build(config, link_model)
    except MadlError as exc:
        _fail(exc)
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

    formats = _figure_formats(figure_format)
    if (torques is None) == (prescribed is None):
        err.print("[bold red]error:[/] give exactly one of --torques CSV and --prescribed CSV|task")
        raise typer.Exit(code=2)
    try:
        model = _build(config, link_model)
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
        _fail(exc)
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
    figure_names = _write_figure(fig, out_dir, "simulation", formats)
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


METHOD_HELP = "indirect (Pontryagin + solve_bvp, the paper's method) or direct (Hermite–Simpson + IPOPT)"


def _solver_options(method: str, intervals: Optional[int], compile_: bool):
    from madl.ocp.direct import DirectOptions
    from madl.ocp.indirect import IndirectOptions

    if method == "indirect":
        return IndirectOptions(intervals=intervals, compile=compile_)
    if method == "direct":
        return DirectOptions(intervals=intervals, compile=compile_)
    raise typer.BadParameter(f"{method!r}: must be indirect or direct", param_hint="--method")


def _solve(spec, method: str, options, guess=None, status=None):
    from madl.ocp.direct import solve_direct
    from madl.ocp.indirect import solve_indirect

    def progress(text: str) -> None:
        if status is not None:
            status.update(f"{method}: {text} …")

    return (solve_indirect if method == "indirect" else solve_direct)(spec, options, guess=guess, progress=progress)


def _trajectory_table(summary: dict, title: str) -> Table:
    table = Table("quantity", "value", title=title)
    rows = [
        ("status", summary["status"]),
        ("method", f"{summary['method']} ({summary['scheme']})"),
        ("link model", summary["link_model"]),
        ("payload", f"{summary['payload_kg']:g} kg"),
        ("cost J", f"{summary['cost']:.6g}"),
        ("terminal residual", f"{summary['terminal_residual']:.3g}"),
        ("replay h (≤ ε)", "—" if summary["replay_h"] is None else f"{summary['replay_h']:.3g} (ε = {summary['epsilon']:g})"),
        ("max torque ratio", "—" if summary["max_torque_ratio"] is None else
         f"{summary['max_torque_ratio']:.4f} ({summary['binding_actuator']} at {summary['binding_time_s']:.3f} s)"),
        ("bounds imposed", str(summary["bounds_imposed"])),
        ("mesh", f"{summary['mesh_intervals']} intervals (ω_max = {summary['omega_max_rad_s']:.4g} rad/s)"),
        ("solve time", f"{summary['solve_time_s']:.3g} s"),
    ]
    for key, value in rows:
        table.add_row(key, value)
    return table


AVOID_HELP = ("obstacles: potential (cost term, eq. 3.11), constraint (hard clearance, direct solver) or none "
              "(ignore them); default: the config's task.avoidance")


def _apply_avoid(spec, avoid: Optional[str]):
    """The spec with the --avoid choice applied."""
    import dataclasses

    from madl.ocp.avoidance import AvoidMethod

    if avoid is None:
        return spec
    if avoid not in ("potential", "constraint", "none"):
        raise typer.BadParameter(f"{avoid!r}: must be potential, constraint or none", param_hint="--avoid")
    if avoid == "none":
        return spec.with_avoidance(None)
    if spec.avoidance is None:
        raise typer.BadParameter(f"{avoid!r}: the config has no [[obstacles]]", param_hint="--avoid")
    return spec.with_avoidance(dataclasses.replace(spec.avoidance, method=AvoidMethod(avoid)))


def _obstacles(spec) -> list:
    """Obstacles to draw: the config's, also when --avoid none ignores them in the solve."""
    cfg = spec.model.config
    if cfg is not None and cfg.obstacles:
        return [(tuple(o.centre), o.radius) for o in cfg.obstacles]
    return [] if spec.avoidance is None else [(o.centre, o.radius) for o in spec.avoidance.obstacles]


def _figure_formats(text: str) -> tuple[str, ...]:
    """'png,pdf' -> ('png', 'pdf'); a clear usage error otherwise."""
    formats = tuple(dict.fromkeys(part.strip().lower() for part in text.split(",") if part.strip()))
    bad = [f for f in formats if f not in FIGURE_FORMATS]
    if bad or not formats:
        raise typer.BadParameter(f"{text!r}: must be one or more of {', '.join(FIGURE_FORMATS)}, comma-separated",
                                 param_hint="--figure-format")
    return formats


def _write_figure(fig, out_dir: Path, stem: str, formats=("png",)) -> list[str]:
    """Save ``fig`` as ``out_dir/stem.<format>`` for each format, close it; the file names."""
    import matplotlib.pyplot as plt

    names = []
    for fmt in formats:
        fig.savefig(out_dir / f"{stem}.{fmt}", dpi=120 if fmt == "png" else None)
        names.append(f"{stem}.{fmt}")
    plt.close(fig)
    return names


def _write_attempts(path: Path, attempts) -> str:
    """Every payload a search tried, one row each, as ``path`` (CSV, SI units in the header)."""
    from madl.io.timeseries import write_timeseries

    rows = list(attempts)

    def opt(values):
        return np.array([np.nan if v is None else v for v in values], dtype=float)

    write_timeseries(path, [
        ("payload", "kg", np.array([a.payload_kg for a in rows])),
        ("max_torque_ratio", "", np.array([min(a.max_torque_ratio, 1e300) for a in rows])),
        ("converged", "", np.array([float(a.converged) for a in rows])),
        ("allowed", "", np.array([float(a.allowed) for a in rows])),
        ("cost", "", np.array([a.cost for a in rows])),
        ("binding_time", "s", opt(a.binding_time_s for a in rows)),
        ("solves", "", np.array([float(a.n_solves) for a in rows])),
        ("solve_time", "s", np.array([a.solve_time_s for a in rows])),
    ])
    return path.name


def _save_figures(model, traj, out_dir: Path, title: str, obstacles=(), formats=("png",)) -> list[str]:
    from madl.plots.trajectory import trajectory_figures

    names = []
    for stem, fig in trajectory_figures(model, traj, title=title, obstacles=obstacles).items():
        names += _write_figure(fig, out_dir, stem, formats)
    return names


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

    formats = _figure_formats(figure_format)
    if method not in ("indirect", "direct"):
        err.print(f"[bold red]error:[/] --method {method!r}: must be indirect or direct")
        raise typer.Exit(code=2)
    try:
        model = _build(config, link_model)
        spec = _apply_avoid(build_spec(model, payload_mass=payload, impose_bounds=bounds), avoid)
        options = _solver_options(method, intervals, compile_)
        with err.status(f"solving ({method}, {model.link_model.value}, {spec.payload[0]:g} kg) …") as status:
            traj = _solve(spec, method, options, status=status)
    except MadlError as exc:
        _fail(exc)
    summary = traj.summary()
    summary["config"] = model.config.name if model.config else config
    if out_dir is not None:
        from madl.ocp.solution import save_trajectory

        save_trajectory(traj, out_dir, extra={"config": model.config.name if model.config else config}, config=model.config)
        summary["figures"] = _save_figures(model, traj, out_dir, f"{summary['config']} ({model.link_model.value}, {method})",
                                           _obstacles(spec), formats)
        summary["out_dir"] = str(out_dir)
    if as_json:
        print(json.dumps(summary, indent=2))
    else:
        out.print(_trajectory_table(summary, f"{summary['config']}: optimal trajectory"))
    if not traj.success:
        err.print(f"[bold red]error:[/] {traj.message}", markup=True, highlight=False)
        raise typer.Exit(code=1)


def _scan_figure(attempts, out_dir: Path, formats=("png",)) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4), constrained_layout=True)
    pts = sorted((a.payload_kg, a.max_torque_ratio) for a in attempts if np.isfinite(a.max_torque_ratio))
    if pts:
        ax.plot(*zip(*pts), "o-", color="tab:blue", label="largest torque ratio")
    ax.axhline(1.0, color="k", lw=0.8, ls="--", label="envelope")
    ax.set_xlabel("payload m_p [kg]")
    ax.set_ylabel("max |u + K2·ω| / K1")
    ax.grid(alpha=0.3)
    ax.legend()
    return _write_figure(fig, out_dir, "payload_scan", formats)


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
    from madl.payload import (Criterion, SearchMethod, default_max_jump, max_feasible_payload, search_bisection,
                              search_two_stage, touch_evaluator)

    formats = _figure_formats(figure_format)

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
        model = _build(config, link_model)
        spec = _apply_avoid(build_spec(model, impose_bounds=False), avoid)
        scan_attempts = []
        with err.status("MADL …") as status:
            def progress(attempt, n):
                status.update(f"{crit.value}: {n} solves; last {attempt.payload_kg:.4g} kg, "
                              f"torque ratio {attempt.max_torque_ratio:.3f}" + ("" if attempt.converged else " (not converged)"))

            if crit is Criterion.TOUCH:
                evaluate = touch_evaluator(spec, method, _solver_options(method, None, compile_))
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
        _fail(exc)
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
        files = ["summary.json", _write_attempts(out_dir / "payload_attempts.csv", rows)]
        if scan_attempts:
            files += _scan_figure(scan_attempts + list(rows), out_dir, formats)
        if result.trajectory is not None:
            save_trajectory(result.trajectory, out_dir, extra={"payload_study": summary}, config=model.config)
            files += ["trajectory.csv"] + _save_figures(model, result.trajectory, out_dir,
                                                        f"{summary['config']} at {summary['payload_max_kg']:.4g} kg ({crit.value})",
                                                        _obstacles(spec), formats)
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


def _parse_link_models(text: str) -> list[LinkModel]:
    models = []
    for part in text.split(","):
        part = part.strip()
        try:
            models.append(LinkModel(part))
        except ValueError:
            raise typer.BadParameter(f"{part!r}: must be rigid, linear or nonlinear", param_hint="--link-models")
    return models


def _compare_output(cfg, rows, out_dir: Optional[Path], title: str, formats=("png",)) -> dict:
    from madl.plots.trajectory import trajectory_figures

    summary = {"config": cfg.name, "rows": [r.summary() for r in rows]}
    if out_dir is not None:
        from madl.ocp.solution import save_trajectory

        out_dir.mkdir(parents=True, exist_ok=True)
        done = [r for r in rows if r.touch.trajectory is not None]
        if done:
            figs = trajectory_figures([r.model for r in done], [r.touch.trajectory for r in done],
                                      [r.link_model for r in done], title=title)
            summary["figures"] = [name for stem, fig in figs.items() for name in _write_figure(fig, out_dir, stem, formats)]
        tables = []
        for r in rows:
            tables.append(_write_attempts(out_dir / f"payload_attempts-touch-{r.link_model}.csv", r.touch.attempts))
            if r.feasible is not None:
                tables.append(_write_attempts(out_dir / f"payload_attempts-feasible-{r.link_model}.csv", r.feasible.attempts))
        summary["payload_tables"] = tables
        for r in done:
            save_trajectory(r.touch.trajectory, out_dir / f"touch-{r.link_model}", extra={"payload_study": r.touch.summary()},
                            config=cfg)
            if r.feasible is not None and r.feasible.trajectory is not None:
                save_trajectory(r.feasible.trajectory, out_dir / f"feasible-{r.link_model}",
                                extra={"payload_study": r.feasible.summary()}, config=cfg)
        (out_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
        summary["out_dir"] = str(out_dir)
    return summary


def _compare_table(summary: dict, title: str) -> Table:
    table = Table("link model", "touch MADL [kg]", "binding", "cost at MADL", "peak ratio", "peak tip defl. [mm]",
                  "feasible MADL [kg]", "solves", "time [s]", title=title)

    def fmt(v, spec=".4g"):
        return "—" if v is None else format(v, spec)

    for r in summary["rows"]:
        binding = "—" if r["touch_binding_actuator"] is None else f"{r['touch_binding_actuator']} @ {r['touch_binding_time_s']:.2f} s"
        if r.get("touch_limited_by") == "failed_solve":
            binding = "failed solve above (not a bound)"
        table.add_row(r["link_model"], fmt(r["touch_kg"]), binding, fmt(r["cost_at_touch"]), fmt(r["peak_torque_ratio"], ".3f"),
                      fmt(None if r["peak_tip_deflection_m"] is None else 1e3 * r["peak_tip_deflection_m"], ".3g"),
                      fmt(r["feasible_kg"]), str(r["touch_solves"]), f"{r['touch_time_s']:.1f}")
    return table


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

    formats = _figure_formats(figure_format)
    models = _parse_link_models(link_models)
    try:
        cfg = _with_modes(load_config(config), modes)
        with err.status("comparing …") as status:
            rows = compare_link_models(cfg, models, feasible=feasible, e=accuracy, compile=compile_,
                                       progress=lambda text: status.update(text + " …"))
    except MadlError as exc:
        _fail(exc)
    summary = _compare_output(cfg, rows, out_dir, f"{cfg.name}: touch MADL per link model", formats)
    if as_json:
        print(json.dumps(summary, indent=2, default=str))
    else:
        out.print(_compare_table(summary, f"{cfg.name}: maximum allowable dynamic load"))
    if not all(r["success"] for r in summary["rows"]):
        err.print("[bold red]error:[/] at least one study failed (see the table)")
        raise typer.Exit(code=1)


def _folder_config(folder: Path, config: Optional[str], modes: Optional[int]):
    """The config given, else the one saved in the folder; with --modes applied."""
    from madl.errors import InputError
    from madl.ocp.solution import saved_config

    if config is not None:
        return _with_modes(load_config(config), modes)
    cfg = saved_config(folder)
    if cfg is None:
        raise InputError(f"{folder}: this folder holds no config_as_solved (written by an older madl); pass --config")
    return _with_modes(cfg, modes)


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

    formats = _figure_formats(figure_format)
    try:
        traj = load_trajectory(folder)
        record = json.loads((folder / "summary.json").read_text())
        summary = traj.summary()
        names = []
        if figures:
            cfg = _folder_config(folder, config, None)
            model = build_model(cfg, LinkModel(traj.link_model))
            obstacles = [(tuple(o.centre), o.radius) for o in cfg.obstacles]
            names = _save_figures(model, traj, folder, f"{cfg.name} ({traj.link_model}, {traj.method})", obstacles, formats)
    except MadlError as exc:
        _fail(exc)
    if as_json:
        print(json.dumps({**record, "figures": names}, indent=2, default=str))
        return
    out.print(_trajectory_table(summary, f"{folder}: saved trajectory"))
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
        cfg = _folder_config(folder, config, modes)
        model = build_model(cfg, LinkModel(traj.link_model))
        obstacles = [(tuple(o.centre), o.radius) for o in cfg.obstacles]
        influence = cfg.task.avoidance.rho0 if cfg.task is not None and cfg.obstacles else None
        target = out_file or folder / f"animation.{fmt}"
        with err.status(f"rendering {frames} frames …"):
            path = animate_trajectory(model, traj, target, fmt=fmt, frames=frames, fps=fps,
                                      deflection_scale=deflection_scale, obstacles=obstacles, influence=influence)
    except MadlError as exc:
        _fail(exc)
    out.print(f"written {path}", markup=False, highlight=False)


STUDIES = {
    "paper-case1": "case study 1 (section 4.1): minimum effort, MADL for rigid, linear and nonlinear links",
    "paper-case2": "case study 2 (section 4.2): minimum vibration against minimum effort, linear and nonlinear links",
    "paper-case3": "case study 3 (section 4.3): MADL with and without the obstacle, and its dependence on eta and rho0",
}
DEFAULT_LINK_MODELS = {"paper-case1": "rigid,linear,nonlinear", "paper-case2": "linear,nonlinear",
                       "paper-case3": "rigid,linear,nonlinear"}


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
    formats = _figure_formats(figure_format)
    models = _parse_link_models(link_models or DEFAULT_LINK_MODELS[name])
    out_dir = out_dir or Path("results") / name
    if name == "paper-case2":
        _run_vibration(name, models, modes, after, compile_, out_dir, as_json, formats)
        return
    if name == "paper-case3":
        _run_obstacle(name, models, modes, accuracy, sweep, compile_, out_dir, as_json, formats)
        return
    if feasible == "all":
        feas = list(models)
    elif feasible == "none":
        feas = []
    else:
        feas = _parse_link_models(feasible)
    from madl.studies import compare_link_models

    try:
        cfg = _with_modes(load_config(name), modes)
        with err.status(f"{name} …") as status:
            rows = compare_link_models(cfg, models, feasible=feas, e=accuracy, compile=compile_,
                                       progress=lambda text: status.update(text + " …"))
    except MadlError as exc:
        _fail(exc)
    summary = _compare_output(cfg, rows, out_dir, f"{name}: trajectories at the touch MADL", formats)
    summary["study"] = STUDIES[name]
    summary["modes_per_link"] = [link.modes for link in cfg.arm.links]
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    if as_json:
        print(json.dumps(summary, indent=2, default=str))
    else:
        out.print(_compare_table(summary, f"{name}: maximum allowable dynamic load"))
        out.print(f"written to {out_dir}/", markup=False, highlight=False)
    if not all(r["success"] for r in summary["rows"]):
        err.print("[bold red]error:[/] at least one study failed (see the table)")
        raise typer.Exit(code=1)


def _run_obstacle(name, models, modes, accuracy, sweep, compile_, out_dir: Path, as_json: bool, formats=("png",)) -> None:
    import dataclasses

    from madl.ocp.solution import save_trajectory
    from madl.plots.trajectory import path_figure, torques_figure
    from madl.studies.obstacle import obstacle_study, potential_sweep

    try:
        cfg = _with_modes(load_config(name), modes)
        with err.status(f"{name} …") as status:
            rows = obstacle_study(cfg, models, e=accuracy, compile=compile_, progress=lambda t: status.update(t + " …"))
            sweep_rows = potential_sweep(cfg, e=accuracy, compile=compile_,
                                         progress=lambda t: status.update(t + " …")) if sweep else []
    except MadlError as exc:
        _fail(exc)
    av = cfg.task.avoidance
    summary = {"config": cfg.name, "study": STUDIES[name], "modes_per_link": [link.modes for link in cfg.arm.links],
               "avoidance": av.model_dump(), "obstacles": [o.model_dump() for o in cfg.obstacles],
               "rows": [r.summary() for r in rows], "sweep": [dataclasses.asdict(r) for r in sweep_rows]}
    out_dir.mkdir(parents=True, exist_ok=True)
    obstacles = [(tuple(o.centre), o.radius) for o in cfg.obstacles]
    done = [r for r in rows if r.with_obstacle.trajectory is not None]
    figures = []
    if done:
        items = [(r.model, r.with_obstacle.trajectory, f"{r.link_model}, obstacle") for r in done]
        items += [(r.model, r.without.trajectory, f"{r.link_model}, no obstacle") for r in done if r.without.trajectory is not None]
        figs = {"path": path_figure([i[0] for i in items], [i[1] for i in items], [i[2] for i in items],
                                    f"{name}: paths at the touch MADL (Fig. 10a)", obstacles),
                "torques": torques_figure([i[0] for i in items], [i[1] for i in items], [i[2] for i in items],
                                          f"{name}: torques at the touch MADL (Fig. 10b)")}
        for stem, fig in figs.items():
            figures += _write_figure(fig, out_dir, stem, formats)
    tables = []
    for r in rows:
        for tag, res in (("with", r.with_obstacle), ("without", r.without)):
            tables.append(_write_attempts(out_dir / f"payload_attempts-{tag}-{r.link_model}.csv", res.attempts))
            if res.trajectory is not None:
                save_trajectory(res.trajectory, out_dir / f"touch-{tag}-{r.link_model}", extra={"payload_study": res.summary()},
                                config=cfg)
    summary["figures"] = figures
    summary["payload_tables"] = tables
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    if as_json:
        print(json.dumps(summary, indent=2, default=str))
    else:
        def kg(v):
            return "none" if v is None else f"{v:.4g}"

        table = Table("links", "MADL without [kg]", "MADL with obstacle [kg]", "binding (with)", "min clearance [m]",
                      "closest part", title=f"{name}: touch MADL, eta = {av.eta:g}, rho0 = {av.rho0:g} m, base: {av.base}")
        for r in summary["rows"]:
            table.add_row(r["link_model"], kg(r["madl_without_kg"]), kg(r["madl_with_kg"]), str(r["binding_with"]),
                          "—" if r["min_clearance_m"] is None else f"{r['min_clearance_m']:.3f}", str(r["closest_part"]))
        out.print(table)
        if sweep_rows:
            st = Table("base", "eta", "rho0 [m]", "rigid MADL [kg]", "binding", "min clearance [m]",
                       title="rigid touch MADL against the potential's parameters")
            for r in sweep_rows:
                st.add_row(r.base, f"{r.eta:g}", f"{r.rho0:g}", kg(r.madl_kg), str(r.binding),
                           "—" if r.min_clearance_m is None else f"{r.min_clearance_m:.3f}")
            out.print(st)
        out.print(f"written to {out_dir}/", markup=False, highlight=False)
    failed = [r for r in summary["rows"] if not r["success"]]
    for r in failed:
        err.print(f"[bold red]error:[/] {r['link_model']}: {r['message_with'] if r['madl_with_kg'] is None else r['message_without']}",
                  markup=True, highlight=False)
    if failed:
        raise typer.Exit(code=1)


def _vibration_table(summary: dict, title: str) -> Table:
    table = Table("links", "cost", "½∫uᵀu", "peak defl. [mm]", "RMS defl. [mm]", "E_f peak, mean [J]",
                  "E_f after [J]", "ratio", title=title)

    def mm(values):
        return "—" if values is None else "/".join(f"{1e3 * v:.2g}" for v in values)

    def g(v, spec=".3g"):
        return "—" if v is None else format(v, spec)

    for r in summary["rows"]:
        energy = "—" if not r["success"] else f"{r['peak_flexural_energy_J']:.3g}, {r['mean_flexural_energy_J']:.3g}"
        table.add_row(r["link_model"], r["cost_preset"] if r["success"] else f"{r['cost_preset']} ({r['status']})",
                      g(r.get("effort"), ".4g"), mm(r.get("peak_tip_deflection_m")), mm(r.get("rms_tip_deflection_m")),
                      energy, g(r.get("residual_flexural_energy_J"), ".1e"), g(r["max_torque_ratio"]))
    return table


def _run_vibration(name, models, modes, after, compile_, out_dir: Path, as_json: bool, formats=("png",)) -> None:
    from madl.studies.vibration import vibration_study

    if not np.isfinite(after) or after <= 0:
        raise typer.BadParameter(f"{after} s: must be > 0", param_hint="--after")
    try:
        cfg = _with_modes(load_config(name), modes)
        with err.status(f"{name} …") as status:
            rows = vibration_study(cfg, models, after_s=after, compile=compile_,
                                   progress=lambda text: status.update(text + " …"))
    except MadlError as exc:
        _fail(exc)
    summary = {"config": cfg.name, "study": STUDIES[name], "modes_per_link": [link.modes for link in cfg.arm.links],
               "payload_kg": cfg.payload.mass, "rows": [r.summary() for r in rows]}
    _write_vibration(rows, summary, out_dir, name, formats)
    if as_json:
        print(json.dumps(summary, indent=2, default=str))
    else:
        out.print(_vibration_table(summary, f"{name}: vibration, bounds not imposed, {cfg.payload.mass:g} kg payload "
                                            "(deflections: link 1/link 2)"))
        out.print(f"written to {out_dir}/", markup=False, highlight=False)
    failed = [r for r in summary["rows"] if not r["success"]]
    for r in failed:
        err.print(f"[bold red]error:[/] {r['link_model']}, {r['cost_preset']}: {r['message']}", markup=True, highlight=False)
    if failed:
        raise typer.Exit(code=1)


def _write_vibration(rows, summary: dict, out_dir: Path, name: str, formats=("png",)) -> None:
    from madl.ocp.solution import save_trajectory
    from madl.plots.trajectory import deflection_figure, path_figure, torques_figure

    out_dir.mkdir(parents=True, exist_ok=True)
    done = [r for r in rows if r.trajectory.success]
    figures = []
    for cost in dict.fromkeys(r.cost for r in done):
        sel = [r for r in done if r.cost == cost]
        figs = {
            f"path-{cost}": path_figure([r.model for r in sel], [r.trajectory for r in sel], [r.link_model for r in sel],
                                        f"{name}: {cost} paths (Fig. 8)"),
            f"torques-{cost}": torques_figure([r.model for r in sel], [r.trajectory for r in sel],
                                              [r.link_model for r in sel], f"{name}: {cost} torques"),
        }
        for stem, fig in figs.items():
            figures += _write_figure(fig, out_dir, stem, formats)
    if done:
        fig = deflection_figure([r.model for r in done], [r.trajectory for r in done],
                                [f"{r.link_model}, {r.cost}" for r in done], f"{name}: flexural deflections (Fig. 9)")
        figures += _write_figure(fig, out_dir, "deflection", formats)
    for r in rows:
        save_trajectory(r.trajectory, out_dir / f"{r.cost}-{r.link_model}", extra={"vibration": r.summary()},
                        config=r.model.config)
    summary["figures"] = figures
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    summary["out_dir"] = str(out_dir)


def _with_modes(cfg, modes: Optional[int]):
    if modes is None:
        return cfg
    from madl.config.load import config_to_dict, parse_config

    data = config_to_dict(cfg)
    for link in data["arm"]["links"]:
        link["modes"] = modes
    return parse_config(data)


def main() -> None:
    """Console-script entry point."""
    try:
        app()
    except MadlError as exc:  # pragma: no cover - commands catch their own
        for line in str(exc).splitlines():
            err.print(f"error: {line}")
        sys.exit(1)
