"""The touch search started on the extremal across a fold (madl.payload.switch, issue 16 item 2).

The problem is test_branches.py's one linear flexible link, whose smooth extremal turns back at 1.3723 kg: below
that fold two extremals exist at each payload, about 6.6e-5 of the cost apart (test_branches.py measures it by
hand). At 1.362 kg the default seed lands on the dearer one, the fold's far side (measured: 33.75673 against
33.75450), so a search switched heavier at that fold starts on the cheaper one. Both are checked against that
cheaper extremal solved independently, by warm starts from 0.5 kg, which natural continuation keeps on it.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from madl.errors import InputError
from madl.ocp.indirect import IndirectOptions
from madl.ocp.method import Method
from madl.ocp.solve import solve
from madl.payload.result import PayloadStatus, SeedRoute
from madl.payload.search import touch_evaluator
from madl.payload.study import find_madl
from madl.payload.switch import FoldSide, SwitchError, switched_evaluator
from tests.payload.test_branches import OPTIONS, _spec

M_START, M_MAX = 1.362, 1.366


@pytest.fixture(scope="module")
def cheaper():
    """The extremal natural continuation follows from 0.5 kg, at 1.362 and 1.366 kg (warm starts)."""
    spec = _spec()
    traj = solve(spec.with_payload(0.5), OPTIONS)
    out = {}
    for m in (1.0, 1.25, M_START, M_MAX):
        traj = solve(spec.with_payload(m), OPTIONS, guess=traj)
        out[m] = traj
    return out


def _same(a, b, rel=1e-6):
    """Same extremal: equal costs to ``rel``, and initial costates within 1e-3 of their scale (the two sides'
    differ by about 8e-3 at 1.362 kg)."""
    scale = np.max(np.abs(b.lam[:, 0]))
    return (abs(a.cost - b.cost) <= rel * abs(b.cost)
            and np.max(np.abs(a.lam[:, 0] - b.lam[:, 0])) <= 1e-3 * scale)


def _search(**kw):
    return find_madl(_spec(bounds=True), m_min=M_START, step=1.0, e=0.02, m_max=M_MAX, compile=False, **kw)


def test_the_search_starts_across_the_fold_and_stays_on_that_extremal(cheaper):
    study = _search(switch_at_fold=FoldSide.HEAVIER)
    res = study.result
    assert res.status is PayloadStatus.M_MAX, res.message
    first, last = res.attempts[0], res.attempts[-1]
    assert first.route is SeedRoute.ACROSS_FOLD and first.converged and first.payload_kg == M_START
    # the record: the fold located where test_branches.py locates it; the default seed's solution, dearer
    record = res.fold_switch
    assert 1.367 < record["fold_payload_kg"] < 1.38
    assert record["side"] == "heavier" and record["points"] > 3
    by_default = solve(_spec().with_payload(M_START), OPTIONS)
    assert record["start_cost"] == pytest.approx(by_default.cost, rel=1e-9)
    assert cheaper[M_START].cost < by_default.cost
    assert -2e-4 * first.cost < record["cost_change"] < -1e-5 * first.cost
    # the first and the last payload's solutions are the cheaper extremal, solved on its own
    assert _same(first.trajectory, cheaper[M_START]) and not _same(by_default, cheaper[M_START])
    assert last.payload_kg == pytest.approx(M_MAX) and last.converged and last.route is not SeedRoute.ACROSS_FOLD
    assert _same(last.trajectory, cheaper[M_MAX])
    # every reported solution is replayed
    assert res.trajectory.replay.h <= study.spec.epsilon
    # said in the message and the summary
    assert "on the extremal across the fold at 1.37" in res.message and "less than the first solve's" in res.message
    assert res.summary()["fold_switch"]["fold_payload_kg"] == record["fold_payload_kg"]
    assert res.summary()["attempts"][0]["route"] == "across_fold"


def test_without_the_switch_the_search_stays_on_the_default_seed_s_extremal(cheaper):
    res = _search().result
    assert res.fold_switch is None and res.summary()["fold_switch"] is None
    assert res.attempts[0].route is SeedRoute.DEFAULT
    # the contrast to the test above: the dearer extremal at the last payload too
    last = res.attempts[-1]
    assert last.converged and not _same(last.trajectory, cheaper[M_MAX]) and last.cost > cheaper[M_MAX].cost


def test_the_note_says_where_the_search_may_have_left_the_extremal():
    """A later payload decided by the default seed after failed continuation may lie on another extremal."""
    import types

    from madl.ocp.result import SolveStatus
    from madl.payload.result import Attempt, Criterion, PayloadResult, SearchMethod
    from madl.payload.switch import with_switch_note

    record = {"fold_payload_kg": 1.2684, "side": "lighter", "points": 113, "start_cost": 180.689424,
              "cost": 179.911689, "cost_change": 179.911689 - 180.689424}

    def attempt(m, route):
        return Attempt(payload_kg=m, status=SolveStatus.SUCCESS, route=route, max_torque_ratio=0.9,
                       trajectory=types.SimpleNamespace(solver_stats={"fold_switch": record}))

    def result(*routes):
        tried = [attempt(1.5, SeedRoute.ACROSS_FOLD)] + [attempt(2.0 + 0.5 * k, r) for k, r in enumerate(routes)]
        return with_switch_note(PayloadResult(2.5, Criterion.TOUCH, SearchMethod.BISECTION, 0.1, tried, 1.0,
                                              PayloadStatus.BOUND, "2.5 kg"))

    plain = result(SeedRoute.CONTINUATION, SeedRoute.WARM).message
    assert "across the fold at 1.2684 kg (lighter)" in plain and "less than the first solve's 180.689 by 0.43%" in plain
    assert "may have left" not in plain
    left = result(SeedRoute.CONTINUATION, SeedRoute.DEFAULT_AFTER_FAILURES).message
    assert "it may have left that extremal at 2.5 kg" in left and "default_seed_after_failures" in left
    # the far side's own solve failed: said so, and no comparison of costs is made
    failed = dataclasses.replace(attempt(1.5, SeedRoute.ACROSS_FOLD), status=SolveStatus.NOT_CONVERGED)
    msg = with_switch_note(PayloadResult(None, Criterion.TOUCH, SearchMethod.BISECTION, 0.1, [failed], 1.0,
                                         PayloadStatus.NONE_ALLOWED, "even the smallest payload")).message
    assert "that is the solve on the far side of the fold at 1.2684 kg (lighter)" in msg and "less" not in msg


def test_a_switch_that_meets_no_fold_raises_and_names_why():
    spec = _spec(bounds=True)
    evaluate = switched_evaluator(touch_evaluator(spec, OPTIONS), spec, OPTIONS, FoldSide.LIGHTER, max_steps=2)
    with pytest.raises(SwitchError, match=r"from 1\.362 kg \(lighter\): no other extremal reached: 2 steps, the most "
                                          r"allowed .*no fold met"):
        evaluate(M_START, None)


@pytest.mark.parametrize("kw, match", [
    ({"switch_at_fold": "lighter"}, "must be a madl.payload.switch.FoldSide"),
    ({"switch_at_fold": FoldSide.LIGHTER, "method": Method.DIRECT}, "indirect method"),
    ({"switch_at_fold": FoldSide.LIGHTER, "damping_homotopy": 1e-4}, "with damping_homotopy = 0.0001 s"),
    ({"switch_at_fold": FoldSide.LIGHTER, "scan": 4}, "with scan = 4"),
])
def test_the_switch_rejects_what_it_cannot_start(kw, match):
    with pytest.raises(InputError, match=match):
        find_madl(_spec(bounds=True), m_min=M_START, compile=False, **kw)


def test_the_switch_s_own_input_is_checked_before_any_solve():
    spec = _spec(bounds=True)
    evaluate = touch_evaluator(spec, OPTIONS)
    with pytest.raises(InputError, match="side = 'up': must be a madl.payload.switch.FoldSide"):
        switched_evaluator(evaluate, spec, IndirectOptions(compile=False), "up")
    with pytest.raises(InputError, match="max_steps = 0"):
        switched_evaluator(evaluate, spec, OPTIONS, FoldSide.LIGHTER, max_steps=0)


def test_a_far_side_that_converges_back_onto_the_start_is_an_error(monkeypatch):
    """The far side's point replaced by the start's own: the solve from it lands on the start, and the switch says so
    instead of searching on the start's extremal as if it were another."""
    import madl.ocp.indirect.branch as branch_module

    monkeypatch.setattr(branch_module, "across_fold", lambda branch, **kw: (branch.points[0], ""))
    spec = _spec(bounds=True)
    evaluate = switched_evaluator(touch_evaluator(spec, OPTIONS), spec, OPTIONS, FoldSide.HEAVIER)
    with pytest.raises(SwitchError, match=r"from 1\.362 kg \(heavier\): the solve from the far side's point .* "
                                          r"converged back onto the start's own solution"):
        evaluate(M_START, None)


@pytest.mark.parametrize("side, expected", [(FoldSide.HEAVIER, 1.3723), (FoldSide.LIGHTER, 1.5 - 0.2316)])
def test_the_fold_s_payload_on_either_side(side, expected):
    """A branch whose value peaks at 0.2316 near its turn (a parabola through its points): heavier, that is the
    payload; lighter, the value is the payload shed from 1.5 kg, so the fold is at 1.2684 kg, below the start."""
    import types

    from madl.payload.switch import fold_payload_kg

    top = 1.3723 if side is FoldSide.HEAVIER else 0.2316
    points = [types.SimpleNamespace(arclength=s, m=top - 0.5 * (s - 0.3) ** 2) for s in np.linspace(0.0, 0.6, 7)]
    branch = types.SimpleNamespace(points=points, payload_at=lambda value: 1.5 - value)
    assert fold_payload_kg(branch, side) == pytest.approx(expected, abs=1e-12)
