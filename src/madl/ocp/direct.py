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

The dynamics are imposed in *implicit* form by default: the accelerations a
(nv per point) are decision variables beside x and u, the defects use
ẋ = [B(q)·v; a], and the reduced equations of motion M_r(q)·a = h(x) + S·u
are constraints at every point (:attr:`Dynamics.IMPLICIT`). Nothing is then
inverted symbolically, and IPOPT's exact Hessian needs only second
derivatives of the compact virtual-power form of the Lagrangian
(:mod:`madl.model.dynamics`), not of f = M_r⁻¹(…). ``Dynamics.EXPLICIT``
collocates f itself (the mass-matrix inverse written out), as a cross-check.

The motor envelopes are hard path constraints at every collocation point,
linear in (u, ω): −K1 <= u + K2·ω <= K1 (eq. 3.6). The dynamics are
evaluated over all points in one mapped call of a Function compiled once with
its derivatives (:mod:`madl.codegen`); the library does not depend on the
mesh or the payload, so one compile serves every mesh size and payload.

The objective is J (eq. 3.1) at the spec's payload, or, for a spec with
:class:`~madl.ocp.problem.MaxPayload`, −m_p + effort_weight·J with m_p a
decision variable (the feasible MADL). The mode basis is then the one of the
spec's payload, held fixed in the NLP (:func:`madl.payload.feasible.max_feasible_payload`
iterates the NLP until the basis and the payload found agree).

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

__all__ = ["Scheme", "Dynamics", "DirectOptions", "solve_direct", "initial_guess", "direct_intervals", "direct_memory_gb"]


class Scheme(enum.Enum):
    TRAPEZOIDAL = "trapezoidal"
    HERMITE_SIMPSON = "hermite-simpson"


class Dynamics(enum.Enum):
    """How the transcription imposes the equations of motion."""

    AUTO = "auto"  # explicit for rigid links, implicit for flexible ones (see DirectOptions.dynamics)
    IMPLICIT = "implicit"  # accelerations as variables, M_r(q)·a = h + S·u as constraints
    EXPLICIT = "explicit"  # ẋ = f(x, u) with the mass-matrix inverse written out

    def resolve(self, model) -> "Dynamics":
        if self is Dynamics.AUTO:
            return Dynamics.IMPLICIT if model.layout.n_flex else Dynamics.EXPLICIT
        return self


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
    dynamics
        Implicit (accelerations as variables) or explicit (f) equations of motion. AUTO (the default)
        takes the explicit form for rigid links and the implicit one for flexible links. The two are
        the same discrete problem, but IPOPT's path differs. With flexible links the explicit f and
        its Hessian are what made the solves slow (the mass matrix inverted symbolically); with rigid
        links they are small, and the explicit form, measured from the same starts, reached the
        better optimum: rigid case 1, feasible NLP from the unbounded optimum, 24.30 kg (explicit)
        against 21.27 kg (implicit), both local maxima; the three-link arm around a post, J = 14.69
        (explicit) against a J = 153 detour whose replay misses the goal (implicit).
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
    dynamics: Dynamics = Dynamics.AUTO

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
    """The NLP of one spec, scheme and mesh (built once, solved for many payloads and guesses)."""

    def __init__(self, spec: OcpSpec, options: DirectOptions, n: int):
        lay = spec.layout
        model = spec.model
        self.spec, self.options, self.n = spec, options, n
        hs = options.scheme is Scheme.HERMITE_SIMPSON
        self.dynamics = options.dynamics.resolve(model)
        implicit = self.dynamics is Dynamics.IMPLICIT
        self.implicit = implicit
        self.t = _points(options.scheme, spec.tf, n)
        m = self.t.size
        h = spec.tf / n
        X = ca.MX.sym("X", lay.nx, m)
        U = ca.MX.sym("U", lay.nu, m)
        A = ca.MX.sym("A", lay.nv, m) if implicit else None
        p = ca.MX.sym("p", model.parameter_layout.n_p)
        objective = spec.max_payload
        self.payload_free = objective is not None
        if self.payload_free:
            # m_p becomes a decision variable; J_p and the basis numbers stay parameters (the basis of the
            # spec's payload, which max_feasible_payload brings to the payload found)
            m_p = ca.MX.sym("m_p")
            p_model = ca.vertcat(m_p, p[1:])
        else:
            p_model = p
        P = ca.repmat(p_model, 1, m)
        self.compile_time_s = 0.0
        start = time.perf_counter()
        if implicit:
            lag = model.lagrangian
            xs, as_ = lag.x, ca.SX.sym("a", lay.nv)
            rates = ca.Function("rates", [xs, as_], [ca.vertcat(lag.qd, as_)])  # ẋ = [B(q) v; a]
            residual = model.functions.residual  # M_r a − h − S u, the compact form
            if options.compile:
                residual = compiled_with_derivatives(residual)
            F = rates.map(m)(X, A)
            R = residual.map(m)(X, A, U, P)
        else:
            f = compiled_with_derivatives(model.functions.f) if options.compile else model.functions.f
            F = f.map(m)(X, U, P)
        self.compile_time_s = time.perf_counter() - start
        xs, us = ca.SX.sym("x", lay.nx), ca.SX.sym("u", lay.nu)
        ps = ca.SX.sym("p", model.parameter_layout.n_p)
        Lfun = ca.Function("running_cost", [xs, us, ps], [spec.running_cost_sx(xs, us, ps)])
        Lall = Lfun.map(m)(X, U, P)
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
            J = -m_p + objective.effort_weight * J
        g = list(defects)
        self.n_eom = lay.nv * m if implicit else 0
        if implicit:
            g.append(ca.vec(R))  # the equations of motion at every point
        phi = spec.functions()["Phi"](X[:, -1], p_model)
        g.append(phi)
        self.bounded = spec.impose_bounds and spec.bounds is not None
        if self.bounded:
            K2 = ca.DM(spec.bounds.slope)
            omega = X[lay.x_actuated_speeds, :]
            g.append(ca.vec(U + ca.repmat(K2, 1, m) * omega))
        self.n_clearance = 0
        if spec.avoidance is not None and spec.avoidance.method is AvoidMethod.CONSTRAINT:
            cfun, self.clearance_labels = clearance_function(model, spec.avoidance)
            self.n_clearance = cfun.size1_out(0)
            g.append(ca.vec(cfun.map(m)(X[: lay.nq, :], P)))  # clearance >= margin at every point
        self.weights = weights
        w = ca.vertcat(ca.vec(X), ca.vec(U), *([ca.vec(A)] if implicit else []), *([m_p] if self.payload_free else []))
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
            lbx[-1], ubx[-1] = objective.m_min, objective.m_max
        n_eq = sum(self.defect_sizes) + self.n_eom + phi.shape[0]
        lbg, ubg = [np.zeros(n_eq)], [np.zeros(n_eq)]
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

    def start(self, spec: OcpSpec, guess: Trajectory | None) -> np.ndarray:
        """The NLP's starting point: the guess (or the straight-line blend), with its accelerations."""
        lay = spec.layout
        x, u = initial_guess(spec, self.t, guess)
        parts = [x.ravel(order="F"), u.ravel(order="F")]
        if self.implicit:
            a = np.asarray(spec.model.f(x, u, spec.payload))[lay.nq :]  # consistent with the dynamics
            parts.append(a.ravel(order="F"))
        if self.payload_free:
            mp = spec.max_payload
            parts.append(np.array([np.clip(spec.payload[0], mp.m_min, mp.m_max)]))
        return np.concatenate(parts)


