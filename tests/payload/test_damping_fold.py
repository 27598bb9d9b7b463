"""Pseudo-arclength in the added damping (issue 16): where the damping homotopy's geometric steps stall, the
extremal is followed in β, through to the undamped links or to the fold where the damped extremal turns back.

The problem is the one-link arm of tests/payload/test_branches.py (EI = 60 N·m², one linear mode, 1 rad in 1 s),
whose undamped smooth extremal turns back at 1.3722 kg. Damping moves that fold: with the links' Kelvin–Voigt β
raised by 2e-4 and 5e-4 s the payload continuation from 1.25 kg turns back at 1.3747 and 1.3884 kg (measured,
`probe`). So at 1.38 kg that extremal exists with 5e-4 s of added damping and not without: followed in β it must
turn back, at the β whose payload fold is 1.38 kg (between 2e-4 and 5e-4 s). The test checks the β found against
the payload continuation, a second method.

With 2e-3 s added, the payload continuation reaches 2.5 kg without turning, and at 1.45, 1.6 and 2.0 kg the
extremal continued there goes on to the undamped links without a fold in β (measured): the damping homotopy
reaches an undamped extremal, but not necessarily the one continued in the payload from lighter loads.
"""

from __future__ import annotations

import dataclasses

import pytest

from madl.ocp.indirect import IndirectOptions
from madl.ocp.indirect.branch import BranchEndKind, HomotopyBranch, probe
from madl.ocp.solve import solve
from madl.payload.damping import _follow_to_zero, damping_twin, descend_damping
from tests.ocp.problems import link_spec

OPTIONS = IndirectOptions(compile=False)
ADDED = 5e-4  # s


def _spec():
    return link_spec(link_model="linear", modes=1, EI=60.0, theta=1.0, tf=1.0, stall=20.0, slope=1.0)


def _damped(spec, added, payloads):
    """The damped extremal continued by warm starts from 0.5 kg through ``payloads``: (spec, twin, solution)."""
    twin = damping_twin(spec.model)
    damped = dataclasses.replace(spec, model=twin.with_added_damping(added), _cache={})
    traj = solve(damped.with_payload(0.5), OPTIONS)
    for m in payloads:
        traj = solve(damped.with_payload(m), OPTIONS, guess=traj)
    return twin, traj


def test_past_the_undamped_fold_the_damped_extremal_turns_back_where_its_payload_fold_is_the_payload():
    spec = _spec()
    m = 1.38
    twin, damped = _damped(spec, ADDED, (1.0, 1.25, m))
    traj, solves, steps = descend_damping(spec.with_payload(m), OPTIONS, damped, ADDED)
    assert not traj.success
    end = traj.solver_stats["damping_branch_end"]
    assert end["kind"] == BranchEndKind.FOLD.value, traj.message
    assert "turns back at an added β" in traj.message and "pseudo-arclength" in steps[-1]
    beta_fold = end["added_kelvin_voigt_s"]
    assert 2e-4 < beta_fold < 5e-4  # between the measured payload folds' β (module docstring)
    assert end["sigma_min"] < 0.1 * end["sigma_min_start"]  # the Newton matrix turns singular there
    # the second method: with that β, the payload continuation from 1.25 kg turns back at 1.38 kg. The payload fold
    # moves by 0.0137 kg per 3e-4 s here (module docstring), so 0.002 kg allows an error of 4e-5 s in the β
    _, at_fold = _damped(spec, beta_fold, (1.0, 1.25))
    at_fold_spec = dataclasses.replace(spec, model=twin.with_added_damping(beta_fold), _cache={})
    point, payload_end, _ = probe(at_fold_spec.with_payload(1.25), OPTIONS, at_fold, 2.5, first_step_kg=0.05)
    assert point is None and payload_end.kind is BranchEndKind.FOLD
    assert abs(payload_end.payload_kg - m) < 0.002


