"""Case-study figures against the references stored in ``reference.py``.

The tolerances come from the solvers' own accuracy, not from the spread of
the numbers:

* costs, rtol 1e-5: the indirect solver's default collocation tolerance
  (1e-3, relative residual) gives the cost to ~4e-8 relative (measured:
  tol 1e-3 and 1e-6 agree to 4e-8, docs/optimal-control.md), and another mesh
  of a scheme of the same or higher order moves it by ~1e-6. 1e-5 still tells
  rigid from one mode per link (3e-5 apart) and one mode from two (3e-4).
* largest torque ratio, rtol 1e-4: it is a maximum over the solver's points,
  so the mesh enters it to first order in the time step near the peak.
* touch MADL by bisection with accuracy e: the search returns an allowed
  payload within e below the touch payload, which the stored attempts
  bracket; so the result must lie in [bracket_lo − e, bracket_hi].
* feasible MADL, 0.01 kg: IPOPT's tolerance (1e-8) fixes the NLP's m_p far
  better; 100 and 200 intervals gave the same 24.30 kg.

The flexible references were computed with the clamped-mass basis built for
the config's 0.5 kg and kept for every payload (see reference.py); the tests
freeze it the same way (``arm.basis_payload``). The two slow tests at the end
check the default, the basis following the payload, against figures stored
after issue 13's solver work (reference.py says which).
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from madl.ocp.indirect import IndirectOptions, solve_indirect
from madl.payload import PayloadStatus, default_max_jump, max_feasible_payload, search_bisection, touch_evaluator
from madl.payload.feasible import feasible_by_continuation
from madl.payload.result import Criterion, SearchMethod
from madl.payload.study import find_madl
from madl.ocp.problem import build_spec
from tests.conftest import paper_dict
from tests.ocp.problems import model_of, paper_spec
from tests.regression import reference as ref


def _frozen_spec(link_model: str, modes: int, payload: float | None = 0.5):
    """Case 1 as the references were computed: flexible links' clamped-mass basis frozen at the config's 0.5 kg
    (``arm.basis_payload``; since issue 12 it follows the payload by default)."""
    d = copy.deepcopy(paper_dict(modes))
    d["link_model"] = link_model
    if modes:
        d["arm"]["basis_payload"] = 0.5
    return build_spec(model_of(d), payload_mass=payload, impose_bounds=False)


@pytest.mark.parametrize("key", [("rigid", 0), ("linear", 1), ("nonlinear", 1)], ids=lambda k: f"{k[0]}-{k[1]}")
def test_unbounded_optimum_at_half_a_kilogram_keeps_its_cost_and_peak_ratio(key):
    link_model, modes = key
    traj = solve_indirect(_frozen_spec(link_model, modes))
    assert traj.success, traj.message
    want = ref.SOLVE_0_5_KG[key]
    np.testing.assert_allclose(traj.cost, want["cost"], rtol=1e-5, atol=0)  # see module docstring
    np.testing.assert_allclose(traj.max_torque_ratio, want["max_torque_ratio"], rtol=1e-4, atol=0)


@pytest.mark.slow
def test_two_modes_per_link_keeps_its_cost():
    traj = solve_indirect(_frozen_spec("nonlinear", 2))
    assert traj.success, traj.message
    np.testing.assert_allclose(traj.cost, ref.SOLVE_0_5_KG[("nonlinear", 2)]["cost"], rtol=1e-5, atol=0)


def test_rigid_costs_and_ratios_along_the_payload():
    spec = _frozen_spec("rigid", 0)
    for m, (cost, ratio) in ref.RIGID_SOLVES.items():
        traj = solve_indirect(spec.with_payload(m))
        assert traj.success, traj.message
        np.testing.assert_allclose(traj.cost, cost, rtol=1e-5, atol=0)
        np.testing.assert_allclose(traj.max_torque_ratio, ratio, rtol=1e-4, atol=0)


@pytest.mark.parametrize("e", [0.1, 0.01])
def test_rigid_touch_madl_lies_in_the_stored_bracket(e):
    spec = _frozen_spec("rigid", 0)
    res = search_bisection(touch_evaluator(spec, IndirectOptions()), e=e)
    lo, hi = ref.RIGID_TOUCH_BRACKET_KG
    assert res.success and res.status is PayloadStatus.BOUND, res.message
    assert lo - e <= res.payload_max_kg <= hi
    assert res.trajectory.binding_actuator == "tau_r"


def test_rigid_feasible_madl_from_the_unbounded_seed():
    """The NLP is local: from the unbounded optimum the explicit transcription (the reference's, and the
    default for rigid links) reaches 24.30 kg, the implicit one (the default for flexible links since
    issue 13) the other known maximum."""
    from madl.ocp.direct import DirectOptions, Dynamics

    spec = _frozen_spec("rigid", 0)
    seed = solve_indirect(spec)
    assert max_feasible_payload(spec, guess=seed).payload_max_kg == pytest.approx(ref.RIGID_FEASIBLE_KG, abs=0.01)
    for dynamics, want in ((Dynamics.EXPLICIT, ref.RIGID_FEASIBLE_KG), (Dynamics.IMPLICIT, ref.RIGID_FEASIBLE_OTHER_KG)):
        res = max_feasible_payload(spec, DirectOptions(dynamics=dynamics), guess=seed)
        assert res.success, res.message
        np.testing.assert_allclose(res.payload_max_kg, want, rtol=0, atol=0.01)


@pytest.mark.slow
def test_nonlinear_one_mode_touch_madl():
    spec = _frozen_spec("nonlinear", 1)
    res = search_bisection(touch_evaluator(spec, IndirectOptions()), e=0.1,
                           max_jump=default_max_jump(spec.model))
    assert res.success and res.status is PayloadStatus.BOUND, res.message
    # the stored 6.68 kg was an allowed payload with a not-allowed one <= 0.1 kg above it
    assert ref.NONLINEAR_1_MODE_TOUCH_KG - 0.1 <= res.payload_max_kg <= ref.NONLINEAR_1_MODE_TOUCH_KG + 0.1
    assert res.trajectory.binding_actuator == "tau_2"


@pytest.mark.slow
def test_nonlinear_one_mode_touch_madl_with_the_basis_following_the_payload():
    spec = paper_spec("nonlinear", modes=1, payload=0.5, bounds=True)
    res = find_madl(spec, Criterion.TOUCH, search=SearchMethod.BISECTION).result
    assert res.success and res.status is PayloadStatus.BOUND, res.message
    # bisection at e = 0.1 returns an allowed payload with a not-allowed one at most e above it: the stored run puts
    # the touch payload in [6.591, 6.691], so another correct run lands in [6.491, 6.691]
    assert ref.NONLINEAR_1_MODE_TOUCH_FOLLOWING_KG - 0.1 <= res.payload_max_kg <= ref.NONLINEAR_1_MODE_TOUCH_FOLLOWING_KG + 0.1
    assert res.best.binding_actuator == "tau_2"
    assert res.trajectory.replay is not None and res.trajectory.replay.h <= spec.epsilon  # the replay's acceptance


@pytest.mark.slow
def test_nonlinear_one_mode_feasible_madl_by_continuation_ends_at_the_stored_fold():
    """The fold is a property of the branch, not of the steps taken to it: stored to six digits, checked to
    1e-3 kg. The reported payload, the heaviest converged solve, depends on the steps: it was 0.106 kg below the
    fold (e = 0.1); 2e is a margin over that, not a bound the search guarantees."""
    spec = paper_spec("nonlinear", modes=1, payload=0.5, bounds=True)
    res = feasible_by_continuation(spec, e=0.1)
    assert res.success and res.status is PayloadStatus.BOUND, res.message
    folds = [a.branch_end.payload_kg for a in res.attempts
             if a.branch_end is not None and a.branch_end.kind.value == "fold"]
    assert folds, "no fold located"
    assert abs(folds[-1] - ref.NONLINEAR_1_MODE_FEASIBLE_FOLD_KG) <= 1e-3
    assert folds[-1] - 0.2 <= res.payload_max_kg <= folds[-1]
    assert res.trajectory.replay is not None and res.trajectory.replay.h <= spec.epsilon
