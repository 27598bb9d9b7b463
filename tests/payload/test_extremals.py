"""The touch MADL of the cheapest of two extremals beside the start's (madl.payload.extremals, issue 16 item 2).

The problem is test_switch.py's one linear flexible link, with a smaller stall torque. Below its fold at 1.3723 kg
two extremals exist; at 1.362 kg the default seed lands on the dearer one. Measured with the ordinary solver (the
cheaper extremal by warm starts from 0.5 kg, the dearer by the default seed), their largest torque ratios against a
20 N·m stall torque are 0.8533 (cheaper) and 0.8626 (dearer) at 1.362 kg, and 0.8553 and 0.8564 for the cheaper at
1.366 and 1.368 kg. With the stall torque 0.8559 of that, the dearer extremal is over its envelope from 1.362 kg,
and the cheaper one crosses it between 1.366 and 1.368 kg: the paper's MADL (the optimal motion's) is there, while
a search on the default seed's extremal allows no payload at all. The bracket is checked below by those
independent warm starts, not taken from the comparison.
"""

from __future__ import annotations

import dataclasses
import json
import types

import numpy as np
import pytest
from typer.testing import CliRunner

from madl.cli.app import app
from madl.errors import InputError
from madl.ocp.indirect import IndirectOptions
from madl.ocp.result import SolveStatus
from madl.ocp.solve import solve
from madl.payload.extremals import Side, compare_extremals, decisive_payloads
from madl.payload.result import Attempt, Criterion, PayloadResult, PayloadStatus, SearchMethod, SeedRoute
from madl.payload.study import find_madl
from madl.payload.switch import FoldSide
from tests.ocp.problems import link_dict, link_spec

OPTIONS = IndirectOptions(compile=False)
STALL = 20.0 * 0.8559  # N·m (module docstring)
ARM = dict(link_model="linear", modes=1, EI=60.0, theta=1.0, tf=1.0, stall=STALL, slope=1.0)
M_MIN, M_MAX, E = 1.362, 1.370, 0.001


def _spec(bounds=True):
    return link_spec(bounds=bounds, **ARM)


@pytest.fixture(scope="module")
def cheaper():
    """The cheaper extremal by warm starts from 0.5 kg (natural continuation keeps it), with its torque ratios."""
    spec = _spec()
    base = spec.with_bounds(False)
    traj = solve(base.with_payload(0.5), OPTIONS)
    out = {}
    for m in (1.0, 1.25, M_MIN, 1.366, 1.368):
        traj = solve(base.with_payload(m), OPTIONS, guess=traj)
        assert traj.success
        out[m] = Attempt.of(m, traj, SeedRoute.WARM, model=spec.model)
    return out


SOLVES: list[int] = []  # the trajectory solves the study made, counted at the solver's entry point


@pytest.fixture(scope="module")
def study():
    import importlib

    module = importlib.import_module("madl.ocp.solve")  # (madl.ocp's ``solve`` is the function)
    plain = module.solve

    def counted(*args, **kwargs):
        SOLVES.append(1)
        return plain(*args, **kwargs)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(module, "solve", counted)
        return find_madl(_spec(), m_min=M_MIN, step=M_MAX - M_MIN, e=E, m_max=M_MAX, compile=False,
                         switch_at_fold=FoldSide.HEAVIER, compare_extremals=True)


def test_the_cheapest_extremal_s_madl_is_where_that_extremal_crosses_its_envelope(study, cheaper):
    # the independent bracket: the cheaper extremal crosses between 1.366 and 1.368 kg
    assert cheaper[1.366].allowed and not cheaper[1.368].allowed
    ex = study.extremals
    assert ex.cheapest is Side.OTHER and study.success
    assert study.result.attempts is ex.other.attempts and study.result.status is PayloadStatus.BOUND
    assert 1.366 - E <= ex.payload_max_kg <= 1.368
    # its solution at the MADL is that cheaper extremal, continued on its own from 1.366 kg
    best = study.result.best
    alone = solve(_spec(False).with_payload(best.payload_kg), OPTIONS, guess=cheaper[1.366].trajectory)
    # (to 2e-6: the meshes differ; the two extremals differ by 2.7e-5 of the cost here, the start's row below)
    assert alone.success and best.cost == pytest.approx(alone.cost, rel=2e-6)
    scale = np.max(np.abs(alone.lam[:, 0]))
    assert np.max(np.abs(best.trajectory.lam[:, 0] - alone.lam[:, 0])) <= 1e-3 * scale
    row = next(r for r in ex.rows if r.payload_kg == best.payload_kg)
    assert row.start.cost - best.cost > 10 * abs(best.cost - alone.cost)
    assert best.allowed and best.binding_actuator == "tau_1"
    assert study.result.trajectory.replay.h <= study.spec.epsilon  # replayed


