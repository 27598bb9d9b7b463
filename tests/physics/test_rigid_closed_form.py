"""Rigid-arm dynamics of madl against hand-written textbook closed forms.

The oracle below is written independently of madl, from the classical
two-link (and one-link) planar arm in a vertical plane:

* link i is a uniform slender rod of mass m_i, length L_i: inertia about its
  root m_i L_i^2 / 3, mass centre at L_i / 2 (no cross-section rotary inertia);
* hub i is a point mass m_hi at joint i plus a rotor J_hi that turns with
  link i (absolute angle alpha_i);
* payload: point mass m_p at the tip of link 2 plus a rotary inertia J_p
  turning with link 2;
* absolute angles alpha_1 = theta_1, alpha_2 = theta_1 + theta_2 (fixed
  pedestal at the origin, heading +x); gravity g along -y.

With the lumped constants

    a = m1 L1^2/3 + J_h1 + (m_h2 + m2 + m_p) L1^2
    b = m2 L2^2/3 + m_p L2^2 + J_h2 + J_p
    c = (m2 L2/2 + m_p L2) L1

the equations of motion are M(theta) theta_dd + C(theta, theta_d) + G(theta) = tau with

    M = [[a + b + 2 c cos t2, b + c cos t2], [b + c cos t2, b]]
    C = [-c sin t2 (2 t1d t2d + t2d^2), c sin t2 t1d^2]
    G = g [k1 cos t1 + k2 cos(t1 + t2), k2 cos(t1 + t2)]
    k1 = m1 L1/2 + (m_h2 + m2 + m_p) L1,  k2 = m2 L2/2 + m_p L2

T = 1/2 theta_d^T M theta_d, V = g (k1 sin t1 + k2 sin(t1 + t2)) (hub 1 sits
at the origin, so it carries neither kinetic nor potential energy).

Tolerances: every rigid-link quantity in madl is exact up to floating-point
round-off (its Gauss-Legendre Gram integrals of the polynomials 1, x, x^2 are
exact), so the comparisons use tight tolerances (rtol ~1e-10) with an atol
scaled to the magnitude of the compared quantity to absorb round-off where a
component happens to cross zero.
"""

from __future__ import annotations

import numpy as np
import pytest

from madl.config.load import parse_config
from madl.config.schema import LinkModel
from madl.model.model import build_model

G_ACC = 9.81

# Two-link arm parameters (deliberately all different and non-zero, so that a
# term attached to the wrong body or the wrong angle cannot hide).
L1, M1, MH1, JH1 = 0.7, 2.0, 0.6, 0.015
L2, M2, MH2, JH2 = 0.5, 1.5, 0.4, 0.008
MP, JP = 0.8, 0.01


def _two_link_config(gravity: float = G_ACC) -> dict:
    return {
        "name": "closed_form_two_link",
        "link_model": "rigid",
        "gravity": gravity,
        "base": {"fixed": True},
        "arm": {
            "mode_basis": "clamped_free",
            "links": [
                {"length": L1, "mass": M1, "EI": 1e3, "modes": 0, "hub_mass": MH1, "hub_inertia": JH1},
                {"length": L2, "mass": M2, "EI": 1e3, "modes": 0, "hub_mass": MH2, "hub_inertia": JH2},
            ],
        },
        "payload": {"mass": MP, "inertia": JP},
    }


@pytest.fixture(scope="module")
def model2():
    return build_model(parse_config(_two_link_config()), LinkModel.RIGID)


# ----------------------------------------------------------------- oracle
def _constants(m_p: float = MP, j_p: float = JP):
    a = M1 * L1**2 / 3.0 + JH1 + (MH2 + M2 + m_p) * L1**2
    b = M2 * L2**2 / 3.0 + m_p * L2**2 + JH2 + j_p
    c = (M2 * L2 / 2.0 + m_p * L2) * L1
    k1 = M1 * L1 / 2.0 + (MH2 + M2 + m_p) * L1
    k2 = M2 * L2 / 2.0 + m_p * L2
    return a, b, c, k1, k2


