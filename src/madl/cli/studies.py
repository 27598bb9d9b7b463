"""The case-study commands' bodies: running the studies, their tables, folders and figures."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import numpy as np
import typer
from rich.table import Table

from madl.cli.common import err, fail, out, with_modes, write_attempts, write_figure
from madl.config.load import load_config
from madl.errors import MadlError

__all__ = ["STUDIES", "DEFAULT_LINK_MODELS", "compare_output", "compare_table", "run_obstacle_study", "vibration_table",
           "run_vibration_study", "write_vibration"]

STUDIES = {
    "paper-case1": "case study 1 (section 4.1): minimum effort, MADL for rigid, linear and nonlinear links",
    "paper-case2": "case study 2 (section 4.2): minimum vibration against minimum effort, linear and nonlinear links",
    "paper-case3": "case study 3 (section 4.3): MADL with and without the obstacle, and its dependence on eta and rho0",
}
DEFAULT_LINK_MODELS = {"paper-case1": "rigid,linear,nonlinear", "paper-case2": "linear,nonlinear",
                       "paper-case3": "rigid,linear,nonlinear"}


def compare_output(cfg, rows, out_dir: Optional[Path], title: str, formats=("png",)) -> dict:
    from madl.plots.trajectory import trajectory_figures

    summary = {"config": cfg.name, "rows": [r.summary() for r in rows]}
    if out_dir is not None:
        from madl.ocp.solution import save_trajectory

        out_dir.mkdir(parents=True, exist_ok=True)
        done = [r for r in rows if r.touch.trajectory is not None]
        if done:
            figs = trajectory_figures([r.model for r in done], [r.touch.trajectory for r in done],
                                      [r.link_model for r in done], title=title)
            summary["figures"] = [name for stem, fig in figs.items() for name in write_figure(fig, out_dir, stem, formats)]
        tables = []
        for r in rows:
            tables.append(write_attempts(out_dir / f"payload_attempts-touch-{r.link_model}.csv", r.touch.attempts))
            if r.feasible is not None:
                tables.append(write_attempts(out_dir / f"payload_attempts-feasible-{r.link_model}.csv", r.feasible.attempts))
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


def compare_table(summary: dict, title: str) -> Table:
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


def run_obstacle_study(name, models, modes, accuracy, sweep, compile_, out_dir: Path, as_json: bool, formats=("png",)) -> None:
    import dataclasses

    from madl.ocp.solution import save_trajectory
    from madl.plots.trajectory import path_figure, torques_figure
    from madl.studies.obstacle import obstacle_study, potential_sweep

    try:
        cfg = with_modes(load_config(name), modes)
        with err.status(f"{name} …") as status:
            rows = obstacle_study(cfg, models, e=accuracy, compile=compile_, progress=lambda t: status.update(t + " …"))
            sweep_rows = potential_sweep(cfg, e=accuracy, compile=compile_,
                                         progress=lambda t: status.update(t + " …")) if sweep else []
    except MadlError as exc:
        fail(exc)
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
            figures += write_figure(fig, out_dir, stem, formats)
    tables = []
    for r in rows:
        for tag, res in (("with", r.with_obstacle), ("without", r.without)):
            tables.append(write_attempts(out_dir / f"payload_attempts-{tag}-{r.link_model}.csv", res.attempts))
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


def vibration_table(summary: dict, title: str) -> Table:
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


def run_vibration_study(name, models, modes, after, compile_, out_dir: Path, as_json: bool, formats=("png",)) -> None:
    from madl.studies.vibration import vibration_study

    if not np.isfinite(after) or after <= 0:
        raise typer.BadParameter(f"{after} s: must be > 0", param_hint="--after")
    try:
        cfg = with_modes(load_config(name), modes)
        with err.status(f"{name} …") as status:
            rows = vibration_study(cfg, models, after_s=after, compile=compile_,
                                   progress=lambda text: status.update(text + " …"))
    except MadlError as exc:
        fail(exc)
    summary = {"config": cfg.name, "study": STUDIES[name], "modes_per_link": [link.modes for link in cfg.arm.links],
               "payload_kg": cfg.payload.mass, "rows": [r.summary() for r in rows]}
    write_vibration(rows, summary, out_dir, name, formats)
    if as_json:
        print(json.dumps(summary, indent=2, default=str))
    else:
        out.print(vibration_table(summary, f"{name}: vibration, bounds not imposed, {cfg.payload.mass:g} kg payload "
                                            "(deflections: link 1/link 2)"))
        out.print(f"written to {out_dir}/", markup=False, highlight=False)
    failed = [r for r in summary["rows"] if not r["success"]]
    for r in failed:
        err.print(f"[bold red]error:[/] {r['link_model']}, {r['cost_preset']}: {r['message']}", markup=True, highlight=False)
    if failed:
        raise typer.Exit(code=1)


def write_vibration(rows, summary: dict, out_dir: Path, name: str, formats=("png",)) -> None:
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
            figures += write_figure(fig, out_dir, stem, formats)
    if done:
        fig = deflection_figure([r.model for r in done], [r.trajectory for r in done],
                                [f"{r.link_model}, {r.cost}" for r in done], f"{name}: flexural deflections (Fig. 9)")
        figures += write_figure(fig, out_dir, "deflection", formats)
    for r in rows:
        save_trajectory(r.trajectory, out_dir / f"{r.cost}-{r.link_model}", extra={"vibration": r.summary()},
                        config=r.model.config)
    summary["figures"] = figures
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    summary["out_dir"] = str(out_dir)