def test_the_start_s_extremal_allows_nothing_and_costs_more_at_every_payload_compared(study):
    ex = study.extremals
    assert ex.start.status is PayloadStatus.NONE_ALLOWED and ex.start.attempts[0].route is SeedRoute.DEFAULT
    # the switched search reused the start's first solve: one default-seed solve in the two searches
    assert ex.other.attempts[0].route is SeedRoute.ACROSS_FOLD and ex.other.attempts[0].n_solves == 1
    both = [row for row in ex.rows if row.start is not None and row.other is not None]
    # at the first payload, and at the two payloads that decide the cheaper one's MADL, where the start's extremal
    # was solved by continuation from its own 1.362 kg solution
    assert {M_MIN, *decisive_payloads(ex.other)} <= {row.payload_kg for row in both}
    for row in both:
        assert not row.same and row.cheaper is Side.OTHER and row.start.cost > row.other.cost
        assert not row.start.allowed
        assert not row.start.route.from_no_neighbour
    assert any(row.start.route is not SeedRoute.DEFAULT for row in both)
    # said in the message and the summary
    assert "the extremal across the fold is the cheaper at every payload where both were solved" in ex.message
    assert "the extremal the search started on: none allowed" in study.result.message
    summary = study.summary()
    assert summary["extremals"]["cheapest"] == "other" and summary["success"]
    assert summary["extremals"]["payload_max_kg"] == summary["payload_max_kg"] == ex.payload_max_kg
    assert summary["extremals"]["start"]["status"] == "none_allowed"
    # every solve counted, the comparison's own too: as many as the solver was called
    assert ex.solves == len(SOLVES) > ex.start.solves + ex.other.solves and ex.time_s > 0
    assert summary["solves"] == ex.solves and summary["time_s"] == ex.time_s


def test_the_cli_reports_both_and_writes_each_search(tmp_path, study):
    cfg = tmp_path / "arm.json"
    cfg.write_text(json.dumps(link_dict(**ARM)), encoding="utf-8")
    out = tmp_path / "out"
    args = ["payload", str(cfg), "--no-compile", "--m-min", str(M_MIN), "--step", str(M_MAX - M_MIN), "--accuracy",
            str(E), "--m-max", str(M_MAX), "--switch-at-fold", "heavier", "--compare-extremals"]
    res = CliRunner().invoke(app, args + ["--json", "--out", str(out)])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert data["extremals"]["cheapest"] == "other"
    assert data["payload_max_kg"] == pytest.approx(study.extremals.payload_max_kg, rel=1e-9)
    for name in ("extremal_start_attempts.csv", "extremal_other_attempts.csv", "payload_attempts.csv"):
        assert (out / name).is_file()
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0 and "two extremals compared" in res.output and "the other" in res.output


def test_compare_extremals_needs_the_switch():
    with pytest.raises(InputError, match="compare_extremals = True: .* give switch_at_fold"):
        find_madl(_spec(), compare_extremals=True, compile=False)
    with pytest.raises(InputError, match="compare_extremals = 'yes': must be True or False"):
        find_madl(_spec(), compare_extremals="yes", switch_at_fold=FoldSide.HEAVIER, compile=False)
    res = CliRunner().invoke(app, ["payload", "paper-case1", "--compare-extremals", "--criterion", "feasible",
                                   "--starts", "2"])
    assert res.exit_code == 1 and "--compare-extremals: a choice of the touch search" in res.output


# the comparison's logic, on attempts made up for it (no solves)

def _attempt(m, cost, ratio=0.9, route=SeedRoute.WARM, converged=True):
    return Attempt(payload_kg=m, status=SolveStatus.SUCCESS if converged else SolveStatus.NOT_CONVERGED, route=route,
                   max_torque_ratio=ratio if converged else float("inf"), cost=cost,
                   trajectory=types.SimpleNamespace(cost=cost, solver_stats={}))


