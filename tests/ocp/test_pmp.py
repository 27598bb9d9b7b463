"""Pontryagin's conditions on the indirect solver's own functions and solutions.

* the AD costate equations equal finite differences of H (and, with bounds,
  of the minimised Hamiltonian H*, whose total gradient carries ∂U±/∂x);
* ∂H/∂u = 0 along an unbounded solution;
* with the bound active, indirect (smooth saturation) and direct (hard
  constraints) agree, and the torques stay inside the envelope.
"""

from __future__ import annotations

import numpy as np
import pytest

from madl.ocp.direct import DirectOptions, solve_direct
from madl.ocp.indirect import IndirectOptions, solve_indirect, tpbvp_functions
from madl.ocp.problem import torque_ratio
from tests.ocp.problems import link_spec, paper_spec


def _fd_gradient(fun, x, step=1e-3):
    """Fourth-order central differences.

    H itself carries round-off of ~1e-12·|H| (it solves with the mass matrix),
    so steps below ~1e-3 are noise-dominated; truncation at 1e-3 is ~1e-12.
    """
    g = np.zeros_like(x)
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = step
        g[i] = (fun(x - 2 * e) - 8 * fun(x - e) + 8 * fun(x + e) - fun(x + 2 * e)) / (12 * step)
    return g


@pytest.mark.parametrize("link_model", ["rigid", "nonlinear"])
def test_costate_equations_match_finite_differences_of_H(link_model):
    spec = paper_spec(link_model, modes=1)
    fns = tpbvp_functions(spec, bounded=False, compile=False)
    nx = spec.layout.nx
    rng = np.random.default_rng(7)
    p = spec.p
    for _ in range(3):
        x = spec.x0 + 0.1 * rng.standard_normal(nx)
        lam = rng.standard_normal(nx)
        y = np.concatenate([x, lam])
        u = np.array(fns.control(y, p, 1.0)).ravel()
        lamdot = np.array(fns.ode(y, p, 1.0)).ravel()[nx:]

        def H(xx):
            return float(fns.hamiltonian(xx, u, lam, p))

        # noise of the differences: ~1e-12·|H| / step (|H| ~ 1e4 here: stiff flexural terms)
        np.testing.assert_allclose(lamdot, -_fd_gradient(H, x), rtol=1e-6, atol=1e-9 * abs(H(x)) + 1e-9)
        # and ẋ = ∂H/∂λ
        xdot = np.array(fns.ode(y, p, 1.0)).ravel()[:nx]
        np.testing.assert_allclose(xdot, np.array(spec.model.functions.f(x, u, p)).ravel(), rtol=1e-12, atol=1e-12)


def test_bounded_costates_use_the_total_gradient_of_the_minimised_hamiltonian():
    spec = paper_spec("rigid", bounds=True)
    fns = tpbvp_functions(spec, bounded=True, compile=False)
    nx = spec.layout.nx
    rng = np.random.default_rng(3)
    p = spec.p
    s = 0.05
    x = spec.x0 + 0.2 * rng.standard_normal(nx)
    lam = 30 * rng.standard_normal(nx)  # large costates: several torques saturated
    y = np.concatenate([x, lam])
    u = np.array(fns.control(y, p, s)).ravel()
    omega = x[spec.layout.nq : spec.layout.nq + spec.layout.nu]
    assert np.any(torque_ratio(u, omega, spec.bounds) > 0.99), "test point must saturate a torque"

    def H_star(xx):
        uu = np.array(fns.control(np.concatenate([xx, lam]), p, s)).ravel()
        return float(fns.hamiltonian(xx, uu, lam, p))

    lamdot = np.array(fns.ode(y, p, s)).ravel()[nx:]
    np.testing.assert_allclose(lamdot, -_fd_gradient(H_star, x), rtol=1e-5, atol=1e-4)
    # holding the clipped torque fixed would give a different (wrong) costate rate
    fixed_u = -np.array(fns.dH_dx(x, u, lam, p)).ravel()
    assert np.max(np.abs(fixed_u - lamdot)) > 1e-3


def test_dH_du_vanishes_along_the_unbounded_solution():
    spec = link_spec(link_model="nonlinear", modes=1, theta=1.0, tf=0.6)
    traj = solve_indirect(spec, IndirectOptions(compile=False, tol=1e-4))
    assert traj.success, traj.message
    fns = tpbvp_functions(spec, bounded=False, compile=False)
    m = traj.t.size
    g = np.array(fns.dH_du.map(m)(traj.x, traj.u, traj.lam, np.tile(spec.p[:, None], (1, m))))
    scale = np.max(np.abs(traj.u))
    assert np.max(np.abs(g)) < 1e-9 * scale


