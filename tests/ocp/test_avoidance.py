"""Obstacle avoidance (issue 5): both methods end collision-free, the reported clearance is right,
the obstacle never raises the MADL, and bad geometry is refused before any solve.

Oracles:
* an independent numpy computation of the rigid robot's geometry (forward
  kinematics of F, the joints and the tip; the footprint rectangle about the
  axle midpoint) on the *saved* trajectory, against the reported clearance;
* the direct and the indirect solution of the same potential-field problem
  (two methods, one problem);
* the hard constraint's margin, which the solution must meet and touch.
"""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest

from madl.payload import PayloadStatus

from madl.config.load import config_to_dict, load_config, parse_config
from madl.config.schema import LinkModel
from madl.errors import ConfigError
from madl.model.model import build_model
from madl.ocp.avoidance import AvoidMethod, clearance_report
from madl.ocp.direct import DirectOptions, solve_direct
from madl.ocp.indirect import IndirectOptions, solve_indirect
from madl.ocp.problem import build_spec
from madl.io.trajectory import load_trajectory, save_trajectory

MARGIN = 0.01


def _case3_dict(base: str = "footprint") -> dict:
    """Case 3 with the base as its footprint (the bundled config reads eq. 3.9: the centre point)."""
    data = config_to_dict(load_config("paper-case3"))
    data["task"]["avoidance"]["base"] = base
    return data


@pytest.fixture(scope="module")
def case3():
    cfg = parse_config(_case3_dict())
    model = build_model(cfg, LinkModel.RIGID)
    return cfg, build_spec(model, impose_bounds=False)


def _numpy_clearance(cfg, q: np.ndarray) -> np.ndarray:
    """Smallest clearance of base, links, joints and tip to the (single) obstacle, per time: plain geometry."""
    (cx, cy), R = cfg.obstacles[0].centre, cfg.obstacles[0].radius
    c = np.array([cx, cy])
    b = cfg.base
    X, Y, phi, th1, th2 = q[0], q[1], q[2], q[5], q[6]
    l1, l2 = (link.length for link in cfg.arm.links)
    F = np.stack([X, Y])
    J2 = F + l1 * np.stack([np.cos(phi + th1), np.sin(phi + th1)])
    tip = J2 + l2 * np.stack([np.cos(phi + th1 + th2), np.sin(phi + th1 + th2)])

    def seg(a, bb):  # distance from c to segments a(t)-b(t)
        e = bb - a
        s = np.clip(np.einsum("in,in->n", c[:, None] - a, e) / np.einsum("in,in->n", e, e), 0, 1)
        return np.linalg.norm(c[:, None] - a - s * e, axis=0)

    # footprint: rectangle centred on the axle midpoint P = F - d·heading; centre in body coordinates
    P = F - b.mount_offset * np.stack([np.cos(phi), np.sin(phi)])
    rel = c[:, None] - P
    u = np.cos(phi) * rel[0] + np.sin(phi) * rel[1]
    v = -np.sin(phi) * rel[0] + np.cos(phi) * rel[1]
    du, dv = np.abs(u) - b.length / 2, np.abs(v) - b.width / 2
    outside = np.hypot(np.maximum(du, 0), np.maximum(dv, 0))
    inside = np.minimum(np.maximum(du, dv), 0)
    base = outside + inside
    parts = [base, seg(F, J2), seg(J2, tip), np.linalg.norm(c[:, None] - F, axis=0),
             np.linalg.norm(c[:, None] - J2, axis=0), np.linalg.norm(c[:, None] - tip, axis=0)]
    return np.min(np.stack(parts), axis=0) - R


def test_the_case3_task_collides_without_avoidance(case3):
    cfg, spec = case3
    free = solve_indirect(spec.with_avoidance(None), IndirectOptions(compile=False), raise_on_failure=True)
    rep = clearance_report(spec.model, spec.avoidance, free.t, free.x)
    assert rep["collides"] and rep["part"] == "base"
    np.testing.assert_allclose(rep["min_clearance_m"], np.min(_numpy_clearance(cfg, free.x)), atol=1e-5)


