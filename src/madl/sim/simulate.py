"""Forward simulation under given torques, with energy and constraint diagnostics.

The flexible modes make the ODE stiff (hundreds to thousands of rad/s), so the
default integrator is SciPy's LSODA, which switches between Adams and BDF
(stiff) steps by itself and is fed the model's analytic Jacobian; Radau and BDF
are offered too. Measured on the paper robot (nonlinear, 2 modes per link, 2 s,
rtol 1e-8): LSODA 42k right-hand sides, DOP853 57k, BDF 67k, Radau 319k —
the paper's links are stiff enough to slow explicit methods but not enough to
stop them, and the explicit DOP853 remains the most accurate for
tight-tolerance checks (energy conservation).

The work done by the actuators, W(t) = ∫ u·omega dt, is integrated alongside
the state, so that E(t) − E(0) − W(t) measures the energy balance (zero up to
the integrator's error when there is no modal damping).

A simulation that blows up (torques in the wrong unit, a linear link spun
past its first frequency) stops as soon as the state passes the growth bound
(:class:`GrowthBound`): a wheel or joint rate above ``MAX_RATE_RAD_S``, or a
link's tip deflection larger than the link's length. Its status is then
``DIVERGED`` and its message says what grew, when, and to what.
"""

from __future__ import annotations

import enum
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
from scipy.integrate import solve_ivp

from madl.errors import InputError
from madl.io.timeseries import column_names, read_table
from madl.model.model import Model

__all__ = ["Integrator", "SimulationStatus", "SimulationResult", "TorqueTable", "GrowthBound", "MAX_RATE_RAD_S",
           "simulate"]

# A wheel or joint turning faster than this (about 95 000 rpm, some 50 times the no-load speed of the
# paper's motors) is a blow-up, not a motion: torques given in N·mm instead of N·m reach it in milliseconds.
MAX_RATE_RAD_S = 1e4


class Integrator(enum.Enum):
    """Forward-simulation integrators: solve_ivp's methods, and SUNDIALS CVODES through CasADi.

    CVODES (variable-order BDF with the exact Jacobian by AD) runs entirely in
    C: no Python call per step. It needs the torques as a :class:`TorqueTable`
    (a CasADi linear interpolant); measured on paper case 1 (1 mode per link,
    1.9 s) it replays a trajectory 11× faster than LSODA at the same tolerances.
    """

    RADAU = "Radau"
    BDF = "BDF"
    LSODA = "LSODA"
    DOP853 = "DOP853"
    CVODES = "cvodes"

    @property
    def uses_jacobian(self) -> bool:
        return self in (Integrator.RADAU, Integrator.BDF, Integrator.LSODA, Integrator.CVODES)


class SimulationStatus(enum.Enum):
    SUCCESS = "success"
    FAILED = "failed"  # the integrator stopped (too much work, NaN)
    DIVERGED = "diverged"  # the state passed the growth bound (GrowthBound)


