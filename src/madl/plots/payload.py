"""Figures of payload searches (results in, Figures out)."""

from __future__ import annotations

import numpy as np

from madl.plots.robot import _subplots

__all__ = ["scan_figure"]


def scan_figure(attempts, title: str = ""):
    """The largest torque ratio against the payload over every converged attempt, and the envelope (ratio 1)."""
    fig, ax = _subplots(figsize=(6, 4))
    pts = sorted((a.payload_kg, a.max_torque_ratio) for a in attempts if np.isfinite(a.max_torque_ratio))
    if pts:
        ax.plot(*zip(*pts), "o-", color="tab:blue", label="largest torque ratio")
    ax.axhline(1.0, color="k", lw=0.8, ls="--", label="envelope")
    ax.set_xlabel("payload m_p [kg]")
    ax.set_ylabel("max |u + K2·ω| / K1")
    if title:
        ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    return fig