@pytest.fixture(scope="module")
def solved(case3):
    cfg, spec = case3
    direct = solve_direct(spec, DirectOptions(compile=False), raise_on_failure=True)
    indirect = solve_indirect(spec, IndirectOptions(compile=False), raise_on_failure=True)
    hard = spec.with_avoidance(dataclasses.replace(spec.avoidance, method=AvoidMethod.CONSTRAINT, margin=MARGIN))
    constrained = solve_direct(hard, DirectOptions(compile=False), raise_on_failure=True)
    return direct, indirect, constrained


def test_both_methods_end_collision_free_and_agree_on_the_potential_problem(solved):
    direct, indirect, constrained = solved
    for traj in solved:
        assert traj.success and traj.clearance["min_clearance_m"] > 0, traj.message
        assert traj.replay.h <= 1e-4
    # one problem (effort + potential), two methods
    assert indirect.cost == pytest.approx(direct.cost, rel=1e-5)
    assert indirect.cost_terms["obstacle"] == pytest.approx(direct.cost_terms["obstacle"], rel=1e-3)
    # the hard constraint is met, and active: the cheapest path grazes the margin
    assert constrained.clearance["min_clearance_on_grid_m"] == pytest.approx(MARGIN, abs=1e-6)
    # between the collocation points (the replayed motion at interval midpoints) it dips only slightly below
    assert MARGIN - 1e-4 < constrained.clearance["min_clearance_between_m"] <= MARGIN + 1e-6
    assert constrained.cost < direct.cost  # the potential keeps a wider berth than it must


def test_reported_clearance_matches_an_independent_geometric_check_on_the_saved_trajectory(case3, solved, tmp_path):
    cfg, _ = case3
    for k, traj in enumerate(solved):
        save_trajectory(traj, tmp_path / str(k))
        back = load_trajectory(tmp_path / str(k))
        numpy_min = float(np.min(_numpy_clearance(cfg, back.x)))
        assert back.clearance["min_clearance_on_grid_m"] == pytest.approx(numpy_min, abs=2e-6)


def test_a_collision_is_a_failed_solve_naming_the_obstacle(case3):
    from madl.ocp.obstacles import Obstacle

    _, spec = case3
    # a far-away first obstacle, then the real one: the report must name obstacles[1]
    far = Obstacle((5.0, 3.0), 0.1)
    weak = spec.with_avoidance(dataclasses.replace(spec.avoidance, obstacles=(far, *spec.avoidance.obstacles),
                                                   eta=1e-9, rho0=0.01))  # too weak to push the base off
    traj = solve_direct(weak, DirectOptions(compile=False), raise_on_failure=False)
    assert traj.status.value == "collision" and not traj.success
    assert "enters obstacles[1]" in traj.message
    assert traj.clearance["parts"]["base"]["obstacle"] == 1


def test_avoidance_settings_are_validated_and_feasible_refuses_the_potential(case3):
    from madl.errors import InputError
    from madl.payload import max_feasible_payload

    _, spec = case3
    with pytest.raises(InputError, match=r"task.avoidance.eta = -1.0: must be a finite number > 0"):
        dataclasses.replace(spec.avoidance, eta=-1.0)
    with pytest.raises(InputError, match="obstacles: an avoidance needs at least one obstacle"):
        dataclasses.replace(spec.avoidance, obstacles=())
    with pytest.raises(InputError, match="use hard clearance constraints"):
        max_feasible_payload(spec.with_bounds(True))
    # a margin larger than the start pose's clearance is refused when the avoidance is switched, too
    with pytest.raises(ConfigError, match=r"task.avoidance.margin = 1.0 m: the start pose is only"):
        spec.with_avoidance(dataclasses.replace(spec.avoidance, method=AvoidMethod.CONSTRAINT, margin=1.0))


