"""The indirect method (the seed paper's): Pontryagin's minimum principle as a
two-point boundary value problem, solved by collocation with solve_bvp.

Symbols
-------
H = L(x, u) + λᵀ f(x, u, p)                              (eq. 3.2)
u* = argmin_u H = −R⁻¹ Gᵀ λ,  G = ∂f/∂u (f is affine in u)  (∂H/∂u = 0, eq. 3.3)
ẋ = f(x, u*(x, λ)),  λ̇ = −∇ₓ H*(x, λ)                    (eq. 3.3, 3.5)

H is written once; λ̇ and every Jacobian come from CasADi's AD.

Motor bounds. The envelope U± = −K2·ω ± K1 depends on the state, so on a
saturated arc the costate equations must carry the bound's dependence on x.
We use the *minimised Hamiltonian* H*(x, λ) = H(x, u(x, λ), λ) and take its
total gradient: where u* is interior, ∂H/∂u = 0 and this is ∇ₓH; where
u = U±(x), it is ∇ₓH + (∂H/∂u)·∂U±/∂x, which equals the mixed-constraint
multiplier form of the necessary conditions (Hartl, Sethi & Vickson, SIAM
Review 37, 1995, the "direct adjoining" approach). The clip is replaced by a
smooth saturation of width s (relative to K1),

    u = c + K1·σ_s((u* − c)/K1),  σ_s(z) = s·sp((z+1)/s) − s·sp((z−1)/s) − 1,

sp the softplus, c = −K2·ω the envelope's centre. σ_s → clip(z, −1, 1) as
s → 0 (error <= s·ln 2); the solve continues s over a decreasing sequence,
each step warm-started from the last. The default ends at s = 1e-3, so a
torque can exceed its bound by at most 0.07 % of K1.

Terminal conditions Φ(x(tf)) = 0 (fixed components and, for an end-effector
goal, tip(q) = target); transversality λ_free(tf) = (∂Φ_tip/∂x_free)ᵀ ν with
the multipliers ν as solve_bvp's unknown parameters.
"""

from __future__ import annotations

import enum
import time
from dataclasses import dataclass
from typing import Callable

import casadi as ca
import numpy as np
from scipy.integrate import solve_bvp

from madl.codegen import compiler_available, native, tell_uncompiled
from madl.errors import ConvergenceError, InputError
from madl.ocp.banded import solve_banded_bvp
from madl.ocp.direct import DirectOptions, Scheme, _check_options, initial_guess, solve_direct
from madl.ocp.mesh import DEFAULT_PHASE_PER_INTERVAL, highest_frequency, intervals_for
from madl.ocp.problem import OcpSpec
from madl.ocp.method import Method
from madl.ocp.result import RawSolution, SolveStatus, Trajectory
from madl.ocp.verdict import finish

__all__ = ["Engine", "Seed", "IndirectOptions", "solve_indirect", "HamiltonianFunctions", "hamiltonian_functions"]


class Engine(enum.Enum):
    """Which collocation solver runs the TPBVP (both: 4th-order Lobatto IIIA)."""

    AUTO = "auto"  # solve_bvp up to ``banded_above`` unknowns on the initial mesh, the banded Newton above
    SOLVE_BVP = "solve_bvp"  # scipy's, with residual-controlled mesh refinement
    BANDED = "banded"  # ours: fixed frequency-sized mesh, block-banded LU (madl.ocp.banded)


class Seed(enum.Enum):
    """Where the first guess of states and costates comes from (when no guess is given)."""

    DIRECT = "direct"  # a coarse trapezoidal direct solve; its multipliers give λ
    STRAIGHT_LINE = "straight-line"  # a smooth start-to-goal blend with λ = 0


NODE_GROWTH = 25  # default cap on solve_bvp's mesh, relative to the mesh it starts from


