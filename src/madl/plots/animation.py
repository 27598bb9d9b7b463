"""Animation of a trajectory: the robot moving, its links deflected (``madl animate``).

Each frame shows the base footprint, the deflected links (the modal
coordinates optionally exaggerated by ``deflection_scale``, labelled on the
frame), the joints and the payload, the obstacles with their influence
circles, the end-effector trace so far, the time, and an inset of each
actuator's torque ratio |u + K2·ω|/K1 with the current time marked.
GIF needs only Pillow (a matplotlib dependency); MP4 needs ffmpeg.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle
import numpy as np
from matplotlib import animation

from madl.errors import InputError
from madl.model.model import Model
from madl.ocp.result import Trajectory
from madl.plots.robot import draw_robot

__all__ = ["animate_trajectory"]


def animate_trajectory(model: Model, traj: Trajectory, path: str | Path, *, fmt: str = "gif", frames: int = 60,
                       fps: int = 15, deflection_scale: float = 1.0, obstacles=(), influence: float | None = None,
                       dpi: int = 80) -> Path:
    """Write an animation of ``traj`` to ``path`` (GIF or MP4) and return the path.

    Parameters
    ----------
    model
        The model the trajectory was solved on (same state size).
    frames, fps
        Number of frames (uniform in time) and frames per second.
    deflection_scale
        Factor on the flexural coordinates when drawing (1: true size).
    obstacles
        (centre, radius) pairs [m]; ``influence`` [m] draws each one's ρ0 circle too.
    """
    lay = model.layout
    if traj.x.shape[0] != lay.nx:
        raise InputError(f"trajectory has {traj.x.shape[0]} states, the model has {lay.nx}: build the model with the "
                         "link model and modes per link the trajectory was solved with (--link-model, --modes)")
    if fmt not in ("gif", "mp4"):
        raise InputError(f"format = {fmt!r}: must be gif or mp4")
    if fmt == "mp4" and shutil.which("ffmpeg") is None:
        raise InputError("format = mp4: needs ffmpeg on the PATH (or use --format gif)")
    for name, value, low in (("frames", frames, 2), ("fps", fps, 1)):
        if not (isinstance(value, (int, np.integer)) and value >= low):
            raise InputError(f"{name} = {value}: must be an integer >= {low}")
    if not (np.isfinite(deflection_scale) and deflection_scale > 0):
        raise InputError(f"deflection_scale = {deflection_scale}: must be a finite number > 0")
    times = np.linspace(traj.t[0], traj.t[-1], frames)
    q = np.vstack([np.interp(times, traj.t, row) for row in traj.x[: lay.nq]])
    q_draw = q.copy()
    q_draw[lay.q_flex] *= deflection_scale
    tip = model.tip(q, traj.payload)
    ratio = None if traj.torque_ratio is None else traj.torque_ratio

    fig = Figure(figsize=(9, 5))
    FigureCanvasAgg(fig)  # the writers grab frames from an Agg canvas
    ax = fig.add_axes([0.08, 0.1, 0.58, 0.8])
    allpts = np.hstack([model.body_points(q_draw[:, k], traj.payload) for k in (0, frames // 2, frames - 1)])
    pad = 0.4
    xlim = (allpts[0].min() - pad, allpts[0].max() + pad)
    ylim = (allpts[1].min() - pad, allpts[1].max() + pad)
    inset = fig.add_axes([0.73, 0.55, 0.25, 0.3]) if ratio is not None else None

    def draw(k: int):
        ax.clear()
        for centre, radius in obstacles:
            ax.add_patch(Circle(centre, radius, color="k", alpha=0.6))
            if influence:
                ax.add_patch(Circle(centre, radius + influence, fill=False, ls=":", color="0.4"))
        ax.plot(tip[0, : k + 1], tip[1, : k + 1], "-", color="tab:blue", lw=1.2)
        draw_robot(ax, model, q_draw[:, k], color="tab:green", payload=traj.payload)
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        scale = "" if lay.n_flex == 0 else f", deflection ×{deflection_scale:g}"
        ax.set_title(f"{traj.link_model.value} links, {traj.payload_kg:.3g} kg, t = {times[k]:.2f} s{scale}", fontsize=10)
        if inset is not None:
            inset.clear()
            for i, name in enumerate(traj.u_names):
                inset.plot(traj.t, ratio[i], lw=0.8, label=name)
            inset.axhline(1.0, color="r", lw=0.8)
            inset.axvline(times[k], color="k", lw=0.8)
            inset.set_ylim(0, max(1.1, float(np.max(ratio)) * 1.05))
            inset.set_title("torque ratio |u + K2·ω|/K1", fontsize=7)
            inset.legend(fontsize=5, loc="lower left")
            inset.tick_params(labelsize=6)
        return []

    anim = animation.FuncAnimation(fig, draw, frames=frames, blit=False)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = animation.PillowWriter(fps=fps) if fmt == "gif" else animation.FFMpegWriter(fps=fps)
    anim.save(str(path), writer=writer, dpi=dpi)
    return path
