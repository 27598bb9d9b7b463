"""The flexible model tends to the rigid one as EI grows; prescribed-motion torques replay."""

from __future__ import annotations

import numpy as np
import pytest

from madl.config.load import parse_config
from madl.config.schema import LinkModel
from madl.model.model import build_model
from madl.sim.motion import task_reference_motion
from madl.sim.prescribed import PrescribedMotion, simulate_prescribed
from madl.sim.simulate import TorqueTable, simulate
from tests.conftest import paper_dict


def _fixed_two_link(EI: float, modes: int = 1, link_model: str = "nonlinear") -> dict:
    return {
        "name": "two-link", "link_model": link_model, "base": {"fixed": True},
        "arm": {"mode_basis": "clamped_mass", "links": [
            {"length": 1.0, "mass": 3.0, "EI": EI, "modes": modes},
            {"length": 0.8, "mass": 2.0, "EI": EI, "modes": modes}]},
        "payload": {"mass": 1.0},
    }


def _smooth_torque(t):
    # rest-to-rest-like bang: smooth in time so that stiff links are barely excited
    s = np.sin(np.pi * np.clip(t / 0.6, 0, 1)) ** 2
    return np.array([6.0 * s, -2.5 * s])


def test_flexible_model_tends_to_rigid_as_EI_grows():
    rigid = build_model(parse_config(_fixed_two_link(800.0, link_model="rigid")))
    x0r = np.zeros(rigid.layout.nx)
    x0r[:2] = [0.3, 1.0]
    ref = simulate(rigid, x0r, _smooth_torque, 0.6, rtol=1e-11, atol=1e-12)
    errors = []
    for EI in (8e2, 8e4, 8e6):
        model = build_model(parse_config(_fixed_two_link(EI)))
        L = model.layout
        x0 = np.zeros(L.nx)
        x0[L.q_joints] = x0r[:2]
        res = simulate(model, x0, _smooth_torque, 0.6, rtol=1e-11, atol=1e-13)
        assert res.success
        errors.append(np.max(np.abs(res.x[L.q_joints] - ref.x[:2])))
    # deflections scale like 1/EI: each factor 100 in EI cuts the joint-angle gap by ~100
    assert errors[1] < errors[0] / 30 and errors[2] < errors[1] / 30, errors
    assert errors[2] < 1e-5


def test_prescribed_torques_replayed_reproduce_the_motion_fixed_base():
    # Second route: the torques that the prescribed-motion solver says a joint motion needs,
    # fed to the forward simulation, must reproduce that motion (and its vibration).
    model = build_model(parse_config(_fixed_two_link(800.0, modes=1)))
    L = model.layout
    t = np.linspace(0.0, 0.6, 401)
    s = (t / 0.6) ** 3 * (10 - 15 * (t / 0.6) + 6 * (t / 0.6) ** 2)
    joints = np.vstack([0.2 + 1.0 * s, 0.5 - 0.8 * s])
    pres = simulate_prescribed(model, PrescribedMotion(t=t, joints=joints), rtol=1e-10, atol=1e-12, n_out=3001)
    assert pres.success
    fwd = simulate(model, pres.x[:, 0], TorqueTable(pres.t, pres.u), 0.6, rtol=1e-10, atol=1e-12, t_eval=pres.t)
    assert fwd.success
    # linear interpolation of the torques between 3001 samples is the only difference
    np.testing.assert_allclose(fwd.x[L.q_joints], pres.x[L.q_joints], rtol=0, atol=2e-6)
    np.testing.assert_allclose(fwd.x[L.q_flex], pres.x[L.q_flex], rtol=0, atol=2e-7)
    assert np.abs(pres.tip_deflection).max() > 1e-4  # the motion really excites the links


def test_prescribed_base_path_mobile_reaches_goal_and_replays():
    cfg = parse_config(paper_dict(1))
    model = build_model(cfg, LinkModel.NONLINEAR)
    L = model.layout
    motion = task_reference_motion(model)
    pres = simulate_prescribed(model, motion, rtol=1e-10, atol=1e-12, n_out=2001)
    assert pres.success
    assert pres.lateral_slip < 1e-8
    # base pose integrated from the wheel rates through B(q) ends on the path's goal
    np.testing.assert_allclose(pres.x[:3, -1], motion.base_path[:, -1], rtol=0, atol=1e-6)
    fwd = simulate(model, pres.x[:, 0], TorqueTable(pres.t, pres.u), motion.t[-1],
                   rtol=1e-10, atol=1e-12, t_eval=pres.t)
    np.testing.assert_allclose(fwd.x[:3, -1], pres.x[:3, -1], rtol=0, atol=1e-4)
    np.testing.assert_allclose(fwd.x[L.q_joints, -1], pres.x[L.q_joints, -1], rtol=0, atol=1e-4)


def test_sideways_base_path_is_rejected():
    model = build_model(parse_config(paper_dict(1)), LinkModel.RIGID)
    t = np.linspace(0, 1, 21)
    path = np.vstack([np.zeros_like(t), t, np.zeros_like(t)])  # moves along y with heading 0
    with pytest.raises(Exception, match="slips sideways"):
        simulate_prescribed(model, PrescribedMotion(t=t, joints=np.ones((2, t.size)), base_path=path))