@dataclass(frozen=True)
class GrowthBound:
    """When a simulated state has blown up: a rigid rate past ``MAX_RATE_RAD_S``, or a tip deflection past its link.

    ``ratio(x)`` is the largest of |omega_k| / MAX_RATE_RAD_S over the wheel
    and joint rates (when ``rates``) and |w_i(L_i)| / L_i over the links' tip
    deflections w_i(L_i) = Σ_j phi_ij(L_i)·q_ij; the state is past the bound
    when it is >= 1.
    """

    rate_index: np.ndarray  # x entries of the wheel and joint rates (empty: not bounded)
    rate_names: tuple[str, ...]
    links: tuple[tuple[int, np.ndarray, np.ndarray, float], ...]  # (link, x entries, tip shape values, length [m])

    @classmethod
    def of(cls, model: Model, payload: np.ndarray, *, rates: bool = True) -> "GrowthBound":
        lay = model.layout
        idx = np.arange(lay.nx)[lay.x_actuated_speeds] if rates else np.zeros(0, dtype=int)
        links = []
        for i, link in enumerate(model.params.links):
            sl = lay.q_link_flex(i)
            if sl.stop > sl.start:
                shape = np.asarray(model.basis(i, payload).shape(link.length), dtype=float)[:, 0]
                links.append((i, np.arange(lay.nx)[sl], shape, float(link.length)))
        return cls(idx, tuple(lay.x_names[k] for k in idx), tuple(links))

    def ratios(self, x: np.ndarray) -> np.ndarray:
        """(n_bounds, N) |quantity| / bound for states ``x`` (nx, N)."""
        x = np.asarray(x, dtype=float).reshape(np.shape(x)[0], -1)
        rows = [np.abs(x[self.rate_index]) / MAX_RATE_RAD_S] if self.rate_index.size else []
        rows += [np.abs(shape @ x[idx])[None, :] / length for _, idx, shape, length in self.links]
        return np.vstack(rows) if rows else np.zeros((0, x.shape[1]))

    def ratio(self, x: np.ndarray) -> float:
        """The largest ratio over the bounds for one state ``x`` (nx,) (NaN counts as past the bound)."""
        r = self.ratios(np.asarray(x, dtype=float)[:, None])
        if r.size == 0:
            return 0.0
        return float("inf") if not np.all(np.isfinite(r)) else float(np.max(r))

    def ratio_sx(self, x):
        """The same largest ratio as a CasADi expression of x (0 when nothing is bounded)."""
        import casadi as ca

        terms = [ca.fabs(x[int(k)]) / MAX_RATE_RAD_S for k in self.rate_index]
        terms += [ca.fabs(ca.dot(ca.DM(shape), x[[int(k) for k in idx]])) / length for _, idx, shape, length in self.links]
        return ca.mmax(ca.vertcat(*terms)) if terms else ca.DM(0.0)

    def describe(self, x: np.ndarray, t: float, when: str = "at") -> str:
        """What grew past its bound in state ``x`` (nx,) at (``when="by"``: by) time ``t``, for the message."""
        r = self.ratios(np.asarray(x, dtype=float)[:, None])[:, 0]
        r = np.where(np.isfinite(r), r, np.inf)
        k = int(np.argmax(r))
        x = np.asarray(x, dtype=float)
        if k < self.rate_index.size:
            value = x[self.rate_index[k]]
            return (f"diverged {when} t = {t:.4g} s: {self.rate_names[k]} reached {value:.3g} rad/s, past the bound of "
                    f"{MAX_RATE_RAD_S:g} rad/s on a wheel or joint rate (are the torques in N·m?)")
        i, idx, shape, length = self.links[k - self.rate_index.size]
        value = float(shape @ x[idx])
        return (f"diverged {when} t = {t:.4g} s: link {i + 1}'s tip deflection reached {value:.3g} m, more than the "
                f"link's length of {length:g} m (the bound on a deflection; a linear link spun past its first "
                "frequency grows without limit: use link_model = \"nonlinear\")")