def test_bounded_indirect_agrees_with_direct_hard_bounds():
    # unbounded optimum needs 6 N·m at t = 0; the envelope 5 − 1·ω cuts it
    spec = link_spec(theta=1.0, tf=1.0, stall=5.0, slope=1.0, bounds=True)
    direct = solve_direct(spec, DirectOptions(intervals=200, compile=False))
    indirect = solve_indirect(spec, IndirectOptions(compile=False))
    assert direct.success and indirect.success, (direct.message, indirect.message)
    unbounded = 6.0
    assert direct.cost > unbounded * 1.001  # the bound is active and costs something
    # the final saturation width 1e-3·K1 perturbs the cost at O(s²) relative
    np.testing.assert_allclose(indirect.cost, direct.cost, rtol=1e-6)
    assert direct.max_torque_ratio <= 1 + 1e-6
    assert indirect.max_torque_ratio <= 1 + 1e-3 * np.log(2) + 1e-9
    np.testing.assert_allclose(np.interp(direct.t, indirect.t, indirect.u[0]), direct.u[0], atol=0.02)


@pytest.mark.parametrize("bounded", [False, True])
def test_tpbvp_jacobian_matches_finite_differences_of_the_rhs(bounded):
    spec = paper_spec("nonlinear", modes=1, bounds=bounded)
    fns = tpbvp_functions(spec, bounded=bounded, compile=False)
    nx = spec.layout.nx
    rng = np.random.default_rng(11)
    y = np.concatenate([spec.x0 + 0.05 * rng.standard_normal(nx), rng.standard_normal(nx)])
    s = 0.1
    J = np.array(fns.ode_jac(y, spec.p, s))
    step = 1e-6
    fd = np.column_stack([
        (np.array(fns.ode(y + step * e, spec.p, s)) - np.array(fns.ode(y - step * e, spec.p, s))).ravel()
        / (2 * step)
        for e in np.eye(2 * nx)
    ])
    scale = np.max(np.abs(J))
    np.testing.assert_allclose(J, fd, rtol=1e-5, atol=1e-7 * scale)


@pytest.mark.parametrize("link_model, modes, bounded", [("rigid", 0, False), ("linear", 1, True),
                                                        ("nonlinear", 1, False), ("nonlinear", 2, True)])
def test_tpbvp_without_the_symbolic_inverse_equals_the_explicit_hamiltonian(link_model, modes, bounded):
    """The TPBVP is built from the Lagrangian's virtual power with numeric solves of the mass matrix
    (madl.ocp.indirect.tpbvp). A second method: H = L + λᵀ f(x, u*) with the explicit f (its symbolic
    inverse) and λ̇ = −∇ₓH*, ∂/∂y of it all by CasADi's AD, as the solver was written before."""
    import casadi as ca

    from madl.ocp.indirect.tpbvp import softplus

    spec = paper_spec(link_model, modes=modes, bounds=bounded, payload=1.3)
    fns = tpbvp_functions(spec, bounded=bounded, compile=False)
    lay, model = spec.layout, spec.model
    nx, nu = lay.nx, lay.nu
    x, lam, s = ca.SX.sym("x", nx), ca.SX.sym("lam", nx), ca.SX.sym("s")
    p, u = ca.SX.sym("p", model.parameter_layout.n_p), ca.SX.sym("u", nu)
    f = model.functions.f
    H = spec.running_cost_sx(x, u, p) + ca.dot(lam, f(x, u, p))
    G = ca.substitute(ca.jacobian(f(x, u, p), u), u, ca.DM.zeros(nu))  # f is affine in u
    law = -ca.mtimes(G.T, lam) / ca.DM(spec.weights.R)
    if bounded:
        K1, K2 = ca.DM(spec.bounds.stall_torque), ca.DM(spec.bounds.slope)
        c = -K2 * spec.omega_sx(x)
        z = (law - c) / K1
        law = c + K1 * (s * softplus((z + 1) / s) - s * softplus((z - 1) / s) - 1)
    rhs = ca.vertcat(ca.substitute(f(x, u, p), u, law), -ca.gradient(ca.substitute(H, u, law), x))
    y = ca.vertcat(x, lam)
    ref = ca.Function("reference", [y, p, s], [rhs, ca.jacobian(rhs, y), law])
    rng = np.random.default_rng(5)
    for _ in range(3):
        yk = np.concatenate([spec.x0 + 0.2 * rng.standard_normal(nx), 3.0 * rng.standard_normal(nx)])
        r, J, law_k = (np.array(v) for v in ref(yk, spec.p, 0.05))
        # round-off only: both are exact; the explicit inverse loses ~1e-12 relative on the stiff modes
        np.testing.assert_allclose(np.array(fns.ode(yk, spec.p, 0.05)), r, rtol=1e-9, atol=1e-9 * np.max(np.abs(r)))
        np.testing.assert_allclose(np.array(fns.ode_jac(yk, spec.p, 0.05)), J, rtol=1e-8, atol=1e-9 * np.max(np.abs(J)))
        np.testing.assert_allclose(np.array(fns.control(yk, spec.p, 0.05)), law_k, rtol=1e-9, atol=1e-9)
