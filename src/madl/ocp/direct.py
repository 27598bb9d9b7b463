"""Direct collocation with CasADi and IPOPT.

Two transcriptions (Betts, *Practical Methods for Optimal Control and
Estimation Using Nonlinear Programming*, 2nd ed., SIAM 2010, section 4.6):

* **trapezoidal** — x_{k+1} − x_k = h/2·(f_k + f_{k+1}), cost by the trapezoid
  rule; second order, cheap; used for the coarse solve that seeds the
  indirect method's costates.
* **Hermite–Simpson** (separated form, default) — a midpoint state and control
  per interval, x_m = (x_k + x_{k+1})/2 + h/8·(f_k − f_{k+1}) and
  x_{k+1} − x_k = h/6·(f_k + 4 f_m + f_{k+1}), cost by Simpson's rule; fourth
  order, the same order as solve_bvp's Lobatto IIIA collocation.

The motor envelopes are hard path constraints at every collocation point,
linear in (u, ω): −K1 <= u + K2·ω <= K1 (eq. 3.6). f is evaluated over all
points in one mapped call; the NLP functions (with IPOPT's exact Hessian) can
use f compiled once with its derivatives (:mod:`madl.codegen`); the library
does not depend on the mesh, so one compile serves every mesh size.

Costate estimate: with the defect written as x_{k+1} − x_k − (quadrature), the
multiplier λ_k of interval k's (Simpson) defect approximates −ψ(t_{k+½}) (the
cost is integrated, so no 1/h factor). This is what seeds the indirect solver.
"""

from __future__ import annotations

import enum
import time
from dataclasses import dataclass
from typing import Callable

import casadi as ca
import numpy as np

from madl.codegen import compiled_with_derivatives
from madl.errors import ConvergenceError, InputError
from madl.ocp.avoidance import AvoidMethod, clearance_function
from madl.ocp.mesh import highest_frequency, intervals_for

# ω_max·h per interval: 0.25 keeps the replayed terminal miss of the fastest mode
# below epsilon = 1e-4 (measured, docs/optimal-control.md); 0.5 gets the cost but not the phase
DIRECT_PHASE_PER_INTERVAL = 0.25
from madl.ocp.problem import OcpSpec
from madl.ocp.method import Method
from madl.ocp.result import RawSolution, SolveStatus, Trajectory
from madl.ocp.verdict import finish

__all__ = ["Scheme", "DirectOptions", "solve_direct", "initial_guess"]


class Scheme(enum.Enum):
    TRAPEZOIDAL = "trapezoidal"
    HERMITE_SIMPSON = "hermite-simpson"


@dataclass(frozen=True)
class DirectOptions:
    """Options of :func:`solve_direct`.

    Attributes
    ----------
    scheme
        Transcription.
    intervals
        Mesh intervals; None sizes the mesh from the highest rest frequency
        (ω_max·h <= ``phase_per_interval``, 0.25 by default).
    tol
        IPOPT's tolerance.
    compile
        Use the model's f compiled with its derivatives (cached on disk).
    ipopt
        Further IPOPT options as (name, value) pairs, e.g. (("mu_init", 1e-4),).
    seed_without_obstacles
        With hard clearance constraints (``avoidance.method = constraint``) and
        no guess, first solve the same problem without the obstacles and start
        from that. The default straight-line start can cross an obstacle, and
        IPOPT then ends "locally infeasible" (measured: the three-link example
        with a post at (1.0, 0.86) m, bounds imposed), while from the
        obstacle-free optimum it converges in ~30 iterations. The result's
        message says so.
    """

    scheme: Scheme = Scheme.HERMITE_SIMPSON
    intervals: int | None = None
    phase_per_interval: float = DIRECT_PHASE_PER_INTERVAL
    tol: float = 1e-8
    max_iter: int = 1000
    compile: bool = True
    print_level: int = 0
    replay: bool = True
    ipopt: tuple = ()
    seed_without_obstacles: bool = True

    def __post_init__(self):
        for pair in self.ipopt:
            if not (isinstance(pair, tuple) and len(pair) == 2 and isinstance(pair[0], str)):
                raise InputError(f"DirectOptions.ipopt = {self.ipopt!r}: must be (name, value) pairs")
        _check_options(self, ("intervals", self.intervals, 1), ("phase_per_interval", self.phase_per_interval, 0),
                       ("tol", self.tol, 0), ("max_iter", self.max_iter, 1))