@dataclass(frozen=True)
class TorqueTable:
    """Torques given at sample times, linearly interpolated in between.

    Attributes
    ----------
    t : (N,)
        Strictly increasing times [s].
    u : (nu, N)
        Torques [N·m] at those times.
    """

    t: np.ndarray
    u: np.ndarray

    def __post_init__(self):
        t = np.asarray(self.t, dtype=float)
        u = np.asarray(self.u, dtype=float)
        if t.ndim != 1 or t.size < 2:
            raise InputError(f"torque table: need at least two times, got shape {t.shape}")
        if u.ndim != 2 or u.shape[1] != t.size:
            raise InputError(f"torque table: u has shape {u.shape}, must be (nu, {t.size})")
        if np.any(np.diff(t) <= 0):
            raise InputError("torque table: column t must be strictly increasing")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(u))):
            raise InputError("torque table contains NaN or Inf")

    def __call__(self, t: float) -> np.ndarray:
        tt, uu = np.asarray(self.t, dtype=float), np.asarray(self.u, dtype=float)
        if t <= tt[0]:
            return uu[:, 0].copy()
        if t >= tt[-1]:
            return uu[:, -1].copy()
        k = int(np.searchsorted(tt, t, side="right")) - 1
        w = (t - tt[k]) / (tt[k + 1] - tt[k])
        return (1.0 - w) * uu[:, k] + w * uu[:, k + 1]

    @classmethod
    def from_csv(cls, path: str | Path, u_names: list[str]) -> "TorqueTable":
        """Read a CSV with a header ``t`` and one column per name in ``u_names``.

        Units: t in s, torques in N·m. Extra columns are an error (a typo in a
        name would otherwise silently give zero torque).
        """
        col = read_table(path, "torque table")
        wanted = ["t"] + list(u_names)
        missing = [name for name in wanted if name not in col]
        extra = [name for name in col if name not in wanted]
        if missing or extra:
            raise InputError(
                f"{path}: columns must be {', '.join(wanted)}"
                + (f"; missing {column_names(missing)}" if missing else "")
                + (f"; unknown {column_names(extra)}" if extra else "")
            )
        if col["t"].size < 2:
            raise InputError(f"{path}: need at least two rows of data")
        return cls(t=col["t"], u=np.vstack([col[name] for name in u_names]))


