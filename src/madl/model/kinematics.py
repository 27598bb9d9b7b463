"""Kinematics of every body point, symbolic (CasADi SX) in q.

Symbols
-------
F = (X_F, Y_F)   mounting point of the arm on the base (eq. 2.6, 2.7)
P                wheel-axle midpoint, P = F − d·e(phi); e(a) = (cos a, sin a)
C                base mass centre, C = P + c·e(phi)
O_i              joint i (O_1 = F), alpha_i absolute angle of link i's root frame
alpha_1 = phi + theta_1;  alpha_{i+1} = alpha_i + v_i'(L_i) + theta_{i+1}
(theta_1 from the base heading, theta_{i+1} from the tangent at link i's tip)

A point at distance x along link i (eq. 2.1–2.3, planar, w = 0)::

    p_i(x) = O_i + R(alpha_i) · [x + u_fs(x), v(x)]
    v(x)    = Σ_k delta_k phi_k(x)
    u_fs(x) = −½ Σ_jk delta_j delta_k S_jk(x),  S_jk = ∫_0^x phi_j' phi_k'   (eq. 2.2)

u_fs is kept in the nonlinear link model only. We write p_i(x) = Pm_i(q) · g_i(x),
a 2×n_a matrix of q-dependent coefficients times a vector of shape functions
g = [1, x, phi_1..phi_n, S_jk (j <= k)] fixed by the basis; the kinetic energy
then needs only the Gram matrix ∫ rho g gᵀ dx (see :mod:`madl.model.dynamics`),
which, with g(L) and phi'(L), is a parameter of the model (:mod:`madl.model.parameters`).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from madl.config.schema import LinkModel
from madl.model.layout import StateLayout
from madl.model.modes import ModeBasis
from madl.model.params import RobotParams

__all__ = ["LinkKinematics", "BaseKinematics", "shape_functions", "base_kinematics", "link_kinematics", "rot"]


def rot(a):
    """2×2 rotation matrix of angle ``a`` (SX or float)."""
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(c, -s), ca.horzcat(s, c))


def _pairs(n: int) -> list[tuple[int, int]]:
    return [(j, k) for j in range(n) for k in range(j, n)]


def shape_functions(basis: ModeBasis, x: np.ndarray | float, nonlinear: bool) -> np.ndarray:
    """Values of the fixed shape functions g(x) = [1, x, phi_k, S_jk] of one link.

    Parameters
    ----------
    basis
        The link's modes.
    x
        Positions along the link [m], shape (m,).
    nonlinear
        Include the foreshortening kernels S_jk (j <= k).

    Returns
    -------
    numpy.ndarray, shape (n_a, m)
    """
    x = np.atleast_1d(np.asarray(x, dtype=float))
    rows = [np.ones_like(x), x]
    if basis.n:
        rows.extend(basis.shape(x, 0))
        if nonlinear:
            S = basis.foreshortening_integrals(x)
            rows.extend(S[j, k] for j, k in _pairs(basis.n))
    return np.vstack(rows)


@dataclass(frozen=True)
class BaseKinematics:
    """Symbolic base points and heading."""

    F: ca.SX  # (2,) mounting point
    phi: ca.SX  # heading
    P: ca.SX  # (2,) axle midpoint
    C: ca.SX  # (2,) mass centre
    corners: ca.SX  # (2, 4) body outline, centred on P


@dataclass(frozen=True)
class LinkKinematics:
    """Symbolic description of one link in the world frame.

    ``Pm @ g(x)`` is the world position of the point at x (see module docstring).
    """

    index: int
    origin: ca.SX  # (2,) joint position O_i
    angle: ca.SX  # alpha_i
    delta: ca.SX  # (n,) flexible coordinates
    Pm: ca.SX  # (2, n_a) coefficient matrix
    tip: ca.SX  # (2,) tip position p_i(L_i)
    tip_slope: ca.SX  # v_i'(L_i)


def base_kinematics(params: RobotParams, layout: StateLayout, q: ca.SX) -> BaseKinematics:
    """Base points; a fixed base is a pedestal at the origin with heading 0."""
    b = params.base
    if layout.fixed_base:
        zero = ca.SX.zeros(2, 1)
        phi = ca.SX(0.0)
        F = zero
        P = zero
        C = zero
    else:
        F = q[0:2]
        phi = q[2]
        e = ca.vertcat(ca.cos(phi), ca.sin(phi))
        P = F - b.mount_offset * e
        C = P + b.com_offset * e
    R = rot(phi)
    half = np.array([[1, 1, -1, -1], [1, -1, -1, 1]], dtype=float) * np.array([[b.length / 2], [b.width / 2]])
    corners = ca.repmat(P, 1, 4) + ca.mtimes(R, ca.DM(half))
    return BaseKinematics(F=F, phi=phi, P=P, C=C, corners=corners)


def link_kinematics(params: RobotParams, layout: StateLayout, q: ca.SX, blocks) -> list[LinkKinematics]:
    """Joint origins, link angles and point-coefficient matrices of every link.

    ``blocks`` are the links' basis numbers (:func:`madl.model.parameters.link_blocks`
    of the symbolic parameter vector): the tip's shape functions and slopes
    depend on the payload through the clamped-mass basis.
    """
    base = base_kinematics(params, layout, q)
    nonlinear = params.link_model is LinkModel.NONLINEAR
    joints = q[layout.q_joints]
    origin = base.F
    angle = base.phi
    out: list[LinkKinematics] = []
    for i, link in enumerate(params.links):
        n = link.n_modes
        block = blocks[i]
        angle = angle + joints[i]
        if i > 0:
            angle = angle + out[-1].tip_slope
        delta = q[layout.q_link_flex(i)]
        R = rot(angle)
        e1, e2 = R[:, 0], R[:, 1]
        cols = [origin, e1]
        cols.extend(delta[k] * e2 for k in range(n))
        if nonlinear:
            for j, k in _pairs(n):
                weight = 1.0 if j == k else 2.0
                cols.append(-0.5 * weight * delta[j] * delta[k] * e1)
        Pm = ca.horzcat(*cols)
        tip = ca.mtimes(Pm, block.g_tip)
        slope = ca.dot(delta, block.slope) if n else ca.SX(0.0)
        out.append(LinkKinematics(i, origin, angle, delta, Pm, tip, slope))
        origin = tip
    return out
