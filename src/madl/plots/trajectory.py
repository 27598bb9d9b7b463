"""Figures of optimal trajectories (they never solve anything).

* :func:`path_figure` — paths of the mount point F and the end effector in the
  plane, the robot drawn at start and goal (the paper's Fig. 5a, 8).
* :func:`angles_figure` — joint angles and wheel angles (Fig. 6).
* :func:`torques_figure` — torques with their speed-dependent envelopes (Fig. 7).
* :func:`deflection_figure` — tip deflections of each link (Fig. 9).

Each takes one trajectory or several (overlaid, labelled by link model or by
the ``labels`` given) and returns a matplotlib Figure.
"""

from __future__ import annotations

from matplotlib.patches import Circle
import numpy as np

from madl.model.model import Model
from madl.ocp.result import Trajectory
from madl.plots.robot import _subplots, draw_robot

__all__ = ["path_figure", "path_panels_figure", "angles_figure", "torques_figure", "deflection_figure", "trajectory_figures", "tip_deflections"]

COLORS = {"rigid": "tab:blue", "linear": "tab:orange", "nonlinear": "tab:green"}


def _items(models, trajs, labels):
    if isinstance(trajs, Trajectory):
        trajs, models = [trajs], [models]
    elif isinstance(models, Model):
        models = [models] * len(trajs)
    labels = labels or [t.link_model.value for t in trajs]
    return list(zip(models, trajs, labels))


def _style(ax, ylabel: str, xlabel: str = "t [s]") -> None:
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)


def _color(label: str, k: int) -> str:
    return COLORS.get(label, f"C{k}")


def tip_deflections(model: Model, traj: Trajectory) -> np.ndarray:
    """Transverse tip deflection v_i(L_i, t) of each link [m], shape (n_links, N).

    With the modes normalised to φ(L) = 1 this is the sum of the link's modal coordinates.
    """
    lay = model.layout
    out = np.zeros((lay.n_links, traj.t.size))
    for i in range(lay.n_links):
        sl = lay.q_link_flex(i)
        out[i] = traj.x[sl].sum(axis=0)
    return out


def _draw_paths(ax, items, obstacles=()) -> None:
    for k, (model, traj, label) in enumerate(items):
        lay = model.layout
        c = _color(label, k)
        q = traj.x[: lay.nq]
        tip = model.tip(q, traj.payload)
        if not lay.fixed_base:
            ax.plot(q[0], q[1], "--", color=c, lw=1.2, label=f"F ({label})")
        ax.plot(tip[0], tip[1], "-", color=c, lw=1.8, label=f"end effector ({label})")
        if k == 0:
            draw_robot(ax, model, q[:, 0], color="0.35", payload=traj.payload)
            ax.annotate("A", tip[:, 0], textcoords="offset points", xytext=(6, 6))
        draw_robot(ax, model, q[:, -1], color=c, alpha=0.8, payload=traj.payload)
        if k == 0:
            ax.annotate("B", tip[:, -1], textcoords="offset points", xytext=(6, 6))
    if len(obstacles):
        # the base footprint along the path, where it matters: near the obstacles
        for k, (model, traj, label) in enumerate(items):
            if model.layout.fixed_base:
                continue
            idx = {name: j for j, name in enumerate(model.point_labels)}
            corners = [idx["corner_fl"], idx["corner_fr"], idx["corner_rr"], idx["corner_rl"], idx["corner_fl"]]
            for j in np.linspace(0, traj.t.size - 1, 9).astype(int)[1:-1]:
                pts = model.body_points(traj.x[: model.layout.nq, j], traj.payload)[:, corners]
                ax.plot(pts[0], pts[1], color=_color(label, k), lw=0.6, alpha=0.35)
    for centre, radius in obstacles:
        ax.add_patch(Circle(centre, radius, color="k", alpha=0.6))
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")


def path_figure(models, trajs, labels=None, title: str = "", obstacles=()):
    """Paths of F and of the end effector, the robot at start and at the goal (all overlaid)."""
    fig, ax = _subplots(figsize=(8, 6))
    _draw_paths(ax, _items(models, trajs, labels), obstacles)
    ax.set_title(title or "paths of the mount point F and the end effector")
    return fig


