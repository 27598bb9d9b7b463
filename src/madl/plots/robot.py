"""Drawing the robot in the plane, and time-series figures of a simulation.

Functions here take results and return matplotlib Figures; they never solve
anything.
"""

from __future__ import annotations

from matplotlib.figure import Figure
import numpy as np

from madl.model.parameters import SAMPLES_PER_LINK
from madl.model.model import Model

__all__ = ["draw_robot", "simulation_figure"]


def _subplots(*args, figsize=(8, 6), **kwargs):
    """A Figure (no pyplot, so no backend is chosen for the caller) and its axes, constrained layout."""
    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.subplots(*args, **kwargs)


def draw_robot(ax, model: Model, q: np.ndarray, color: str = "k", label: str | None = None, alpha: float = 1.0,
               payload=None):
    """Draw base outline, deflected links, joints and payload at configuration ``q`` (nq,).

    ``payload`` = [m_p, J_p] picks the mode basis the links deflect in (the configured one when None).
    """
    pts = model.body_points(q, payload)
    labels = model.point_labels
    idx = {name: k for k, name in enumerate(labels)}
    lay = model.layout
    if not lay.fixed_base:
        corners = pts[:, [idx["corner_fl"], idx["corner_fr"], idx["corner_rr"], idx["corner_rl"], idx["corner_fl"]]]
        ax.plot(corners[0], corners[1], color=color, lw=1.2, alpha=alpha)
    first = idx["link_1_s0"]
    for i in range(lay.n_links):
        seg = pts[:, first + i * SAMPLES_PER_LINK : first + (i + 1) * SAMPLES_PER_LINK]
        ax.plot(seg[0], seg[1], color=color, lw=2.0, alpha=alpha, label=label if i == 0 else None)
    joints = pts[:, [idx[f"joint_{i + 1}"] for i in range(lay.n_links)]]
    ax.plot(joints[0], joints[1], "o", color=color, ms=4, alpha=alpha)
    tip = pts[:, idx["tip"]]
    ax.plot(tip[0], tip[1], "s", color=color, ms=5, alpha=alpha)


def simulation_figure(model: Model, t: np.ndarray, x: np.ndarray, u: np.ndarray,
                      tip_deflection: np.ndarray | None = None, title: str = "", payload=None):
    """Four panels: paths in the plane with the robot at start and end, joint angles, torques,
    and tip deflections (when given) or flexible coordinates.

    Parameters
    ----------
    t : (N,)
    x : (nx, N)
    u : (nu, N)
    tip_deflection : (n_links, N), optional
    """
    lay = model.layout
    fig, axes = _subplots(2, 2, figsize=(11, 8))
    ax = axes[0, 0]
    q = x[: lay.nq]
    tip = model.tip(q, payload)
    if not lay.fixed_base:
        ax.plot(q[0], q[1], "-", color="tab:blue", label="mount point F")
    ax.plot(tip[0], tip[1], "-", color="tab:red", label="end effector")
    draw_robot(ax, model, q[:, 0], color="0.4", label="start", payload=payload)
    draw_robot(ax, model, q[:, -1], color="k", label="end", payload=payload)
    ax.set_aspect("equal")
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")
    ax.legend(fontsize=8)
    ax.set_title("paths")
    ax = axes[0, 1]
    for k in range(lay.n_wheels + lay.n_links):
        name = lay.q_names[lay.q_wheels.start + k]
        ax.plot(t, q[lay.q_wheels.start + k], label=name)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("angle [rad]")
    ax.legend(fontsize=8)
    ax.set_title("wheel and joint angles")
    ax = axes[1, 0]
    for k, name in enumerate(lay.u_names):
        ax.plot(t, u[k], label=name)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("torque [N·m]")
    ax.legend(fontsize=8)
    ax.set_title("torques")
    ax = axes[1, 1]
    if tip_deflection is not None:
        for i in range(lay.n_links):
            ax.plot(t, 1e3 * tip_deflection[i], label=f"link {i + 1}")
        ax.set_ylabel("tip deflection [mm]")
        ax.set_title("link tip deflections")
    else:
        for k, name in enumerate(lay.flex_names):
            ax.plot(t, 1e3 * x[lay.q_flex.start + k], label=name)
        ax.set_ylabel("flexible coordinate [mm]")
        ax.set_title("flexible coordinates")
    ax.set_xlabel("t [s]")
    if lay.n_flex:
        ax.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    return fig