@dataclass(frozen=True)
class IndirectOptions:
    """Options of :func:`solve_indirect`.

    Attributes
    ----------
    tol
        Relative collocation tolerance. 1e-3 by default: on paper case 1 (1 mode per
        link) it gives the cost of 1e-6 to 4e-8 with a ninth of the nodes, and the
        replay checks the accuracy that matters.
    intervals
        Initial uniform mesh; None sizes it from the highest rest frequency.
    max_nodes
        solve_bvp's limit on mesh nodes; None: 600,000 unknowns (2·nx per node), beyond
        which its sparse LU of the full robot runs out of memory, and for a solve started
        from a ``guess`` also at most ``NODE_GROWTH`` times the mesh it starts from (at
        least 1000). Warm starts at the default tol end on 1–3× their initial mesh, but
        may pass through 8× or more on the way (measured: the potential's continuation
        from 0.01·eta to 0.1·eta on the three-link example fails when capped at 8×); one
        whose Newton iteration has left its basin keeps adding nodes instead, so the cap
        makes a failed warm start cost a fraction of a second instead of 15 s (measured:
        rigid three-link arm, 1.5 -> 3.5 kg), and the payload searches' fallbacks
        (continuation, default seed) take over sooner. Pass ``max_nodes`` for tight tols.
    seed, seed_intervals
        Default seeding (coarse direct solve on ``seed_intervals`` trapezoidal intervals).
    saturation_widths
        Continuation sequence of the smooth saturation's width s (relative to K1).
    compile
        Compile the ODE right-hand side and its Jacobian (cached on disk).
    engine, banded_above, banded_phase_per_interval
        solve_bvp refines its mesh itself but its general sparse LU runs out
        of memory beyond ~10⁴ nodes of the full robot; the banded Newton uses
        a fixed mesh with ω_max·h <= ``banded_phase_per_interval``. AUTO picks
        the banded one when the initial mesh has more than ``banded_above``
        unknowns (2·nx per node).
    """

    tol: float = 1e-3
    intervals: int | None = None
    phase_per_interval: float = DEFAULT_PHASE_PER_INTERVAL
    max_nodes: int | None = None
    seed: Seed = Seed.DIRECT
    seed_intervals: int = 20
    saturation_widths: tuple[float, ...] = (0.1, 0.03, 0.01, 0.003, 0.001)
    compile: bool = True
    replay: bool = True
    verbose: int = 0
    engine: Engine = Engine.AUTO
    banded_above: int = 60_000
    banded_phase_per_interval: float = 0.25
    eta_continuation: tuple[float, ...] = (0.01, 0.03, 0.1, 0.3)

    def __post_init__(self):
        _check_options(
            self, ("tol", self.tol, 0), ("intervals", self.intervals, 1), ("phase_per_interval", self.phase_per_interval, 0),
            ("max_nodes", self.max_nodes, 10), ("seed_intervals", self.seed_intervals, 2),
            ("banded_phase_per_interval", self.banded_phase_per_interval, 0),
        )
        if not self.saturation_widths or any(not (0 < w <= 1) for w in self.saturation_widths):
            raise InputError(f"IndirectOptions.saturation_widths = {self.saturation_widths}: must be values in (0, 1]")
        if any(not (0 < w < 1) for w in self.eta_continuation):
            raise InputError(f"IndirectOptions.eta_continuation = {self.eta_continuation}: must be fractions in (0, 1)")


@dataclass
class HamiltonianFunctions:
    """Vectorised ODE pieces of the TPBVP; all take y = [x; λ] as columns."""

    ode: ca.Function  # (y, p, s) -> [ẋ; λ̇]
    ode_jac: ca.Function  # (y, p, s) -> ∂[ẋ; λ̇]/∂y
    control: ca.Function  # (y, p, s) -> u
    hamiltonian: ca.Function  # (x, u, λ, p) -> H
    dH_du: ca.Function  # (x, u, λ, p) -> ∂H/∂u
    dH_dx: ca.Function  # (x, u, λ, p) -> ∂H/∂x at fixed u
    bc: ca.Function  # (ya, yb, ν) -> residual
    bc_jac: ca.Function  # (ya, yb, ν) -> (∂/∂ya, ∂/∂yb, ∂/∂ν)
    n_params: int
    _maps: dict

    native: dict | None = None  # name -> NativeFunction (compiled), else None

    def mapped(self, name: str, m: int) -> ca.Function:
        key = (name, m)
        if key not in self._maps:
            self._maps[key] = getattr(self, name).map(m)
        return self._maps[key]

    def columns(self, name: str, Y: np.ndarray, p: np.ndarray, s: float) -> np.ndarray:
        """``name`` at the columns of Y: (rows of one output, M), one column per point."""
        m = Y.shape[1]
        if self.native is not None:
            return self.native[name].columns(Y, np.asarray(p, float), np.array([s]))[0]
        out = np.array(self.mapped(name, m)(Y, np.tile(np.asarray(p, float)[:, None], (1, m)), s))
        if name == "ode_jac":  # CasADi's map concatenates the (n, n) blocks horizontally
            n = Y.shape[0]
            return out.reshape(n, m, n).transpose(0, 2, 1).reshape(n * n, m, order="F")
        return out


