"""MADL searches against closed forms, and the touch <= feasible ordering.

Along a fixed trajectory the torques are affine in the payload,
τ(t) = a(t) + m_p·b(t) (the payload enters T linearly), so the touch payload
is the smallest m_p >= 0 at which some |τ_i(t) + K2_i·ω_i(t)| reaches K1_i —
known exactly. The searches must find it within ``e``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from madl.errors import InputError
from madl.ocp.direct import DirectOptions
from madl.ocp.indirect import IndirectOptions, solve_indirect
from madl.ocp.result import SolveStatus
from madl.payload import (Attempt, PayloadStatus, SeedRoute, max_feasible_payload, search_bisection,
                          search_two_stage, touch_evaluator)
from tests.ocp.problems import link_spec, paper_spec

E = 0.01


def _affine_evaluator(spec, traj):
    """Inverse dynamics along a fixed trajectory: τ(m) = S⁻¹(M(q, m)·v̇ − h(x, m)), exactly affine in m."""
    model, L = spec.model, spec.layout
    x, t = traj.x, traj.t
    v = x[L.nq :]
    vdot = np.gradient(v, t, axis=1)
    S = model.input_matrix()

    def torques(m):
        p = model.payload_vector(m)
        tau = np.zeros((L.nu, t.size))
        for k in range(t.size):
            M = model.mass_matrix(x[: L.nq, k], p)
            h = model.bias(x[:, k], p)
            tau[:, k] = np.linalg.solve(S, M @ vdot[:, k] - h)
        return tau

    a = torques(0.0)
    b = torques(1.0) - a
    omega = x[L.x_actuated_speeds]
    c = spec.bounds.slope[:, None] * omega
    K1 = spec.bounds.stall_torque[:, None]
    # exact touch: smallest m >= 0 with |a + m b + c| = K1 somewhere
    with np.errstate(divide="ignore", invalid="ignore"):
        roots = np.concatenate([((K1 - a - c) / b).ravel(), ((-K1 - a - c) / b).ravel()])
    exact = float(np.min(roots[(roots >= 0) & np.isfinite(roots)]))

    def evaluate(m, near):
        r = np.abs(a + m * b + c) / K1
        i, k = np.unravel_index(int(np.argmax(r)), r.shape)
        return Attempt(payload_kg=m, status=SolveStatus.SUCCESS, route=SeedRoute.WARM, max_torque_ratio=float(r[i, k]),
                       binding_actuator=L.u_names[i], binding_time_s=float(t[k]))

    return evaluate, exact


@pytest.fixture(scope="module")
def affine_case():
    spec = paper_spec("rigid", modes=0, payload=0.5)
    traj = solve_indirect(spec, IndirectOptions(compile=False))
    return _affine_evaluator(spec, traj)


@pytest.mark.parametrize("search", [search_two_stage, search_bisection])
def test_searches_find_the_closed_form_touch_payload(affine_case, search):
    evaluate, exact = affine_case
    assert 1.0 < exact < 50.0
    res = search(evaluate, m_min=0.5, step=1.0, e=E)
    assert res.success
    assert exact - E <= res.payload_max_kg <= exact + 1e-12  # allowed, and within e below the exact value


@pytest.mark.parametrize("search", [search_two_stage, search_bisection])
def test_max_jump_continues_the_payload_and_still_finds_the_closed_form(affine_case, search):
    evaluate, exact = affine_case
    jumps = []

    def with_warm_start(m, near):  # record how far each solve is from the one it is warm-started from
        if near is not None:
            jumps.append(abs(m - near.payload_kg))
        return dataclasses.replace(evaluate(m, near), trajectory=object())

    res = search(with_warm_start, m_min=0.5, step=4.0, e=E, max_jump=0.5)
    assert exact - E <= res.payload_max_kg <= exact + 1e-12
    assert max(jumps) <= 0.5 + 1e-9
    # every continuation step is a recorded, counted solve
    assert res.solves == len(res.attempts) == len(jumps) + 1
    assert res.solves >= (exact - 0.5) / 0.5


def test_max_jump_must_be_positive(affine_case):
    from madl.errors import InputError

    with pytest.raises(InputError, match=r"max_jump = 0.0 kg: must be a finite number > 0"):
        search_bisection(affine_case[0], max_jump=0.0)


def test_bisection_needs_at_most_a_third_of_the_two_stage_solves(affine_case):
    evaluate, _ = affine_case
    two = search_two_stage(evaluate, m_min=0.5, step=1.0, e=E)
    bis = search_bisection(evaluate, m_min=0.5, step=1.0, e=E)
    assert bis.solves * 3 <= two.solves, (bis.solves, two.solves)


def test_touch_on_a_rigid_link_matches_its_closed_form_and_is_below_feasible():
    """Rigid link, Θ = 1 rad in 1 s: τ(0) = 6(J0 + m)Θ/T² at ω = 0 binds first, so m* = K1/6 − J0 = 20/6 − 1."""
    spec = link_spec(theta=1.0, tf=1.0, stall=20.0, slope=1.0)
    evaluate = touch_evaluator(spec, IndirectOptions(compile=False))
    touch = search_bisection(evaluate, m_min=0.5, step=1.0, e=E)
    assert touch.success and abs(touch.payload_max_kg - (20 / 6 - 1)) <= E
    traj = touch.trajectory
    assert traj.replay.h <= spec.epsilon and traj.max_torque_ratio <= 1.0
    assert traj.max_torque_ratio > 1.0 - 0.01  # it touches the bound
    feasible = max_feasible_payload(spec, DirectOptions(intervals=100, compile=False))
    assert feasible.success, feasible.message
    assert feasible.payload_max_kg >= touch.payload_max_kg
    ft = feasible.trajectory
    assert ft.replay.h <= spec.epsilon and ft.max_torque_ratio <= 1.0 + 1e-6


@pytest.mark.parametrize("change", [{"tf": 1.2}, {"stall": 25.0}])
def test_maximum_payload_grows_with_time_and_stall_torque(change):
    base = dict(theta=1.0, tf=1.0, stall=20.0, slope=1.0)
    out = []
    for kw in (base, {**base, **change}):
        spec = link_spec(**kw)
        touch = search_bisection(touch_evaluator(spec, IndirectOptions(compile=False)), e=E)
        feas = max_feasible_payload(spec, DirectOptions(intervals=60, compile=False, replay=False))
        out.append((touch.payload_max_kg, feas.payload_max_kg))
    assert out[1][0] > out[0][0] and out[1][1] > out[0][1], out


def test_a_search_stopped_by_a_failed_solve_says_so(affine_case):
    evaluate, exact = affine_case

    def flaky(m, near):  # the solver fails above half the touch payload
        a = evaluate(m, near)
        if m > exact / 2:
            return Attempt(payload_kg=m, status=SolveStatus.NOT_CONVERGED, route=SeedRoute.WARM,
                           max_torque_ratio=float("inf"))
        return a

    res = search_bisection(flaky, m_min=0.5, step=1.0, e=E)
    assert res.payload_max_kg <= exact / 2
    assert res.status is PayloadStatus.FAILED_SOLVE and not res.success
    assert res.summary()["status"] == "failed_solve"
    assert "only a lower bound" in res.message


def test_a_failed_solve_whose_damped_extremal_turns_back_in_the_damping_says_where(affine_case):
    """The damping route's failed attempt carries where its damped extremal turned back in β (the trajectory's
    solver_stats, tests/payload/test_damping_fold.py); the result's message and the attempt's summary give it."""
    import types

    evaluate, exact = affine_case
    end = {"kind": "fold", "added_kelvin_voigt_s": 1.71e-5, "from_added_kelvin_voigt_s": 1.78e-5, "sigma_min": 1e-9,
           "sigma_min_start": 1e-7, "steps": 12, "time_s": 80.0}
    failed = types.SimpleNamespace(solver_stats={"damping_branch_end": end})

    def folding(m, near):
        if m > exact / 2:
            return Attempt(payload_kg=m, status=SolveStatus.NOT_CONVERGED, route=SeedRoute.DAMPING,
                           max_torque_ratio=float("inf"), trajectory=failed)
        return evaluate(m, near)

    res = search_bisection(folding, m_min=0.5, step=1.0, e=E)
    assert res.status is PayloadStatus.FAILED_SOLVE
    assert "the damped extremal leading there turns back at an added β = 1.71e-05 s" in res.message
    stop = min((a for a in res.attempts if not a.converged), key=lambda a: a.payload_kg)
    assert stop.summary()["damping_branch_end"]["added_kelvin_voigt_s"] == 1.71e-5
    assert all(a.summary()["damping_branch_end"] is None for a in res.attempts if a.converged)


def test_none_allowed_names_the_damped_fold_at_the_smallest_payload(affine_case):
    """When even the first payload fails at a located fold in β, the search's message says where the damped extremal
    turned back (measured: linear links, two undamped modes, case 1 at 1.5 kg, the fold at 8.77e-7 s)."""
    import types

    end = {"kind": "fold", "added_kelvin_voigt_s": 8.77e-7, "from_added_kelvin_voigt_s": 3.29e-6, "sigma_min": 6e-11,
           "sigma_min_start": 1.7e-9, "steps": 63, "time_s": 252.0}
    failed = types.SimpleNamespace(solver_stats={"damping_branch_end": end})

    def folding(m, near):
        return Attempt(payload_kg=m, status=SolveStatus.NOT_CONVERGED, route=SeedRoute.DAMPING,
                       max_torque_ratio=float("inf"), trajectory=failed)

    res = search_bisection(folding, m_min=1.5, step=1.0, e=E)
    assert res.status is PayloadStatus.NONE_ALLOWED and res.payload_max_kg is None
    assert "1.5 kg did not converge (not_converged; the damped extremal leading there turns back at an added β = " \
           "8.77e-07 s" in res.message
    assert len(res.attempts) == 1


def _failing_in(evaluate, low: float, high: float, calls: list):
    """``evaluate`` whose solves fail for low < m < high (a stretch no solve converges on); the converged ones carry
    a trajectory, so that ``max_jump`` marches from them."""
    import types

    def failing(m, near):
        calls.append(m)
        if low < m < high:
            return Attempt(payload_kg=m, status=SolveStatus.NOT_CONVERGED, route=SeedRoute.WARM,
                           max_torque_ratio=float("inf"))
        return dataclasses.replace(evaluate(m, near), trajectory=types.SimpleNamespace(solver_stats={}, basis_payload_kg=None))

    return failing


def _quartic(m, near):
    """A torque ratio convex in the payload, 0.5 + 0.5 (m / 3 kg)⁴: the touch payload is 3 kg, and regula falsi from
    below lands short of it."""
    import types

    return Attempt(payload_kg=m, status=SolveStatus.SUCCESS, route=SeedRoute.WARM,
                   max_torque_ratio=0.5 + 0.5 * (m / 3.0) ** 4, binding_actuator="tau_2", binding_time_s=1.0,
                   trajectory=types.SimpleNamespace(solver_stats={}, basis_payload_kg=None))


def test_bisection_steps_over_a_failed_trial_inside_the_bracket():
    """A trial inside the final bracket that fails is stepped over too: the later trials stay above it, and none is
    solved again. Here the bracket is [1.5, 3.5] kg, its regula-falsi trial (2.55 kg) fails, and the search ends on
    the bound at 3 kg. Without ``past_failures`` it ends below the failing stretch."""
    calls: list = []
    res = search_bisection(_failing_in(_quartic, 2.4, 2.7, calls), m_min=0.5, step=1.0, e=E, past_failures=1)
    assert res.status is PayloadStatus.PAST_FAILURES
    assert abs(res.payload_max_kg - 3.0) <= E
    assert len(res.unsolved_below_kg) == 1 and 2.4 < res.unsolved_below_kg[0] < 2.7
    failed = [m for m in calls if 2.4 < m < 2.7]
    assert failed == list(res.unsolved_below_kg)  # solved once, and never tried again

    paper = search_bisection(_failing_in(_quartic, 2.4, 2.7, []), m_min=0.5, step=1.0, e=E)
    assert paper.status is PayloadStatus.FAILED_SOLVE and 2.4 - E <= paper.payload_max_kg <= 2.4


@pytest.mark.parametrize("max_jump", [None, 0.5])
def test_bisection_steps_over_a_failed_payload_to_the_closed_form_bound(affine_case, max_jump):
    """With ``past_failures`` the bracketing steps over a payload whose solve fails and ends on the bound above it,
    within e of the closed form; the result is not a success and names the payload it stepped over. Without, the same
    failure ends the search with a lower bound below it (the paper's)."""
    evaluate, exact = affine_case
    assert exact > 2.5  # the failing stretch lies well below the bound (rigid case 1: 2.83 kg)
    calls: list = []
    res = search_bisection(_failing_in(evaluate, 1.2, 1.8, calls), m_min=0.5, step=1.0, e=E, max_jump=max_jump,
                           past_failures=1)
    assert res.status is PayloadStatus.PAST_FAILURES and not res.success
    assert abs(res.payload_max_kg - exact) <= E
    assert res.unsolved_below_kg == (1.5,)
    assert res.summary()["unsolved_below_kg"] == [1.5]
    assert "stepped over, whose solves failed: 1.5 kg (not_converged; the converged payloads next to it: " in res.message
    below = max(a.payload_kg for a in res.attempts if a.converged and a.payload_kg < 1.5)
    ratio = next(a.max_torque_ratio for a in res.attempts if a.payload_kg == below)
    assert f"{below:.4g} kg at {ratio:.3f} and " in res.message
    assert calls.count(1.5) == 1  # stepped over, not asked again

    paper = search_bisection(_failing_in(evaluate, 1.2, 1.8, []), m_min=0.5, step=1.0, e=E, max_jump=max_jump)
    assert paper.status is PayloadStatus.FAILED_SOLVE  # the bisection below 1.5 kg finds the stretch's edge
    assert 1.2 - E <= paper.payload_max_kg <= 1.2 < paper.failed_at_kg <= 1.2 + E
    assert paper.unsolved_below_kg == ()


def test_bisection_steps_over_no_more_failures_than_allowed(affine_case):
    """One failure may be stepped over; the second ends the bracket, and the search reports the lower bound below
    the first (its bisection meets the failing stretch again)."""
    evaluate, exact = affine_case
    res = search_bisection(_failing_in(evaluate, 1.2, 2.8, []), m_min=0.5, step=1.0, e=E, past_failures=1)
    assert res.status is PayloadStatus.FAILED_SOLVE
    assert res.payload_max_kg <= 1.2 and res.failed_at_kg < 2.8
    assert res.unsolved_below_kg == ()


@pytest.mark.parametrize("bad", [-1, True, 1.5, 11, "2"])
def test_past_failures_must_be_a_small_whole_number(affine_case, bad):
    evaluate, _ = affine_case
    with pytest.raises(InputError, match="past_failures"):
        search_bisection(evaluate, m_min=0.5, past_failures=bad)


def test_past_failures_is_a_choice_of_the_touch_bisection():
    from madl.payload import Criterion, SearchMethod
    from madl.payload.study import find_madl

    spec = paper_spec("rigid", modes=0, payload=0.5)
    with pytest.raises(InputError, match="past_failures = 2: a choice of the touch bisection"):
        find_madl(spec, Criterion.TOUCH, search=SearchMethod.TWO_STAGE, past_failures=2)
    with pytest.raises(InputError, match="past_failures = 2: a choice of the touch bisection"):
        find_madl(spec, Criterion.FEASIBLE, past_failures=2)


def test_feasible_matches_the_bang_bang_limit_of_a_rigid_link():
    """With a speed-independent bound (K2 = 0) a rest-to-rest swing of Θ in T can move at most
    the inertia J = K1·T²/(4Θ): full torque for half the time, then full braking (the time-optimal
    bang-bang law run backwards). Here J0 = m L²/3 = 1 kg·m², so m_max = 20/4 − 1 = 4 kg."""
    spec = link_spec(theta=1.0, tf=1.0, stall=20.0, slope=0.0)
    feasible = max_feasible_payload(spec, DirectOptions(intervals=200, compile=False))
    assert feasible.success, feasible.message
    # the bang-bang switch falls inside an interval: O(h) below the exact limit, h = 1/200
    assert 4.0 - 0.05 <= feasible.payload_max_kg <= 4.0 + 1e-6


def _basin(monkeypatch, reach_kg: float, walls: tuple[float, ...] = ()) -> list[float]:
    """A synthetic Newton basin: every warm start from more than ``reach_kg`` away fails, and so does every one across
    a payload in ``walls`` (a stretch no natural step passes). Returns the list that records the payload distance of
    each warm start tried."""
    import sys

    solve_module = sys.modules["madl.ocp.solve"]
    real = solve_module.solve
    jumps: list[float] = []

    def solve_in_a_basin(spec, options=None, *, guess=None, raise_on_failure=True, **kw):
        if guess is not None:
            jump = abs(float(spec.payload[0]) - guess.payload_kg)
            jumps.append(jump)
            ends = sorted((float(spec.payload[0]), guess.payload_kg))
            if jump > reach_kg or any(ends[0] < w < ends[1] for w in walls):
                return dataclasses.replace(guess, status=SolveStatus.NOT_CONVERGED, message="outside the basin")
        return real(spec, options, guess=guess, raise_on_failure=raise_on_failure, **kw)

    monkeypatch.setattr(solve_module, "solve", solve_in_a_basin)
    return jumps


def _link_touch(**kw):
    """The touch evaluator of the one-link arm (bounded), its steps halved down to 0.125 kg, no other extremal."""
    spec = link_spec(theta=1.0, tf=1.0, stall=20.0, slope=1.0, bounds=True)
    return touch_evaluator(spec, IndirectOptions(compile=False), other_extremal=False, min_step_kg=0.125, **kw)


def test_after_a_continuation_the_search_steps_at_once_with_the_step_that_converged(monkeypatch):
    """A synthetic basin: every warm start from more than 0.3 kg away fails. The first 0.5 kg jump fails
    (predicted and plain guess, 2 solves) and two 0.25 kg steps converge; the next 0.5 kg jump then goes
    straight to 0.25 kg steps (2 solves), and no solve is tried from farther than the step learned."""
    jumps = _basin(monkeypatch, reach_kg=0.3)
    spec = link_spec(theta=1.0, tf=1.0, stall=20.0, slope=1.0, bounds=True)
    evaluate = touch_evaluator(spec, IndirectOptions(compile=False), arclength=False, other_extremal=False)
    first = evaluate(0.5, None)
    second = evaluate(1.0, first)
    assert second.route is SeedRoute.CONTINUATION and second.n_solves == 4 and second.converged
    assert second.trajectory.payload_kg == pytest.approx(1.0)
    jumps.clear()
    third = evaluate(1.5, second)
    assert third.route is SeedRoute.CONTINUATION and third.n_solves == 2 and third.converged
    assert jumps == pytest.approx([0.25, 0.25])


def test_a_continuation_takes_its_last_step_however_short_the_distance_left(monkeypatch):
    """The same synthetic basin (warm starts from more than 0.3 kg away fail), continued down from 1.5 kg to 0.9 kg
    with the learned 0.25 kg steps: 1.25 and 1.0 kg converge, and 0.1 kg is left, less than ``min_step_kg``. That
    step is taken (it is the distance left, not a step halved after failures). Before, the continuation stopped
    there and the attempt went to the default seed (measured: the three-mode damped touch search on case 1 reported
    ``failed_solve`` at 5.372 kg, its regula-falsi payload 5.4252 kg 0.0123 kg below its continuation's last
    point)."""
    jumps = _basin(monkeypatch, reach_kg=0.3)
    evaluate = _link_touch(arclength=False)
    first = evaluate(1.0, None)
    second = evaluate(1.5, first)  # learns 0.25 kg
    assert second.route is SeedRoute.CONTINUATION and second.converged
    jumps.clear()
    third = evaluate(0.9, second)
    assert third.route is SeedRoute.CONTINUATION and third.converged, (third.route, third.status)
    assert third.trajectory.payload_kg == pytest.approx(0.9)
    assert jumps == pytest.approx([0.25, 0.25, 0.1])


def _probe_targets(monkeypatch) -> list[float]:
    """Records the target payload of every pseudo-arclength probe the touch search starts (the probes themselves
    are the real ones)."""
    import madl.ocp.indirect.branch as branch_module

    real = branch_module.probe
    targets: list[float] = []

    def recorded(spec, options, start, target_kg, **kw):
        targets.append(target_kg)
        return real(spec, options, start, target_kg, **kw)

    monkeypatch.setattr(branch_module, "probe", recorded)
    return targets


def test_a_stretch_no_natural_step_crosses_is_bridged_and_natural_continuation_goes_on_past_it(monkeypatch):
    """A synthetic basin: warm starts from more than 0.3 kg away fail, and so does any across 1.1 kg. From 1.0 kg to
    1.5 kg the 0.5 kg warm start fails (predicted and plain), then 0.25 and 0.125 kg; the probe goes only to the
    payload whose step failed, 1.125 kg, and three natural 0.125 kg steps go on from there. Before, the probe went to
    1.5 kg itself (measured, case 1, two modes per link, undamped: the probe passes a near-vertical stretch at
    0.530 kg in ten arclength steps, and beyond it only 1/64 kg steps converge, natural or arclength)."""
    jumps = _basin(monkeypatch, reach_kg=0.3, walls=(1.1,))
    targets = _probe_targets(monkeypatch)
    evaluate = _link_touch()
    first = evaluate(1.0, None)
    jumps.clear()
    res = evaluate(1.5, first)
    assert res.route is SeedRoute.ARCLENGTH and res.converged, (res.route, res.status)
    assert res.trajectory.payload_kg == pytest.approx(1.5)
    assert targets == pytest.approx([1.125])
    assert jumps == pytest.approx([0.5, 0.5, 0.25, 0.125, 0.125, 0.125, 0.125])


def test_where_natural_continuation_fails_right_after_a_bridge_the_next_probe_goes_to_the_payload_asked_for(
        monkeypatch):
    """The same, with a second wall at 1.15 kg: after the bridge to 1.125 kg the 0.125 kg step fails across it, so
    the next probe goes to 1.5 kg at once (no bridge after a bridge that no natural step followed)."""
    _basin(monkeypatch, reach_kg=0.3, walls=(1.1, 1.15))
    targets = _probe_targets(monkeypatch)
    evaluate = _link_touch()
    res = evaluate(1.5, evaluate(1.0, None))
    assert res.route is SeedRoute.ARCLENGTH and res.converged, (res.route, res.status)
    assert targets == pytest.approx([1.125, 1.5])


def test_a_continuation_goes_on_for_as_long_as_its_steps_converge(monkeypatch):
    """Warm starts from more than 0.2 kg away fail: from 1.0 kg to 4.0 kg only steps of 0.1875 kg converge, and the
    continuation takes more than 20 solves (before, a cap of 20 solves ended it on the default seed)."""
    _basin(monkeypatch, reach_kg=0.2)
    evaluate = _link_touch(arclength=False)
    res = evaluate(4.0, evaluate(1.0, None))
    assert res.route is SeedRoute.CONTINUATION and res.converged, (res.route, res.status)
    assert res.trajectory.payload_kg == pytest.approx(4.0)
    assert res.n_solves > 20


@pytest.mark.parametrize("bad", [0, -3, 2.5, True, "20"])
def test_the_solve_cap_must_be_a_positive_whole_number_or_none(bad):
    spec = link_spec(theta=1.0, tf=1.0, stall=20.0, slope=1.0, bounds=True)
    with pytest.raises(InputError, match="max_solves"):
        touch_evaluator(spec, IndirectOptions(compile=False), max_solves=bad)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf")])
def test_the_route_memory_limit_must_be_a_positive_number_of_gigabytes(bad):
    from madl.errors import InputError

    spec = link_spec(theta=1.0, tf=1.0, stall=20.0, slope=1.0, bounds=True)
    with pytest.raises(InputError, match=r"route_memory_gb = .*must be a finite number of GB > 0"):
        touch_evaluator(spec, IndirectOptions(compile=False), route_memory_gb=bad)