def test_the_indirect_solver_refuses_hard_constraints(case3):
    from madl.errors import InputError

    _, spec = case3
    hard = spec.with_avoidance(dataclasses.replace(spec.avoidance, method=AvoidMethod.CONSTRAINT))
    with pytest.raises(InputError, match="constraint: hard clearance constraints belong to the direct solver"):
        solve_indirect(hard)


def test_the_obstacle_does_not_raise_the_touch_madl():
    """Same task, same criterion, with and without the obstacle (tf = 3 s so that 0.5 kg fits either way).

    For hard constraints and the global feasible maximum this is a theorem (a smaller feasible set); for a
    potential in the touch criterion's cost it is the property the issue asks for, checked here on case 3.
    """
    from madl.payload import search_bisection, touch_evaluator

    data = _case3_dict()
    data["task"]["tf"] = 3.0
    spec = build_spec(build_model(parse_config(data), LinkModel.RIGID), impose_bounds=False)
    out = {}
    for name, s in (("without", spec.with_avoidance(None)), ("with", spec)):
        res = search_bisection(touch_evaluator(s, DirectOptions()), e=0.1)
        assert res.success and res.status is PayloadStatus.BOUND, res.message
        out[name] = res
    assert out["with"].payload_max_kg <= out["without"].payload_max_kg
    assert out["with"].trajectory.clearance["min_clearance_m"] > 0


def _with(data: dict, **changes) -> dict:
    d = copy.deepcopy(data)
    for key, value in changes.items():
        d[key] = value
    return d


def test_bad_geometry_is_refused_before_any_solve():
    data = _case3_dict()
    model_of = lambda d: build_model(parse_config(d), LinkModel.RIGID)  # noqa: E731
    on_start = _with(data, obstacles=[{"centre": [0.75, -0.5], "radius": 0.05}])  # under the base at A
    with pytest.raises(ConfigError, match=r"obstacles\[0\] .* overlaps the robot's base at the task's start pose"):
        build_spec(model_of(on_start))
    on_goal = _with(data, obstacles=[{"centre": [3.31, -0.25], "radius": 0.02}])  # on the payload at B
    with pytest.raises(ConfigError, match=r"overlaps the robot's (link_2|payload) at the task's goal pose"):
        build_spec(model_of(on_goal))
    from pydantic import ValidationError

    from madl.config.load import parse_config as parse

    with pytest.raises((ConfigError, ValidationError), match=r"obstacles\[0\]\.radius = -0.05 m: must be > 0"):
        parse(_with(data, obstacles=[{"centre": [1.1, -0.55], "radius": -0.05}]))


def test_hard_constraints_start_from_the_obstacle_free_optimum_when_no_guess_is_given():
    """A post on the three-link example's path, motor bounds imposed: the constrained direct solve
    starts from the obstacle-free optimum (which collides), ends clear by the margin, and cannot be
    cheaper than the obstacle-free optimum. Without that seed IPOPT starts on a straight line."""
    data = config_to_dict(load_config("three-link-arm"))
    data["obstacles"] = [{"centre": [0.93, 0.80], "radius": 0.05}]
    data["task"]["avoidance"] = {"method": "constraint", "margin": 0.05}
    model = build_model(parse_config(data), LinkModel.RIGID)
    spec = build_spec(model)
    options = DirectOptions(compile=False)
    free = solve_direct(spec.with_avoidance(None), options)
    assert free.success
    assert clearance_report(model, spec.avoidance, free.t, free.x)["collides"]  # the post is in the way
    traj = solve_direct(spec, options)
    assert traj.success, traj.message
    assert "seeded from the solution without the obstacles" in traj.message
    assert traj.clearance["min_clearance_m"] >= 0.05 - 1e-4
    assert traj.max_torque_ratio <= 1.0 + 1e-6
    assert traj.cost >= free.cost - 1e-9
    plain = solve_direct(spec, dataclasses.replace(options, seed_without_obstacles=False), raise_on_failure=False)
    assert "seeded" not in plain.message