def _softplus(a):
    return ca.fmax(a, 0) + ca.log1p(ca.exp(-ca.fabs(a)))


def hamiltonian_functions(spec: OcpSpec, *, bounded: bool, compile: bool = True) -> HamiltonianFunctions:
    """Build (and optionally compile) the TPBVP functions of ``spec``."""
    key = ("hamiltonian", bounded, compile)
    if key in spec._cache:
        return spec._cache[key]
    lay = spec.layout
    nx, nu = lay.nx, lay.nu
    f = spec.model.functions.f
    x, lam, u = ca.SX.sym("x", nx), ca.SX.sym("lam", nx), ca.SX.sym("u", nu)
    p, s = ca.SX.sym("p", 2), ca.SX.sym("s")
    H_of = spec.running_cost_sx(x, u) + ca.dot(lam, f(x, u, p))
    G = ca.substitute(ca.jacobian(f(x, u, p), u), u, ca.DM.zeros(nu))  # f is affine in u
    u_star = -(ca.mtimes(G.T, lam)) / ca.DM(spec.weights.R)
    if bounded:
        K1, K2 = ca.DM(spec.bounds.stall_torque), ca.DM(spec.bounds.slope)
        c = -K2 * spec.omega_sx(x)
        z = (u_star - c) / K1
        sat = s * _softplus((z + 1) / s) - s * _softplus((z - 1) / s) - 1
        u_law = c + K1 * sat
    else:
        u_law = u_star
    H_star = ca.substitute(H_of, u, u_law)
    xdot = ca.substitute(f(x, u, p), u, u_law)
    lamdot = -ca.gradient(H_star, x)  # total gradient: includes the bound's dependence on x
    y = ca.vertcat(x, lam)
    rhs = ca.vertcat(xdot, lamdot)
    if bounded:
        jac = ca.jacobian(rhs, y)
    else:
        # Hamiltonian structure (ẋ = ∂H*/∂λ exactly when u* is interior):
        # J = [[A, B], [−H*_xx, −Aᵀ]] — half the operations of differentiating the whole RHS
        A = ca.jacobian(xdot, x)
        Hxx, _ = ca.hessian(H_star, x)
        jac = ca.blockcat([[A, ca.jacobian(xdot, lam)], [-Hxx, -A.T]])
    ode = ca.Function("tpbvp_ode", [y, p, s], [rhs])
    ode_jac = ca.Function("tpbvp_jac", [y, p, s], [ca.densify(jac)])
    control = ca.Function("tpbvp_control", [y, p, s], [u_law])

    # boundary conditions
    T = spec.terminal
    ya, yb = ca.SX.sym("ya", 2 * nx), ca.SX.sym("yb", 2 * nx)
    n_tip = 0 if T.tip_goal is None else 2
    nu_sym = ca.SX.sym("nu", n_tip)
    xb, lamb = yb[:nx], yb[nx:]
    free = [int(i) for i in np.flatnonzero(~T.fixed)]
    parts = [ya[:nx] - ca.DM(spec.x0), spec.terminal_error_sx(xb)]
    if free:
        trans = lamb[free]
        if n_tip:
            tip_rows = spec.model.functions.tip(xb[: lay.nq])
            trans = trans - ca.mtimes(ca.jacobian(tip_rows, xb)[:, free].T, nu_sym)
        parts.append(trans)
    res = ca.vertcat(*parts)
    bc = ca.Function("tpbvp_bc", [ya, yb, nu_sym], [res])
    bc_jac = ca.Function(
        "tpbvp_bc_jac",
        [ya, yb, nu_sym],
        [ca.densify(ca.jacobian(res, ya)), ca.densify(ca.jacobian(res, yb)), ca.densify(ca.jacobian(res, nu_sym))],
    )
    native_fns = None
    if compile and compiler_available() is not None:
        native_fns = {"ode": native(ode), "ode_jac": native(ode_jac), "control": native(control)}
    elif compile:
        tell_uncompiled()
    fns = HamiltonianFunctions(
        ode=ode,
        ode_jac=ode_jac,
        control=control,
        hamiltonian=ca.Function("H", [x, u, lam, p], [H_of]),
        dH_du=ca.Function("dH_du", [x, u, lam, p], [ca.gradient(H_of, u)]),
        dH_dx=ca.Function("dH_dx", [x, u, lam, p], [ca.gradient(H_of, x)]),
        bc=bc,
        bc_jac=bc_jac,
        n_params=n_tip,
        _maps={},
        native=native_fns,
    )
    spec._cache[key] = fns
    return fns