def _check_options(options, *fields) -> None:
    """Each (name, value, lower) must be None or finite and above ``lower`` (>= for ints)."""
    for name, value, lower in fields:
        if value is None:
            continue
        ok = np.isfinite(value) and (value >= lower if isinstance(value, (int, np.integer)) else value > lower)
        if not ok:
            rule = f">= {lower}" if isinstance(value, (int, np.integer)) else f"> {lower}"
            raise InputError(f"{type(options).__name__}.{name} = {value}: must be {rule}")


def _points(scheme: Scheme, tf: float, n: int) -> np.ndarray:
    """Collocation times: nodes, with midpoints interleaved for Hermite–Simpson."""
    return np.linspace(0.0, tf, (2 * n if scheme is Scheme.HERMITE_SIMPSON else n) + 1)


def initial_guess(spec: OcpSpec, t: np.ndarray, guess: Trajectory | None = None) -> tuple[np.ndarray, np.ndarray]:
    """States (nx, N) and torques (nu, N) at times ``t``.

    From ``guess`` (interpolated per row) or, without one, a smooth rest-to-rest
    blend of start and goal (quintic in time; rates of the actuated coordinates
    consistent with it; flexible coordinates and torques zero).
    """
    lay = spec.layout
    if guess is not None:
        tg = guess.t * (spec.tf / guess.tf)
        x = np.vstack([np.interp(t, tg, row) for row in guess.x])
        u = np.vstack([np.interp(t, tg, row) for row in guess.u])
        if x.shape[0] != lay.nx:
            raise ConvergenceError(f"guess has {x.shape[0]} states, this model has {lay.nx}")
        return x, u
    s = t / spec.tf
    sigma = 10 * s**3 - 15 * s**4 + 6 * s**5
    dsigma = (30 * s**2 - 60 * s**3 + 30 * s**4) / spec.tf
    x0, xg = spec.x0, spec.terminal.x_goal
    x = x0[:, None] + (xg - x0)[:, None] * sigma[None, :]
    x[lay.q_flex] = 0.0
    x[lay.nq :] = 0.0
    qa = slice(lay.q_wheels.start, lay.q_joints.stop)  # the coordinates matching v's actuated part
    x[lay.x_actuated_speeds] = (xg - x0)[qa, None] * dsigma[None, :]
    return x, np.zeros((lay.nu, t.size))


_TRANSCRIPTIONS: dict = {}  # the last two NLPs built, keyed by everything they depend on


