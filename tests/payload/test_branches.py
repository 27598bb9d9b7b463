"""Following one extremal in the payload: a fold located and passed, and the touch search continued on
another extremal to a bound (issue 16).

The problem: one linear flexible link (EI = 60 N·m², one clamped-free mode, 1 m, 3 kg) on a fixed pedestal, rest to
rest through 1 rad in 1 s, stall torque 20 N·m, slope 1 N·m·s. Measured with natural continuation (the
ordinary solver, each payload warm-started from the last): the smooth branch converges up to 1.367 kg
with steps down to 1/128 kg and fails beyond, while the direct solver from the straight line finds another
extremal at 1.4, 1.5 and 2.0 kg.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from madl.ocp.indirect import IndirectOptions
from madl.ocp.indirect.branch import BranchEndKind, LighterBranch, follow_branch, probe
from madl.ocp.result import SolveStatus
from madl.ocp.solve import solve
from madl.payload.result import PayloadStatus, SeedRoute
from madl.payload.search import search_bisection, touch_evaluator
from tests.ocp.problems import link_spec

OPTIONS = IndirectOptions(compile=False)


def _spec(bounds=False):
    return link_spec(link_model="linear", modes=1, EI=60.0, theta=1.0, tf=1.0, stall=20.0, slope=1.0, bounds=bounds)


@pytest.fixture(scope="module")
def near_the_fold():
    spec = _spec()
    traj = solve(spec.with_payload(0.5), OPTIONS)
    for m in (1.0, 1.25):
        traj = solve(spec.with_payload(m), OPTIONS, guess=traj)
    return spec, traj


def test_the_fold_is_located_and_the_branch_turns_back(near_the_fold):
    spec, traj = near_the_fold
    point, end, branch = probe(spec.with_payload(1.25), OPTIONS, traj, 1.5, first_step_kg=0.05)
    assert point is None and end.kind is BranchEndKind.FOLD
    # natural continuation stalls at 1.367 kg (measured, module docstring): the fold lies just above
    assert 1.367 < end.payload_kg < 1.38
    assert end.sigma_min < 0.1 * end.sigma_min_start  # the Newton matrix turns singular there
    # past the turn, the branch's other side: a second solution at a payload the first side also has.
    # The ordinary solver, warm-started from each, keeps both (two distinct extremals at one payload)
    assert branch.points[-1].tau_m < 0  # the probe stopped at the first point past the turn
    for _ in range(30):  # follow the other side down to 1.36 kg
        point, _why = branch.step(0.002)
        if point is not None and point.m < 1.36:
            break
    assert branch.points[-1].m < 1.362 and branch.points[-1].tau_m < 0
    m = 1.362
    other = branch.land(m)
    assert other is not None
    from madl.ocp.indirect.solver import trajectory_from_bvp

    s = spec.with_payload(m)
    far_traj = trajectory_from_bvp(s, OPTIONS, branch.result_of(other), "far side", 0.0)
    near_traj = solve(s, OPTIONS, guess=traj)
    again = solve(s, OPTIONS, guess=far_traj)
    assert near_traj.success and again.success
    assert abs(again.cost - far_traj.cost) < 1e-6 * far_traj.cost  # the far side is a solution of its own
    # and not the near side's: dearer (costs of the two sides differ as (m* - m)^(3/2) near a fold; here by
    # 6.6e-5 of the cost, 60 times the agreement of the far side with itself), with other costates
    assert again.cost - near_traj.cost > 1e-5 * near_traj.cost
    lam_scale = np.max(np.abs(near_traj.lam[:, 0]))
    assert np.max(np.abs(again.lam[:, 0] - near_traj.lam[:, 0])) > 1e-3 * lam_scale


def test_a_probe_that_does_not_meet_a_fold_lands_on_the_payload(near_the_fold):
    spec, traj = near_the_fold
    point, end, _ = probe(spec.with_payload(1.25), OPTIONS, traj, 1.3, first_step_kg=0.05)
    assert end is None and point is not None and point.m == 1.3
    direct = solve(spec.with_payload(1.3), OPTIONS, guess=traj)  # the ordinary solver agrees
    assert direct.success
    np.testing.assert_allclose(point.y[:, 0], np.concatenate([direct.x[:, 0], direct.lam[:, 0]]), rtol=1e-3,
                               atol=1e-3)


def test_the_lighter_branch_lands_where_natural_continuation_from_below_converges(near_the_fold):
    spec, traj = near_the_fold  # converged at 1.25 kg, reached from 0.5 kg through 1.0 kg
    branch = LighterBranch(spec.with_payload(1.25), OPTIONS, traj)
    assert branch.describe(0.25) == "1 kg" and branch.payload_at(0.25) == 1.0
    point, end, _ = follow_branch(branch, 0.25, first_step=0.05)  # 0.25 kg shed: down to 1.0 kg
    assert end is None and point is not None and point.m == 0.25
    assert point.tau_m > 0  # still heading to lighter payloads: no fold on the way
    s = spec.with_payload(1.0)
    on_branch = solve(s, OPTIONS, guess=branch.guess_at(point, like=traj))
    # the second method: the ordinary solver at 1.0 kg, warm-started from 0.5 kg (not from the branch)
    from_below = solve(s, OPTIONS, guess=solve(spec.with_payload(0.5), OPTIONS))
    assert on_branch.success and from_below.success
    assert abs(on_branch.cost - from_below.cost) < 1e-7 * from_below.cost
    lam_scale = np.max(np.abs(from_below.lam[:, 0]))
    assert np.max(np.abs(on_branch.lam[:, 0] - from_below.lam[:, 0])) < 1e-4 * lam_scale
    with pytest.raises(ValueError, match="target 1.5 kg must be below the start's 1.25 kg"):
        follow_branch(LighterBranch(spec.with_payload(1.25), OPTIONS, traj), -0.25, first_step=0.05)
    # and the branch's own point is that solution before any re-solve (its parameters are the 1.0 kg ones): the
    # initial costates agree (a branch at the wrong payload lands elsewhere, and the re-solve above would hide it)
    assert np.max(np.abs(point.y[s.layout.nx :, 0] - from_below.lam[:, 0])) < 1e-4 * lam_scale


def test_a_probe_s_outcome_does_not_depend_on_the_clock(near_the_fold, monkeypatch):
    """Its budget counts Newton matrices at a modelled cost, not seconds: a clock that jumps by an hour at every
    reading changes nothing (with a wall-clock budget, a loaded machine once stopped a probe 1.5 g short of its
    target at two modes per link). A budget smaller than one matrix stops it at once, and says so."""
    import itertools

    import madl.ocp.indirect.branch as branch_module

    spec, traj = near_the_fold
    hours = itertools.count(step=3600.0)
    monkeypatch.setattr(branch_module.time, "perf_counter", lambda: next(hours))
    point, end, _ = probe(spec.with_payload(1.25), OPTIONS, traj, 1.3, first_step_kg=0.05)
    assert end is None and point is not None and point.m == 1.3
    point, end, _ = probe(spec.with_payload(1.25), OPTIONS, traj, 1.3, first_step_kg=0.05, budget_s=1e-12)
    assert point is None and end.kind is BranchEndKind.STALLED and end.steps == 0
    assert "Newton matrices, a budget of 1e-12 s" in end.message, end.message


def test_a_lighter_branch_stepping_past_zero_payload_fails_the_step_and_goes_on(near_the_fold):
    """A predictor past m = 0 (the payload shed above the start's) is a failed step, shortened, not an error."""
    spec, traj = near_the_fold
    branch = LighterBranch(spec.with_payload(1.25), OPTIONS, traj)
    assert branch.step(2.0) == (None, "the branch reaches no payload (at 1.25 kg it heads below 0 kg)")
    point, end, _ = follow_branch(branch, 1.0, first_step=2.0)  # down to 0.25 kg, from a first step of 2 kg
    assert end is None and branch.payload_at(point.m) == 0.25


def test_a_stall_says_which_limit_ended_it(near_the_fold, monkeypatch):
    """The step halved below its minimum, or the steps spent, each named; a failure recovered from is not the cause."""
    from madl.ocp.indirect.branch import PayloadBranch

    spec, traj = near_the_fold
    monkeypatch.setattr(PayloadBranch, "step", lambda self, ds: (None, "the corrector ran away"))
    _, end, _ = probe(spec.with_payload(1.25), OPTIONS, traj, 1.3, first_step_kg=0.05, min_step=0.01)
    assert end.kind is BranchEndKind.STALLED
    assert "the arclength step fell below 0.01; the corrector ran away" in end.message, end.message
    monkeypatch.undo()
    failed = []
    real = PayloadBranch.step

    def every_other(self, ds):  # converges, fails, converges, fails: the steps run out, the last one failed
        failed.append(bool(failed) and not failed[-1])
        return (None, "the corrector ran away") if failed[-1] else real(self, ds)

    monkeypatch.setattr(PayloadBranch, "step", every_other)
    _, end, _ = probe(spec.with_payload(1.25), OPTIONS, traj, 1.3, first_step_kg=1e-3, max_steps=4)
    assert end.kind is BranchEndKind.STALLED and end.steps == 4 and failed == [False, True, False, True]
    assert "(4 steps, the most allowed; its last step failed: the corrector ran away; smallest" in end.message, \
        end.message
    failed.clear()
    failed.append(False)  # now fails, converges, fails, converges: a failure recovered from is not the cause
    _, end, _ = probe(spec.with_payload(1.25), OPTIONS, traj, 1.3, first_step_kg=1e-3, max_steps=4)
    assert failed == [False, True, False, True, False] and "(4 steps, the most allowed; smallest" in end.message, \
        end.message


@pytest.mark.slow
def test_the_touch_search_passes_the_fold_and_ends_on_a_bound():
    spec = _spec(bounds=True)
    res = search_bisection(touch_evaluator(spec, OPTIONS), m_min=0.5, step=0.5, e=0.02, max_jump=0.5)
    assert res.status is PayloadStatus.BOUND, res.message
    assert res.payload_max_kg > 1.4  # beyond the fold at 1.372 kg
    assert res.best.max_torque_ratio <= 1.0 + 1e-6 and res.best.max_torque_ratio > 0.98
    ends = [a.branch_end for a in res.attempts if a.branch_end is not None]
    assert ends and ends[0].kind is BranchEndKind.FOLD and 1.367 < ends[0].payload_kg < 1.38
    assert any(a.route is SeedRoute.OTHER_EXTREMAL and a.converged for a in res.attempts)
    # the MADL of the extremal it started on, beside: below its fold
    assert 1.0 <= res.start_extremal_payload_max_kg < ends[0].payload_kg
    assert res.summary()["start_extremal_payload_max_kg"] == res.start_extremal_payload_max_kg
    # the MADL trajectory replays to the goal (every reported solution is replayed)
    assert res.trajectory.status is SolveStatus.SUCCESS and res.trajectory.replay.h <= spec.epsilon


def test_without_other_extremals_the_search_reports_the_branch_end():
    spec = _spec(bounds=True)
    evaluate = touch_evaluator(spec, OPTIONS, other_extremal=False)
    res = search_bisection(evaluate, m_min=1.25, step=0.25, e=0.02, max_jump=0.25)
    assert res.status is PayloadStatus.BRANCH_END, res.message
    assert not res.success
    assert res.payload_max_kg < 1.3723
    assert "turns back at 1.37" in res.message
    summary = res.summary()
    assert summary["branch_ends"][0]["kind"] == "fold"


def test_the_touch_search_s_arclength_limits_reach_its_continuation():
    """The same search as above with its continuation cut to 2 steps: it stalls short of the fold it locates with
    the default limits, and says which limit ended it."""
    spec = _spec(bounds=True)
    evaluate = touch_evaluator(spec, OPTIONS, other_extremal=False, arclength_steps=2)
    res = search_bisection(evaluate, m_min=1.25, step=0.25, e=0.02, max_jump=0.25)
    ends = [a.branch_end for a in res.attempts if a.branch_end is not None]
    assert ends and all(end.kind is BranchEndKind.STALLED for end in ends), [end.message for end in ends]
    assert "2 steps, the most allowed" in ends[0].message
    assert res.status is PayloadStatus.FAILED_SOLVE and res.payload_max_kg < 1.3723


def test_a_corrector_that_runs_away_is_a_failed_step_not_an_error(near_the_fold):
    """Measured on paper case 1 (linear, clamped-free): a diverging corrector reached m = −698 kg, where the
    payload check raised. A step whose corrector leaves its neighbourhood now fails, and the step shrinks."""
    spec, traj = near_the_fold
    point, end, branch = probe(spec.with_payload(1.25), OPTIONS, traj, 50.0, first_step_kg=20.0, max_steps=3)
    assert point is None and end is not None
    assert all(0.0 <= p.m < 1.25 + 4 * 20.0 for p in branch.points)


def test_the_tangent_predictor_is_first_order_accurate():
    """tangent_guess(m0 -> m0 + d) misses the converged solution at m0 + d by O(d²); the plain solution by O(d).

    Independent of the predictor: the reference solutions are ordinary converged solves at each payload.
    """
    from madl.ocp.indirect.branch import tangent_guess

    spec = _spec()
    start = solve(spec.with_payload(0.5), OPTIONS)
    err_plain, err_pred = [], []
    for d in (0.08, 0.04):
        guess = tangent_guess(spec.with_payload(0.5), OPTIONS, start, 0.5 + d)
        true = solve(spec.with_payload(0.5 + d), OPTIONS, guess=start)
        assert true.success
        y_true = np.vstack([true.x, true.lam])
        scale = np.maximum(1.0, np.max(np.abs(y_true), axis=1, keepdims=True))

        def miss(traj):
            y = np.vstack([np.interp(true.t, traj.t, row) for row in np.vstack([traj.x, traj.lam])])
            return float(np.max(np.abs(y - y_true) / scale))

        err_plain.append(miss(start))
        err_pred.append(miss(guess))
    assert err_pred[0] < 0.2 * err_plain[0] and err_pred[1] < 0.2 * err_plain[1]
    assert 1.6 < err_plain[0] / err_plain[1] < 2.5  # first order
    assert 3.0 < err_pred[0] / err_pred[1] < 5.5  # second order: the predictor's own error


def test_the_second_order_predictor_is_third_order_accurate():
    """With the point it was continued from, the prediction is the quadratic through both: stepping on by as far as
    the two points lie apart, it misses the converged solution by O(h³), where the tangent alone misses it by O(h²).

    Independent of the predictor: the reference solutions are ordinary converged solves at each payload.
    """
    from madl.ocp.indirect.branch import tangent_predictor

    spec = _spec()
    start = solve(spec.with_payload(0.5), OPTIONS)
    first = tangent_predictor(spec.with_payload(0.5), OPTIONS, start)
    err_first, err_second = [], []
    for h in (0.05, 0.025):
        previous = solve(spec.with_payload(0.5 - h), OPTIONS, guess=start)
        true = solve(spec.with_payload(0.5 + h), OPTIONS, guess=start)
        assert previous.success and true.success
        second = tangent_predictor(spec.with_payload(0.5), OPTIONS, start, previous=previous)
        y_true = np.vstack([true.x, true.lam])
        scale = np.maximum(1.0, np.max(np.abs(y_true), axis=1, keepdims=True))

        def miss(traj):
            y = np.vstack([np.interp(true.t, traj.t, row) for row in np.vstack([traj.x, traj.lam])])
            return float(np.max(np.abs(y - y_true) / scale))

        guess = second(0.5 + h)
        assert "curvature through" in guess.message
        err_first.append(miss(first(0.5 + h)))
        err_second.append(miss(guess))
        # beyond twice the distance between the two points, the tangent alone
        far = second(0.5 + 2.5 * h)
        assert "curvature" not in far.message and np.array_equal(far.x, first(0.5 + 2.5 * h).x)
    assert err_second[0] < 0.7 * err_first[0] and err_second[1] < 0.4 * err_first[1]
    assert 3.0 < err_first[0] / err_first[1] < 5.5  # second order
    assert 6.0 < err_second[0] / err_second[1] < 11.0  # third order


def test_the_solver_s_payload_slope_is_the_branch_tangent():
    """IndirectOptions(payload_slope=True): dy/dm from the solver's last LU (refined) equals the tangent from a fresh
    Newton matrix (PayloadBranch), and the central difference of two converged solutions on the same mesh."""
    from madl.ocp.indirect.branch import PayloadBranch

    spec = _spec()
    opts = dataclasses.replace(OPTIONS, payload_slope=True)
    start = solve(spec.with_payload(0.5), opts)
    assert start.payload_slope is not None and start.payload_slope.shape == (2 * start.x.shape[0], start.t[0::2].size)
    branch = PayloadBranch(spec.with_payload(0.5), OPTIONS, start)
    point = branch.points[0]
    fresh = branch._unpack(point.tau_z / point.tau_m)[0]
    scale = np.maximum(1.0, np.max(np.abs(fresh), axis=1, keepdims=True))
    assert np.max(np.abs(start.payload_slope - fresh) / scale) < 1e-3
    # a second method: the solutions at 0.5 ± d, on the start's mesh
    fixed = dataclasses.replace(OPTIONS, refine=False)
    d = 0.01
    up, down = (solve(spec.with_payload(0.5 + s * d), fixed, guess=start) for s in (1, -1))
    assert up.success and down.success and np.array_equal(up.t, start.t) and np.array_equal(down.t, start.t)
    central = (np.vstack([up.x, up.lam]) - np.vstack([down.x, down.lam]))[:, 0::2] / (2 * d)
    assert np.max(np.abs(start.payload_slope - central) / scale) < 1e-2
    # it is the solver's alone: not saved with the trajectory, and a prediction from it carries none
    assert "payload_slope" not in repr(start)


def test_a_start_gets_the_second_order_prediction_only_when_continued_from_the_last_one():
    """TangentPredictors(second_order=True) uses the old start as the new one's previous point only when the new
    start is at a payload it predicted, on the same mesh nodes (continued from it), never for another start."""
    from madl.ocp.indirect.branch import TangentPredictors

    spec = _spec()
    a = solve(spec.with_payload(0.5), OPTIONS)
    predictors = TangentPredictors(OPTIONS, second_order=True)
    to_b = predictors(spec.with_payload(0.5), a, 0.55)
    assert "curvature" not in to_b.message  # the first start has no previous point
    b = solve(spec.with_payload(0.55), OPTIONS, guess=to_b)
    assert b.success and np.all(np.isin(a.t[0::2], b.t[0::2]))  # a's mesh, refined at most
    assert "curvature through 0.5 kg" in predictors(spec.with_payload(0.55), b, 0.6).message
    # a cold solve at a payload it never predicted: first order
    c = solve(spec.with_payload(0.7), OPTIONS)
    assert "curvature" not in predictors(spec.with_payload(0.7), c, 0.75).message
    # and without second_order, never
    plain = TangentPredictors(OPTIONS)
    plain(spec.with_payload(0.5), a, 0.55)
    assert "curvature" not in plain(spec.with_payload(0.55), b, 0.6).message


def test_the_new_switches_reject_what_is_not_a_boolean():
    from madl.errors import InputError

    with pytest.raises(InputError, match=r"second_order = 'yes': must be True or False"):
        touch_evaluator(_spec(bounds=True), OPTIONS, second_order="yes")
    with pytest.raises(InputError, match=r"IndirectOptions.payload_slope = 1: must be True or False"):
        IndirectOptions(payload_slope=1)
    for bad, match in (({"arclength_steps": 2.5}, r"arclength_steps = 2.5: must be a whole number of steps >= 1"),
                       ({"arclength_steps": True}, r"arclength_steps = True"),
                       ({"arclength_budget_s": float("nan")}, r"arclength_budget_s = nan s: must be a finite number")):
        with pytest.raises(InputError, match=match):
            touch_evaluator(_spec(bounds=True), OPTIONS, **bad)


def test_the_other_extremal_route_is_skipped_when_its_nlp_would_not_fit_in_memory(monkeypatch):
    """Two modes per link on case 1 the route's NLP reached 10.1 GB; above ``route_memory_gb`` it is not built."""
    import sys

    from madl.ocp.direct import DirectOptions, direct_intervals, direct_memory_gb

    def no_direct_solve(*args, **kwargs):
        raise AssertionError("the direct solver ran although its NLP is over the memory limit")

    monkeypatch.setattr(sys.modules["madl.ocp.solve"], "solve_direct", no_direct_solve)
    spec = _spec(bounds=True)
    need = direct_memory_gb(spec.with_payload(1.4), DirectOptions())
    n = direct_intervals(spec.with_payload(1.4), DirectOptions())
    assert need == pytest.approx(0.15 + 1.75e-6 * n * (spec.layout.nx + spec.layout.nu) ** 2)
    evaluate = touch_evaluator(spec, OPTIONS, route_memory_gb=0.5 * need)
    res = search_bisection(evaluate, m_min=1.25, step=0.25, e=0.02, max_jump=0.25)
    # as without other extremals: the branch end is reported, and the attempts past it say why no other was tried
    assert res.status is PayloadStatus.BRANCH_END, res.message
    skipped = [a for a in res.attempts if "route (the direct solver from the straight line) was skipped" in
               (a.trajectory.message if a.trajectory is not None else "")]
    assert skipped and all(not a.converged and a.route is SeedRoute.DEFAULT_AFTER_FAILURES for a in skipped)
    assert f"more than the {0.5 * need:g} GB allowed" in skipped[0].trajectory.message
    assert not any(a.route is SeedRoute.OTHER_EXTREMAL for a in res.attempts)


def test_the_corrector_goes_on_while_it_contracts_and_stops_where_it_diverges(near_the_fold):
    """Past its iteration limit the corrector goes on while its correction still shrinks fast (a step that
    converges later is not thrown away), and a corrector that diverges stops early instead of using all of
    its iterations (measured near case 1's fold: 9 of 19 failed steps grew 10^2-10^3-fold, at 0.3 s a fresh
    bordered matrix each)."""
    from madl.ocp.indirect.branch import PayloadBranch

    spec, traj = near_the_fold

    def branch():
        return PayloadBranch(spec.with_payload(1.25), OPTIONS, traj)

    generous, why = branch().step(0.05, max_iter=30, max_contracting=30)
    assert generous is not None and generous.corrector_iterations > 2, why
    strict, why = branch().step(0.05, max_iter=2, max_contracting=2)
    assert strict is None and "did not converge in 2 iterations" in why
    patient, why = branch().step(0.05, max_iter=2, max_contracting=30)
    assert patient is not None, why
    assert patient.m == pytest.approx(generous.m, abs=1e-12)
    assert patient.corrector_iterations == generous.corrector_iterations
    # a step far too long (8 times one that converges): stopped as diverging within a few iterations
    b = branch()
    before = b.stats["residuals"]
    point, why = b.step(0.4, max_iter=30, max_contracting=30)
    assert point is None and "diverges" in why
    assert b.stats["residuals"] - before <= 12


def test_inside_the_halving_loop_only_the_prediction_is_tried(near_the_fold, monkeypatch):
    """After the first warm start (the prediction, then the plain solution) fails, the shorter steps start from
    the prediction only: its error falls as the step squared (measured, case 1 at two modes per link, bending
    damped: the plain retries inside the loop never converged, 10-21 s each)."""
    import sys

    from madl.payload.result import Attempt

    solve_module = sys.modules["madl.ocp.solve"]  # the module (madl.ocp's attribute `solve` is the function)

    spec, _ = near_the_fold
    bounded = _spec(bounds=True)
    guesses, second = [], []
    real = solve_module.solve

    def recording(sp, opts=None, guess=None, **kw):
        out = real(sp, opts, guess=guess, **kw)
        if guess is not None:
            guesses.append("predicted" if "along the branch's tangent" in guess.message else "plain")
            second.append("curvature through" in guess.message)
            if abs(float(sp.payload[0]) - guess.payload_kg) > 0.3:  # a basin of 0.3 kg, whatever the start
                return dataclasses.replace(out, status=SolveStatus.NOT_CONVERGED)
        return out

    monkeypatch.setattr(solve_module, "solve", recording)
    evaluate = touch_evaluator(bounded, OPTIONS, arclength=False, other_extremal=False, second_order=True)
    start = solve(spec.with_payload(0.5), OPTIONS)
    near = Attempt.of(0.5, start, SeedRoute.DEFAULT, model=spec.model)
    attempt = evaluate(1.36, near)  # 0.86 kg away: the first warm start fails, both ways, then 0.43 kg
    assert guesses[:2] == ["predicted", "plain"]  # the first warm start: both
    assert len(guesses) > 3 and set(guesses[2:]) == {"predicted"}, guesses
    assert attempt.payload_kg == 1.36 and attempt.converged and attempt.route is SeedRoute.CONTINUATION
    # the first warm start is first order; inside the loop, a start continued from the one before is second order
    assert not any(second[:2]) and any(second[2:]), second


def test_switching_at_the_fold_gives_the_far_side_s_extremal_at_the_start_s_own_payload(near_the_fold):
    """From the near side at 1.362 kg, across the fold at 1.3723 kg and back: the second solution at 1.362 kg that
    the fold test above reaches by hand, dearer by about 6.6e-5 of the cost, with other costates."""
    from madl.ocp.indirect.branch import PayloadBranch, across_fold

    spec, traj = near_the_fold
    m = 1.362
    s = spec.with_payload(m)
    near = solve(s, OPTIONS, guess=traj)
    branch = PayloadBranch(s, OPTIONS, near)
    point, why = across_fold(branch, first_step=0.002, max_steps=80)
    assert point is not None, why
    assert max(p.m for p in branch.points) > 1.3723 - 1e-3  # it went past the fold located above
    far = solve(s, OPTIONS, guess=branch.guess_at(point, like=near))
    assert far.success
    # the far side, not the start again, and the known one: dearer by about 6.6e-5 of the cost (the fold test)
    assert 1e-5 * near.cost < far.cost - near.cost < 2e-4 * near.cost
    lam_scale = np.max(np.abs(near.lam[:, 0]))
    assert np.max(np.abs(far.lam[:, 0] - near.lam[:, 0])) > 1e-3 * lam_scale
    # the branch's point itself is that solution: its initial costates are the solve's to 1e-5 of their scale
    # (measured 5e-8), where the two sides' differ by 7.8e-3
    np.testing.assert_allclose(point.y[far.x.shape[0]:, 0], far.lam[:, 0], rtol=0, atol=1e-5 * lam_scale)


def test_switching_at_a_fold_that_is_not_reached_says_so(near_the_fold):
    from madl.ocp.indirect.branch import PayloadBranch, across_fold

    spec, traj = near_the_fold
    branch = PayloadBranch(spec.with_payload(1.25), OPTIONS, traj)
    point, why = across_fold(branch, first_step=0.002, max_steps=2)
    assert point is None and why.startswith("2 steps, the most allowed (at 1.2") and "no fold met" in why, why
    with pytest.raises(ValueError, match="first_step = 0"):
        across_fold(branch, first_step=0.0)