def mass_matrix_cf(theta, m_p=MP, j_p=JP):
    a, b, c, _, _ = _constants(m_p, j_p)
    c2 = np.cos(theta[1])
    return np.array([[a + b + 2.0 * c * c2, b + c * c2], [b + c * c2, b]])


def coriolis_cf(theta, theta_d, m_p=MP, j_p=JP):
    _, _, c, _, _ = _constants(m_p, j_p)
    h = c * np.sin(theta[1])
    t1d, t2d = theta_d
    return np.array([-h * (2.0 * t1d * t2d + t2d**2), h * t1d**2])


def gravity_cf(theta, m_p=MP, j_p=JP, g=G_ACC):
    _, _, _, k1, k2 = _constants(m_p, j_p)
    c1, c12 = np.cos(theta[0]), np.cos(theta[0] + theta[1])
    return g * np.array([k1 * c1 + k2 * c12, k2 * c12])


def accel_cf(theta, theta_d, tau, m_p=MP, j_p=JP, g=G_ACC):
    M = mass_matrix_cf(theta, m_p, j_p)
    rhs = tau - coriolis_cf(theta, theta_d, m_p, j_p) - gravity_cf(theta, m_p, j_p, g)
    return np.linalg.solve(M, rhs)


def energy_cf(theta, theta_d, m_p=MP, j_p=JP, g=G_ACC):
    _, _, _, k1, k2 = _constants(m_p, j_p)
    T = 0.5 * theta_d @ mass_matrix_cf(theta, m_p, j_p) @ theta_d
    V = g * (k1 * np.sin(theta[0]) + k2 * np.sin(theta[0] + theta[1]))
    return T, V


def tip_cf(theta):
    t1, t12 = theta[0], theta[0] + theta[1]
    return np.array([L1 * np.cos(t1) + L2 * np.cos(t12), L1 * np.sin(t1) + L2 * np.sin(t12)])


def _random_states(rng, n):
    theta = rng.uniform(-np.pi, np.pi, size=(n, 2))
    theta_d = rng.uniform(-3.0, 3.0, size=(n, 2))
    tau = rng.uniform(-20.0, 20.0, size=(n, 2))
    return theta, theta_d, tau


# ------------------------------------------------------------------ tests
def test_layout_is_two_joint_fixed_base(model2):
    L = model2.layout
    assert (L.nq, L.nv, L.nx, L.nu) == (2, 2, 4, 2)


def test_mass_matrix_matches_closed_form(model2):
    rng = np.random.default_rng(20240601)
    thetas = np.vstack([[0.0, 0.0], [0.3, np.pi], rng.uniform(-np.pi, np.pi, size=(8, 2))])
    for theta in thetas:
        M_model = np.asarray(model2.mass_matrix(theta))
        M_ref = mass_matrix_cf(theta)
        # Exact algebra on both sides: only round-off differs. Entries are
        # O(1) kg m^2, so atol 1e-12 kg m^2 is far below any physical term.
        np.testing.assert_allclose(M_model, M_ref, rtol=1e-10, atol=1e-12)
        # symmetric positive definite, as any mass matrix must be
        np.testing.assert_allclose(M_model, M_model.T, rtol=0.0, atol=1e-14)  # exact symmetry up to round-off
        assert np.all(np.linalg.eigvalsh(M_model) > 0.0)


def test_forward_dynamics_with_gravity_matches_closed_form(model2):
    rng = np.random.default_rng(12345)
    theta, theta_d, tau = _random_states(rng, 12)
    for th, thd, u in zip(theta, theta_d, tau):
        x = np.concatenate([th, thd])
        xdot = np.asarray(model2.f(x, u))
        # kinematic rows: dq/dt = v exactly
        np.testing.assert_allclose(xdot[:2], thd, rtol=0.0, atol=1e-14)  # identity map, round-off only
        acc_ref = accel_cf(th, thd, u)
        # Accelerations are O(10-100) rad/s^2; both sides solve the same 2x2
        # system (cond(M) ~ 10-100), so relative agreement ~1e-10 and an atol
        # of 1e-9 rad/s^2 for components near zero are pure round-off margins.
        np.testing.assert_allclose(xdot[2:], acc_ref, rtol=1e-10, atol=1e-9)