def _result(madl, *attempts):
    status = PayloadStatus.NONE_ALLOWED if madl is None else PayloadStatus.BOUND
    return PayloadResult(madl, Criterion.TOUCH, SearchMethod.BISECTION, 0.1, list(attempts), 1.0, status, "")


def _never(side, m, near):
    raise AssertionError(f"no solve expected ({side}, {m})")


def test_an_order_that_changes_claims_no_cheapest():
    start = _result(2.0, _attempt(1.0, 10.0), _attempt(2.0, 20.0), _attempt(2.5, 26.0, ratio=1.1))
    other = _result(2.0, _attempt(1.0, 9.0), _attempt(2.0, 21.0), _attempt(2.5, 25.0, ratio=1.1))
    ex = compare_extremals(start, other, _never, same=lambda a, b: False)
    assert ex.cheapest is None and ex.result is None and not ex.success and ex.payload_max_kg is None
    assert [row.cheaper for row in ex.rows] == [Side.OTHER, Side.START, Side.OTHER]
    assert "neither is the cheaper everywhere: the start's extremal at 2 kg, the other at 1, 2.5 kg" in ex.message


def test_each_side_is_solved_where_the_other_s_verdict_is_decided_from_its_nearest_attempt():
    calls = []

    def solve_on(side, m, near):
        calls.append((side, m, near.payload_kg))
        return _attempt(m, 100.0 + m, ratio=0.5)

    start = _result(1.0, _attempt(1.0, 10.0), _attempt(3.0, 30.0, ratio=1.2), _attempt(2.0, 20.0, ratio=1.1))
    other = _result(2.5, _attempt(1.0, 9.0), _attempt(3.0, 29.0, ratio=1.2), _attempt(2.5, 24.0))
    ex = compare_extremals(start, other, solve_on, same=lambda a, b: False)
    # the start's verdict is set at 1.0 (allowed) and 2.0 kg (not): the other extremal is solved at 2.0 kg from its
    # 2.5 kg attempt; the other's at 2.5 and 3.0 kg: the start's extremal at 2.5 kg from its 2.0 (or 3.0) kg one
    assert set(calls) in ({(Side.OTHER, 2.0, 2.5), (Side.START, 2.5, 2.0)},
                          {(Side.OTHER, 2.0, 2.5), (Side.START, 2.5, 3.0)}) and len(calls) == 2
    assert [row.payload_kg for row in ex.rows] == [1.0, 2.0, 2.5, 3.0]
    # the filled costs (100 + m) make the start's extremal dearer at 2.0 and the other's dearer at 2.5: mixed
    assert ex.cheapest is None


def test_a_fill_that_fails_or_comes_from_no_neighbour_is_not_compared_and_refuses_the_claim():
    def solve_on(side, m, near):
        return _attempt(m, 1.0, route=SeedRoute.DEFAULT_AFTER_FAILURES) if m == 2.0 else \
            _attempt(m, 0.0, converged=False)

    start = _result(1.0, _attempt(1.0, 10.0), _attempt(2.0, 20.0, ratio=1.1))
    other = _result(2.5, _attempt(1.0, 9.0), _attempt(2.5, 24.0), _attempt(3.0, 29.0, ratio=1.2))
    ex = compare_extremals(start, other, solve_on, same=lambda a, b: False)
    assert [row.payload_kg for row in ex.rows if row.cheaper is not None] == [1.0]
    rows = {row.payload_kg: row for row in ex.rows}
    assert rows[2.0].other is None and "decided from no neighbour" in rows[2.0].missing
    assert rows[2.5].start is None and "did not converge" in rows[2.5].missing
    # the other extremal is the cheaper wherever both were solved (1.0 kg), but its own MADL (2.5 kg) and the payload
    # above it (3.0 kg) were never compared: no claim
    assert ex.cheapest is None and not ex.success and ex.payload_max_kg is None
    assert "but no cheapest-extremal MADL is claimed: it was not compared at 2.5, 3 kg" in ex.message
    assert "not compared at 2 kg (other: continued from 2.5 kg, it was decided from no neighbour" in ex.message