def path_panels_figure(models, trajs, labels=None, title: str = "", obstacles=()):
    """One panel per trajectory: its paths and the robot drawn at A and B (the paper's Fig. 5a)."""
    items = _items(models, trajs, labels)
    fig, axes = _subplots(1, len(items), figsize=(5.5 * len(items), 3.4), squeeze=False)
    for ax, (model, traj, label) in zip(axes[0], items):
        _draw_paths(ax, [(model, traj, label)], obstacles)
        ax.set_title(label)
    fig.suptitle(title or "paths of F and the end effector, robot at A and B")
    return fig


def angles_figure(models, trajs, labels=None, title: str = ""):
    """Joint angles (left) and wheel angles (right, mobile base)."""
    items = _items(models, trajs, labels)
    mobile = not items[0][0].layout.fixed_base
    fig, axes = _subplots(1, 2 if mobile else 1, figsize=(11 if mobile else 6, 4), squeeze=False)
    for k, (model, traj, label) in enumerate(items):
        lay = model.layout
        c = _color(label, k)
        for j, name in enumerate(lay.q_names[lay.q_joints]):
            axes[0, 0].plot(traj.t, traj.x[lay.q_joints][j], color=c, ls=["-", "--", ":", "-."][j % 4], label=f"{name} ({label})")
        if mobile:
            for j, name in enumerate(lay.q_names[lay.q_wheels]):
                axes[0, 1].plot(traj.t, traj.x[lay.q_wheels][j], color=c, ls=["-", "--"][j], label=f"{name} ({label})")
    _style(axes[0, 0], "joint angle [rad]")
    if mobile:
        _style(axes[0, 1], "wheel angle [rad]")
    fig.suptitle(title or "optimal angular positions")
    return fig


def torques_figure(models, trajs, labels=None, title: str = ""):
    """Each actuator's torque with its envelope U± = ±K1 − K2·ω (one panel per actuator)."""
    items = _items(models, trajs, labels)
    nu = items[0][0].layout.nu
    cols = 2 if nu > 1 else 1
    rows = int(np.ceil(nu / cols))
    fig, axes = _subplots(rows, cols, figsize=(11, 3.2 * rows), squeeze=False)
    for k, (model, traj, label) in enumerate(items):
        c = _color(label, k)
        for i, name in enumerate(model.layout.u_names):
            ax = axes.flat[i]
            ax.plot(traj.t, traj.u[i], color=c, lw=1.5, label=f"{name} ({label})")
            if traj.lower is not None:
                ax.plot(traj.t, traj.upper[i], color=c, lw=0.8, ls="--")
                ax.plot(traj.t, traj.lower[i], color=c, lw=0.8, ls="--")
    for i, ax in enumerate(axes.flat):
        if i >= nu:
            ax.set_visible(False)
            continue
        _style(ax, "torque [N·m]")
    fig.suptitle(title or "torques and their speed-dependent bounds (dashed)")
    return fig


def deflection_figure(models, trajs, labels=None, title: str = ""):
    """Tip deflection of each link against time."""
    items = _items(models, trajs, labels)
    n = items[0][0].layout.n_links
    fig, axes = _subplots(1, n, figsize=(5.5 * n, 3.6), squeeze=False)
    for k, (model, traj, label) in enumerate(items):
        if not model.layout.n_flex:
            continue  # rigid links: nothing to draw
        d = tip_deflections(model, traj)
        for i in range(n):
            axes[0, i].plot(traj.t, d[i] * 1e3, color=_color(label, k), lw=1.0, label=label)
    for i, ax in enumerate(axes[0]):
        ax.set_title(f"link {i + 1}")
        _style(ax, "tip deflection [mm]")
    fig.suptitle(title or "flexural deflections")
    return fig


def trajectory_figures(models, trajs, labels=None, title: str = "", obstacles=()) -> dict:
    """All four figures, keyed by file stem."""
    figs = {
        "path": path_figure(models, trajs, labels, title, obstacles),
        "angles": angles_figure(models, trajs, labels, title),
        "torques": torques_figure(models, trajs, labels, title),
    }
    items = _items(models, trajs, labels)
    if len(items) > 1:
        figs["path_panels"] = path_panels_figure(models, trajs, labels, title, obstacles)
    if any(model.layout.n_flex for model, _, _ in items):
        figs["deflection"] = deflection_figure(models, trajs, labels, title)
    return figs
