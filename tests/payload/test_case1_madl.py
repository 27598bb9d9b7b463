"""Case study 1's MADL by both criteria: touch <= feasible, and both trajectories are what they claim.

The rigid robot runs in the default suite (seconds); the flexible ones, one
mode per link, are slow (``pytest -m slow``; tens of minutes).
"""

from __future__ import annotations

import numpy as np
import pytest

from madl.ocp.direct import DirectOptions
from madl.ocp.indirect import IndirectOptions
from madl.payload import WARM_START_IPOPT, PayloadStatus, default_max_jump, max_feasible_payload, search_bisection, touch_evaluator
from madl.payload.result import RATIO_TOLERANCE
from tests.ocp.problems import paper_spec

E = 0.1  # the paper's accuracy


def _check_case1(link_model: str, modes: int, direct: DirectOptions):
    spec = paper_spec(link_model, modes=modes, payload=0.5)
    touch = search_bisection(touch_evaluator(spec, IndirectOptions()), e=E,
                             max_jump=default_max_jump(spec.model))
    assert touch.success and touch.status is PayloadStatus.BOUND, touch.message
    t = touch.trajectory
    # at the maximum: inside every envelope, touching one of them, and the replay reaches the goal
    assert 1.0 - 0.05 <= t.max_torque_ratio <= 1.0 + RATIO_TOLERANCE
    assert t.replay.h <= spec.epsilon
    # a payload e above is not allowed: the bracket really closed
    above = [a for a in touch.attempts if a.payload_kg > touch.payload_max_kg]
    assert above and min(a.payload_kg for a in above) - touch.payload_max_kg <= E + 1e-9
    feas = max_feasible_payload(spec, direct, guess=t)
    assert feas.success, feas.message
    f = feas.trajectory
    assert np.all(f.torque_ratio <= 1.0 + 1e-6)
    assert f.replay.h <= spec.epsilon
    assert touch.payload_max_kg <= feas.payload_max_kg
    return touch, feas


def test_case1_rigid_touch_is_below_feasible_and_both_trajectories_hold():
    touch, feas = _check_case1("rigid", 0, DirectOptions())
    assert 5.0 < touch.payload_max_kg < 12.0
    assert feas.payload_max_kg > 2 * touch.payload_max_kg  # the paper's criterion is conservative here


@pytest.mark.slow
@pytest.mark.parametrize("link_model", ["linear", "nonlinear"])
def test_case1_flexible_touch_is_below_feasible(link_model):
    _check_case1(link_model, 1, DirectOptions(ipopt=WARM_START_IPOPT, phase_per_interval=0.2))