def test_a_search_whose_own_decisive_solve_is_off_its_extremal_is_not_filled_there_nor_claimed():
    """The other's 2.0 kg verdict came from the default seed after failures: its extremal is not known there, so it
    is neither solved there again (that would be a solve of the comparison standing for the search's) nor claimed."""
    start = _result(1.0, _attempt(1.0, 10.0), _attempt(2.0, 20.0, ratio=1.1))
    other = _result(1.0, _attempt(1.0, 9.0), _attempt(2.0, 19.0, ratio=1.1, route=SeedRoute.DEFAULT_AFTER_FAILURES))
    ex = compare_extremals(start, other, _never, same=lambda a, b: False)
    assert ex.cheapest is None and not ex.success
    row = next(r for r in ex.rows if r.payload_kg == 2.0)
    assert row.other is None and "other: its search's solve here is off its extremal" in row.missing


def test_attempts_continued_from_a_solve_from_no_neighbour_are_off_the_extremal():
    from madl.payload.extremals import on_extremal

    def continued(m, cost, near, ratio=0.9):
        return dataclasses.replace(_attempt(m, cost, ratio=ratio), continued_from_kg=near)

    start = _result(2.0, _attempt(1.0, 10.0), _attempt(1.5, 15.0, route=SeedRoute.DEFAULT_AFTER_FAILURES),
                    continued(2.0, 20.0, 1.5), continued(2.5, 25.0, 2.0, ratio=1.1), continued(1.25, 12.0, 1.0))
    assert [a.payload_kg for a in on_extremal(start)] == [1.0, 1.25]
    other = _result(2.0, _attempt(1.0, 11.0), _attempt(2.0, 21.0), _attempt(2.5, 26.0, ratio=1.1))
    # the start's MADL (2.0 kg) is set by a solve continued from the default seed's: it is not that extremal's
    ex = compare_extremals(start, other, lambda side, m, near: _attempt(m, 0.0, converged=False),
                           same=lambda a, b: False)
    assert ex.cheapest is None
    assert "start: its search's solve here is off its extremal" in next(r for r in ex.rows if r.payload_kg == 2.0).missing


def test_a_tie_refuses_the_claim_and_the_m_max_case_needs_only_its_madl():
    start = _result(2.0, _attempt(1.0, 10.0), _attempt(2.0, 20.0))
    other = _result(2.0, _attempt(1.0, 9.0), _attempt(2.0, 20.0 * (1 - 1e-10)))
    ex = compare_extremals(start, other, _never, same=lambda a, b: False)
    assert ex.rows[1].tie and ex.rows[1].cheaper is None and ex.cheapest is None
    assert "cost the same (to the solver's tolerance) at 2 kg" in ex.message
    # m_max: the largest allowed payload is the only decisive one
    other = dataclasses.replace(_result(2.0, _attempt(1.0, 9.0), _attempt(2.0, 19.0)), status=PayloadStatus.M_MAX)
    assert decisive_payloads(other) == [2.0]
    ex = compare_extremals(start, other, _never, same=lambda a, b: False)
    assert ex.cheapest is Side.OTHER and ex.payload_max_kg == 2.0 and ex.success


def test_none_allowed_on_both_is_an_answer_without_a_madl():
    start = _result(None, _attempt(1.0, 10.0, ratio=1.2))
    other = _result(None, _attempt(1.0, 9.0, ratio=1.3))
    ex = compare_extremals(start, other, _never, same=lambda a, b: False)
    assert decisive_payloads(start) == [1.0]
    assert ex.cheapest is Side.OTHER and ex.payload_max_kg is None and not ex.success
    assert "the touch MADL of the cheapest of these two extremals is none allowed" in ex.message


def test_first_solves_that_disagree_refuse_the_claim():
    start = _result(2.0, _attempt(1.0, 10.0), _attempt(2.0, 20.0))
    far = _attempt(1.0, 9.0, route=SeedRoute.ACROSS_FOLD)
    far = dataclasses.replace(far, trajectory=types.SimpleNamespace(cost=9.0, solver_stats={"fold_switch": {
        "start_cost": 10.001, "fold_payload_kg": 0.8, "side": "lighter"}}))
    other = _result(2.0, far, _attempt(2.0, 19.0))
    ex = compare_extremals(start, other, _never, same=lambda a, b: False)
    assert ex.cheapest is None and "first solves disagree (J = 10 and 10.001)" in ex.message


