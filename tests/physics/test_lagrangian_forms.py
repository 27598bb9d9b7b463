"""The dynamics in virtual-power form (madl.model.dynamics) against the textbook Lagrange equations.

madl evaluates the equations of motion as wᵀe(q, qd, qdd) = Σ (J_k w)ᵀ W_k (J_k qdd + J̇_k qd) + wᵀ∂V/∂q,
from T = ½ Σ ṗ_kᵀ W_k ṗ_k. The second method here uses only the model's kinetic energy T(q, qd) and
potential V(q) and CasADi's AD: M = ∂²T/∂qd², c = ∂(∂T/∂qd)/∂q·qd − ∂T/∂q, then the nonholonomic
reduction (eq. 2.15) by hand-free AD as well: h = Bᵀ(−c − ∂V/∂q) − BᵀM·(dB/dt)·v.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from madl.config.load import parse_config
from madl.model.model import build_model
from tests.conftest import paper_dict


def _textbook(model):
    lag, lay = model.lagrangian, model.layout
    q, p = lag.q, lag.p
    qd = ca.SX.sym("qd", lay.nq)
    T = 0.0
    for pk, W in lag.terms:
        pd = ca.jtimes(pk, q, qd)
        T += 0.5 * ca.dot(pd, ca.mtimes(W, pd))
    dT = ca.gradient(T, qd)
    M = ca.jacobian(dT, qd)
    c = ca.jtimes(dT, q, qd) - ca.gradient(T, q)
    B = lag.B
    v = lag.v
    qd_v = ca.mtimes(B, v)
    Bdot_v = ca.jtimes(qd_v, q, qd_v)
    damping = ca.SX.zeros(lay.nq, 1)  # the Rayleigh function's gradient: C·δ̇ on each damped link's modes
    for rows, C in lag.damping:
        damping[rows] = ca.mtimes(C, qd[rows])
    h = ca.mtimes(B.T, ca.substitute(-c - ca.gradient(lag.V, q) - damping, qd, qd_v) - ca.mtimes(M, Bdot_v))
    Mr = ca.mtimes([B.T, M, B])
    return ca.Function("textbook", [lag.x, p], [Mr, h])


@pytest.mark.parametrize("link_model, modes, damped", [("rigid", 0, False), ("linear", 2, False),
                                                       ("nonlinear", 2, False), ("nonlinear", 2, True)])
def test_mass_matrix_and_bias_equal_the_textbook_lagrange_equations(link_model, modes, damped):
    data = paper_dict(modes)
    data["link_model"] = link_model
    if damped:  # both kinds: modal ratios on link 1, Kelvin–Voigt on link 2
        data["arm"]["links"][0]["damping_ratio"] = [0.02, 0.05]
        data["arm"]["links"][1]["kelvin_voigt"] = 1e-3
    model = build_model(parse_config(data))
    ref = _textbook(model)
    rng = np.random.default_rng(2)
    for m_p in (0.5, 4.0):
        p = model.parameters([m_p, 0.02])
        for _ in range(3):
            x = rng.standard_normal(model.layout.nx) * 0.4
            Mr, h = (np.array(v) for v in ref(x, p))
            # both are exact; 1e-12 relative is the round-off of the stiff modal terms
            np.testing.assert_allclose(model.mass_matrix(x[: model.layout.nq], [m_p, 0.02]), Mr, rtol=1e-12,
                                       atol=1e-12 * np.max(np.abs(Mr)))
            np.testing.assert_allclose(model.bias(x, [m_p, 0.02]), h.ravel(), rtol=1e-10, atol=1e-10 * np.max(np.abs(h)))


def test_a_payload_change_rebuilds_nothing_and_moves_the_basis():
    """The basis numbers are inputs of the Functions: the same Function objects serve every payload,
    and the clamped-mass frequencies fall as the carried load grows (more tip mass)."""
    model = build_model(parse_config(paper_dict(1)))
    f_before = model.functions.f
    p1, p2 = model.parameters([0.5, 0.0]), model.parameters([6.0, 0.0])
    assert model.functions.f is f_before
    assert not np.allclose(p1, p2)
    w1 = model.basis(0, [0.5, 0.0]).frequencies[0]
    w2 = model.basis(0, [6.0, 0.0]).frequencies[0]
    assert w2 < w1