class _Transcription:
    """The NLP of one spec, scheme and mesh (built once, solved many times)."""

    def __init__(self, spec: OcpSpec, options: DirectOptions, n: int, payload_range: tuple[float, float] | None = None,
                 effort_weight: float = 0.0):
        lay = spec.layout
        self.spec, self.options, self.n = spec, options, n
        hs = options.scheme is Scheme.HERMITE_SIMPSON
        self.t = _points(options.scheme, spec.tf, n)
        m = self.t.size
        h = spec.tf / n
        X = ca.MX.sym("X", lay.nx, m)
        U = ca.MX.sym("U", lay.nu, m)
        p = ca.MX.sym("p", 2)
        self.payload_free = payload_range is not None
        if self.payload_free:  # m_p becomes a decision variable; p[1] (J_p) stays a parameter
            m_p = ca.MX.sym("m_p")
            p_model = ca.vertcat(m_p, p[1])
        else:
            p_model = p
        f = spec.model.functions.f
        self.compile_time_s = 0.0
        if options.compile:
            start = time.perf_counter()
            f = compiled_with_derivatives(f)
            self.compile_time_s = time.perf_counter() - start
        F = f.map(m)(X, U, ca.repmat(p_model, 1, m))
        xs, us = ca.SX.sym("x", lay.nx), ca.SX.sym("u", lay.nu)
        Lfun = ca.Function("L", [xs, us], [spec.running_cost_sx(xs, us)])
        Lall = Lfun.map(m)(X, U)
        if hs:
            k, mid, k1 = slice(0, m - 1, 2), slice(1, m, 2), slice(2, m, 2)
            d_mid = X[:, mid] - 0.5 * (X[:, k] + X[:, k1]) - h / 8 * (F[:, k] - F[:, k1])
            d_simpson = X[:, k1] - X[:, k] - h / 6 * (F[:, k] + 4 * F[:, mid] + F[:, k1])
            weights = np.zeros(m)
            weights[0:-1:2] += h / 6
            weights[2::2] += h / 6
            weights[1::2] += 4 * h / 6
            defects = [ca.vec(d_mid), ca.vec(d_simpson)]
            self.defect_sizes = [lay.nx * n, lay.nx * n]
        else:
            d = X[:, 1:] - X[:, :-1] - h / 2 * (F[:, 1:] + F[:, :-1])
            weights = np.full(m, h)
            weights[[0, -1]] = h / 2
            defects = [ca.vec(d)]
            self.defect_sizes = [lay.nx * n]
        J = ca.dot(Lall, ca.DM(weights).T)
        if self.payload_free:
            # maximise m_p; a small effort term makes the torques unique (the maximum itself is
            # then polished by a fixed-payload solve, see madl.payload.feasible)
            J = -m_p + effort_weight * J
        groups = [("dynamics defects", sum(self.defect_sizes))]
        g = list(defects)
        phi = spec.functions()["Phi"](X[:, -1])
        g.append(phi)
        groups.append(("terminal", phi.shape[0]))
        self.bounded = spec.impose_bounds and spec.bounds is not None
        if self.bounded:
            K2 = ca.DM(spec.bounds.slope)
            omega = X[lay.x_actuated_speeds, :]
            g.append(ca.vec(U + ca.repmat(K2, 1, m) * omega))
            groups.append(("motor bounds", lay.nu * m))
        self.n_clearance = 0
        if spec.avoidance is not None and spec.avoidance.method is AvoidMethod.CONSTRAINT:
            cfun, self.clearance_labels = clearance_function(spec.model, spec.avoidance)
            self.n_clearance = cfun.size1_out(0)
            g.append(ca.vec(cfun.map(m)(X[: lay.nq, :])))  # clearance >= margin at every collocation point
            groups.append(("clearance", self.n_clearance * m))
        self.groups = groups
        self.weights = weights
        w = ca.vertcat(ca.vec(X), ca.vec(U), *([m_p] if self.payload_free else []))
        nlp = {"x": w, "p": p, "f": J, "g": ca.vertcat(*g)}
        ipopt = {
            "ipopt.tol": options.tol,
            "ipopt.max_iter": options.max_iter,
            "ipopt.print_level": options.print_level,
            "ipopt.sb": "yes",
            "print_time": False,
            "ipopt.linear_solver": "mumps",
            **{f"ipopt.{name}": value for name, value in options.ipopt},
        }
        self.solver = ca.nlpsol("direct", "ipopt", nlp, ipopt)
        # bounds of w and g
        nw = w.shape[0]
        lbx, ubx = -np.inf * np.ones(nw), np.inf * np.ones(nw)
        lbx[: lay.nx], ubx[: lay.nx] = spec.x0, spec.x0  # x at t = 0 fixed
        if self.payload_free:
            lbx[-1], ubx[-1] = payload_range
        lbg = [np.zeros(sum(self.defect_sizes)), np.zeros(phi.shape[0])]
        ubg = [np.zeros(sum(self.defect_sizes)), np.zeros(phi.shape[0])]
        if self.bounded:
            K1 = np.tile(spec.bounds.stall_torque, m)
            lbg.append(-K1)
            ubg.append(K1)
        if self.n_clearance:
            lbg.append(np.full(self.n_clearance * m, spec.avoidance.margin))
            ubg.append(np.full(self.n_clearance * m, np.inf))
        self.lbx, self.ubx = lbx, ubx
        self.lbg, self.ubg = np.concatenate(lbg), np.concatenate(ubg)
        self.m = m