def _mesh_frequency(spec: OcpSpec, guess: Trajectory | None) -> float:
    omega_max = highest_frequency(spec.model, [spec.x0, spec.terminal.x_goal], spec.payload)
    if guess is not None and guess.x.shape[0] == spec.layout.nx and np.isfinite(guess.omega_max_path):
        # the arm stiffens as it folds (case 1: 281 -> 365 rad/s): size the mesh for the guess's path too
        omega_max = max(omega_max, float(guess.omega_max_path))
    return omega_max


def direct_intervals(spec: OcpSpec, options: DirectOptions, guess: Trajectory | None = None,
                     omega_max: float | None = None) -> int:
    """The mesh :func:`solve_direct` transcribes ``spec`` on: ``options.intervals``, or sized from the frequencies."""
    if options.intervals:
        return options.intervals
    omega_max = _mesh_frequency(spec, guess) if omega_max is None else omega_max
    # at least 100 intervals: slow (rigid) dynamics still need a replay-accurate control interpolant
    return intervals_for(spec.tf, omega_max, phase_per_interval=options.phase_per_interval, minimum=100)


# Peak resident memory of a direct solve (NLP built, IPOPT with MUMPS iterating), measured on paper case 1 with
# one mode per link (nx = 15, nu = 4, Hermite–Simpson, implicit dynamics): 0.63 GB on 800 intervals, 1.23 GB on
# 1746 and 2.02 GB on 3000, i.e. 0.15 GB + 1.75 kB per interval and per (nx + nu)²; with two modes per link
# (7,997 intervals) that rule gives 7.6 GB, where the other-extremal route of a search was seen at 10.1 GB.
_DIRECT_GB_BASE, _DIRECT_GB_PER_ENTRY = 0.15, 1.75e-6


def direct_memory_gb(spec: OcpSpec, options: DirectOptions, guess: Trajectory | None = None) -> float:
    """An estimate of the peak memory [GB] :func:`solve_direct` needs for ``spec`` (measured rule, see above)."""
    width = spec.layout.nx + spec.layout.nu
    return _DIRECT_GB_BASE + _DIRECT_GB_PER_ENTRY * direct_intervals(spec, options, guess) * width * width