def _seed(spec: OcpSpec, options: IndirectOptions, guess: Trajectory | None, t: np.ndarray):
    """States, costates and tip multipliers at times ``t``; and a note of where they came from."""
    lay = spec.layout
    if guess is not None:
        x, _ = initial_guess(spec, t, guess)
        tg = guess.t * (spec.tf / guess.tf)
        lam = np.zeros_like(x) if guess.lam is None else np.vstack([np.interp(t, tg, r) for r in guess.lam])
        return x, lam, f"{guess.method.value} solution ({guess.link_model.value}, {guess.payload_kg:g} kg)"
    if options.seed is Seed.STRAIGHT_LINE:
        x, _ = initial_guess(spec, t)
        return x, np.zeros((lay.nx, t.size)), "straight line, zero costates"
    coarse = solve_direct(
        spec,
        DirectOptions(scheme=Scheme.TRAPEZOIDAL, intervals=options.seed_intervals, compile=False, replay=False),
        raise_on_failure=False,
    )
    x, _ = initial_guess(spec, t, coarse)
    lam = np.vstack([np.interp(t, coarse.t, r) for r in coarse.lam])
    return x, lam, f"coarse direct solve ({options.seed_intervals} trapezoidal intervals, {coarse.status.value})"


def _nu_guess(spec: OcpSpec, fns: HamiltonianFunctions, y_end: np.ndarray) -> np.ndarray:
    """Least-squares tip multipliers from the guessed λ(tf) on the free components."""
    if fns.n_params == 0:
        return np.zeros(0)
    lay = spec.layout
    xs = ca.SX.sym("x", lay.nx)
    dtip = ca.Function("dtip", [xs], [ca.jacobian(spec.model.functions.tip(xs[: lay.nq]), xs)])
    J = np.array(dtip(y_end[: lay.nx]))
    free = ~spec.terminal.fixed
    return np.linalg.lstsq(J[:, free].T, y_end[lay.nx :][free], rcond=None)[0]