def test_gravity_and_coriolis_terms_separately(model2):
    """Isolate G (at rest, no torque) and C (known gravity torque cancelled)."""
    rng = np.random.default_rng(777)
    for th in rng.uniform(-np.pi, np.pi, size=(5, 2)):
        # at rest with tau = G(theta) the arm must be in equilibrium
        x = np.concatenate([th, [0.0, 0.0]])
        acc = np.asarray(model2.f(x, gravity_cf(th)))[2:]
        # exact balance: residual is round-off on O(10) N m torques / O(1) inertia
        np.testing.assert_allclose(acc, 0.0, rtol=0.0, atol=1e-10)
        # with tau = G + C the arm moves with zero acceleration (velocity-only terms)
        thd = rng.uniform(-3.0, 3.0, size=2)
        x = np.concatenate([th, thd])
        acc = np.asarray(model2.f(x, gravity_cf(th) + coriolis_cf(th, thd)))[2:]
        # same round-off argument, Coriolis torques are O(10) N m too
        np.testing.assert_allclose(acc, 0.0, rtol=0.0, atol=1e-10)


def test_energy_matches_closed_form(model2):
    rng = np.random.default_rng(4242)
    theta, theta_d, _ = _random_states(rng, 10)
    for th, thd in zip(theta, theta_d):
        T_model, V_model = model2.energy(np.concatenate([th, thd]))
        T_ref, V_ref = energy_cf(th, thd)
        # T ~ O(1-10) J, V ~ O(10) J with sign changes; exact formulas on both
        # sides, so rtol 1e-10 plus a 1e-11 J floor for V crossing zero.
        np.testing.assert_allclose(float(T_model), T_ref, rtol=1e-10, atol=1e-11)
        np.testing.assert_allclose(float(V_model), V_ref, rtol=1e-10, atol=1e-11)


def test_energy_is_conserved_along_free_motion(model2):
    """Integrating the model with tau = 0 conserves T + V (RK4, small step)."""
    x = np.array([0.4, -0.9, 1.0, -0.5])
    u = np.zeros(2)
    E0 = sum(float(e) for e in model2.energy(x))
    h = 1e-3
    for _ in range(300):
        k1 = model2.f(x, u)
        k2 = model2.f(x + 0.5 * h * k1, u)
        k3 = model2.f(x + 0.5 * h * k2, u)
        k4 = model2.f(x + h * k3, u)
        x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    E1 = sum(float(e) for e in model2.energy(x))
    # RK4 with h = 1 ms over 0.3 s: global error ~h^4 * O(1e3) << 1e-6 J;
    # a wrong Coriolis/gravity term would break this at the 1e-2 J level.
    np.testing.assert_allclose(E1, E0, rtol=0.0, atol=1e-6)


def test_tip_position_matches_closed_form(model2):
    rng = np.random.default_rng(99)
    thetas = np.vstack([[0.0, 0.0], [np.pi / 2, -np.pi / 2], rng.uniform(-np.pi, np.pi, size=(8, 2))])
    for th in thetas:
        # positions O(1) m, pure trigonometry: 1e-12 m absolute floor for
        # coordinates that vanish (e.g. y at theta = 0), rtol 1e-12 otherwise
        np.testing.assert_allclose(np.asarray(model2.tip(th)), tip_cf(th), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.asarray(model2.tip([0.0, 0.0])), [L1 + L2, 0.0], rtol=1e-12, atol=1e-12)  # stretched along +x


# ---------------------------------------------------------- one-link arm
S_L, S_M, S_JH, S_MH = 0.9, 1.7, 0.02, 0.5
S_MP, S_JP = 0.6, 0.012