def solve_direct(
    spec: OcpSpec,
    options: DirectOptions | None = None,
    *,
    guess: Trajectory | None = None,
    raise_on_failure: bool = True,
    progress: Callable[[str], None] | None = None,
    payload_range: tuple[float, float] | None = None,
    effort_weight: float = 1e-3,
) -> Trajectory:
    """Solve the spec by direct collocation.

    Parameters
    ----------
    spec
        The problem.
    options
        Scheme, mesh, tolerances.
    guess
        An earlier trajectory to start from (any mesh; interpolated), else a
        smooth rest-to-rest blend of start and goal.
    raise_on_failure
        Raise :class:`ConvergenceError` (carrying the result) instead of
        returning a failed Trajectory.
    progress
        Called with a one-line description of each stage (for a live display).
    payload_range
        (min, max) [kg]: make m_p a decision variable and *maximise* it, with
        ``effort_weight``·J added to make the torques unique (the feasible
        MADL, :mod:`madl.payload.feasible`). The result carries the m_p found.

    Returns
    -------
    Trajectory
        Replayed; ``status`` tells whether IPOPT converged, the constraints
        are infeasible, or the replay missed the goal.
    """
    options = options or DirectOptions()
    seed = None
    seeding = (guess is None and spec.avoidance is not None and not spec.potential_active and payload_range is None
               and options.seed_without_obstacles)
    if seeding:
        (progress or (lambda text: None))("seeding: the same problem without the obstacles")
        seed = solve_direct(spec.with_avoidance(None), options, progress=progress, raise_on_failure=False)
        if seed.status in (SolveStatus.NOT_CONVERGED, SolveStatus.INFEASIBLE):
            seed = None  # nothing to start from: the default start, and the message says so
        guess = seed
    lay = spec.layout
    omega_max = highest_frequency(spec.model, [spec.x0, spec.terminal.x_goal], spec.payload)
    if guess is not None and guess.x.shape[0] == spec.layout.nx and np.isfinite(guess.omega_max_path):
        # the arm stiffens as it folds (case 1: 281 -> 365 rad/s): size the mesh for the guess's path too
        omega_max = max(omega_max, float(guess.omega_max_path))
    # at least 100 intervals: slow (rigid) dynamics still need a replay-accurate control interpolant
    n = options.intervals or intervals_for(spec.tf, omega_max, phase_per_interval=options.phase_per_interval, minimum=100)
    key = (id(spec.model), spec.tf, spec.impose_bounds, spec.x0.tobytes(), spec.terminal.x_goal.tobytes(),
           spec.terminal.fixed.tobytes(), None if spec.terminal.tip_goal is None else spec.terminal.tip_goal.tobytes(),
           spec.weights.R.tobytes(), spec.weights.Wp.tobytes(), spec.weights.Wv.tobytes(), spec.avoidance, options.scheme,
           options.tol, options.max_iter, options.compile, options.print_level, options.ipopt, n, payload_range,
           effort_weight)
    say = progress or (lambda text: None)
    tr = _TRANSCRIPTIONS.get(key)
    if tr is None:
        say(f"building the NLP ({options.scheme.value}, {n} intervals)")
        tr = _Transcription(spec, options, n, payload_range, effort_weight)
        # keep two NLPs per process (they are large): a constrained solve and its obstacle-free seed
        while len(_TRANSCRIPTIONS) >= 2:
            _TRANSCRIPTIONS.pop(next(iter(_TRANSCRIPTIONS)))
        _TRANSCRIPTIONS[key] = tr
    start = time.perf_counter()
    x_init, u_init = initial_guess(spec, tr.t, guess)
    w0 = np.concatenate([x_init.ravel(order="F"), u_init.ravel(order="F")])
    if tr.payload_free:
        w0 = np.append(w0, np.clip(spec.payload[0], *payload_range))
    say(f"IPOPT on {n} {options.scheme.value} intervals")
    sol = tr.solver(x0=w0, p=spec.payload, lbx=tr.lbx, ubx=tr.ubx, lbg=tr.lbg, ubg=tr.ubg)
    stats = tr.solver.stats()
    wall = time.perf_counter() - start
    w = np.array(sol["x"]).ravel()
    g = np.array(sol["g"]).ravel()
    lam_g = np.array(sol["lam_g"]).ravel()
    X = w[: lay.nx * tr.m].reshape(lay.nx, tr.m, order="F")
    U = w[lay.nx * tr.m : (lay.nx + lay.nu) * tr.m].reshape(lay.nu, tr.m, order="F")
    if tr.payload_free:
        spec = spec.with_payload(float(w[-1]), float(spec.payload[1]))
    nd = sum(tr.defect_sizes)
    # costate estimate from the (last) defect block's multipliers, at interval midpoints
    lam_blk = -lam_g[nd - tr.defect_sizes[-1] : nd].reshape(lay.nx, tr.n, order="F")
    t_mid = (np.arange(tr.n) + 0.5) * spec.tf / tr.n
    lam = np.vstack([np.interp(tr.t, t_mid, row) for row in lam_blk])
    violations = _violations(tr, spec, g)
    collocation = float(np.max(np.abs(g[:nd]))) if nd else 0.0
    status_text = stats.get("return_status", "unknown")
    converged = bool(stats.get("success", False))
    if converged:
        message = f"IPOPT: {status_text} in {stats.get('iter_count', 0)} iterations"
        failed_status = SolveStatus.NOT_CONVERGED
    else:
        worst = "; ".join(f"{name} violated by {v:.3g}{where}" for name, v, where in violations[:3] if v > 1e-6)
        message = f"IPOPT: {status_text}" + (f"; largest violations: {worst}" if worst else "")
        failed_status = SolveStatus.INFEASIBLE if "nfeasible" in status_text else SolveStatus.NOT_CONVERGED
    if seed is not None:
        message += f"; seeded from the solution without the obstacles (J = {seed.cost:.6g})"
        wall += seed.solve_time_s
    elif seeding:
        message += "; the solve without the obstacles failed, so it started from the default guess"
    raw = RawSolution(
        method=Method.DIRECT,
        scheme=options.scheme.value,
        t=tr.t.copy(),
        x=X,
        u=U,
        lam=lam,
        cost=float(sol["f"]) if not tr.payload_free else (float(sol["f"]) + float(w[-1])) / effort_weight,
        collocation_residual=collocation,
        converged=converged,
        failure=failed_status,
        message=message,
        iterations=int(stats.get("iter_count", 0)),
        solve_time_s=wall,
        mesh_intervals=tr.n,
        omega_max=omega_max,
        solver_stats={
            "return_status": status_text,
            "compile_time_s": tr.compile_time_s,
            "nlp_variables": int(w.size),
            "nlp_constraints": int(g.size),
            "violations": [{"group": a, "value": b, "where": c} for a, b, c in violations],
            "quadrature_weights": tr.weights,
        },
        replay_torques=_dense_control(options.scheme, tr.t, U),
    )
    traj = finish(spec, raw, do_replay=options.replay, compile=options.compile)
    if raise_on_failure and not traj.success:
        raise ConvergenceError(f"direct solve failed: {traj.message}", traj)
    return traj


