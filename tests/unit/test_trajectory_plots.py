"""Trajectory figures: one per quantity, overlaid models, deflections equal the modal sums."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from madl.ocp.direct import DirectOptions, solve_direct
from madl.plots.trajectory import tip_deflections, trajectory_figures
from tests.ocp.problems import link_spec


def test_figures_for_a_flexible_trajectory():
    spec = link_spec(link_model="linear", modes=2, theta=1.0, tf=0.5, EI=200.0)
    traj = solve_direct(spec, DirectOptions(intervals=60, compile=False, replay=False))
    figs = trajectory_figures(spec.model, [traj, traj], labels=["a", "b"])
    assert set(figs) == {"path", "path_panels", "angles", "torques", "deflection"}
    # two trajectories drawn on the torque panel, with their two envelope lines each
    assert len(figs["torques"].axes[0].lines) == 2 * 3
    d = tip_deflections(spec.model, traj)
    # φ_k(L) = 1 normalisation: the tip deflection is the sum of the modal coordinates
    np.testing.assert_allclose(d[0], traj.x[spec.layout.q_flex].sum(axis=0), rtol=0, atol=0)
    tip = spec.model.link_points(traj.x[: spec.layout.nq, 20], 0, [1.0])
    rigid_dir = np.array([np.cos(traj.x[0, 20]), np.sin(traj.x[0, 20])])
    normal = np.array([-rigid_dir[1], rigid_dir[0]])
    np.testing.assert_allclose(tip[:, 0] @ normal, d[0, 20], rtol=1e-12, atol=1e-15)
    for fig in figs.values():
        plt.close(fig)