@dataclass(frozen=True)
class SimulationResult:
    """A forward simulation; time is on the last axis.

    Attributes
    ----------
    t : (N,)
        Output times [s].
    x : (nx, N)
        States.
    u : (nu, N)
        Applied torques [N·m].
    kinetic, potential, energy : (N,)
        T, V and E = T + V [J].
    work : (N,)
        Actuator work ∫ u·omega dt [J].
    constraint_residual : (N,)
        max_i |(A(q)·dq/dt)_i| [m/s], dq/dt by central differences of the
        integrator's dense output: how well the integrated path obeys the
        no-slip constraints (0 on a fixed base).
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    kinetic: np.ndarray
    potential: np.ndarray
    energy: np.ndarray
    work: np.ndarray
    constraint_residual: np.ndarray
    status: SimulationStatus
    message: str
    method: Integrator
    rtol: float
    atol: float
    n_rhs: int
    n_jac: int
    wall_time_s: float
    payload: np.ndarray
    x_names: list[str] = field(default_factory=list)
    u_names: list[str] = field(default_factory=list)

    @property
    def success(self) -> bool:
        return self.status is SimulationStatus.SUCCESS

    @property
    def energy_balance(self) -> np.ndarray:
        """E(t) − E(0) − W(t) [J]: zero for an exact, undamped simulation."""
        return self.energy - self.energy[0] - self.work


def simulate(
    model: Model,
    x0: np.ndarray,
    torques: Callable[[float], np.ndarray] | TorqueTable | None,
    t_final: float,
    *,
    payload: np.ndarray | None = None,
    method: Integrator = Integrator.LSODA,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    n_out: int = 401,
    t_eval: np.ndarray | None = None,
    compile: bool = False,
    diagnostics: bool = True,
) -> SimulationResult:
    """Integrate dx/dt = f(x, u(t), p) from ``x0`` over [0, t_final].

    Parameters
    ----------
    model
        The robot model.
    x0 : (nx,)
        Initial state.
    torques
        u(t) -> (nu,) [N·m], a :class:`TorqueTable`, or ``None`` for zero torque.
    t_final
        End time [s] (> 0).
    payload : (2,), optional
        [m_p, J_p]; the configured payload when omitted.
    method, rtol, atol
        Integrator and its tolerances.
    n_out, t_eval
        Output grid: ``t_eval`` if given, else ``n_out`` uniform times.
    compile
        Use compiled f and ∂f/∂x (:mod:`madl.codegen`; compiled once, cached on disk).
    diagnostics
        Compute the energies, the work and the no-slip residual (CVODES only: False leaves them NaN,
        for a replay that needs only the states).

    Returns
    -------
    SimulationResult
        ``status`` FAILED (with solve_ivp's message) if integration stopped early.
    """
    lay = model.layout
    x0 = np.asarray(x0, dtype=float)
    if x0.shape != (lay.nx,):
        raise InputError(f"x0 has shape {x0.shape}: must be ({lay.nx},)")
    if not np.all(np.isfinite(x0)):
        raise InputError("x0 contains NaN or Inf")
    if not (np.isfinite(t_final) and t_final > 0):
        raise InputError(f"t_final = {t_final} s: must be > 0")
    p = model.default_payload if payload is None else np.asarray(payload, dtype=float).ravel()
    if p.shape != (2,):
        raise InputError(f"payload = {p.tolist()}: must be [m_p (kg), J_p (kg·m²)]")
    p = model.payload_vector(p[0], p[1])
    theta = model.parameters(p)  # the Functions' parameters: the payload and its mode basis
    if torques is None:
        zero = np.zeros(lay.nu)

        def u_of_t(t):
            return zero

    else:
        u_of_t = torques
    u_test = np.asarray(u_of_t(0.0), dtype=float)
    if u_test.shape != (lay.nu,):
        raise InputError(f"torques(t) returns shape {u_test.shape}: must be ({lay.nu},)")
    if t_eval is None:
        t_eval = np.linspace(0.0, t_final, n_out)
    t_eval = np.asarray(t_eval, dtype=float)
    if t_eval.ndim != 1 or not np.all(np.isfinite(t_eval)) or t_eval.min() < 0 or t_eval.max() > t_final:
        raise InputError(f"t_eval: must be finite times within [0, {t_final}] s")

    if method is Integrator.CVODES:
        return _simulate_cvodes(model, x0, torques, t_final, p, theta, rtol, atol, t_eval, compile, diagnostics)
    if compile:
        from madl.codegen import native

        f_native, jac_native = native(model.functions.f), native(model.functions.jac_f)

        def f_fun(x, u, p):
            return f_native(x, u, p)[0]

        def jac_fun(x, u, p):
            return jac_native(x, u, p)
    else:
        f_fun, jac_fun = model.functions.f, model.functions.jac_f
    w_sl = lay.x_actuated_speeds

    def rhs(t, z):
        x = z[:-1]
        u = np.asarray(u_of_t(t), dtype=float)
        xdot = np.array(f_fun(x, u, theta)).ravel()
        return np.append(xdot, u @ x[w_sl])

    def jac(t, z):
        x = z[:-1]
        u = np.asarray(u_of_t(t), dtype=float)
        J = np.zeros((lay.nx + 1, lay.nx + 1))
        J[:-1, :-1] = np.array(jac_fun(x, u, theta)[0])
        J[-1, w_sl] = u
        return J

    growth = GrowthBound.of(model, p)
    if growth.ratio(x0) >= 1.0:
        raise InputError(f"x0 is past the growth bound already: {growth.describe(x0, 0.0).split(': ', 1)[1]}")

    def blown_up(t, z):  # a terminal event: > 0 while the state is within the growth bound
        return 1.0 - growth.ratio(z[:-1])

    blown_up.terminal = True
    start = time.perf_counter()
    kwargs = {"jac": jac} if method.uses_jacobian else {}
    sol = solve_ivp(
        rhs, (0.0, t_final), np.append(x0, 0.0), method=method.value, t_eval=t_eval,
        rtol=rtol, atol=atol, dense_output=True, events=blown_up, **kwargs,
    )
    wall = time.perf_counter() - start
    diverged = sol.status == 1
    ok = sol.status == 0 and np.all(np.isfinite(sol.y))
    t_out, y_out = sol.t, sol.y
    if diverged:  # the state where it passed the bound is the last output
        t_out, y_out = np.append(t_out, sol.t_events[0][0]), np.hstack([y_out, sol.y_events[0][0][:, None]])
    X = y_out[:-1]
    W = y_out[-1]
    U = np.stack([np.asarray(u_of_t(t), dtype=float) for t in t_out], axis=1) if t_out.size else np.zeros((lay.nu, 0))
    T, V = model.energy(X, p) if t_out.size else (np.zeros(0), np.zeros(0))
    T, V = np.atleast_1d(T), np.atleast_1d(V)
    resid = np.zeros(t_out.size)
    if not lay.fixed_base and t_out.size:
        h = 1e-5 * t_final  # fourth-order central difference of the dense output
        tc = np.clip(t_out, 2 * h, t_final - 2 * h)

        def qs(tt):
            return sol.sol(tt)[: lay.nq]

        dq = (qs(tc - 2 * h) - 8 * qs(tc - h) + 8 * qs(tc + h) - qs(tc + 2 * h)) / (12 * h)
        X_c = sol.sol(tc)[: lay.nq]
        resid = np.max(np.abs(model.constraint_residual(X_c, dq)), axis=0)
    if diverged:
        status, message = SimulationStatus.DIVERGED, growth.describe(sol.y_events[0][0][:-1], float(sol.t_events[0][0]))
    elif ok:
        status, message = SimulationStatus.SUCCESS, str(sol.message)
    else:
        status, message = SimulationStatus.FAILED, f"integration failed: {sol.message}"
    return SimulationResult(
        t=t_out, x=X, u=U, kinetic=T, potential=V, energy=T + V, work=W, constraint_residual=resid,
        status=status, message=message,
        method=method, rtol=rtol, atol=atol, n_rhs=int(sol.nfev), n_jac=int(sol.njev),
        wall_time_s=wall, payload=p, x_names=lay.x_names, u_names=lay.u_names,
    )


def _status(ok: bool, diverged: bool) -> SimulationStatus:
    if diverged:
        return SimulationStatus.DIVERGED
    return SimulationStatus.SUCCESS if ok else SimulationStatus.FAILED


def _simulate_cvodes(model: Model, x0, torques, t_final, p, theta, rtol, atol, t_eval, compile,
                     diagnostics=True) -> SimulationResult:
    """simulate() with SUNDIALS CVODES through CasADi; the torque table becomes a linear interpolant."""
    import casadi as ca

    lay = model.layout
    if torques is None:
        torques = TorqueTable(np.array([0.0, t_final]), np.zeros((lay.nu, 2)))
    if not isinstance(torques, TorqueTable):
        raise InputError("method cvodes: the torques must be a TorqueTable (times and values), not a Python function")
    tt, uu = np.asarray(torques.t, dtype=float), np.asarray(torques.u, dtype=float)
    if tt[0] > 0.0 or tt[-1] < t_final:  # hold the end values, as TorqueTable.__call__ does
        tt = np.concatenate([[min(0.0, tt[0]) - 1.0], tt, [max(t_final, tt[-1]) + 1.0]])
        uu = np.hstack([uu[:, :1], uu, uu[:, -1:]])
    if compile:
        from madl.codegen import compiled_with_jacobian

        f = compiled_with_jacobian(model.functions.f)
    else:
        f = model.functions.f
    x = ca.MX.sym("x", lay.nx)
    tau = ca.MX.sym("tau")
    work = ca.MX.sym("work")
    u = ca.interpolant("torques", "linear", [tt], uu.ravel(order="F"))(tau)
    xdot = f(x, u, ca.DM(theta))
    omega = x[lay.x_actuated_speeds]
    # past the growth bound the state freezes (dx/dt = 0, exactly the same ODE below it), so a blow-up costs
    # CVODES a few steps instead of millions; the outputs then show it (GrowthBound.ratio >= 1)
    growth = GrowthBound.of(model, p)
    frozen = growth.ratio_sx(x) >= 1.0
    dae = {"x": ca.vertcat(x, tau, work),
           "ode": ca.vertcat(ca.if_else(frozen, ca.DM.zeros(lay.nx), xdot), 1.0,
                             ca.if_else(frozen, 0.0, ca.dot(u, omega)))}
    grid = t_eval[t_eval > 0.0]
    start = time.perf_counter()
    ok, diverged, message, xs, stats = True, False, "CVODES reached t_final", np.zeros((lay.nx + 2, 0)), {}
    if grid.size:
        try:
            integ = ca.integrator("replay", "cvodes", dae, 0.0, grid,
                                  {"reltol": rtol, "abstol": atol, "max_num_steps": 10_000_000})
            xs = np.array(integ(x0=np.concatenate([x0, [0.0, 0.0]]))["xf"]).reshape(lay.nx + 2, grid.size)
            stats = integ.stats()
        except RuntimeError as exc:  # CVODES stopped (too much work, repeated error test failures)
            ok, message = False, f"integration failed: CVODES: {str(exc).splitlines()[-1]}"
    wall = time.perf_counter() - start
    if not ok:
        X = np.zeros((lay.nx, 0))
        t_out = np.zeros(0)
        W = np.zeros(0)
    else:
        head = t_eval.size - grid.size
        X = np.hstack([np.repeat(x0[:, None], head, axis=1), xs[: lay.nx]])
        W = np.concatenate([np.zeros(head), xs[-1]])
        t_out = t_eval
        ok = bool(np.all(np.isfinite(X)))
        message = message if ok else "integration failed: CVODES returned NaN or Inf"
        past = np.flatnonzero(np.max(growth.ratios(X), axis=0, initial=0.0) >= 1.0) if ok else []
        if len(past):  # frozen at the bound: keep the samples before it and the first one past it
            k = int(past[0])
            diverged, message = True, growth.describe(X[:, k], float(t_out[k]), "by")  # the first output past it
            X, W, t_out = X[:, : k + 1], W[: k + 1], t_out[: k + 1]
    if not diagnostics:
        nan = np.full(t_out.size, np.nan)
        return SimulationResult(
            t=t_out, x=X, u=np.full((lay.nu, t_out.size), np.nan), kinetic=nan, potential=nan, energy=nan, work=W,
            constraint_residual=nan, status=_status(ok, diverged),
            message=message, method=Integrator.CVODES, rtol=rtol, atol=atol, n_rhs=int(stats.get("nfevals", 0)),
            n_jac=int(stats.get("nlinsetups", 0)), wall_time_s=wall, payload=p, x_names=lay.x_names,
            u_names=lay.u_names,
        )
    U = np.stack([torques(t) for t in t_out], axis=1) if t_out.size else np.zeros((lay.nu, 0))
    T, V = model.energy(X, p) if t_out.size else (np.zeros(0), np.zeros(0))
    T, V = np.atleast_1d(T), np.atleast_1d(V)
    resid = np.zeros(t_out.size)
    if not lay.fixed_base and t_out.size:
        # dq/dt from the ODE at the output points (no dense output to difference)
        qdot = np.atleast_2d(model.f(X, U, p))[: lay.nq] if t_out.size > 1 else model.f(X[:, 0], U[:, 0], p)[: lay.nq, None]
        resid = np.max(np.abs(model.constraint_residual(X[: lay.nq], qdot)), axis=0)
    return SimulationResult(
        t=t_out, x=X, u=U, kinetic=T, potential=V, energy=T + V, work=W, constraint_residual=resid,
        status=_status(ok, diverged), message=message,
        method=Integrator.CVODES, rtol=rtol, atol=atol, n_rhs=int(stats.get("nfevals", 0)),
        n_jac=int(stats.get("nlinsetups", 0)), wall_time_s=wall, payload=p, x_names=lay.x_names, u_names=lay.u_names,
    )