@pytest.fixture(scope="module")
def model1():
    cfg = parse_config(
        {
            "name": "closed_form_one_link",
            "link_model": "rigid",
            "gravity": G_ACC,
            "base": {"fixed": True},
            "arm": {
                "mode_basis": "clamped_free",
                "links": [
                    {"length": S_L, "mass": S_M, "EI": 1e3, "modes": 0, "hub_mass": S_MH, "hub_inertia": S_JH}
                ],
            },
            "payload": {"mass": S_MP, "inertia": S_JP},
        }
    )
    return build_model(cfg, LinkModel.RIGID)


def test_single_link_matches_pendulum_closed_form(model1):
    assert (model1.layout.nx, model1.layout.nu) == (2, 1)
    rng = np.random.default_rng(2718)
    # hub mass sits on the fixed axis: it must not appear anywhere
    J = S_M * S_L**2 / 3.0 + S_MP * S_L**2 + S_JP + S_JH
    for _ in range(10):
        th = rng.uniform(-np.pi, np.pi)
        thd = rng.uniform(-4.0, 4.0)
        tau = rng.uniform(-15.0, 15.0)
        acc_ref = (tau - (S_M * S_L / 2.0 + S_MP * S_L) * G_ACC * np.cos(th)) / J
        xdot = np.asarray(model1.f(np.array([th, thd]), np.array([tau])))
        # scalar accelerations O(10-100) rad/s^2, exact on both sides: round-off only
        np.testing.assert_allclose(xdot, [thd, acc_ref], rtol=1e-10, atol=1e-9)
        # the single-link mass matrix is the scalar J (kg m^2, round-off only)
        np.testing.assert_allclose(np.asarray(model1.mass_matrix([th])).ravel(), [J], rtol=1e-12, atol=1e-14)


# ------------------------------------------------------- payload parameter
def test_payload_is_a_symbolic_parameter(model2):
    rng = np.random.default_rng(31415)
    theta, theta_d, tau = _random_states(rng, 6)
    payloads = [(0.0, 0.0), (2.5, 0.05), (0.1, 0.3)]
    for m_p2, j_p2 in payloads:
        p = np.array([m_p2, j_p2])
        for th, thd, u in zip(theta, theta_d, tau):
            x = np.concatenate([th, thd])
            xdot = np.asarray(model2.f(x, u, payload=p))
            acc_ref = accel_cf(th, thd, u, m_p=m_p2, j_p=j_p2)
            # same round-off argument as the default-payload dynamics test
            np.testing.assert_allclose(xdot[2:], acc_ref, rtol=1e-10, atol=1e-9)
            # and the result must really depend on p: it differs from the
            # configured payload's closed form by far more than round-off
            acc_default = accel_cf(th, thd, u)
            assert np.max(np.abs(acc_ref - acc_default)) > 1e-3
            # mass matrix and energy follow the new payload as well (exact, round-off margins)
            np.testing.assert_allclose(
                np.asarray(model2.mass_matrix(th, payload=p)), mass_matrix_cf(th, m_p2, j_p2), rtol=1e-10, atol=1e-12
            )
            T_m, V_m = model2.energy(x, payload=p)
            T_r, V_r = energy_cf(th, thd, m_p2, j_p2)
            np.testing.assert_allclose([float(T_m), float(V_m)], [T_r, V_r], rtol=1e-10, atol=1e-11)


def test_batched_columns_match_closed_form(model2):
    """Many points as columns (one vectorised call) give the same closed form."""
    rng = np.random.default_rng(8080)
    theta, theta_d, tau = _random_states(rng, 7)
    X = np.vstack([theta.T, theta_d.T])
    xdot = np.asarray(model2.f(X, tau.T))
    ref = np.stack([accel_cf(th, thd, u) for th, thd, u in zip(theta, theta_d, tau)], axis=1)
    # identical arithmetic to the single-point path: round-off margins only
    np.testing.assert_allclose(xdot[2:], ref, rtol=1e-10, atol=1e-9)