def solve_direct(
    spec: OcpSpec,
    options: DirectOptions | None = None,
    *,
    guess: Trajectory | None = None,
    raise_on_failure: bool = True,
    progress: Callable[[str], None] | None = None,
) -> Trajectory:
    """Solve the spec by direct collocation (the same signature as :func:`~madl.ocp.indirect.solve_indirect`).

    Parameters
    ----------
    spec
        The problem; with ``spec.max_payload`` the payload is maximised instead of J minimised
        (the feasible MADL, :mod:`madl.payload.feasible`), and the result carries the m_p found.
    options
        Scheme, mesh, tolerances, implicit or explicit dynamics.
    guess
        An earlier trajectory to start from (any mesh; interpolated), else a
        smooth rest-to-rest blend of start and goal.
    raise_on_failure
        Raise :class:`ConvergenceError` (carrying the result) instead of
        returning a failed Trajectory.
    progress
        Called with a one-line description of each stage (for a live display).

    Returns
    -------
    Trajectory
        Replayed; ``status`` tells whether IPOPT converged, the constraints
        are infeasible, or the replay missed the goal.
    """
    options = options or DirectOptions()
    if not isinstance(options, DirectOptions):
        raise InputError(f"options: solve_direct takes DirectOptions, got {type(options).__name__}")
    seed = None
    seeding = (guess is None and spec.avoidance is not None and not spec.potential_active and spec.max_payload is None
               and options.seed_without_obstacles)
    if seeding:
        (progress or (lambda text: None))("seeding: the same problem without the obstacles")
        seed = solve_direct(spec.with_avoidance(None), options, progress=progress, raise_on_failure=False)
        if seed.status in (SolveStatus.NOT_CONVERGED, SolveStatus.INFEASIBLE):
            seed = None  # nothing to start from: the default start, and the message says so
        guess = seed
    lay = spec.layout
    omega_max = _mesh_frequency(spec, guess)
    n = direct_intervals(spec, options, guess, omega_max)
    key = (id(spec.model), spec.tf, spec.impose_bounds, spec.x0.tobytes(), spec.terminal.x_goal.tobytes(),
           spec.terminal.fixed.tobytes(), None if spec.terminal.tip_goal is None else spec.terminal.tip_goal.tobytes(),
           spec.weights.R.tobytes(), spec.weights.Wp.tobytes(), spec.weights.Wv.tobytes(), spec.avoidance, options.scheme,
           options.dynamics, options.tol, options.max_iter, options.compile, options.print_level, options.ipopt, n,
           spec.max_payload)
    say = progress or (lambda text: None)
    tr = _TRANSCRIPTIONS.get(key)
    if tr is None or tr.spec.model is not spec.model:
        say(f"building the NLP ({options.scheme.value}, {options.dynamics.resolve(spec.model).value} dynamics, "
            f"{n} intervals)")
        tr = _Transcription(spec, options, n)
        # keep two NLPs per process (they are large): a constrained solve and its obstacle-free seed
        while len(_TRANSCRIPTIONS) >= 2:
            _TRANSCRIPTIONS.pop(next(iter(_TRANSCRIPTIONS)))
        _TRANSCRIPTIONS[key] = tr
    start = time.perf_counter()
    w0 = tr.start(spec, guess)
    say(f"IPOPT on {n} {options.scheme.value} intervals")
    sol = tr.solver(x0=w0, p=spec.p, lbx=tr.lbx, ubx=tr.ubx, lbg=tr.lbg, ubg=tr.ubg)
    stats = tr.solver.stats()
    wall = time.perf_counter() - start
    w = np.array(sol["x"]).ravel()
    g = np.array(sol["g"]).ravel()
    lam_g = np.array(sol["lam_g"]).ravel()
    X = w[: lay.nx * tr.m].reshape(lay.nx, tr.m, order="F")
    U = w[lay.nx * tr.m : (lay.nx + lay.nu) * tr.m].reshape(lay.nu, tr.m, order="F")
    effort_weight = spec.max_payload.effort_weight if tr.payload_free else None
    if tr.payload_free:
        spec = spec.with_payload(float(w[-1]), float(spec.payload[1]))
    nd = sum(tr.defect_sizes)
    # costate estimate from the (last) defect block's multipliers, at interval midpoints
    lam_blk = -lam_g[nd - tr.defect_sizes[-1] : nd].reshape(lay.nx, tr.n, order="F")
    t_mid = (np.arange(tr.n) + 0.5) * spec.tf / tr.n
    lam = np.vstack([np.interp(tr.t, t_mid, row) for row in lam_blk])
    violations = _violations(tr, spec, g)
    collocation = float(np.max(np.abs(g[: nd + tr.n_eom]))) if nd else 0.0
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
        scheme=f"{options.scheme.value} ({tr.dynamics.value} dynamics)",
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
    if tr.n_eom:
        r = np.abs(g[offset : offset + tr.n_eom])
        k = int(np.argmax(r))
        out.append(("equations of motion", float(r[k]), f" ({lay.v_names[k % lay.nv]} row, t = {tr.t[k // lay.nv]:.3f} s)"))
        offset += tr.n_eom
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
