"""The two-point boundary-value problem of Pontryagin's principle, without a symbolic mass-matrix inverse.

Symbols
-------
H = L(x, u) + λ_qᵀ B(q) v + λ_vᵀ v̇                 (eq. 3.2), v̇ = K⁻¹ (h + S u), K = BᵀMB
μ = K⁻¹ λ_v                                         the costate of the rates, mapped through the mass matrix
u* = argmin_u H = −R⁻¹ Sᵀ μ                          (∂H/∂u = 0, eq. 3.3); with bounds, a smooth saturation U(x, μ)
ẋ = [B v; a],  a = K⁻¹ (h + S U)
λ̇ = −∇ₓ H*(x, λ)                                   (eq. 3.3, 3.5), the *total* gradient with bounds

Writing f with the inverse of the symbolic mass matrix and differentiating it
twice (the costate Jacobian needs ∂²f/∂x²) is what made the two-mode model
slow: 726k operations per point. Here nothing is inverted symbolically.
With the virtual power of the Lagrangian (:class:`madl.model.dynamics.Lagrangian`),
ψ(a, w) = (B w)ᵀ e(q, Bv, B a + Ḃ v), define

    Γ(x, λ_q, μ, a') = L(x, U) + λ_qᵀ B v + μᵀ S U − ψ(a', μ)        (U = U(x, μ)).

Then, with μ = K⁻¹λ_v and a' the root of ∂Γ/∂μ = 0 (a' = a without bounds),

    λ̇ = −∂Γ/∂x  at fixed μ, a'

(the chain rule through μ(x) = K(q)⁻¹λ_v gives exactly the −a'ᵀ ∂(Kμ)/∂x
term that ψ carries; with bounds it also carries ∂U/∂x, the total gradient of
Hartl, Sethi & Vickson, SIAM Review 37, 1995). The Newton matrix of the BVP
follows from the implicit-function theorem on the three linear equations
that define μ, a' and a (each with matrix K), using only first and second
derivatives of Γ and of the reduced equations, both by CasADi's AD:

    dμ = K⁻¹(Γ_a'x dx + dλ_v),  da' = K⁻¹(Γ_μx dx + Γ_μμ dμ),  da = −K⁻¹(r_x dx + r_μ dμ),
    dλ̇ = −(Γ_xx dx + (∂Bv/∂x)ᵀ dλ_q + Γ_xμ dμ + Γ_xa' da').

The numeric solves with K (8×8 for the paper's robot) are part of the
generated C code (CasADi's LDLᵀ). Operation counts per point, two modes per
link: 726k for the Jacobian through the symbolic inverse, 64k for Γ's
Hessian and r's Jacobian here. ``tests/ocp/test_pmp.py`` checks the right-hand
side and the Jacobian against the explicit-inverse Hamiltonian and against
finite differences.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from madl.codegen import compiler_available, native_many, tell_uncompiled
from madl.ocp.problem import OcpSpec

__all__ = ["TpbvpFunctions", "tpbvp_functions", "softplus"]


def softplus(a):
    """log(1 + e^a), overflow-free."""
    return ca.fmax(a, 0) + ca.log1p(ca.exp(-ca.fabs(a)))


@dataclass
class TpbvpFunctions:
    """The TPBVP's functions of y = [x; λ] (columns), p (model parameters) and s (saturation width).

    ``ode``, ``ode_jac`` and ``control`` are CasADi Functions; ``columns``
    evaluates one of them at many points (compiled and threaded when a C
    compiler is there). ``hamiltonian``, ``dH_du`` and ``dH_dx`` are H and its
    partial derivatives at a given u, from the explicit dynamics f (for checks).
    """

    ode: ca.Function  # (y, p, s) -> [ẋ; λ̇]
    ode_jac: ca.Function  # (y, p, s) -> ∂[ẋ; λ̇]/∂y (2nx, 2nx)
    control: ca.Function  # (y, p, s) -> u
    hamiltonian: ca.Function  # (x, u, λ, p) -> H
    dH_du: ca.Function  # (x, u, λ, p) -> ∂H/∂u
    dH_dx: ca.Function  # (x, u, λ, p) -> ∂H/∂x at fixed u
    n_ops: dict = field(default_factory=dict)
    native: dict | None = None  # name -> NativeFunction (compiled), else None
    _maps: dict = field(default_factory=dict)

    def columns(self, name: str, Y: np.ndarray, p: np.ndarray, s: float) -> np.ndarray:
        """``name`` at the columns of Y: (rows·cols of one output, M), one column per point."""
        m = Y.shape[1]
        p = np.asarray(p, dtype=float)
        if self.native is not None:
            return self.native[name].columns(Y, p, np.array([s]))[0]
        key = (name, m)
        if key not in self._maps:
            self._maps[key] = getattr(self, name).map(m)
        out = np.array(self._maps[key](Y, np.tile(p[:, None], (1, m)), s))
        if name == "ode_jac":  # CasADi's map concatenates the (n, n) blocks horizontally
            n = Y.shape[0]
            return out.reshape(n, m, n).transpose(0, 2, 1).reshape(n * n, m, order="F")
        return out


_CACHE: dict = {}  # structure key -> (model kept alive, TpbvpFunctions); the payload is an input, not a key


def _structure_key(spec: OcpSpec, bounded: bool, compile: bool) -> tuple:
    w = spec.weights
    return (spec.model.derivation_key, bounded, compile, w.R.tobytes(), w.Wp.tobytes(), w.Wv.tobytes(),
            None if not bounded else (spec.bounds.stall_torque.tobytes(), spec.bounds.slope.tobytes()),
            repr(spec.avoidance) if spec.potential_active else None)


def tpbvp_functions(spec: OcpSpec, *, bounded: bool, compile: bool = True) -> TpbvpFunctions:
    """Build (and optionally compile) the TPBVP functions of ``spec`` — once per problem structure.

    The payload and the mode basis are inputs (p), so every payload of a search uses the same functions.
    """
    key = _structure_key(spec, bounded, compile)
    if key in _CACHE:
        return _CACHE[key][1]
    model = spec.model
    lag = model.lagrangian
    lay = model.layout
    nq, nv, nx, nu = lay.nq, lay.nv, lay.nx, lay.nu
    x, p = lag.x, lag.p
    S = lag.S
    R = ca.DM(spec.weights.R)
    lam = ca.SX.sym("lam", nx)
    lq = lam[:nq]
    mu, a1, a = ca.SX.sym("mu", nv), ca.SX.sym("a1", nv), ca.SX.sym("a", nv)
    s = ca.SX.sym("s")
    u_star = -ca.mtimes(S.T, mu) / R
    if bounded:
        K1, K2 = ca.DM(spec.bounds.stall_torque), ca.DM(spec.bounds.slope)
        c = -K2 * spec.omega_sx(x)
        z = (u_star - c) / K1
        U = c + K1 * (s * softplus((z + 1) / s) - s * softplus((z - 1) / s) - 1)
    else:
        U = u_star
    Lrun = spec.running_cost_sx(x, U, p)
    Gamma = Lrun + ca.dot(lq, lag.qd) + ca.dot(mu, ca.mtimes(S, U)) - lag.reduced_virtual_power(a1, mu)
    w = ca.SX.sym("w", nv)
    r3 = ca.gradient(lag.reduced_virtual_power(a, w), w) - ca.mtimes(S, U)  # K a − h − S U
    zero = ca.SX.zeros(nv)
    F1 = ca.Function("tp_mass", [x, p], [lag.mass_matrix()])
    F2 = ca.Function("tp_parts", [x, lam, mu, p, s],
                     [ca.substitute(ca.gradient(Gamma, mu), a1, zero), ca.substitute(r3, a, zero)])
    F_out = ca.Function("tp_out", [x, lam, mu, a1, a, p, s], [ca.vertcat(lag.qd, a, -ca.gradient(Gamma, x))])
    H_z, _ = ca.hessian(Gamma, ca.vertcat(x, mu, a1))
    F3 = ca.Function("tp_second", [x, lam, mu, a1, a, p, s],
                     [H_z, ca.jacobian(r3, ca.vertcat(x, mu)), ca.jacobian(lag.qd, x)])
    F_u = ca.Function("tp_u", [x, mu, s], [U])

    # compose with numeric LDLᵀ solves of K (MX; generated into the same C code)
    Y, P, Sm = ca.MX.sym("y", 2 * nx), ca.MX.sym("p", model.parameter_layout.n_p), ca.MX.sym("s")
    X, LAM = Y[:nx], Y[nx:]
    K = F1(X, P)
    MU = ca.solve(K, LAM[nq:], "ldl")
    b2, b3 = F2(X, LAM, MU, P, Sm)
    A12 = ca.solve(K, ca.horzcat(b2, -b3), "ldl")
    A1, A = A12[:, 0], A12[:, 1]
    ode = ca.Function("tpbvp_ode", [Y, P, Sm], [F_out(X, LAM, MU, A1, A, P, Sm)], ["y", "p", "s"], ["f"])
    Hz, J3, Qx = F3(X, LAM, MU, A1, A, P, Sm)
    Gxx, Gxm, Gxa = Hz[:nx, :nx], Hz[:nx, nx : nx + nv], Hz[:nx, nx + nv :]
    Gmm = Hz[nx : nx + nv, nx : nx + nv]
    J3x, J3m = J3[:, :nx], J3[:, nx:]
    Znq, Zx = ca.MX.zeros(nv, nq), ca.MX.zeros(nv, nx)
    Dmu = ca.solve(K, ca.horzcat(Gxa.T, Znq, ca.MX.eye(nv)), "ldl")  # nv × 2nx
    rhs2 = ca.horzcat(ca.horzcat(Gxm.T, Zx) + ca.mtimes(Gmm, Dmu), -(ca.horzcat(J3x, Zx) + ca.mtimes(J3m, Dmu)))
    D2 = ca.solve(K, rhs2, "ldl")
    Da1, Da = D2[:, : 2 * nx], D2[:, 2 * nx :]
    top = ca.vertcat(ca.horzcat(Qx, ca.MX.zeros(nq, nx)), Da)
    bottom = -(ca.horzcat(Gxx, Qx.T, ca.MX.zeros(nx, nv)) + ca.mtimes(Gxm, Dmu) + ca.mtimes(Gxa, Da1))
    ode_jac = ca.Function("tpbvp_jac", [Y, P, Sm], [ca.densify(ca.vertcat(top, bottom))], ["y", "p", "s"], ["J"])
    control = ca.Function("tpbvp_control", [Y, P, Sm], [F_u(X, MU, Sm)], ["y", "p", "s"], ["u"])

    # H and its partials at a given u, from the explicit f (for checks, not for solving)
    us, ls = ca.SX.sym("u", nu), ca.SX.sym("lam", nx)
    H_of = spec.running_cost_sx(x, us, p) + ca.dot(ls, model.functions.f(x, us, p))
    fns = TpbvpFunctions(
        ode=ode, ode_jac=ode_jac, control=control,
        hamiltonian=ca.Function("H", [x, us, ls, p], [H_of]),
        dH_du=ca.Function("dH_du", [x, us, ls, p], [ca.gradient(H_of, us)]),
        dH_dx=ca.Function("dH_dx", [x, us, ls, p], [ca.gradient(H_of, x)]),
        n_ops={"mass": F1.n_instructions(), "second_derivatives": F3.n_instructions(),
               "rhs_parts": F2.n_instructions() + F_out.n_instructions()},
    )
    if compile and compiler_available() is not None:
        start = time.perf_counter()
        compiled = native_many([ode, ode_jac, control])
        fns.native = dict(zip(("ode", "ode_jac", "control"), compiled))
        fns.n_ops["compile_s"] = time.perf_counter() - start
    elif compile:
        tell_uncompiled()
    while len(_CACHE) >= 8:  # a few problems per process (payload searches reuse one)
        _CACHE.pop(next(iter(_CACHE)))
    _CACHE[key] = (model, fns)
    return fns