def test_the_same_solution_on_both_sides_is_no_comparison():
    def searches(met):
        start = _result(2.0, _attempt(1.0, 10.0), _attempt(met, 15.0), _attempt(2.0 if met != 2.0 else 1.8, 20.0),
                        _attempt(2.5, 26.0, ratio=1.1))
        start = dataclasses.replace(start, payload_max_kg=2.0)
        other = _result(2.0, _attempt(1.0, 9.0), _attempt(met, 15.0), _attempt(2.0 if met != 2.0 else 1.8, 19.0),
                        _attempt(2.5, 25.0, ratio=1.1))
        return start, other

    # met at 1.5 kg, a payload that decides nothing: the claim stands on the others
    ex = compare_extremals(*searches(1.5), _never, same=lambda a, b: a.cost == b.cost)
    assert [row.same for row in ex.rows] == [False, True, False, False] and ex.cheapest is Side.OTHER
    assert "at 1.5 kg the two searches found the same solution" in ex.message
    # met at 2.0 kg, where the other's MADL is decided: the start's extremal was not found there, so no claim
    ex = compare_extremals(*searches(2.0), _never, same=lambda a, b: a.cost == b.cost)
    assert ex.cheapest is None and "it was not compared at 2 kg" in ex.message


def test_no_other_extremal_is_said_and_is_not_a_success():
    start = _result(2.0, _attempt(1.0, 10.0), _attempt(2.0, 20.0))
    ex = compare_extremals(start, None, _never, why_no_other="no fold within 400 steps")
    assert ex.cheapest is None and not ex.success and ex.rows == ()
    assert ex.message.startswith("no other extremal to compare: no fold within 400 steps")
    assert "2 kg (bound)" in ex.message


def test_a_switch_that_reaches_nothing_keeps_the_start_s_search_and_fails(monkeypatch):
    """The start's search is not lost when the switch fails; the study says why and does not succeed."""
    import madl.ocp.indirect.branch as branch_module

    monkeypatch.setattr(branch_module, "across_fold", lambda branch, **kw: (None, "no fold met (made up)"))
    study = find_madl(_spec(), m_min=M_MIN, step=M_MAX - M_MIN, e=E, m_max=M_MAX, compile=False,
                      switch_at_fold=FoldSide.HEAVIER, compare_extremals=True)
    ex = study.extremals
    assert ex.other is None and ex.cheapest is None and not study.success
    assert study.result.attempts is ex.start.attempts and study.result.status is PayloadStatus.NONE_ALLOWED
    assert "no other extremal to compare: switch at a fold from 1.362 kg (heavier): no other extremal reached: " \
           "no fold met (made up)" in study.result.message


def test_the_two_searches_as_jobs_on_an_engine_give_the_in_process_study(study):
    """``madl payload --compare-extremals`` runs the two searches as jobs (madl.sweeps.api.run_extremals); here on
    the serial engine, whose jobs run the same function a Dask worker does. The switched job solves the first payload
    itself, so it has one solve more than the in-process study's, and the same verdict."""
    from madl.config.schema import LinkModel
    from madl.sweeps.api import run_extremals
    from madl.sweeps.engine import SerialEngine

    config = dict(link_dict(**ARM), link_model="linear")
    jobs = run_extremals(config, LinkModel.LINEAR, FoldSide.HEAVIER, SerialEngine(), m_min=M_MIN, step=M_MAX - M_MIN,
                         e=E, m_max=M_MAX, compile=False)
    ex, there = jobs.extremals, study.extremals
    assert ex.cheapest is there.cheapest is Side.OTHER and jobs.success
    assert ex.payload_max_kg == pytest.approx(there.payload_max_kg, rel=1e-12)
    assert [row.payload_kg for row in ex.rows] == pytest.approx([row.payload_kg for row in there.rows], rel=1e-12)
    assert ex.other.attempts[0].n_solves == 2 and ex.other.attempts[0].cost == pytest.approx(
        there.other.attempts[0].cost, rel=1e-9)
    with pytest.raises(InputError, match="switch_at_fold = 'heavier': must be a madl.payload.switch.FoldSide"):
        run_extremals(config, LinkModel.LINEAR, "heavier", SerialEngine(), compile=False)


