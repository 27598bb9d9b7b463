"""Energy conservation, the no-slip constraints and the reduced mass matrix of the mobile robot."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from madl.config.load import parse_config
from madl.config.schema import LinkModel
from madl.model.model import build_model
from madl.sim.simulate import Integrator, simulate
from tests.conftest import paper_dict

MODELS = [LinkModel.RIGID, LinkModel.LINEAR, LinkModel.NONLINEAR]


@pytest.fixture(scope="module")
def models():
    cfg = parse_config(paper_dict(1))
    return {lm: build_model(cfg, lm) for lm in MODELS}


def _random_state(model, rng, flex=0.01):
    L = model.layout
    x = np.zeros(L.nx)
    x[:3] = rng.uniform(-1, 1, 3)
    x[L.q_wheels] = rng.uniform(-3, 3, L.n_wheels)
    x[L.q_joints] = rng.uniform(-np.pi, np.pi, L.n_links)
    x[L.q_flex] = flex * rng.standard_normal(L.n_flex)
    x[L.nq:] = rng.standard_normal(L.nv) * np.r_[np.ones(L.nu), 0.1 * np.ones(L.n_flex)]
    return x


@pytest.mark.parametrize("link_model", MODELS, ids=lambda m: m.value)
def test_free_motion_conserves_energy_and_obeys_no_slip(models, link_model):
    # Unforced, undamped motion of the whole mobile flexible manipulator: the no-slip
    # constraints are ideal (workless), so E = T + V is constant. At rtol = atol = 1e-11
    # with the 8th-order DOP853 the drift measured 2e-11; the bound 1e-7 is the issue's.
    model = models[link_model]
    x0 = _random_state(model, np.random.default_rng(7))
    res = simulate(model, x0, None, 2.0, method=Integrator.DOP853, rtol=1e-11, atol=1e-11)
    assert res.success, res.message
    drift = np.max(np.abs(res.energy - res.energy[0])) / res.energy[0]
    assert drift < 1e-7
    # the integrated path (dq/dt from the dense output) satisfies A(q)·dq/dt = 0
    assert res.constraint_residual.max() < 1e-8
    assert res.kinetic.min() > 0


def test_work_energy_balance_under_torques(models):
    # With torques, E(t) − E(0) equals the actuator work ∫ u·omega dt (omega = wheel and
    # joint rates): checks that u enters as the generalised force of eq. 2.6.
    model = models[LinkModel.NONLINEAR]
    x0 = _random_state(model, np.random.default_rng(3))

    def torques(t):
        return np.array([3 * np.sin(2 * t), -2.0, 10 * np.cos(3 * t), 4 * t])

    res = simulate(model, x0, torques, 1.0, method=Integrator.DOP853, rtol=1e-11, atol=1e-11)
    assert res.success
    assert np.max(np.abs(res.work)) > 1.0  # the torques really do work
    np.testing.assert_allclose(res.energy_balance, 0.0, rtol=0, atol=1e-7 * np.max(np.abs(res.energy)))


def test_default_stiff_integrator_agrees_with_dop853(models):
    # Second route for the same free motion: LSODA (stiff-capable default) vs DOP853.
    model = models[LinkModel.NONLINEAR]
    x0 = _random_state(model, np.random.default_rng(5))
    a = simulate(model, x0, None, 0.5, rtol=1e-10, atol=1e-12)
    b = simulate(model, x0, None, 0.5, method=Integrator.DOP853, rtol=1e-11, atol=1e-12)
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-6)  # both far below 1e-6 of error


angles = st.floats(-np.pi, np.pi, allow_nan=False)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(phi=angles, t1=angles, t2=angles, f=st.lists(st.floats(-0.05, 0.05), min_size=2, max_size=2),
       mp=st.floats(0.0, 20.0))
def test_null_space_and_reduced_mass_matrix(models, phi, t1, t2, f, mp):
    # A(q)B(q) = 0 (eq. 2.10) with A written from eq. 2.9 and B from eq. 2.11 independently,
    # and BᵀMB symmetric positive definite for any configuration and payload.
    for lm in MODELS:
        model = models[lm]
        L = model.layout
        q = np.zeros(L.nq)
        q[2] = phi
        q[L.q_joints] = [t1, t2]
        q[L.q_flex] = f[: L.n_flex]
        AB = model.constraint_matrix(q) @ model.null_space(q)
        assert np.abs(AB).max() < 1e-15
        M = model.mass_matrix(q, [mp, 0.01])
        np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-12 * np.abs(M).max())
        assert np.linalg.eigvalsh(M).min() > 0
        Mfull = model.full_mass_matrix(q, [mp, 0.01])
        np.testing.assert_allclose(model.null_space(q).T @ Mfull @ model.null_space(q), M,
                                   rtol=0, atol=1e-12 * np.abs(M).max())


@pytest.mark.slow
@pytest.mark.parametrize("modes, duration", [(2, 2.0), (3, 0.3)], ids=["2-modes", "3-modes"])
@pytest.mark.parametrize("link_model", MODELS[1:], ids=lambda m: m.value)
def test_full_paper_model_two_and_three_modes_conserve_energy(link_model, modes, duration):
    # The bundled robot as configured (2 modes per link, highest frequency ~1050 rad/s), and with 3
    # (the mode-convergence study's, up to ~2300 rad/s; a shorter run: DOP853 at 1e-11 is slow there).
    # Measured 2026-12-21 at 3 modes, 0.3 s: drift 1.3e-10 (linear), 9.3e-10 (nonlinear).
    model = build_model(parse_config(paper_dict(modes)), link_model)
    x0 = _random_state(model, np.random.default_rng(11))
    res = simulate(model, x0, None, duration, method=Integrator.DOP853, rtol=1e-11, atol=1e-11)
    assert res.success
    assert np.max(np.abs(res.energy - res.energy[0])) / res.energy[0] < 1e-7
    assert res.constraint_residual.max() < 1e-8


@pytest.mark.parametrize("compile_", [False, True], ids=["casadi-vm", "compiled"])
def test_cvodes_agrees_with_dop853_and_balances_work(models, compile_):
    # CVODES (C-level BDF, the replay's integrator) against DOP853 on the same forced motion,
    # torques given as a table (CVODES interpolates them linearly, as TorqueTable does).
    from madl.sim.simulate import TorqueTable

    model = models[LinkModel.NONLINEAR]
    x0 = _random_state(model, np.random.default_rng(3))
    t = np.linspace(0.0, 1.0, 201)
    table = TorqueTable(t, np.vstack([3 * np.sin(2 * t), -2.0 + 0 * t, 10 * np.cos(3 * t), 4 * t]))
    ref = simulate(model, x0, table, 1.0, method=Integrator.DOP853, rtol=1e-11, atol=1e-11)
    cv = simulate(model, x0, table, 1.0, method=Integrator.CVODES, rtol=1e-10, atol=1e-11, compile=compile_)
    assert cv.success and cv.method is Integrator.CVODES, cv.message
    np.testing.assert_array_equal(cv.t, ref.t)
    np.testing.assert_allclose(cv.x, ref.x, rtol=0, atol=1e-6 * np.max(np.abs(ref.x)))
    np.testing.assert_allclose(cv.energy_balance, 0.0, rtol=0, atol=1e-6 * np.max(np.abs(cv.energy)))
    assert cv.constraint_residual.max() < 1e-10


def test_cvodes_refuses_a_python_torque_function(models):
    from madl.errors import InputError

    model = models[LinkModel.RIGID]
    with pytest.raises(InputError, match="method cvodes: the torques must be a TorqueTable"):
        simulate(model, np.zeros(model.layout.nx), lambda t: np.zeros(model.layout.nu), 1.0, method=Integrator.CVODES)