def test_below_the_fold_pseudo_arclength_in_damping_reaches_the_undamped_optimum():
    spec = _spec()
    m = 1.3
    twin, damped = _damped(spec, ADDED, (1.0, 1.25, m))
    traj, solves, steps = _follow_to_zero(spec.with_payload(m), OPTIONS, twin, damped, ADDED, damped, 0, [])
    assert traj.success, traj.message
    assert "pseudo-arclength from 0.0005 s to 0 s" in steps[0] and steps[-1] == "0 s success"
    # the undamped optimum by natural continuation of the undamped links (a second method)
    plain = solve(spec.with_payload(0.5), OPTIONS)
    for mm in (1.0, 1.25, m):
        plain = solve(spec.with_payload(mm), OPTIONS, guess=plain)
    # both solves meet the collocation tolerance 1e-4 (its Newton stops at 1e-7): costs to 1e-7 of J
    assert traj.cost == pytest.approx(plain.cost, rel=1e-7, abs=0.0)


def test_a_homotopy_branch_refuses_parameter_vectors_that_do_not_match():
    spec = _spec()
    twin, damped = _damped(spec, ADDED, ())
    p = twin.parameters([0.5, 0.0])
    with pytest.raises(ValueError, match="p_from and p_to"):
        HomotopyBranch(dataclasses.replace(spec, model=twin, _cache={}).with_payload(0.5), OPTIONS, damped, p, p[:-1])
    bad = p.copy()
    bad[0] = float("nan")
    with pytest.raises(ValueError, match="finite"):
        HomotopyBranch(dataclasses.replace(spec, model=twin, _cache={}).with_payload(0.5), OPTIONS, damped, p, bad)


def test_the_descent_replays_only_its_last_solve_the_problem_as_configured(monkeypatch):
    import importlib

    spec = _spec()
    m = 1.3
    twin, damped = _damped(spec, ADDED, (1.0, 1.25, m))
    solve_module = importlib.import_module("madl.ocp.solve")
    calls = []
    real = solve_module.solve

    def recording(s, options=None, **kw):
        calls.append((s.model.added_kelvin_voigt, s.model is spec.model, options.replay))
        return real(s, options, **kw)

    monkeypatch.setattr(solve_module, "solve", recording)
    traj, solves, steps = descend_damping(spec.with_payload(m), OPTIONS, damped, ADDED)
    assert traj.success and traj.status.value == "success"
    assert len(calls) == solves >= 2
    assert all(beta > 0 and not configured and not replay for beta, configured, replay in calls[:-1]), calls
    assert calls[-1] == (0.0, True, True)  # the answer: the configured model, replayed


def test_a_last_solve_that_misses_the_replay_is_solved_again_tighter_and_replayed():
    """On a mesh sized by a loose tolerance (3e-3) the arm's optimum converges and misses the replay (h = 5.7e-4 >
    ε = 1e-4, measured); solved again from it at a quarter of the tolerance it replays, and its cost is the one at the
    default tolerance (1e-4), to 3e-5: a tolerance of 7.5e-4 leaves 1.1e-5 (measured), the loose 1e-2 left 7.5e-5,
    and this arm's two extremals near its fold differ by 6.6e-5 (tests/payload/test_branches.py)."""
    from madl.ocp.result import SolveStatus
    from madl.payload.damping import solve_configured

    spec = _spec().with_payload(1.0)
    loose = IndirectOptions(compile=False, tol=3e-3, min_intervals=10, phase_per_interval=2.0)
    missed = solve(spec, loose, raise_on_failure=False)
    assert missed.status is SolveStatus.REPLAY_MISS
    steps: list = []
    traj, solves = solve_configured(spec, loose, missed, steps)
    assert solves == 2 and steps == ["0 s replay_miss", "0 s at tolerance 0.00075 success"]
    assert traj.success and "solved again at tolerance 0.00075" in traj.message
    reference = solve(spec, OPTIONS)
    assert traj.cost == pytest.approx(reference.cost, rel=3e-5, abs=0.0)