class _DyingEngine:
    """An engine whose jobs all come back as a lost worker (as Dask reports a KilledWorker)."""

    description = "a test engine"

    def __init__(self):
        self.cancelled = []

    def submit(self, fn, arg):
        return len(self.cancelled) + id(arg)

    def results(self, handles):
        for h in handles:
            yield h, None, RuntimeError("worker killed\nwith a second line")

    def lost(self, exc):
        return True

    def cancel(self, handles):
        self.cancelled.append(list(handles))


def test_a_lost_worker_is_a_madl_error_naming_the_search_and_the_other_job_is_cancelled():
    from madl.config.schema import LinkModel
    from madl.errors import MadlError
    from madl.sweeps.api import run_extremals

    engine = _DyingEngine()
    config = dict(link_dict(**ARM), link_model="linear")
    with pytest.raises(MadlError, match=r"the touch search (on the extremal the first solve lands on|across the "
                                        r"fold) did not finish on a test engine: its worker died or the job was "
                                        r"cancelled \(RuntimeError: worker killed\)$"):
        run_extremals(config, LinkModel.LINEAR, FoldSide.HEAVIER, engine, compile=False)
    assert engine.cancelled and len(engine.cancelled[0]) == 2


def test_the_cli_without_a_cheapest_extremal_reports_no_madl_and_exits_1(tmp_path, monkeypatch):
    """The study's answer is the cheapest extremal's: with none, no MADL, no trajectory, exit 1."""
    import madl.cli.app as cli
    from madl.payload.study import PayloadStudy

    import madl.io.folders as folders

    at_madl = dataclasses.replace(_attempt(2.0, 20.0), binding_actuator="tau_1", binding_time_s=0.5)
    start = _result(2.0, _attempt(1.0, 10.0), at_madl, _attempt(2.5, 26.0, ratio=1.1))
    # the start's search has a trajectory at its MADL: it is not the study's answer, and must not be written
    start = dataclasses.replace(start, trajectory=types.SimpleNamespace(basis_payload_kg=2.0, solver_stats={}))
    other = _result(2.0, _attempt(1.0, 9.0), _attempt(2.0, 21.0), _attempt(2.5, 25.0, ratio=1.1))
    ex = compare_extremals(start, other, _never, same=lambda a, b: False)

    def fake(cfg, link_model, avoid, side, workers, scheduler, search):
        return PayloadStudy(_spec(False), dataclasses.replace(start, message=ex.message), extremals=ex)

    def written(*args, **kwargs):
        raise AssertionError("the start's trajectory was written as the answer's")

    monkeypatch.setattr(cli, "payload_extremals", fake)
    monkeypatch.setattr(folders, "save_trajectory", written)
    monkeypatch.setattr(folders, "trajectory_figure_files", written)
    cfg = tmp_path / "arm.json"
    cfg.write_text(json.dumps(link_dict(**ARM)), encoding="utf-8")
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["payload", str(cfg), "--no-compile", "--switch-at-fold", "heavier",
                                   "--compare-extremals", "--json", "--out", str(out)])
    assert res.exit_code == 1
    data = json.loads(res.stdout)
    assert data["payload_max_kg"] is None and data["status"] == "no_cheapest_extremal" and not data["success"]
    assert data["binding_actuator"] is None and data["extremals"]["cheapest"] is None
    assert data["basis_payload_kg"] is None and data["attempts"] == []
    assert data["extremals"]["start"]["payload_max_kg"] == 2.0  # the start's, kept where it belongs
    assert not (out / "trajectory.csv").exists() and (out / "extremal_other_attempts.csv").is_file()
    assert "neither is the cheaper everywhere" in res.output


@pytest.mark.parametrize("extra, match", [
    ([], "compare_extremals = True: compares the extremal the first solve lands on"),
    (["--switch-at-fold", "lighter", "--method", "direct"], "switch_at_fold = lighter: a start of the touch search"),
    (["--switch-at-fold", "lighter", "--scan"], "with scan = 8"),
    (["--switch-at-fold", "lighter", "--damping-homotopy", "1e-4"], "with damping_homotopy = 0.0001 s"),
])
def test_the_cli_checks_the_comparison_s_options_before_any_job(extra, match, monkeypatch):
    import madl.cli.app as cli

    monkeypatch.setattr(cli, "payload_extremals", _never)  # no cluster is started
    res = CliRunner().invoke(app, ["payload", "paper-case1", "--compare-extremals", *extra])
    assert res.exit_code == 1 and match in res.output and "Traceback" not in res.output
