"""The one Lagrangian derivation of the mobile flexible manipulator.

Symbols (eq. numbers of the seed paper)
---------------------------------------
q, qd      generalised coordinates and their rates (eq. 2.6)
v          reduced velocities, qd = B(q)·v (eq. 2.12–2.13)
p          the model's parameters: payload and basis numbers (:mod:`madl.model.parameters`)
T, V       kinetic and potential (strain + gravity) energy
M(q)       mass matrix, M = ∂²T/∂qd²
A(q), B(q) no-slip constraint matrix, A·qd = 0 (eq. 2.7–2.9), and its null space, A·B = 0 (eq. 2.10–2.11)
S          BᵀE, how the torques u enter the reduced equations (constant: B's lower block is the identity)
e(q, qd, qdd)   the generalised forces the motion needs, d/dt ∂T/∂qd − ∂T/∂q + ∂V/∂q − Q_d

The kinetic energy is a sum of quadratic forms of the rates of "generalised
positions" p_k(q), with weights W_k that do not depend on q::

    T = ½ Σ_k ṗ_kᵀ W_k ṗ_k,   ṗ_k = J_k(q) qd,   J_k = ∂p_k/∂q

* base: its mass centre C (W = m_b I), heading φ (I_b), wheel angles (I_w)
* link i: the coefficients vec(Pm_i) of its points, p_i(x) = Pm_i(q) g_i(x)
  (W = G_i ⊗ I₂ with the Gram matrix G_i = ∫ ρ g gᵀ dx; Euler–Bernoulli:
  rotary inertia of the cross-section neglected)
* hub i: its joint O_i (m_h) and the link angle α_i (J_h, the rotor turns with the link)
* payload: the tip (m_p) and the tip's angle α_N + v_N'(L_N) (J_p)

For T of this form Lagrange's equations read d/dt ∂T/∂qd − ∂T/∂q = Σ J_kᵀ W_k p̈_k
with p̈_k = J_k qdd + J̇_k qd, so for any vector w the virtual power is

    wᵀ e = Σ_k (J_k w)ᵀ W_k (J_k qdd + J̇_k qd) + wᵀ ∂V/∂q − wᵀ Q_d,

which CasADi evaluates by forward directional derivatives of the p_k — no
mass matrix, no Christoffel symbols, and second derivatives of it (what the
optimal-control solvers need) stay small. V = Σ ½ δᵀK δ (eq. 2.4, w = s = 0)
plus gravity (fixed base only); Q_d = −C·δ̇ is the damping of each link's modes
(C = diag(2 ζ_k ω_k m_k), ω_k and m_k of the generating problem, plus β·K for Kelvin–Voigt damping of the
bending moment, EI·(κ + β·κ̇); zero by default, as in the paper).

Reduced dynamics (eq. 2.15–2.16): with qd = B v and qdd = B v̇ + Ḃ v,

    Bᵀ e(q, Bv, B v̇ + Ḃ v) = S u    ⇔    M_r v̇ = h + S u,   M_r = BᵀMB,   h = −Bᵀ e(q, Bv, Ḃ v),
    dx/dt = f(x, u, p) = [B v ; M_r⁻¹ (h + S u)].

Everything is derived here once; rigid links are the zero-mode case, the
linear model drops the foreshortening terms (eq. 2.2) and the nonlinear model
keeps them. ``tests/physics`` checks M and h against the textbook form
(M = ∂²T/∂qd², c from d/dt ∂T/∂qd − ∂T/∂q by AD of T alone).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from madl.model.kinematics import BaseKinematics, LinkKinematics, base_kinematics, link_kinematics
from madl.model.layout import StateLayout
from madl.model.parameters import SAMPLES_PER_LINK, ParameterLayout, link_blocks
from madl.model.params import RobotParams

__all__ = ["Lagrangian", "ModelFunctions", "derive_model", "point_labels", "SAMPLES_PER_LINK"]


@dataclass(frozen=True)
class ModelFunctions:
    """CasADi Functions of the model (SX, uncompiled).

    Inputs are column vectors: x (nx), u (nu), q (nq), p (n_p, see
    :mod:`madl.model.parameters`).
    """

    f: ca.Function  # (x, u, p) -> xdot
    jac_f: ca.Function  # (x, u, p) -> (df/dx (nx, nx), df/du (nx, nu))
    mass_matrix: ca.Function  # (q, p) -> BᵀMB (nv, nv)
    bias: ca.Function  # (x, p) -> h (nv): BᵀMB dv/dt = h + S u
    residual: ca.Function  # (x, a, u, p) -> BᵀMB a − h − S u (nv): the reduced equations in implicit form
    input_matrix: ca.Function  # () -> S (nv, nu)
    energy: ca.Function  # (x, p) -> (T, V)
    full_mass_matrix: ca.Function  # (q, p) -> M (nq, nq)
    A: ca.Function  # (q) -> A (3, nq), eq. 2.9 (mobile only; empty for fixed base)
    B: ca.Function  # (q) -> B (nq, nv), eq. 2.11
    points: ca.Function  # (q, p) -> (2, n_points) body points, see point_labels
    link_coefficients: ca.Function  # (q, p) -> Pm_1..Pm_N: p_i(x) = Pm_i(q) @ g_i(x), see kinematics
    tip: ca.Function  # (q, p) -> (2,) end effector
    n_ops_f: int  # size of f's expression graph (operations)


def point_labels(layout: StateLayout) -> list[str]:
    """Names of the columns returned by the ``points`` function."""
    labels = ["F", "axle_midpoint", "base_com", "corner_fl", "corner_fr", "corner_rr", "corner_rl"]
    labels += [f"joint_{i + 1}" for i in range(layout.n_links)]
    labels += [f"link_{i + 1}_s{k}" for i in range(layout.n_links) for k in range(SAMPLES_PER_LINK)]
    labels += ["tip"]
    return labels


def _constraint_matrices(params: RobotParams, layout: StateLayout, q: ca.SX) -> tuple[ca.SX, ca.SX]:
    nq, nv = layout.nq, layout.nv
    if layout.fixed_base:
        return ca.SX.zeros(0, nq), ca.SX.eye(nq)
    r, b, d = params.base.wheel_radius, params.base.half_track, params.base.mount_offset
    phi = q[2]
    c, s = ca.cos(phi), ca.sin(phi)
    A = ca.SX.zeros(3, nq)
    A[0, 0], A[0, 1], A[0, 2] = -s, c, -d  # eq. 2.9, row 1: no lateral slip at the axle
    A[1, 0], A[1, 1], A[1, 2], A[1, 3] = -c, -s, -b, r  # right wheel rolls
    A[2, 0], A[2, 1], A[2, 2], A[2, 4] = -c, -s, b, r  # left wheel rolls
    k = r / (2 * b)
    B = ca.SX.zeros(nq, nv)
    B[0, 0], B[0, 1] = k * (b * c - d * s), k * (b * c + d * s)  # eq. 2.11
    B[1, 0], B[1, 1] = k * (b * s + d * c), k * (b * s - d * c)  # (stray "n" dropped)
    B[2, 0], B[2, 1] = k, -k
    B[3:, :] = ca.SX.eye(nv)
    return A, B


class Lagrangian:
    """The symbolic model in the symbols x = [q; v] (nx) and p (n_p).

    Attributes
    ----------
    x, q, v, p
        The symbols (q and v are slices of x).
    terms
        (p_k(q) column, W_k) of T = ½ Σ ṗ_kᵀ W_k ṗ_k.
    V
        Potential energy (strain + gravity).
    damping
        (flexible coordinates of a link, its damping matrix C) for each damped link: Q_d = −C·δ̇ (for every
        flexible link with ``damping_terms``: C is read from p, so a model variant can change it).
    A, B, S
        Constraint matrix, its null space, the input matrix (constant).
    base, links
        The kinematics the terms were built from.
    """

    def __init__(self, params: RobotParams, layout: StateLayout, p_layout: ParameterLayout,
                 damping_terms: bool = False):
        self.params, self.layout, self.p_layout = params, layout, p_layout
        nq, nv, nu = layout.nq, layout.nv, layout.nu
        self.x = ca.SX.sym("x", layout.nx)
        self.q, self.v = self.x[:nq], self.x[nq:]
        self.p = ca.SX.sym("p", p_layout.n_p)
        self._qds = ca.SX.sym("qd", nq)  # a free rate symbol for second derivatives (then substituted)
        q, p = self.q, self.p
        self.blocks = link_blocks(p_layout, p)
        self.base: BaseKinematics = base_kinematics(params, layout, q)
        self.links: list[LinkKinematics] = link_kinematics(params, layout, q, self.blocks)
        m_p, J_p = p[0], p[1]

        terms: list[tuple[ca.SX, ca.SX]] = []
        if not layout.fixed_base:
            bp = params.base
            terms += [(self.base.C, bp.mass * ca.SX.eye(2)), (q[2], ca.SX(bp.yaw_inertia)),
                      (q[3:5], bp.wheel_inertia * ca.SX.eye(2))]
        for lk, link, block in zip(self.links, params.links, self.blocks):
            terms.append((ca.vec(lk.Pm), ca.kron(block.G, ca.SX.eye(2))))  # vec is column-major: (row, col) pairs
            if link.hub_mass:
                terms.append((lk.origin, link.hub_mass * ca.SX.eye(2)))
            if link.hub_inertia:
                terms.append((lk.angle, ca.SX(link.hub_inertia)))
        last = self.links[-1]
        terms += [(last.tip, m_p * ca.SX.eye(2)), (last.angle + last.tip_slope, J_p * ca.SX.eye(1))]
        self.terms = terms

        V = ca.SX(0.0)
        damping = []  # (flexible coordinates of a link, its damping matrix C)
        for lk, link, block in zip(self.links, params.links, self.blocks):
            if link.n_modes:
                V += 0.5 * ca.mtimes([lk.delta.T, block.K, lk.delta])
                if link.damped or damping_terms:
                    damping.append((layout.q_link_flex(lk.index), block.C))
        if params.gravity > 0.0:
            for lk, link, block in zip(self.links, params.links, self.blocks):
                V += params.gravity * (ca.mtimes(lk.Pm[1, :], block.m1) + link.hub_mass * lk.origin[1])
            V += params.gravity * m_p * last.tip[1]
        self.V, self.damping = V, damping
        self.A, self.B = _constraint_matrices(params, layout, q)
        E = np.zeros((nq, nu))
        E[layout.q_wheels.start : layout.q_joints.stop, :] = np.eye(nu)
        B_rows = np.zeros((nq, nv))  # B's lower block is the identity: S = BᵀE is constant
        B_rows[layout.n_base :, :] = np.eye(nv)
        self.S = ca.DM(B_rows.T @ E)
        self.qd = ca.mtimes(self.B, self.v)
        self.Bdot_v = ca.substitute(ca.jtimes(self.qd, q, self._qds), self._qds, self.qd)  # (dB/dt)·v

    # ------------------------------------------------------------------ pieces
    def virtual_power(self, qd, qdd, w) -> ca.SX:
        """wᵀ e(q, qd, qdd) (no inputs): Σ (J_k w)ᵀ W_k (J_k qdd + J̇_k qd) + wᵀ ∂V/∂q + Σ wᵀ C δ̇ (each link's damping)."""
        q, qs = self.q, self._qds
        total = ca.SX(0.0)
        for pk, W in self.terms:
            pdd = ca.jtimes(ca.jtimes(pk, q, qs), q, qs) + ca.jtimes(pk, q, qdd)
            total += ca.dot(ca.jtimes(pk, q, w), ca.mtimes(W, pdd))
        total += ca.dot(w, ca.gradient(self.V, q))
        for rows, C in self.damping:
            total += ca.dot(w[rows], ca.mtimes(C, qs[rows]))
        return ca.substitute(total, qs, qd)

    def reduced_virtual_power(self, a, w_v) -> ca.SX:
        """(B w_v)ᵀ e(q, Bv, B a + Ḃ v): the reduced equations' left side, weighted by w_v (nv)."""
        return self.virtual_power(self.qd, ca.mtimes(self.B, a) + self.Bdot_v, ca.mtimes(self.B, w_v))

    def mass_matrix(self) -> ca.SX:
        """M_r = BᵀMB = Σ (J_k B)ᵀ W_k (J_k B), (nv, nv) in (q, p)."""
        Mr = ca.SX.zeros(self.layout.nv, self.layout.nv)
        for pk, W in self.terms:
            JB = ca.mtimes(ca.jacobian(pk, self.q), self.B)
            Mr += ca.mtimes([JB.T, W, JB])
        return Mr

    def full_mass_matrix(self) -> ca.SX:
        """M = Σ J_kᵀ W_k J_k, (nq, nq) in (q, p)."""
        M = ca.SX.zeros(self.layout.nq, self.layout.nq)
        for pk, W in self.terms:
            J = ca.jacobian(pk, self.q)
            M += ca.mtimes([J.T, W, J])
        return M

    def bias(self) -> ca.SX:
        """h(x, p) = −Bᵀ e(q, Bv, Ḃv), (nv,): M_r v̇ = h + S u."""
        w = ca.SX.sym("w", self.layout.nv)
        return -ca.gradient(self.reduced_virtual_power(ca.SX.zeros(self.layout.nv), w), w)

    def kinetic_energy(self) -> ca.SX:
        """T at qd = B v."""
        T = ca.SX(0.0)
        for pk, W in self.terms:
            pd = ca.jtimes(pk, self.q, self.qd)
            T += 0.5 * ca.dot(pd, ca.mtimes(W, pd))
        return T


def derive_model(params: RobotParams, layout: StateLayout, p_layout: ParameterLayout,
                 damping_terms: bool = False) -> tuple[ModelFunctions, Lagrangian]:
    """Derive T, V and the reduced dynamics once and wrap them as CasADi Functions (``damping_terms``: see
    :class:`Lagrangian`)."""
    lag = Lagrangian(params, layout, p_layout, damping_terms)
    x, q, p = lag.x, lag.q, lag.p
    nv, nu = layout.nv, layout.nu
    u = ca.SX.sym("u", nu)
    a = ca.SX.sym("a", nv)
    Mr = lag.mass_matrix()
    h = lag.bias()
    vdot = ca.solve(Mr, h + ca.mtimes(lag.S, u))
    xdot = ca.vertcat(lag.qd, vdot)
    f = ca.Function("f", [x, u, p], [xdot], ["x", "u", "p"], ["xdot"])
    jac_f = ca.Function("jac_f", [x, u, p], [ca.jacobian(xdot, x), ca.jacobian(xdot, u)], ["x", "u", "p"],
                        ["dfdx", "dfdu"])
    w = ca.SX.sym("w", nv)
    residual = ca.gradient(lag.reduced_virtual_power(a, w), w) - ca.mtimes(lag.S, u)
    energy = ca.Function("energy", [x, p], [lag.kinetic_energy(), lag.V], ["x", "p"], ["T", "V"])

    # body points ------------------------------------------------------
    base, links = lag.base, lag.links
    cols = [base.F, base.P, base.C, base.corners]
    cols.extend(lk.origin for lk in links)
    for lk, block in zip(links, lag.blocks):
        cols.append(ca.mtimes(lk.Pm, block.samples))
    cols.append(links[-1].tip)
    return ModelFunctions(
        f=f,
        jac_f=jac_f,
        mass_matrix=ca.Function("mass_matrix", [q, p], [Mr], ["q", "p"], ["M"]),
        bias=ca.Function("bias", [x, p], [h], ["x", "p"], ["h"]),
        residual=ca.Function("residual", [x, a, u, p], [residual], ["x", "a", "u", "p"], ["r"]),
        input_matrix=ca.Function("input_matrix", [], [lag.S], [], ["S"]),
        energy=energy,
        full_mass_matrix=ca.Function("full_mass_matrix", [q, p], [lag.full_mass_matrix()], ["q", "p"], ["M"]),
        A=ca.Function("A", [q], [lag.A], ["q"], ["A"]),
        B=ca.Function("B", [q], [lag.B], ["q"], ["B"]),
        points=ca.Function("points", [q, p], [ca.horzcat(*cols)], ["q", "p"], ["points"]),
        link_coefficients=ca.Function("link_coefficients", [q, p], [lk.Pm for lk in links]),
        tip=ca.Function("tip", [q, p], [links[-1].tip], ["q", "p"], ["tip"]),
        n_ops_f=int(f.n_instructions()),
    ), lag
