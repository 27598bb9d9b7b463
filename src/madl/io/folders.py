"""Result folders: what ``madl solve``, ``payload`` and the studies write, in one place.

A trajectory folder holds ``trajectory.csv``, ``summary.json`` and its figures;
a payload folder also ``payload_attempts.csv`` (every payload tried). Figures
are written first and ``summary.json`` last (atomically), so a folder with a
``summary.json`` is complete.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from madl.io.jsonio import write_json
from madl.io.timeseries import write_timeseries
from madl.io.trajectory import save_trajectory

__all__ = ["FIGURE_FORMATS", "write_figure", "write_attempts", "trajectory_figure_files", "write_solve_folder",
           "write_payload_folder", "write_simulation_folder", "write_compare_folder", "write_obstacle_folder",
           "write_vibration_folder", "config_obstacles"]

FIGURE_FORMATS = ("png", "svg", "pdf")


def write_figure(fig, folder: Path, stem: str, formats=("png",)) -> list[str]:
    """Save ``fig`` as ``folder/stem.<format>`` for each format; the file names."""
    names = []
    for fmt in formats:
        fig.savefig(Path(folder) / f"{stem}.{fmt}", dpi=120 if fmt == "png" else None)
        names.append(f"{stem}.{fmt}")
    return names


def write_attempts(path: Path, attempts) -> str:
    """Every payload a search tried, one row each, as ``path`` (CSV, SI units in the header).

    A solve that did not converge has no torque ratio, binding time or cost: those cells are empty
    (read them with ``read_timeseries(path, missing=True)``; summary.json keeps its last iterate's cost).
    """

    rows = list(attempts)

    def if_converged(values):  # NaN (an empty cell) where the solve failed or there is no value
        return np.array([v if a.converged and v is not None else np.nan for a, v in zip(rows, values)], dtype=float)

    write_timeseries(path, [
        ("payload", "kg", np.array([a.payload_kg for a in rows])),
        ("max_torque_ratio", "", if_converged(a.max_torque_ratio for a in rows)),
        ("converged", "", np.array([float(a.converged) for a in rows])),
        ("allowed", "", np.array([float(a.allowed) for a in rows])),
        ("cost", "", if_converged(a.cost for a in rows)),
        ("binding_time", "s", if_converged(a.binding_time_s for a in rows)),
        ("solves", "", np.array([float(a.n_solves) for a in rows])),
        ("solve_time", "s", np.array([a.solve_time_s for a in rows])),
    ], missing=True)
    return Path(path).name


def config_obstacles(config, spec=None) -> list:
    """Obstacles to draw: the config's (also when the solve ignored them), else the spec's."""
    if config is not None and config.obstacles:
        return [(tuple(o.centre), o.radius) for o in config.obstacles]
    if spec is not None and spec.avoidance is not None:
        return [(o.centre, o.radius) for o in spec.avoidance.obstacles]
    return []


def trajectory_figure_files(model, traj, folder: Path, title: str, obstacles=(), formats=("png",)) -> list[str]:
    """Write the path, angles, torques (and deflection) figures of ``traj``; the file names."""
    from madl.plots.trajectory import trajectory_figures

    names = []
    for stem, fig in trajectory_figures(model, traj, title=title, obstacles=obstacles).items():
        names += write_figure(fig, folder, stem, formats)
    return names


def write_solve_folder(folder: Path, spec, traj, formats=("png",), title: str | None = None) -> list[str]:
    """A solved trajectory's folder: figures, trajectory.csv, then summary.json; the file names."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    cfg = spec.model.config
    name = cfg.name if cfg is not None else "madl"
    title = title or f"{name} ({spec.model.link_model.value}, {traj.method.value})"
    figures = trajectory_figure_files(spec.model, traj, folder, title, config_obstacles(cfg, spec), formats)
    save_trajectory(traj, folder, extra={"config": name, "figures": figures}, config=cfg)
    return ["summary.json", "trajectory.csv", *figures]


def write_payload_folder(folder: Path, study, formats=("png",)) -> list[str]:
    """A payload study's folder: every attempt, the scan figure, the trajectory at the maximum, summary.json (and
    with ``--compare-extremals`` each extremal's search's attempts, ``extremal_start_attempts.csv`` and
    ``extremal_other_attempts.csv``)."""
    from madl.plots.payload import scan_figure

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    spec, res = study.spec, study.result
    cfg = spec.model.config
    files = [write_attempts(folder / "payload_attempts.csv", res.attempts)]
    if study.extremals is not None:  # --compare-extremals: each extremal's own search
        for name, side in (("start", study.extremals.start), ("other", study.extremals.other)):
            if side is not None:
                files.append(write_attempts(folder / f"extremal_{name}_attempts.csv", side.attempts))
    if study.scan:
        files += write_figure(scan_figure(list(study.scan) + list(res.attempts)), folder, "payload_scan", formats)
    summary = study.summary()
    # --compare-extremals without a cheapest extremal: no trajectory is the answer's
    answered = study.extremals is None or study.extremals.cheapest is not None
    if res.trajectory is not None and answered:
        title = f"{summary['config']} at {res.payload_max_kg:.4g} kg ({res.criterion.value})"
        files += trajectory_figure_files(spec.model, res.trajectory, folder, title, config_obstacles(cfg, spec), formats)
        summary["files"] = ["summary.json", "trajectory.csv", *files]
        save_trajectory(res.trajectory, folder, extra={"payload_study": summary}, config=cfg)
        return summary["files"]
    summary["files"] = ["summary.json", *files]
    write_json(folder / "summary.json", {"payload_study": summary})
    return summary["files"]


def write_simulation_folder(folder: Path, model, run, formats=("png",)) -> dict:
    """simulation.csv (columns in docs/conventions.md), the figure, then summary.json; the summary."""
    from madl import __version__
    from madl.plots.robot import simulation_figure

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    res, kind, defl = run.result, run.kind, run.tip_deflection
    lay = model.layout
    if run.motion is not None and kind == "prescribed":
        run.motion.to_csv(folder / "prescribed_motion.csv")
    units = lay.q_units() + lay.v_units()
    cols = [("t", "s", res.t)]
    cols += [(name, unit, res.x[k]) for k, (name, unit) in enumerate(zip(lay.x_names, units))]
    cols += [(name, "N*m", res.u[k]) for k, name in enumerate(lay.u_names)]
    tip = model.tip(res.x[: lay.nq], res.payload) if res.t.size else np.zeros((2, 0))
    cols += [("x_e", "m", tip[0]), ("y_e", "m", tip[1])]
    if kind == "prescribed":
        cols += [(f"tip_deflection_{i + 1}", "m", defl[i]) for i in range(lay.n_links)]
        cols += [("tip_deviation", "m", res.tip_deviation)]
    else:
        cols += [("energy", "J", res.energy), ("work", "J", res.work),
                 ("constraint_residual", "m/s", res.constraint_residual)]
    write_timeseries(folder / "simulation.csv", cols)
    name = model.config.name if model.config else ""
    figure_names = []
    if res.t.size:
        fig = simulation_figure(model, res.t, res.x, res.u, defl, title=f"{name} ({model.link_model.value}, {kind})",
                                payload=res.payload)
        figure_names = write_figure(fig, folder, "simulation", formats)
    has = res.t.size > 0
    summary = {
        "madl_version": __version__,
        "config": name,
        "kind": kind,
        "link_model": model.link_model.value,
        "payload_kg": float(res.payload[0]),
        "success": bool(res.success),
        "status": getattr(res, "status", None),
        "message": res.message,
        "t_final_s": float(res.t[-1]) if has else 0.0,
        "samples": int(res.t.size),
        "final_state": dict(zip(lay.x_names, [float(v) for v in res.x[:, -1]])) if has else {},
        "end_effector_final_m": [float(tip[0, -1]), float(tip[1, -1])] if has else [],
        "max_abs_torque_Nm": dict(zip(lay.u_names, [float(v) for v in np.max(np.abs(res.u), axis=1)])) if has else {},
        "wall_time_s": res.wall_time_s,
        "files": ["simulation.csv", *figure_names, "summary.json"],
    }
    if kind == "prescribed":
        summary["max_abs_tip_deflection_m"] = [float(v) for v in np.max(np.abs(defl), axis=1)] if has else []
        summary["max_tip_deviation_m"] = float(np.max(res.tip_deviation)) if has else 0.0
    else:
        summary["max_energy_balance_J"] = float(np.max(np.abs(res.energy_balance))) if has else 0.0
        summary["max_constraint_residual_m_s"] = float(np.max(res.constraint_residual)) if has else 0.0
    write_json(folder / "summary.json", summary)
    from madl.io.jsonio import jsonable

    return jsonable({**summary, "out_dir": str(folder)})


def write_compare_folder(folder: Path, cfg, rows, summary: dict, title: str, formats=("png",)) -> dict:
    """Overlaid figures, each model's payload tables and trajectories, then summary.json; what to add to the summary."""
    from madl.plots.trajectory import trajectory_figures

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    added: dict = {}
    done = [r for r in rows if r.touch.trajectory is not None]
    if done:
        figs = trajectory_figures([r.model for r in done], [r.touch.trajectory for r in done],
                                  [r.link_model for r in done], title=title)
        added["figures"] = [name for stem, fig in figs.items() for name in write_figure(fig, folder, stem, formats)]
    tables = []
    for r in rows:
        tables.append(write_attempts(folder / f"payload_attempts-touch-{r.link_model}.csv", r.touch.attempts))
        if r.feasible is not None:
            tables.append(write_attempts(folder / f"payload_attempts-feasible-{r.link_model}.csv", r.feasible.attempts))
    added["payload_tables"] = tables
    for r in done:
        save_trajectory(r.touch.trajectory, folder / f"touch-{r.link_model}", extra={"payload_study": r.touch.summary()},
                        config=cfg)
        if r.feasible is not None and r.feasible.trajectory is not None:
            save_trajectory(r.feasible.trajectory, folder / f"feasible-{r.link_model}",
                            extra={"payload_study": r.feasible.summary()}, config=cfg)
    write_json(folder / "summary.json", {**summary, **added})
    added["out_dir"] = str(folder)
    return added


def write_obstacle_folder(folder: Path, cfg, rows, sweep_rows, description: str, formats=("png",)) -> dict:
    """Case study 3: paths and torques with and without the obstacle, payload tables, trajectories; the summary."""
    import dataclasses

    from madl.io.jsonio import jsonable
    from madl.plots.trajectory import path_figure, torques_figure

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    summary = {"config": cfg.name, "study": description, "modes_per_link": [link.modes for link in cfg.arm.links],
               "avoidance": cfg.task.avoidance.model_dump(mode="json"),
               "obstacles": [o.model_dump(mode="json") for o in cfg.obstacles],
               "rows": [r.summary() for r in rows], "sweep": [dataclasses.asdict(r) for r in sweep_rows]}
    obstacles = config_obstacles(cfg)
    done = [r for r in rows if r.with_obstacle.trajectory is not None]
    figures = []
    if done:
        items = [(r.model, r.with_obstacle.trajectory, f"{r.link_model}, obstacle") for r in done]
        items += [(r.model, r.without.trajectory, f"{r.link_model}, no obstacle") for r in done if r.without.trajectory is not None]
        figs = {"path": path_figure([i[0] for i in items], [i[1] for i in items], [i[2] for i in items],
                                    f"{cfg.name}: paths at the touch MADL (Fig. 10a)", obstacles),
                "torques": torques_figure([i[0] for i in items], [i[1] for i in items], [i[2] for i in items],
                                          f"{cfg.name}: torques at the touch MADL (Fig. 10b)")}
        for stem, fig in figs.items():
            figures += write_figure(fig, folder, stem, formats)
    tables = []
    for r in rows:
        for tag, res in (("with", r.with_obstacle), ("without", r.without)):
            tables.append(write_attempts(folder / f"payload_attempts-{tag}-{r.link_model}.csv", res.attempts))
            if res.trajectory is not None:
                save_trajectory(res.trajectory, folder / f"touch-{tag}-{r.link_model}", extra={"payload_study": res.summary()},
                                config=cfg)
    summary["figures"] = figures
    summary["payload_tables"] = tables
    write_json(folder / "summary.json", summary)
    return jsonable({**summary, "out_dir": str(folder)})


def write_vibration_folder(folder: Path, cfg, rows, description: str, formats=("png",)) -> dict:
    """Case study 2: paths, torques and deflections per cost, each trajectory, then summary.json; the summary."""
    from madl.io.jsonio import jsonable
    from madl.plots.trajectory import deflection_figure, path_figure, torques_figure

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    summary = {"config": cfg.name, "study": description, "modes_per_link": [link.modes for link in cfg.arm.links],
               "payload_kg": cfg.payload.mass, "rows": [r.summary() for r in rows]}
    done = [r for r in rows if r.trajectory.success]
    figures = []
    for cost in dict.fromkeys(r.cost for r in done):
        sel = [r for r in done if r.cost == cost]
        figs = {
            f"path-{cost}": path_figure([r.model for r in sel], [r.trajectory for r in sel], [r.link_model for r in sel],
                                        f"{cfg.name}: {cost} paths (Fig. 8)"),
            f"torques-{cost}": torques_figure([r.model for r in sel], [r.trajectory for r in sel],
                                              [r.link_model for r in sel], f"{cfg.name}: {cost} torques"),
        }
        for stem, fig in figs.items():
            figures += write_figure(fig, folder, stem, formats)
    if done:
        fig = deflection_figure([r.model for r in done], [r.trajectory for r in done],
                                [f"{r.link_model}, {r.cost}" for r in done], f"{cfg.name}: flexural deflections (Fig. 9)")
        figures += write_figure(fig, folder, "deflection", formats)
    for r in rows:
        save_trajectory(r.trajectory, folder / f"{r.cost}-{r.link_model}", extra={"vibration": r.summary()},
                        config=r.model.config)
    summary["figures"] = figures
    write_json(folder / "summary.json", summary)
    return jsonable({**summary, "out_dir": str(folder)})
