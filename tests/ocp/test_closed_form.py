"""Both solvers against closed-form optima.

A rigid link of inertia J about its joint, rest to rest through Θ in T with
minimum ∫½τ² dt, is the double integrator J·θ'' = τ: the optimum is the
cubic θ(t) = Θ(3s² − 2s³), s = t/T, with τ(t) = 6JΘ/T²·(1 − 2s) and cost
J* = 6J²Θ²/T³ (Bryson & Ho, Applied Optimal Control, 1975, §5.2 — the
minimum-energy transfer of a double integrator). J = m L²/3 + m_p L².
"""

from __future__ import annotations

import numpy as np
import pytest

from madl.ocp.direct import DirectOptions, Scheme, solve_direct
from madl.ocp.indirect import IndirectOptions, Seed, solve_indirect
from madl.ocp.result import SolveStatus
from tests.ocp.problems import link_spec

M, LEN = 3.0, 1.0


def closed_form(theta, T, payload):
    J = M * LEN**2 / 3 + payload * LEN**2
    return 6 * J**2 * theta**2 / T**3, (lambda t: 6 * J * theta / T**2 * (1 - 2 * t / T))


@pytest.mark.parametrize("theta,T,payload", [(1.0, 1.0, 0.0), (0.4, 0.7, 1.5)])
def test_indirect_matches_closed_form(theta, T, payload):
    spec = link_spec(theta=theta, tf=T, payload=payload)
    cost, tau = closed_form(theta, T, payload)
    traj = solve_indirect(spec, IndirectOptions(compile=False))
    assert traj.success, traj.message
    # solve_bvp's cubic collocation is exact for a cubic θ(t): only round-off remains
    np.testing.assert_allclose(traj.cost, cost, rtol=1e-9, atol=0)
    np.testing.assert_allclose(traj.u[0], tau(traj.t), rtol=0, atol=1e-7 * abs(tau(0.0)))
    assert traj.replay.h < 1e-12


@pytest.mark.parametrize("scheme", list(Scheme))
def test_direct_matches_closed_form(scheme):
    spec = link_spec(theta=1.0, tf=1.0)
    cost, tau = closed_form(1.0, 1.0, 0.0)
    traj = solve_direct(spec, DirectOptions(scheme=scheme, intervals=40, compile=False))
    assert traj.success, traj.message
    if scheme is Scheme.HERMITE_SIMPSON:
        # Simpson's rule and Hermite interpolation are exact on the cubic optimum
        np.testing.assert_allclose(traj.cost, cost, rtol=1e-8)
        np.testing.assert_allclose(traj.u[0], tau(traj.t), atol=1e-6 * tau(0.0))
    else:
        # second order: the error is O(h²), here about 1e-3 at h = 1/40
        np.testing.assert_allclose(traj.cost, cost, rtol=5e-3)


def test_trapezoidal_error_falls_as_h_squared():
    spec = link_spec(theta=1.0, tf=1.0)
    cost, _ = closed_form(1.0, 1.0, 0.0)
    errors = []
    for n in (10, 20, 40):
        traj = solve_direct(spec, DirectOptions(scheme=Scheme.TRAPEZOIDAL, intervals=n, compile=False, replay=False))
        errors.append(abs(traj.cost - cost))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    # halving h divides a second-order error by 4 (allow 3.5–4.5 for the leading-term approximation)
    assert np.all((ratios > 3.5) & (ratios < 4.5)), ratios


def test_costates_of_the_double_integrator():
    """u = −Gᵀψ/R with G = [0; 1/J] and R = 1 gives ψ_v(t) = −J·τ(t); θ is cyclic, so ψ_θ is constant."""
    spec = link_spec(theta=1.0, tf=1.0)
    _, tau = closed_form(1.0, 1.0, 0.0)
    J = M * LEN**2 / 3
    traj = solve_indirect(spec, IndirectOptions(compile=False))
    np.testing.assert_allclose(traj.lam[1], -J * tau(traj.t), atol=1e-7)
    np.testing.assert_allclose(traj.lam[0], traj.lam[0, 0], atol=1e-7)
    # the direct solver's multiplier estimate carries the same costates (to O(h))
    direct = solve_direct(spec, DirectOptions(intervals=40, compile=False))
    np.testing.assert_allclose(direct.lam[1], -J * tau(direct.t), atol=0.05 * J * tau(0.0))


# (Seed.FORESHORTENING starts linear flexible links from the nonlinear ones: tests/ocp/test_foreshortening_seed.py)
@pytest.mark.parametrize("seed", [Seed.DIRECT, Seed.STRAIGHT_LINE])
def test_both_seeds_reach_the_optimum(seed):
    spec = link_spec(theta=1.0, tf=1.0)
    cost, _ = closed_form(1.0, 1.0, 0.0)
    traj = solve_indirect(spec, IndirectOptions(seed=seed, compile=False))
    assert traj.status is SolveStatus.SUCCESS
    np.testing.assert_allclose(traj.cost, cost, rtol=1e-9)
