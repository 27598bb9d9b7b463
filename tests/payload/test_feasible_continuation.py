"""The feasible MADL by continuation of bounded solves, checked against the NLP and against itself.

Rigid case 1 (seconds): the continuation of bounded minimum-effort solves ends where their branch turns
vertical in the payload, and the maximum-payload NLP, seeded there with a vanishing effort weight, finds the
same local maximum. The pieces it rests on are checked on their own: the tangent of a bounded branch
predicts the next bounded solution (a first-order prediction beats the plain warm start by far), and a
bounded solve started from a saturated neighbour lands on the solution a cold solve finds.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from madl.errors import InputError
from madl.ocp.indirect import IndirectOptions
from madl.ocp.indirect.branch import BranchEndKind, tangent_guess
from madl.ocp.result import SolveStatus
from madl.ocp.solve import solve
from madl.payload import PayloadStatus, max_feasible_payload
from madl.payload.feasible import FOLD_TAU_M, feasible_by_continuation
from madl.payload.result import RATIO_TOLERANCE, SearchMethod, SeedRoute
from tests.ocp.problems import paper_spec


@pytest.fixture(scope="module")
def rigid_bounded():
    return paper_spec("rigid", bounds=True)


# the starts whose tangent predictor the continuation computed (filled by the ``continued`` fixture)
PREDICTED_FROM: list = []


@pytest.fixture(scope="module")
def continued(rigid_bounded):
    import madl.ocp.indirect.branch as branch

    real = branch.tangent_predictor

    def recording(spec, options, start, previous=None):
        PREDICTED_FROM.append(start)
        return real(spec, options, start, previous=previous)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(branch, "tangent_predictor", recording)
        return feasible_by_continuation(rigid_bounded, e=0.1)


def test_continuation_ends_at_the_fold_the_nlp_finds(rigid_bounded, continued):
    res = continued
    assert res.status is PayloadStatus.BOUND and res.search is SearchMethod.CONTINUATION, res.message
    end = next(a.branch_end for a in reversed(res.attempts) if a.branch_end)
    assert end is not None and end.kind is BranchEndKind.FOLD and end.tau_m <= FOLD_TAU_M
    # the heaviest converged payload is below the fold, and within the search's accuracy of it
    assert res.payload_max_kg <= end.payload_kg <= res.payload_max_kg + 0.1
    # every payload it calls feasible is a replayed trajectory inside every envelope
    for a in res.attempts:
        if a.allowed:
            t = a.trajectory
            assert t.bounds_imposed and t.replay.h <= rigid_bounded.epsilon
            assert np.all(t.torque_ratio <= 1.0 + RATIO_TOLERANCE)
    assert res.trajectory.max_torque_ratio == pytest.approx(1.0, abs=1e-6)
    # a second method: the NLP (payload a variable, effort weight small enough not to trade payload for
    # effort) from the continuation's last trajectory finds the same local maximum
    nlp = max_feasible_payload(rigid_bounded.with_payload(res.payload_max_kg), guess=res.trajectory,
                               effort_weight=1e-6)
    assert nlp.success, nlp.message
    assert nlp.nlp_payload_kg == pytest.approx(end.payload_kg, rel=2e-3)


def test_bounded_tangent_predicts_the_next_bounded_solution(rigid_bounded, continued):
    # a saturated solution on the branch, and its neighbour 0.25 kg heavier
    start = next(a.trajectory for a in reversed(continued.attempts)
                 if a.allowed and a.payload_kg < 15.0 and a.trajectory.solver_stats.get("saturation_width"))
    m0 = start.payload_kg
    opts = IndirectOptions()
    target = solve(rigid_bounded.with_payload(m0 + 0.25), opts, guess=start)
    predicted = tangent_guess(rigid_bounded.with_payload(m0), opts, start, m0 + 0.25)

    def error(traj):  # state error against the converged neighbour, on the start's grid
        ref = np.vstack([np.interp(start.t, target.t, row) for row in target.x])
        return float(np.max(np.abs(traj.x - ref)))

    assert error(predicted) < 0.2 * error(start)


def test_a_saturated_warm_start_lands_on_the_cold_solution(rigid_bounded, continued):
    start = next(a.trajectory for a in continued.attempts
                 if a.allowed and a.trajectory.solver_stats.get("saturation_width") and a.payload_kg > 8.0)
    m = start.payload_kg + 0.2
    warm = solve(rigid_bounded.with_payload(m), IndirectOptions(), guess=start)
    cold = solve(rigid_bounded.with_payload(m), IndirectOptions())
    assert warm.solver_stats["stages"][0]["stage"].endswith("from the saturated guess")
    assert warm.solver_stats["stages"][0]["status"] == 0
    assert all("from the saturated guess" not in s["stage"] for s in cold.solver_stats["stages"])
    assert warm.cost == pytest.approx(cold.cost, rel=1e-5)


def test_saturated_fallback_is_the_cold_route_and_can_be_switched_off(rigid_bounded, continued):
    # far beyond the fold (21.8 kg), the bounded solve from a saturated guess fails; with the fallback the solver
    # then takes the cold route from that guess (unbounded first), without it the failure is reported at once
    start = next(a.trajectory for a in continued.attempts
                 if a.allowed and a.trajectory.solver_stats.get("saturation_width") and a.payload_kg > 8.0)
    far = rigid_bounded.with_payload(40.0)
    on = solve(far, IndirectOptions(), guess=start, raise_on_failure=False)
    off = solve(far, IndirectOptions(saturated_fallback=False), guess=start, raise_on_failure=False)
    assert not on.success and not off.success
    assert [s["stage"] for s in off.solver_stats["stages"]] == ["saturation width 0.001 from the saturated guess"]
    assert [s["stage"] for s in on.solver_stats["stages"]][:2] == ["saturation width 0.001 from the saturated guess",
                                                                    "unbounded"]
    assert off.status is SolveStatus.NOT_CONVERGED and "did not converge" in off.message, off.message


def test_reported_trajectory_is_solved_again_on_a_refined_mesh(rigid_bounded):
    # with a tolerance tighter than the carried meshes meet, the last step's trajectory misses it between its
    # points; the continuation solves it again at the same payload with the mesh refined (route polish)
    tol = 2e-5
    res = feasible_by_continuation(rigid_bounded, IndirectOptions(tol=tol), e=0.2, m_max=12.0)
    assert res.status is PayloadStatus.M_MAX, res.message
    last, polish = res.attempts[-2], res.attempts[-1]
    assert polish.route is SeedRoute.POLISH and polish.payload_kg == last.payload_kg == res.payload_max_kg
    assert last.trajectory.collocation_residual > tol >= res.trajectory.collocation_residual
    assert res.trajectory is polish.trajectory and res.trajectory.mesh_intervals > last.trajectory.mesh_intervals
    assert res.trajectory.cost == pytest.approx(last.trajectory.cost, rel=1e-5)
    # the summary's binding actuator and time are the reported trajectory's, not the unrefined one's
    assert res.best is polish
    assert res.summary()["binding_time_s"] == res.trajectory.binding_time_s


def test_bounded_always_inside_the_envelopes_is_the_unbounded_optimum(rigid_bounded):
    # at 5 kg (rigid touch MADL 7.58 kg) the unbounded optimum stays inside every envelope: the bounded TPBVP
    # at the final width gives the same trajectory, to the width's effect, on the bounded branch
    spec = rigid_bounded.with_payload(5.0)
    plain = solve(spec, IndirectOptions())
    forced = solve(spec, IndirectOptions(bounded_always=True))
    assert plain.solver_stats["saturation_width"] is None and plain.max_torque_ratio < 0.95
    assert forced.solver_stats["saturation_width"] == IndirectOptions().saturation_widths[-1]
    assert forced.cost == pytest.approx(plain.cost, rel=1e-6)
    ref = np.vstack([np.interp(plain.t, forced.t, row) for row in forced.x])
    assert np.max(np.abs(ref - plain.x)) < 1e-5


def test_new_solver_switches_reject_non_booleans():
    for name in ("bounded_always", "saturated_fallback"):
        with pytest.raises(InputError, match=rf"IndirectOptions\.{name} = 'no': must be True or False"):
            IndirectOptions(**{name: "no"})


def test_continuation_input_errors(rigid_bounded):
    with pytest.raises(InputError, match=r"e \(--accuracy\) = 0: must be a finite number > 0 kg"):
        feasible_by_continuation(rigid_bounded, e=0)
    with pytest.raises(InputError, match=r"m_max \(--m-max\) = 0\.4 kg: must be > m_min \(--m-min\) = 0\.5 kg"):
        feasible_by_continuation(rigid_bounded, m_max=0.4)
    with pytest.raises(InputError, match="needs motor envelopes"):
        feasible_by_continuation(dataclasses.replace(rigid_bounded, bounds=None, _cache={}))


def test_one_tangent_per_start_however_many_steps_fail(continued):
    """A failed step is tried again, shorter, from the same start with the same tangent (measured, case 1 at one
    mode per link: 0.3-0.4 s a tangent, recomputed after every failed step before)."""
    assert PREDICTED_FROM, "the saturated steps start from the tangent's prediction"
    assert len({id(start) for start in PREDICTED_FROM}) == len(PREDICTED_FROM)
    predicted_steps = [a for a in continued.attempts
                       if a.route is SeedRoute.CONTINUATION and a.continued_from_kg is not None
                       and any(abs(s.payload_kg - a.continued_from_kg) < 1e-12 for s in PREDICTED_FROM)]
    assert len(predicted_steps) > len(PREDICTED_FROM)  # some start served a failed step and the one after it


def test_the_recorded_attempts_keep_no_tangent_and_the_reported_trajectory_is_its_attempt_s(continued):
    # each converged solve brings its payload tangent (2.8 MB at two modes per link) for the next prediction; the
    # list of attempts keeps none of them (a 143-solve search had kept 0.4 GB of them), and the reported trajectory is
    # the recorded one, not a copy
    assert all(a.trajectory is None or a.trajectory.payload_slope is None for a in continued.attempts)
    assert continued.best.trajectory is continued.trajectory


def test_a_probe_keeps_at_most_one_band_lu_while_it_builds_the_next(rigid_bounded, continued, monkeypatch):
    # the last point's factorisation (for a shorter step, should one fail) and the one being built: a band LU is
    # 0.47 GB at two modes per link and 1.5 GB at three
    import madl.ocp.indirect.branch as branch
    from tests.ocp.problems import count_band_lus

    alive_when_built = count_band_lus(monkeypatch, branch)
    start = max((a for a in continued.attempts if a.allowed and a.payload_kg < 15.0), key=lambda a: a.payload_kg)
    m0 = start.payload_kg
    # long first steps, so that correctors refresh their bordered matrix (with the old code up to four LUs were alive)
    point, end, _ = branch.probe(rigid_bounded.with_payload(m0), IndirectOptions(), start.trajectory, m0 + 1.0,
                                 first_step_kg=2.0)
    assert point is not None and point.m == pytest.approx(m0 + 1.0), end
    assert len(alive_when_built) >= 4 and max(alive_when_built) <= 1, alive_when_built


def test_a_step_after_a_failed_factorisation_refactorises_the_last_point(rigid_bounded, continued):
    # the new point's factorisation frees the last point's first; where it fails (a singular matrix), the step
    # returns no point and the next step factorises the last point again: the same step lands on the same point
    from madl.ocp.indirect.branch import PayloadBranch

    start = max((a for a in continued.attempts if a.allowed and a.payload_kg < 15.0), key=lambda a: a.payload_kg)
    spec = rigid_bounded.with_payload(start.payload_kg)
    intact = PayloadBranch(spec, IndirectOptions(), start.trajectory)
    broken = PayloadBranch(spec, IndirectOptions(), start.trajectory)
    broken._lu = None  # as a failed factorisation in the new point's tangent leaves it
    a, why_a = intact.step(0.2)
    b, why_b = broken.step(0.2)
    assert a is not None and b is not None, (why_a, why_b)
    assert b.m == pytest.approx(a.m, rel=1e-9) and np.allclose(b.y, a.y, rtol=1e-7, atol=1e-9)


def test_continuation_routes(continued):
    routes = [a.route for a in continued.attempts]
    assert routes[0] is SeedRoute.DEFAULT and SeedRoute.CONTINUATION in routes
    # steps from a saturated neighbour are solved on its mesh; the reported one, when its mesh was not
    # refined enough, is solved again with the mesh refined (the last attempt, route polish)
    assert set(routes[1:-1]) == {SeedRoute.CONTINUATION} and routes[-1] in (SeedRoute.CONTINUATION, SeedRoute.POLISH)
    assert continued.trajectory.collocation_residual <= IndirectOptions().tol


def test_arclength_bridges_a_payload_natural_continuation_cannot_cross(rigid_bounded, continued, monkeypatch):
    """Natural continuation made to fail across 10 kg: pseudo-arclength carries the search over it."""
    import sys

    from madl.ocp.result import SolveStatus

    solve_module = sys.modules["madl.ocp.solve"]  # the module (madl.ocp's attribute `solve` is the function)
    real = solve_module.solve

    def failing(spec, options=None, *, guess=None, **kw):
        out = real(spec, options, guess=guess, **kw)
        crossing = guess is not None and guess.payload_kg < 10.0 <= float(spec.payload[0])
        if crossing and "by pseudo-arclength" not in guess.message:
            return dataclasses.replace(out, status=SolveStatus.NOT_CONVERGED)
        return out

    monkeypatch.setattr(solve_module, "solve", failing)
    res = feasible_by_continuation(rigid_bounded, e=0.1)
    bridges = [a for a in res.attempts if a.route is SeedRoute.ARCLENGTH]
    assert len(bridges) == 1 and bridges[0].allowed, res.message
    assert bridges[0].continued_from_kg < 10.0 <= bridges[0].payload_kg
    # the same fold as without the barrier
    assert res.status is PayloadStatus.BOUND, res.message
    assert _fold(res).payload_kg == pytest.approx(_fold(continued).payload_kg, rel=1e-4)


def _fold(res):
    return next(a.branch_end for a in reversed(res.attempts) if a.branch_end)


def test_where_natural_steps_fail_again_after_a_bridge_the_branch_is_followed_to_its_fold(rigid_bounded, continued,
                                                                                        monkeypatch):
    """Natural continuation made to fail from every start at 10 kg or more (as the damped one-mode search's
    saturated steps did from 19.6 kg on, at 0.1 kg: 10 bridges of 0.1 kg, then a lower bound). After one bridge
    and one more failure, one pseudo-arclength probe follows the branch to its fold, and a bounded solve from its
    heaviest point is the MADL: within e of the fold the undisturbed search locates."""
    import sys

    solve_module = sys.modules["madl.ocp.solve"]
    real = solve_module.solve

    def failing(spec, options=None, *, guess=None, **kw):
        out = real(spec, options, guess=guess, **kw)
        if guess is not None and float(spec.payload[0]) >= 10.0 and "by pseudo-arclength" not in guess.message:
            return dataclasses.replace(out, status=SolveStatus.NOT_CONVERGED)
        return out

    monkeypatch.setattr(solve_module, "solve", failing)
    e = 0.1
    res = feasible_by_continuation(rigid_bounded, e=e)
    assert res.status is PayloadStatus.BOUND, res.message
    arclength = [a for a in res.attempts if a.route is SeedRoute.ARCLENGTH]
    assert arclength[0].allowed and arclength[0].continued_from_kg < 10.0 <= arclength[0].payload_kg
    assert len(arclength) <= 1 + 3  # one bridge, then at most LANDINGS solves from the branch's heaviest points
    fold = _fold(res)
    assert fold.kind is BranchEndKind.FOLD
    assert fold.payload_kg == pytest.approx(_fold(continued).payload_kg, rel=1e-4)
    assert res.payload_max_kg <= fold.payload_kg <= res.payload_max_kg + e
    t = res.trajectory
    assert t.replay.h <= rigid_bounded.epsilon and t.max_torque_ratio <= 1.0 + RATIO_TOLERANCE


def test_a_probe_that_stalls_on_the_way_to_the_end_is_a_long_bridge(rigid_bounded, continued, monkeypatch):
    """The same barrier, and the first two probes towards the branch's end cut to 10 steps (as the damped
    one-mode probe spent its 200 on 1.1 kg): a probe that stalls after some way is a long bridge, natural
    continuation is tried again from where it landed, and the next probe goes on from there to the same fold."""
    import sys

    import madl.ocp.indirect.branch as branch_module

    solve_module = sys.modules["madl.ocp.solve"]
    real_solve, real_probe = solve_module.solve, branch_module.probe
    probes = []

    def failing(spec, options=None, *, guess=None, **kw):
        out = real_solve(spec, options, guess=guess, **kw)
        if guess is not None and float(spec.payload[0]) >= 10.0 and "by pseudo-arclength" not in guess.message:
            return dataclasses.replace(out, status=SolveStatus.NOT_CONVERGED)
        return out

    def short(spec, options, start, target_kg, **kw):
        probes.append(target_kg)
        if target_kg >= 100.0 and sum(t >= 100.0 for t in probes) <= 2:  # towards the end (m_max)
            kw["max_steps"] = 10
        return real_probe(spec, options, start, target_kg, **kw)

    monkeypatch.setattr(solve_module, "solve", failing)
    monkeypatch.setattr(branch_module, "probe", short)
    e = 0.1
    res = feasible_by_continuation(rigid_bounded, e=e)
    assert res.status is PayloadStatus.BOUND, res.message
    assert sum(t >= 100.0 for t in probes) >= 3, probes
    landed = [a for a in res.attempts if a.route is SeedRoute.ARCLENGTH and a.allowed]
    assert [a.payload_kg for a in landed] == sorted(a.payload_kg for a in landed)
    fold = _fold(res)
    assert fold.payload_kg == pytest.approx(_fold(continued).payload_kg, rel=1e-4)
    assert res.payload_max_kg <= fold.payload_kg <= res.payload_max_kg + e


def test_the_bounded_tpbvp_carries_the_search_where_the_widths_fail(rigid_bounded, continued, monkeypatch):
    """Above rigid case 1's touch MADL (7.58 kg) the widths' continuation from an unbounded solution is made to
    fail, as it does for linear links (5.40-5.57 kg): the start re-solved on the bounded TPBVP carries on."""
    import sys

    solve_module = sys.modules["madl.ocp.solve"]
    real = solve_module.solve

    def failing(spec, options=None, *, guess=None, **kw):
        out = real(spec, options, guess=guess, **kw)
        cold = guess is not None and guess.solver_stats.get("saturation_width") is None
        if cold and float(spec.payload[0]) >= 7.6 and not (options and options.bounded_always):
            stages = [{"stage": "unbounded", "status": 0}, {"stage": "saturation width 0.1", "status": 5}]
            return dataclasses.replace(out, status=SolveStatus.NOT_CONVERGED,
                                       solver_stats={**out.solver_stats, "stages": stages})
        return out

    monkeypatch.setattr(solve_module, "solve", failing)
    res = feasible_by_continuation(rigid_bounded, e=0.1)
    assert res.status is PayloadStatus.BOUND, res.message
    rebounds = [a for a in res.attempts if a.continued_from_kg == a.payload_kg and a.route is SeedRoute.CONTINUATION]
    assert len(rebounds) == 1 and rebounds[0].allowed and rebounds[0].payload_kg < 7.6
    assert rebounds[0].trajectory.solver_stats["saturation_width"] == IndirectOptions().saturation_widths[-1]
    assert _fold(res).payload_kg == pytest.approx(_fold(continued).payload_kg, rel=1e-4)


@pytest.mark.slow
def test_linear_links_cross_into_saturation_and_reach_the_fold_a_second_route_finds():
    """Linear links, one mode per link (about 4 minutes; 6.5 before one tangent per start): the search used to stop at 5.229 kg, where the widths'
    continuation fails just above the touch MADL (5.26 kg); the start re-solved on the bounded TPBVP carries it
    to a fold. The second route, the bounded TPBVP followed from 0.5 kg (``bounded_always`` on the first solve),
    located that fold at 17.824 kg (measured once; docs/case-studies.md)."""
    spec = paper_spec("linear", modes=1, bounds=True)
    res = feasible_by_continuation(spec, e=0.1)
    assert res.status is PayloadStatus.BOUND, res.message
    assert _fold(res).payload_kg == pytest.approx(17.824, rel=2e-3)
    assert res.payload_max_kg <= _fold(res).payload_kg <= res.payload_max_kg + 0.2
    assert res.trajectory.replay.h <= spec.epsilon and res.trajectory.max_torque_ratio <= 1.0 + RATIO_TOLERANCE
    assert any(a.payload_kg == a.continued_from_kg and a.route is SeedRoute.CONTINUATION for a in res.attempts)


def test_below_saturation_the_start_that_rescued_a_step_goes_first(rigid_bounded, monkeypatch):
    """Below the rigid touch MADL (7.58 kg) the steps start from the plain solution, then from the prediction.
    Made to fail from every plain solution (as at two modes per link, damped: 0 of 39), the search tries the
    plain one once: after the prediction has rescued that step, the prediction goes first."""
    import sys

    solve_module = sys.modules["madl.ocp.solve"]
    real = solve_module.solve
    starts = []

    def plain_fails(spec, options=None, *, guess=None, **kw):
        out = real(spec, options, guess=guess, **kw)
        kind = None if guess is None else ("prediction" if "along the branch" in guess.message else "plain")
        starts.append(kind)
        if kind == "plain":
            return dataclasses.replace(out, status=SolveStatus.NOT_CONVERGED)
        return out

    monkeypatch.setattr(solve_module, "solve", plain_fails)
    res = feasible_by_continuation(rigid_bounded, m_max=6.0)
    assert res.status is PayloadStatus.M_MAX, res.message
    assert starts[:3] == [None, "plain", "prediction"]
    assert starts.count("plain") == 1 and starts.count("prediction") >= 3, starts
