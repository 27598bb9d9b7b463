"""Kinematic conventions: angles, mounting point, inverse kinematics, foreshortening."""

from __future__ import annotations

import numpy as np
import pytest

from madl.config.load import load_config, parse_config
from madl.config.schema import ElbowBranch, LinkModel
from madl.errors import ConfigError
from madl.model.model import build_model
from madl.model.task import task_states, two_link_ik
from tests.conftest import single_link_dict


def test_case1_goal_puts_the_end_effector_at_the_case2_goal():
    # theta_1 from the base heading, theta_2 from link 1: case 1's goal configuration
    # (1.6, -0.2, 15 deg; -0.86, 1.09 rad) puts the tip at about (3.31, -0.29) — next to the
    # (3.31, -0.25) goal of the paper's cases 2 and 3. By hand, with unit links:
    # x = 1.6 + cos(phi + t1) + cos(phi + t1 + t2), y = -0.2 + sin(...) + sin(...).
    model = build_model(load_config("paper-case1"), LinkModel.RIGID)
    _, goal, tf = task_states(model)
    phi, t1, t2 = np.radians(15.0), -0.86, 1.09
    by_hand = [1.6 + np.cos(phi + t1) + np.cos(phi + t1 + t2), -0.2 + np.sin(phi + t1) + np.sin(phi + t1 + t2)]
    np.testing.assert_allclose(model.tip(goal.q), by_hand, rtol=0, atol=1e-14)
    np.testing.assert_allclose(by_hand, [3.31, -0.29], rtol=0, atol=5e-3)
    assert tf == 1.9


def test_case2_inverse_kinematics_reaches_the_end_effector_targets():
    model = build_model(load_config("paper-case2"), LinkModel.RIGID)
    start, goal, _ = task_states(model)
    np.testing.assert_allclose(model.tip(start.q), [0.5, -0.08], rtol=0, atol=1e-12)
    np.testing.assert_allclose(model.tip(goal.q), [3.31, -0.25], rtol=0, atol=1e-12)
    # base poses are those of case 1; the elbow branch is theta_2 > 0, as in case 1
    np.testing.assert_allclose(start.q[:3], [0.75, -0.5, 0.0], rtol=0, atol=0)
    assert start.q[6] > 0 and goal.q[6] > 0


def test_ik_branches_and_out_of_reach():
    t1p, t2p = two_link_ik((1.2, 0.7), (0.0, 0.0), 0.3, (1.0, 0.8), ElbowBranch.POSITIVE)
    t1n, t2n = two_link_ik((1.2, 0.7), (0.0, 0.0), 0.3, (1.0, 0.8), ElbowBranch.NEGATIVE)
    assert t2p > 0 > t2n
    for t1, t2 in ((t1p, t2p), (t1n, t2n)):
        a1 = 0.3 + t1
        tip = np.array([np.cos(a1) + 0.8 * np.cos(a1 + t2), np.sin(a1) + 0.8 * np.sin(a1 + t2)])
        np.testing.assert_allclose(tip, [1.2, 0.7], rtol=0, atol=1e-12)
    with pytest.raises(ConfigError, match="out of reach"):
        two_link_ik((3.0, 0.0), (0.0, 0.0), 0.0, (1.0, 0.8), ElbowBranch.POSITIVE)


def test_mounting_point_offset_and_axle_midpoint():
    # F is d ahead of the wheel-axle midpoint along the heading (eq. 2.7 with b the
    # half-track): with d = 0.1 m and heading 90 deg the midpoint is 0.1 m below F.
    model = build_model(load_config("paper-case1"), LinkModel.RIGID)
    q = np.zeros(model.layout.nq)
    q[:3] = [1.0, 2.0, np.pi / 2]
    pts = model.body_points(q)
    idx = {n: k for k, n in enumerate(model.point_labels)}
    np.testing.assert_allclose(pts[:, idx["F"]], [1.0, 2.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(pts[:, idx["axle_midpoint"]], [1.0, 1.9], rtol=0, atol=1e-15)


@pytest.mark.parametrize("link_model, shortening", [("linear", False), ("nonlinear", True)])
def test_foreshortening_pulls_the_tip_in(link_model, shortening):
    # A deflected link: tip transverse position = Σ delta_k (unit-tip normalisation); the
    # nonlinear model also shortens its projection by ½∫(v')² (eq. 2.2), second order.
    model = build_model(parse_config(single_link_dict(2, link_model=link_model)))
    q = np.array([0.0, 0.03, -0.01])
    tip = model.tip(q)
    np.testing.assert_allclose(tip[1], 0.02, rtol=0, atol=1e-15)
    basis = model.basis(0)
    S = basis.foreshortening_integrals(1.0)[:, :, 0]
    expected = 1.0 - 0.5 * q[1:] @ S @ q[1:] if shortening else 1.0
    np.testing.assert_allclose(tip[0], expected, rtol=0, atol=1e-14)
    if shortening:
        # independent check of S by a fine trapezoid rule of (v')²
        x = np.linspace(0, 1, 20001)
        vp = q[1:] @ basis.shape(x, 1)
        np.testing.assert_allclose(1 - tip[0], 0.5 * np.trapezoid(vp**2, x), rtol=1e-7, atol=0)


def test_link_points_match_body_points_and_the_tip():
    model = build_model(load_config("paper-case1"))
    rng = np.random.default_rng(2)
    q = np.zeros(model.layout.nq)
    q[:3] = [0.4, -0.2, 0.3]
    q[model.layout.q_joints] = [0.7, -1.1]
    q[model.layout.q_flex] = 0.05 * rng.standard_normal(model.layout.n_flex)
    pts = model.body_points(q)
    idx = {n: k for k, n in enumerate(model.point_labels)}
    x = np.linspace(0.0, 1.0, 11)
    for i in range(2):
        cols = [idx[f"link_{i + 1}_s{k}"] for k in range(11)]
        np.testing.assert_allclose(model.link_points(q, i, x), pts[:, cols], rtol=0, atol=1e-13)
    np.testing.assert_allclose(model.link_points(q, 1, [1.0])[:, 0], model.tip(q), rtol=0, atol=1e-13)
    # link 2 starts where link 1 ends
    np.testing.assert_allclose(model.link_points(q, 1, [0.0]), model.link_points(q, 0, [1.0]), rtol=0, atol=1e-13)
