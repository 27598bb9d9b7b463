"""Indirect against direct on the paper's case 1 (section 4.1) at a fixed payload.

Rigid links run in the default suite (about a second each). The flexible
models (one mode per link) need meshes of thousands of intervals and run with
``pytest -m slow``.
"""

from __future__ import annotations

import numpy as np
import pytest

from madl.ocp.direct import DirectOptions, solve_direct
from madl.ocp.indirect import IndirectOptions, solve_indirect
from tests.ocp.problems import paper_spec


def _agree(a, b, spec):
    """Costs within 0.5 % (the issue's bar) and trajectories to plotting accuracy."""
    np.testing.assert_allclose(a.cost, b.cost, rtol=5e-3)
    L = spec.layout
    dense, coarse = (a, b) if a.t.size >= b.t.size else (b, a)  # interpolate the denser onto the coarser
    for k in list(range(L.q_flex.start)) + list(range(L.nq, L.nq + L.nu)):
        span = np.ptp(coarse.x[k]) or 1.0
        other = np.interp(coarse.t, dense.t, dense.x[k])
        assert np.max(np.abs(coarse.x[k] - other)) < 5e-3 * span, L.x_names[k]


def test_rigid_case1_indirect_and_direct_agree():
    spec = paper_spec("rigid", modes=0, payload=0.5)
    ind = solve_indirect(spec, IndirectOptions(compile=False, tol=1e-5))
    direct = solve_direct(spec, DirectOptions(intervals=100, compile=False))
    assert ind.success and direct.success, (ind.message, direct.message)
    np.testing.assert_allclose(ind.cost, direct.cost, rtol=1e-5)  # far inside the 0.5 % bar
    _agree(ind, direct, spec)
    for traj in (ind, direct):
        assert traj.replay.h <= spec.epsilon
        assert traj.max_torque_ratio < 1  # 0.5 kg is well inside the envelopes


def test_heavier_payload_costs_more_and_loads_the_motors_more():
    light = solve_indirect(paper_spec("rigid", modes=0, payload=0.5), IndirectOptions(compile=False))
    heavy = solve_indirect(paper_spec("rigid", modes=0, payload=3.0), guess=light,
                           options=IndirectOptions(compile=False))
    assert heavy.success and "rigid, 0.5 kg" in heavy.message  # warm-started from the light one
    assert heavy.cost > light.cost
    assert heavy.max_torque_ratio > light.max_torque_ratio


@pytest.mark.slow
@pytest.mark.parametrize("link_model", ["linear", "nonlinear"])
def test_flexible_case1_direct_and_indirect_agree_on_the_same_extremal(link_model):
    """Minimum effort with flexible links has more than one extremal (docs/optimal-control.md):
    the direct solve from a straight-line guess, and the indirect solve seeded from it, must
    land on the same one and agree there."""
    spec = paper_spec(link_model, modes=1, payload=0.5)
    direct = solve_direct(spec, DirectOptions(phase_per_interval=0.5, replay=False))
    assert direct.solver_stats["return_status"] == "Solve_Succeeded", direct.message
    ind = solve_indirect(spec, IndirectOptions(tol=1e-5), guess=direct)
    assert ind.success, ind.message
    _agree(ind, direct, spec)


@pytest.mark.slow
@pytest.mark.parametrize("link_model", ["linear", "nonlinear"])
def test_flexible_case1_default_indirect_is_near_the_rigid_optimum(link_model):
    """The default seed (coarse direct solve) finds the smooth extremal, a hair above the rigid cost:
    EI = 800 N·m² links barely bend under these torques."""
    rigid = solve_indirect(paper_spec("rigid", modes=0, payload=0.5))
    flex = solve_indirect(paper_spec(link_model, modes=1, payload=0.5), IndirectOptions(tol=1e-3))
    assert flex.success, flex.message
    np.testing.assert_allclose(flex.cost, rigid.cost, rtol=1e-3)
