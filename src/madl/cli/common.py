"""Shared pieces of the command line: consoles, option help, parsing, figure and table writers."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from madl.config.load import load_config
from madl.config.schema import LinkModel
from madl.errors import MadlError

__all__ = ["out", "err", "LINK_MODEL_HELP", "FIGURE_FORMATS", "FIGURE_FORMAT_HELP", "METHOD_HELP", "AVOID_HELP",
           "parse_link_model", "fail", "build_from_config", "with_modes", "parse_link_models", "figure_formats",
           "write_figure", "write_attempts", "save_figures", "scan_figure", "drawn_obstacles", "apply_avoid",
           "solver_options", "solve_spec", "trajectory_table", "folder_config"]

out = Console()
err = Console(stderr=True)

LINK_MODEL_HELP = "override the config's link model: rigid, linear or nonlinear"
FIGURE_FORMATS = ("png", "svg", "pdf")
FIGURE_FORMAT_HELP = "figure file formats, comma-separated: png, svg, pdf (e.g. png,pdf for a paper)"
METHOD_HELP = "indirect (Pontryagin + solve_bvp, the paper's method) or direct (Hermite–Simpson + IPOPT)"
AVOID_HELP = ("obstacles: potential (cost term, eq. 3.11), constraint (hard clearance, direct solver) or none "
              "(ignore them); default: the config's task.avoidance")


def parse_link_model(value: Optional[str]) -> Optional[LinkModel]:
    if value is None:
        return None
    try:
        return LinkModel(value)
    except ValueError:
        raise typer.BadParameter(f"{value!r}: must be rigid, linear or nonlinear", param_hint="--link-model")


def fail(exc: MadlError) -> None:
    for line in str(exc).splitlines():
        err.print(f"[bold red]error:[/] {line}", highlight=False, markup=True)
    raise typer.Exit(code=1)


def build_from_config(config: str, link_model: Optional[str]):
    from madl.model.model import build_model

    cfg = load_config(config)
    return build_model(cfg, parse_link_model(link_model))


def with_modes(cfg, modes: Optional[int]):
    if modes is None:
        return cfg
    from madl.config.load import config_to_dict, parse_config

    data = config_to_dict(cfg)
    for link in data["arm"]["links"]:
        link["modes"] = modes
    return parse_config(data)


def parse_link_models(text: str) -> list[LinkModel]:
    models = []
    for part in text.split(","):
        part = part.strip()
        try:
            models.append(LinkModel(part))
        except ValueError:
            raise typer.BadParameter(f"{part!r}: must be rigid, linear or nonlinear", param_hint="--link-models")
    return models


def figure_formats(text: str) -> tuple[str, ...]:
    """'png,pdf' -> ('png', 'pdf'); a clear usage error otherwise."""
    formats = tuple(dict.fromkeys(part.strip().lower() for part in text.split(",") if part.strip()))
    bad = [f for f in formats if f not in FIGURE_FORMATS]
    if bad or not formats:
        raise typer.BadParameter(f"{text!r}: must be one or more of {', '.join(FIGURE_FORMATS)}, comma-separated",
                                 param_hint="--figure-format")
    return formats


def write_figure(fig, out_dir: Path, stem: str, formats=("png",)) -> list[str]:
    """Save ``fig`` as ``out_dir/stem.<format>`` for each format, close it; the file names."""
    import matplotlib.pyplot as plt

    names = []
    for fmt in formats:
        fig.savefig(out_dir / f"{stem}.{fmt}", dpi=120 if fmt == "png" else None)
        names.append(f"{stem}.{fmt}")
    plt.close(fig)
    return names


def write_attempts(path: Path, attempts) -> str:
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


def save_figures(model, traj, out_dir: Path, title: str, obstacles=(), formats=("png",)) -> list[str]:
    from madl.plots.trajectory import trajectory_figures

    names = []
    for stem, fig in trajectory_figures(model, traj, title=title, obstacles=obstacles).items():
        names += write_figure(fig, out_dir, stem, formats)
    return names


def scan_figure(attempts, out_dir: Path, formats=("png",)) -> list[str]:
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
    return write_figure(fig, out_dir, "payload_scan", formats)


def drawn_obstacles(spec) -> list:
    """Obstacles to draw: the config's, also when --avoid none ignores them in the solve."""
    cfg = spec.model.config
    if cfg is not None and cfg.obstacles:
        return [(tuple(o.centre), o.radius) for o in cfg.obstacles]
    return [] if spec.avoidance is None else [(o.centre, o.radius) for o in spec.avoidance.obstacles]


def apply_avoid(spec, avoid: Optional[str]):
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


def solver_options(method: str, intervals: Optional[int], compile_: bool):
    from madl.ocp.direct import DirectOptions
    from madl.ocp.indirect import IndirectOptions

    if method == "indirect":
        return IndirectOptions(intervals=intervals, compile=compile_)
    if method == "direct":
        return DirectOptions(intervals=intervals, compile=compile_)
    raise typer.BadParameter(f"{method!r}: must be indirect or direct", param_hint="--method")


def solve_spec(spec, method: str, options, guess=None, status=None):
    from madl.ocp.direct import solve_direct
    from madl.ocp.indirect import solve_indirect

    def progress(text: str) -> None:
        if status is not None:
            status.update(f"{method}: {text} …")

    return (solve_indirect if method == "indirect" else solve_direct)(spec, options, guess=guess, progress=progress)


def trajectory_table(summary: dict, title: str) -> Table:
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


def folder_config(folder: Path, config: Optional[str], modes: Optional[int]):
    """The config given, else the one saved in the folder; with --modes applied."""
    from madl.errors import InputError
    from madl.ocp.solution import saved_config

    if config is not None:
        return with_modes(load_config(config), modes)
    cfg = saved_config(folder)
    if cfg is None:
        raise InputError(f"{folder}: this folder holds no config_as_solved (written by an older madl); pass --config")
    return with_modes(cfg, modes)