def _run_bvp(spec, fns, t, y, nu, s, options, engine, warm=False):
    p = spec.payload
    n = y.shape[0]
    k = fns.n_params

    def fun(tt, yy, pp=None):
        return fns.columns("ode", yy, p, s)

    def fun_jac(tt, yy, pp=None):
        m = yy.shape[1]
        J = fns.columns("ode_jac", yy, p, s).reshape(n, n, m, order="F")
        if k:
            return J, np.zeros((n, k, m))
        return J

    def bc(ya, yb, pp=None):
        return np.array(fns.bc(ya, yb, pp if k else np.zeros(0))).ravel()

    def bc_jac(ya, yb, pp=None):
        da, db, dp = fns.bc_jac(ya, yb, pp if k else np.zeros(0))
        if k:
            return np.array(da), np.array(db), np.array(dp)
        return np.array(da), np.array(db)

    if engine is Engine.BANDED:
        nx = n // 2

        def bc_a(ya):
            da = np.zeros((nx, n))
            da[:, :nx] = np.eye(nx)
            return ya[:nx] - spec.x0, da

        def bc_b(yb, pp):
            res = np.array(fns.bc(np.concatenate([spec.x0, np.zeros(nx)]), yb, pp)).ravel()[nx:]
            _, db, dp = fns.bc_jac(np.zeros(n), yb, pp)
            return res, np.array(db)[nx:], np.array(dp)[nx:]

        return solve_banded_bvp(
            lambda yy: fun(None, yy),
            lambda yy: fun_jac(None, yy)[0] if k else fun_jac(None, yy),
            bc_a, bc_b, t, y, nu if k else None, tol=options.tol,
        )
    max_nodes = options.max_nodes or max(1000, 600_000 // n)
    if warm and options.max_nodes is None:
        max_nodes = min(max_nodes, max(1000, NODE_GROWTH * t.size))
    kwargs = dict(fun_jac=fun_jac, bc_jac=bc_jac, tol=options.tol, max_nodes=max_nodes, verbose=options.verbose)
    try:
        if k:
            return solve_bvp(fun, bc, t, y, p=nu, **kwargs)
        return solve_bvp(fun, bc, t, y, **kwargs)
    except MemoryError:
        from madl.ocp.banded import BandedResult

        return BandedResult(x=t, y=y, p=nu if k else None, sol=lambda tt: np.vstack([np.interp(tt, t, row) for row in y]),
                            status=4, message=f"solve_bvp ran out of memory (n = {n} equations); "
                            "use IndirectOptions(engine=Engine.BANDED)", success=False, niter=0,
                            rms_residuals=np.full(max(t.size - 1, 1), np.inf))


def solve_indirect(
    spec: OcpSpec,
    options: IndirectOptions | None = None,
    *,
    guess: Trajectory | None = None,
    raise_on_failure: bool = True,
    progress: Callable[[str], None] | None = None,
) -> Trajectory:
    """Solve the spec by Pontryagin's principle and collocation (solve_bvp).

    Parameters
    ----------
    spec
        The problem. With ``spec.impose_bounds`` the smooth-saturation
        continuation runs after an unbounded solve whose torques leave the
        envelope (an unbounded optimum inside the envelope is the bounded one).
    options
        Tolerances, mesh, seeding, continuation.
    guess
        An earlier trajectory (another payload, weight or link model, or a
        direct solution) whose states and costates start the iteration.
    raise_on_failure
        Raise :class:`ConvergenceError` instead of returning a failed result.
    progress
        Called with a one-line description of each stage (for a live display).

    Returns
    -------
    Trajectory
        With costates; replayed.
    """
    options = options or IndirectOptions()
    if spec.avoidance is not None and not spec.potential_active:
        raise InputError("task.avoidance.method = constraint: hard clearance constraints belong to the direct solver "
                         "(--method direct); the indirect solver avoids obstacles through the potential")
    # continue in eta unless the guess was already solved clear of these obstacles (e.g. a nearby payload)
    solved_around = (guess is not None and guess.clearance is not None and not guess.clearance["collides"]
                     and guess.solver_stats.get("avoidance") == repr(spec.avoidance))
    if spec.potential_active and options.eta_continuation and not solved_around:
        return _solve_with_eta_continuation(spec, options, guess, raise_on_failure, progress)
    return _solve_indirect_once(spec, options, guess, raise_on_failure, progress)


def _solve_with_eta_continuation(spec, options, guess, raise_on_failure, progress) -> Trajectory:
    """The potential's weight raised in steps, each solve seeded by the last (eq. 3.11 is stiff near ρ0)."""
    import dataclasses

    say = progress or (lambda text: None)
    av = spec.avoidance
    steps, spent, iterations = [], 0.0, 0
    for frac in (*sorted(options.eta_continuation), 1.0):
        say(f"potential weight {frac:g}·eta")
        sub = spec if frac == 1.0 else dataclasses.replace(spec, avoidance=dataclasses.replace(av, eta=frac * av.eta),
                                                           _cache={})
        traj = _solve_indirect_once(sub, options, guess, False, progress)
        spent, iterations = spent + traj.solve_time_s, iterations + traj.iterations
        steps.append(f"{frac:g}·eta: {traj.status.value}")
        # an intermediate problem may graze the obstacle or miss its replay: it still seeds the next one
        if traj.status in (SolveStatus.NOT_CONVERGED, SolveStatus.INFEASIBLE):
            break
        guess = traj
    if frac != 1.0:  # stopped early: the result is a failure of the real problem, not a solution of a weaker one
        traj = dataclasses.replace(traj, status=SolveStatus.NOT_CONVERGED)
    traj = dataclasses.replace(traj, message=f"{traj.message}; continuation in eta: {', '.join(steps)}",
                               solve_time_s=spent, iterations=iterations,
                               solver_stats={**traj.solver_stats, "eta_steps": steps})
    if raise_on_failure and not traj.success:
        raise ConvergenceError(f"indirect solve failed: {traj.message}", traj)
    return traj


def _solve_indirect_once(spec, options, guess, raise_on_failure, progress) -> Trajectory:
    say = progress or (lambda text: None)
    lay = spec.layout
    start = time.perf_counter()
    omega_max = highest_frequency(spec.model, [spec.x0, spec.terminal.x_goal], spec.payload)
    n0 = options.intervals or intervals_for(spec.tf, omega_max, phase_per_interval=options.phase_per_interval)
    engine = options.engine
    if engine is Engine.AUTO:
        engine = Engine.BANDED if 2 * lay.nx * (n0 + 1) > options.banded_above else Engine.SOLVE_BVP
    if engine is Engine.BANDED and options.intervals is None:
        # no mesh adaptation: a floor of 200 intervals for slow (rigid) dynamics
        n0 = intervals_for(spec.tf, omega_max, phase_per_interval=options.banded_phase_per_interval, minimum=200)
    t = np.linspace(0.0, spec.tf, n0 + 1)
    say("seeding states and costates")
    x, lam, seed_note = _seed(spec, options, guess, t)
    y = np.vstack([x, lam])
    stages = []
    say("building the TPBVP functions")
    fns = hamiltonian_functions(spec, bounded=False, compile=options.compile)
    nu = _nu_guess(spec, fns, y[:, -1])
    say(f"{engine.value} on {t.size} nodes (unbounded)")
    sol = _run_bvp(spec, fns, t, y, nu, 1.0, options, engine, warm=guess is not None)
    stages.append(("unbounded", sol.status, sol.niter, sol.x.size))
    s_final, bounded_used = 1.0, False
    if sol.success and spec.impose_bounds and spec.bounds is not None:
        u = fns.columns("control", sol.y, spec.payload, 1.0)
        from madl.ocp.problem import torque_ratio

        omega = sol.y[lay.x_actuated_speeds]
        if float(np.max(torque_ratio(u, omega, spec.bounds))) > 1.0:
            bounded_used = True
            fns = hamiltonian_functions(spec, bounded=True, compile=options.compile)
            for s in options.saturation_widths:
                say(f"solve_bvp with smooth saturation width {s:g}·K1")
                sol = _run_bvp(spec, fns, sol.x, sol.y, sol.p if fns.n_params else None, s, options, engine,
                               warm=guess is not None)
                stages.append((f"saturation width {s:g}", sol.status, sol.niter, sol.x.size))
                s_final = s
                if not sol.success:
                    break
    wall = time.perf_counter() - start
    say("replaying the torques")
    # evaluate at nodes and interval midpoints
    tn = sol.x
    tt = np.empty(2 * tn.size - 1)
    tt[0::2], tt[1::2] = tn, 0.5 * (tn[:-1] + tn[1:])
    yy = sol.sol(tt)
    yy[:, 0::2] = sol.y
    m = tt.size
    u = fns.columns("control", yy, spec.payload, s_final)
    Lval = np.array(spec.functions()["running_cost"].map(m)(yy[: lay.nx], u)).ravel()
    hk = np.diff(tn)
    cost = float(np.sum(hk / 6 * (Lval[0:-1:2] + 4 * Lval[1::2] + Lval[2::2])))  # Simpson, as the collocation
    td = np.append((tn[:-1, None] + np.diff(tn)[:, None] * np.linspace(0, 1, 5)[None, :-1]).ravel(), tn[-1])
    ud = fns.columns("control", sol.sol(td), spec.payload, s_final)
    collocation = float(np.max(sol.rms_residuals)) if sol.rms_residuals.size else 0.0
    stage_text = ", ".join(f"{name}: {'ok' if st == 0 else f'status {st}'}" for name, st, _, _ in stages)
    if sol.success:
        message = f"{engine.value} converged on {tn.size} nodes (max rms residual {collocation:.2g}); seed: {seed_note}"
        if bounded_used:
            message += f"; bounds by smooth saturation down to width {s_final:g}·K1"
    else:
        message = f"{engine.value} did not converge: {sol.message} (max rms residual {collocation:.3g}); stages: {stage_text}; seed: {seed_note}"
    weights = np.zeros(m)
    weights[0:-1:2] += hk / 6
    weights[2::2] += hk / 6
    weights[1::2] += 4 * hk / 6
    raw = RawSolution(
        method=Method.INDIRECT,
        scheme=f"lobatto-iiia ({engine.value})",
        t=tt,
        x=yy[: lay.nx],
        u=u,
        lam=yy[lay.nx :],
        cost=cost,
        collocation_residual=collocation,
        converged=bool(sol.success),
        failure=SolveStatus.NOT_CONVERGED,
        message=message,
        iterations=int(sum(st[2] for st in stages)),
        solve_time_s=wall,
        mesh_intervals=tn.size - 1,
        omega_max=omega_max,
        solver_stats={
            "stages": [{"stage": a, "status": b, "iterations": c, "nodes": d} for a, b, c, d in stages],
            "seed": seed_note,
            "initial_intervals": n0,
            "tip_multipliers": None if fns.n_params == 0 else np.asarray(sol.p).tolist(),
            "saturation_width": s_final if bounded_used else None,
            "quadrature_weights": weights,
        },
        replay_torques=(td, ud),
    )
    traj = finish(spec, raw, do_replay=options.replay, compile=options.compile)
    if raise_on_failure and not traj.success:
        raise ConvergenceError(f"indirect solve failed: {traj.message}", traj)
    return traj