def _dense_control(scheme: Scheme, t: np.ndarray, U: np.ndarray, per_interval: int = 8):
    """The transcription's own control between points: quadratic through u_k, u_m, u_k+1
    for Hermite–Simpson (Betts 2010, section 4.6.6), linear for trapezoidal."""
    if scheme is Scheme.TRAPEZOIDAL:
        return t, U
    n = (t.size - 1) // 2
    s = np.linspace(0.0, 1.0, per_interval + 1)[:-1]
    uk, um, uk1 = U[:, 0:-1:2], U[:, 1::2], U[:, 2::2]
    l0, lm, l1 = 2 * (s - 0.5) * (s - 1), -4 * s * (s - 1), 2 * s * (s - 0.5)  # Lagrange basis on 0, ½, 1
    dense = uk[:, :, None] * l0 + um[:, :, None] * lm + uk1[:, :, None] * l1
    td = (t[0:-1:2][:, None] + (t[2::2] - t[0:-1:2])[:, None] * s[None, :]).ravel()
    ud = dense.reshape(U.shape[0], n * per_interval)
    return np.append(td, t[-1]), np.hstack([ud, U[:, -1:]])


def _violations(tr: _Transcription, spec: OcpSpec, g: np.ndarray) -> list[tuple[str, float, str]]:
    """Largest violation per named constraint group, worst first."""
    out = []
    lay = spec.layout
    offset = 0
    nd = sum(tr.defect_sizes)
    if nd:
        d = np.abs(g[:nd])
        k = int(np.argmax(d))
        out.append(("dynamics defects", float(d[k]), f" ({lay.x_names[k % lay.nx]})"))
    offset = nd
    n_term = spec.terminal.n_conditions
    e = g[offset : offset + n_term]
    names = spec.terminal_names()
    for name, value in zip(names, e):
        out.append((f"terminal {name}", float(abs(value)), ""))
    offset += n_term
    if tr.bounded:
        c = g[offset : offset + lay.nu * tr.m].reshape(tr.m, lay.nu).T  # rows: actuators
        excess = np.abs(c) - spec.bounds.stall_torque[:, None]
        for i, name in enumerate(lay.u_names):
            k = int(np.argmax(excess[i]))
            out.append((f"motor bound {name}", float(max(excess[i, k], 0.0)), f" at t = {tr.t[k]:.3f} s"))
        offset += lay.nu * tr.m
    if tr.n_clearance:
        c = g[offset : offset + tr.n_clearance * tr.m].reshape(tr.m, tr.n_clearance).T
        short = spec.avoidance.margin - c
        r, k = np.unravel_index(int(np.argmax(short)), short.shape)
        out.append((f"clearance of {tr.clearance_labels[r]}", float(max(short[r, k], 0.0)), f" at t = {tr.t[k]:.3f} s"))
    out.sort(key=lambda item: -item[1])
    return out
