"""Solutions are replayed and failures say so.

* an aliased flexible solution (mesh too coarse for the vibration) is
  reported as a replay miss, not a success;
* a goal the motors cannot reach ends as infeasible, naming the bound;
* refining the mesh changes the cost by less than the stated tolerance;
* an end-effector goal with free configuration meets its transversality
  conditions, and both solvers agree on it.
"""

from __future__ import annotations

import numpy as np
import pytest

from madl import build_model
from madl.config.load import parse_config
from madl.errors import ConvergenceError
from madl.ocp.direct import DirectOptions, solve_direct
from madl.ocp.indirect import IndirectOptions, solve_indirect
from madl.ocp.mesh import highest_frequency
from madl.ocp.problem import build_spec
from madl.io.trajectory import load_trajectory, save_trajectory
from madl.ocp.result import SolveStatus
from tests.ocp.problems import link_spec, two_link_free_goal_dict

FLEX = dict(link_model="nonlinear", modes=1, theta=1.0, tf=0.6, EI=800.0, payload=0.5)


def test_frequency_sized_mesh_resolves_what_a_coarse_mesh_aliases():
    spec = link_spec(**FLEX)
    omega = highest_frequency(spec.model, [spec.x0], spec.payload)
    assert omega > 200  # the paper's stiff links: a fast mode to alias
    coarse = solve_direct(spec, DirectOptions(phase_per_interval=2.0, compile=False), raise_on_failure=False)
    fine = solve_direct(spec, DirectOptions(phase_per_interval=0.25, compile=False))
    assert coarse.solver_stats["return_status"] == "Solve_Succeeded"  # IPOPT is happy ...
    assert coarse.status is SolveStatus.REPLAY_MISS  # ... but the robot would not get there
    assert "replayed torques miss the goal" in coarse.message
    assert fine.success, fine.message
    assert fine.replay.h <= spec.epsilon


def test_mesh_refinement_changes_the_cost_less_than_its_tolerance():
    spec = link_spec(**FLEX)
    costs = [solve_direct(spec, DirectOptions(phase_per_interval=c, compile=False, replay=False)).cost
             for c in (0.5, 0.25)]
    indirect = solve_indirect(spec, IndirectOptions(compile=False, tol=1e-5))
    # fourth order: halving h at omega*h = 0.5 moves the cost by < 1e-5 relative
    assert abs(costs[1] - costs[0]) < 1e-5 * costs[1]
    np.testing.assert_allclose(indirect.cost, costs[1], rtol=1e-5)


def test_unreachable_goal_is_reported_infeasible_with_the_bound_named():
    # rest to rest through 1 rad in 1 s needs 6 N·m; the motor has 0.5 N·m
    spec = link_spec(theta=1.0, tf=1.0, stall=0.5, slope=0.0, bounds=True)
    traj = solve_direct(spec, DirectOptions(intervals=40, compile=False), raise_on_failure=False)
    assert not traj.success
    assert traj.status in (SolveStatus.INFEASIBLE, SolveStatus.NOT_CONVERGED)
    assert "motor bound tau_1" in traj.message or "terminal" in traj.message
    with pytest.raises(ConvergenceError, match="direct solve failed") as raised:  # by default a failure raises
        solve_direct(spec, DirectOptions(intervals=40, compile=False))
    assert raised.value.result.status is traj.status  # and carries the judged result
    ind = solve_indirect(spec, IndirectOptions(compile=False), raise_on_failure=False)
    assert not ind.success
    assert ind.status is not SolveStatus.SUCCESS and ind.message


def test_free_end_effector_goal_meets_transversality_and_both_solvers_agree():
    model = build_model(parse_config(two_link_free_goal_dict()))
    spec = build_spec(model, impose_bounds=False)
    assert spec.terminal.tip_goal is not None and not spec.terminal.fixed[: model.layout.nq].any()
    ind = solve_indirect(spec, IndirectOptions(compile=False))
    direct = solve_direct(spec, DirectOptions(intervals=100, compile=False))
    assert ind.success and direct.success, (ind.message, direct.message)
    np.testing.assert_allclose(model.tip(ind.x[: model.layout.nq, -1]), [0.2, 1.4], atol=1e-6)
    np.testing.assert_allclose(ind.cost, direct.cost, rtol=1e-5)
    # λ_q(tf) = J_tipᵀ ν: the costates of the joint angles lie in the range of J_tipᵀ
    from madl.ocp.indirect.solver import boundary_functions, nu_guess

    y_end = np.concatenate([ind.x[:, -1], ind.lam[:, -1]])
    nu = nu_guess(spec, boundary_functions(spec), y_end)
    h = 1e-6
    q = ind.x[: model.layout.nq, -1]
    J = np.column_stack([(model.tip(q + h * e) - model.tip(q - h * e)) / (2 * h) for e in np.eye(q.size)])
    np.testing.assert_allclose(ind.lam[: model.layout.nq, -1], J.T @ nu, atol=1e-6)
    # a two-link arm on a fixed base has no redundancy: fixing the tip fixes the joints,
    # so the free goal is the inverse-kinematics goal and costs the same
    ik = dict(two_link_free_goal_dict())
    ik["task"] = {**ik["task"], "goal": {"end_effector": [0.2, 1.4], "elbow": "positive"}}
    ik_spec = build_spec(build_model(parse_config(ik)), impose_bounds=False)
    ik_cost = solve_direct(ik_spec, DirectOptions(intervals=100, compile=False, replay=False)).cost
    np.testing.assert_allclose(direct.cost, ik_cost, rtol=1e-9)


def test_a_free_goal_on_the_mobile_robot_is_cheaper_than_the_fixed_pose():
    """Case 2 posed both ways (rigid links): freeing the base pose and arm angles can only lower J."""
    import copy

    from tests.conftest import paper_dict

    d = copy.deepcopy(paper_dict(0))
    d["link_model"] = "rigid"
    d["task"]["start"] = {"base": {"x": 0.75, "y": -0.5, "phi_deg": 0.0}, "end_effector": [0.5, -0.08]}
    fixed = copy.deepcopy(d)
    fixed["task"]["goal"] = {"base": {"x": 1.6, "y": -0.2, "phi_deg": 15.0}, "end_effector": [3.31, -0.25]}
    free = copy.deepcopy(fixed)
    free["task"]["goal"]["free"] = True
    results = []
    for data in (fixed, free):
        spec = build_spec(build_model(parse_config(data)), impose_bounds=False)
        traj = solve_indirect(spec, IndirectOptions(compile=False, tol=1e-5))
        assert traj.success, traj.message
        results.append(traj)
    model = build_model(parse_config(free))
    np.testing.assert_allclose(model.tip(results[1].x[: model.layout.nq, -1]), [3.31, -0.25], atol=1e-6)
    assert results[1].cost < results[0].cost


def test_trajectory_round_trips_through_its_folder(tmp_path):
    spec = link_spec(theta=1.0, tf=1.0, bounds=True, stall=5.0)
    traj = solve_direct(spec, DirectOptions(intervals=30, compile=False))
    save_trajectory(traj, tmp_path / "run")
    back = load_trajectory(tmp_path / "run")
    for name in ("t", "x", "u", "lam", "lower", "upper", "torque_ratio", "payload", "terminal_error"):
        np.testing.assert_array_equal(getattr(back, name), getattr(traj, name))
    assert back.summary() == traj.summary()


def test_a_warm_start_that_leaves_newtons_basin_fails_on_a_capped_mesh_and_says_so():
    """Three-link arm, rigid, equal effort weights: from the 1.5 kg optimum, 3.5 kg does not converge
    (measured). The failure must be reported (not_converged, with the engine's reason: here the damped
    Newton step that no longer reduces the residual, or damped steps that stall outside Newton's basin)
    within NODE_GROWTH x the starting mesh; the
    payload searches then fall back on continuation, which reaches the same payload."""
    from madl.config.load import config_to_dict, load_config
    from madl.config.schema import LinkModel
    from madl.model.model import build_model
    from madl.ocp.indirect import NODE_GROWTH

    data = config_to_dict(load_config("three-link-arm"))
    data["task"]["cost"]["R"] = 1.0
    spec = build_spec(build_model(parse_config(data), LinkModel.RIGID), impose_bounds=False)
    options = IndirectOptions(compile=False)
    near = solve_indirect(spec.with_payload(1.5), options)
    assert near.success
    far = solve_indirect(spec.with_payload(3.5), options, guess=near, raise_on_failure=False)
    assert far.status is SolveStatus.NOT_CONVERGED
    reasons = ("line search failed", "Newton stalls", "maximum number of mesh nodes")
    assert any(reason in far.message for reason in reasons), far.message
    assert far.mesh_intervals + 1 <= NODE_GROWTH * (near.mesh_intervals + 1)
    # the same payload is reachable: the continuation the searches use converges
    steps = near
    for m in (2.0, 2.5, 3.0, 3.5):
        steps = solve_indirect(spec.with_payload(m), options, guess=steps)
        assert steps.success, (m, steps.message)
