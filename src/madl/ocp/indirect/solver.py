"""``solve_indirect``: Pontryagin's minimum principle as a two-point boundary-value problem, by collocation.

The TPBVP (ẋ = f(x, u*), λ̇ = −∇ₓH*, :mod:`madl.ocp.indirect.tpbvp`) is solved
by Hermite–Simpson collocation with Newton's method (:mod:`madl.ocp.indirect.collocation`,
or SciPy's solve_bvp on request).

Motor bounds. The envelope U± = −K2·ω ± K1 depends on the state; the clip is
replaced by a smooth saturation of width s (relative to K1),

    u = c + K1·σ_s((u* − c)/K1),  σ_s(z) = s·sp((z+1)/s) − s·sp((z−1)/s) − 1,

sp the softplus, c = −K2·ω the envelope's centre. σ_s → clip(z, −1, 1) as
s → 0 (error <= s·ln 2); the solve continues s over a decreasing sequence,
each step warm-started from the last. The default ends at s = 1e-3, so a
torque can exceed its bound by at most 0.07 % of K1.

Terminal conditions Φ(x(tf)) = 0 (fixed components and, for an end-effector
goal, tip(q) = target); transversality λ_free(tf) = (∂Φ_tip/∂x_free)ᵀ ν with
the multipliers ν as the BVP's unknown parameters.

Meshes. The flexible links are stiff, so the mesh is sized from the highest
rest frequency ω_max (``madl.ocp.mesh``): ω_max·h <= 0.25 on the final mesh
(the same rule as the direct solver's; measured there, docs/optimal-control.md),
and refined where the interpolant's residual exceeds ``tol``. Without a
guess, the problem is first solved on a coarse mesh (ω_max·h = 1), whose
solution starts Newton on the fine one: the fine mesh then needs two or
three Newton steps instead of eight (measured, two modes per link).
"""

from __future__ import annotations

import dataclasses
import enum
import time
from dataclasses import dataclass
from typing import Callable

import casadi as ca
import numpy as np
from scipy.integrate import solve_bvp
from scipy.interpolate import CubicSpline

from madl.errors import ConvergenceError, InputError
from madl.ocp.direct import DirectOptions, Scheme, _check_options, initial_guess, solve_direct
from madl.ocp.indirect.collocation import BvpResult, residual_vector, solve_collocation
from madl.ocp.indirect.tpbvp import TpbvpFunctions, tpbvp_functions
from madl.ocp.mesh import highest_frequency, intervals_for
from madl.ocp.method import Method
from madl.ocp.problem import OcpSpec, torque_ratio
from madl.ocp.result import RawSolution, SolveStatus, Trajectory
from madl.ocp.verdict import finish

__all__ = ["Engine", "Seed", "IndirectOptions", "solve_indirect", "boundary_functions", "nu_guess", "NODE_GROWTH",
           "trajectory_from_bvp", "collocation_closures", "payload_slope"]


class Engine(enum.Enum):
    """Which collocation solver runs the TPBVP (both: 4th-order Lobatto IIIA, i.e. Hermite–Simpson)."""

    COLLOCATION = "collocation"  # ours: frequency-sized mesh, residual refinement, block-banded LU
    SOLVE_BVP = "solve_bvp"  # scipy's, with its own mesh refinement and a general sparse LU (small problems)


class Seed(enum.Enum):
    """Where the first guess of states and costates comes from (when no guess is given)."""

    DIRECT = "direct"  # a coarse trapezoidal direct solve; its multipliers give λ
    STRAIGHT_LINE = "straight-line"  # a smooth start-to-goal blend with λ = 0
    # linear links only: the nonlinear links' optimum (default seed) continued to them in the foreshortening
    # (madl.ocp.indirect.homotopy)
    FORESHORTENING = "foreshortening-homotopy"


# A solve started from a guess may grow its mesh to at most this many times its start (at least 1000
# nodes): a warm start whose Newton iteration has left its basin then fails in a fraction of a second
# instead of refining for 15 s (measured: rigid three-link arm, 1.5 -> 3.5 kg), and the payload
# searches' fallbacks (continuation, default seed) take over sooner.
NODE_GROWTH = 25


@dataclass(frozen=True)
class IndirectOptions:
    """Options of :func:`solve_indirect`.

    Attributes
    ----------
    tol
        Accuracy of the collocation solution: the largest residual of the collocation polynomial
        between its points, each component relative to its own scale 1 + max|f_i|
        (:func:`~madl.ocp.indirect.collocation.collocation_residuals`); the mesh is refined until it
        holds, and Newton solves the collocation equations to a thousandth of it. 1e-4: measured on paper
        case 1, meshes with ω_max·h = 0.25 reach 7e-5 (one mode per link) and 9e-5 (two) and replay to
        the goal to h = 2e-7 and 2e-5; ω_max·h = 0.5 reaches 7e-4 and misses it (h = 5e-3 > ε = 1e-4).
        With ``Engine.SOLVE_BVP`` it is solve_bvp's own ``tol`` (its measure divides by 1 + |f_i(t)|
        pointwise; 1e-3 suits it).
    intervals
        Initial uniform mesh; None sizes it from the highest rest frequency.
    phase_per_interval, min_intervals
        ω_max·h of the final mesh (0.25) and its smallest number of intervals
        (100: slow, rigid dynamics still need a replay-accurate torque interpolant).
    coarse_phase_per_interval
        ω_max·h of the first solve when no guess is given (None: solve on the final mesh at once).
    max_nodes
        Limit of the mesh refinement; None: 600,000 unknowns (2·nx per node) or 1.5 times the
        mesh it starts from, whichever is larger, and
        for a solve started from a ``guess`` also at most ``NODE_GROWTH`` times
        the mesh it starts from (at least 1000).
    seed, seed_intervals
        Seeding when no guess is given: a coarse direct solve on ``seed_intervals`` trapezoidal intervals
        (``Seed.DIRECT``, the default), a straight line, or for linear links the nonlinear links' optimum
        continued to them in the foreshortening (``Seed.FORESHORTENING``, :mod:`madl.ocp.indirect.homotopy`).
    saturation_widths
        Continuation sequence of the smooth saturation's width s (relative to K1).
    compile
        Compile the TPBVP functions (cached on disk).
    engine
        Our collocation Newton (default) or SciPy's solve_bvp.
    eta_continuation
        Fractions of the obstacle potential's η solved first, each seeding the next.
    refine
        Refine the mesh where the residual exceeds ``tol`` (False: the frequency-sized mesh only).
    bounded_always
        With bounds imposed, solve the bounded TPBVP (the widths' continuation) even when the unbounded
        optimum stays inside the envelopes. The solution is then the same trajectory to the width's effect,
        but on the bounded TPBVP's branch, which a payload continuation follows smoothly through the payload
        where a motor starts to saturate.
    payload_slope
        On success, also compute dy/dm at the mesh nodes (the branch's tangent in the payload, J·dy/dm = −R_m) with
        the last Newton matrix the solver factorised, refined by a few residuals (:func:`payload_slope`), and keep it
        in the Trajectory (``payload_slope``, not saved). The payload searches set it: their next prediction then
        needs no fresh Newton matrix (measured, two modes per link: 2 s a tangent).
    saturated_fallback
        When the bounded solve from a saturated guess (at the final width) fails, take the route of a cold
        bounded solve from the same guess: unbounded, then every width. False: fail at once. A payload
        continuation sets it False: on paper case 1 (nonlinear links, one mode per link, 8-21 kg) that route
        never converged where the first had failed (20 of 20), and it doubled the cost of each failed step.
    """

    tol: float = 1e-4
    intervals: int | None = None
    phase_per_interval: float = 0.25
    min_intervals: int = 100
    coarse_phase_per_interval: float | None = 1.0
    max_nodes: int | None = None
    seed: Seed = Seed.DIRECT
    seed_intervals: int = 20
    saturation_widths: tuple[float, ...] = (0.1, 0.03, 0.01, 0.003, 0.001)
    compile: bool = True
    replay: bool = True
    verbose: int = 0
    engine: Engine = Engine.COLLOCATION
    eta_continuation: tuple[float, ...] = (0.01, 0.03, 0.1, 0.3)
    max_iter: int = 30
    refine: bool = True
    bounded_always: bool = False
    saturated_fallback: bool = True
    payload_slope: bool = False

    def __post_init__(self):
        _check_options(
            self, ("tol", self.tol, 0), ("intervals", self.intervals, 1), ("phase_per_interval", self.phase_per_interval, 0),
            ("min_intervals", self.min_intervals, 2), ("coarse_phase_per_interval", self.coarse_phase_per_interval, 0),
            ("max_nodes", self.max_nodes, 10), ("seed_intervals", self.seed_intervals, 2), ("max_iter", self.max_iter, 1),
        )
        if not isinstance(self.engine, Engine):
            raise InputError(f"IndirectOptions.engine = {self.engine!r}: must be an Engine ({', '.join(e.value for e in Engine)})")
        if not isinstance(self.seed, Seed):
            raise InputError(f"IndirectOptions.seed = {self.seed!r}: must be a Seed ({', '.join(e.value for e in Seed)})")
        for name in ("bounded_always", "saturated_fallback", "payload_slope"):
            if not isinstance(getattr(self, name), bool):
                raise InputError(f"IndirectOptions.{name} = {getattr(self, name)!r}: must be True or False")
        if not self.saturation_widths or any(not (0 < w <= 1) for w in self.saturation_widths):
            raise InputError(f"IndirectOptions.saturation_widths = {self.saturation_widths}: must be values in (0, 1]")
        if any(not (0 < w < 1) for w in self.eta_continuation):
            raise InputError(f"IndirectOptions.eta_continuation = {self.eta_continuation}: must be fractions in (0, 1)")


# ------------------------------------------------------------------ boundary conditions

_BC_CACHE: dict = {}


@dataclass
class BoundaryFunctions:
    """Separated boundary conditions: x(0) = x0 (bc_a), and at tf Φ = 0 with transversality (bc_b)."""

    bc_b: ca.Function  # (yb, ν, p) -> residual (n_b)
    bc_b_jac: ca.Function  # (yb, ν, p) -> (∂/∂yb, ∂/∂ν)
    dtip: ca.Function | None  # (x, p) -> ∂tip/∂x, for the multipliers' first guess
    n_params: int


def boundary_functions(spec: OcpSpec) -> BoundaryFunctions:
    """The terminal conditions of ``spec`` as CasADi Functions of (y(tf), ν, p) — built once per task."""
    T = spec.terminal
    key = (spec.model.derivation_key, spec.x0.tobytes(), T.x_goal.tobytes(), T.fixed.tobytes(),
           None if T.tip_goal is None else T.tip_goal.tobytes())
    if key in _BC_CACHE:
        return _BC_CACHE[key][1]
    lay = spec.layout
    nx = lay.nx
    yb = ca.SX.sym("yb", 2 * nx)
    p = ca.SX.sym("p", spec.model.parameter_layout.n_p)
    n_tip = 0 if T.tip_goal is None else 2
    nu_sym = ca.SX.sym("nu", n_tip)
    xb, lamb = yb[:nx], yb[nx:]
    free = [int(i) for i in np.flatnonzero(~T.fixed)]
    parts = [spec.terminal_error_sx(xb, p)]
    dtip = None
    if free:
        trans = lamb[free]
        if n_tip:
            tip_jac = ca.jacobian(spec.model.functions.tip(xb[: lay.nq], p), xb)
            trans = trans - ca.mtimes(tip_jac[:, free].T, nu_sym)
            dtip = ca.Function("dtip", [xb, p], [tip_jac])
        parts.append(trans)
    res = ca.vertcat(*parts)
    fns = BoundaryFunctions(
        bc_b=ca.Function("tpbvp_bc_b", [yb, nu_sym, p], [res]),
        bc_b_jac=ca.Function("tpbvp_bc_b_jac", [yb, nu_sym, p],
                             [ca.densify(ca.jacobian(res, yb)), ca.densify(ca.jacobian(res, nu_sym))]),
        dtip=dtip, n_params=n_tip)
    while len(_BC_CACHE) >= 16:
        _BC_CACHE.pop(next(iter(_BC_CACHE)))
    _BC_CACHE[key] = (spec.model, fns)
    return fns


def nu_guess(spec: OcpSpec, bcs: BoundaryFunctions, y_end: np.ndarray) -> np.ndarray:
    """Least-squares tip multipliers from the guessed λ(tf) on the free components."""
    if bcs.n_params == 0:
        return np.zeros(0)
    nx = spec.layout.nx
    J = np.array(bcs.dtip(y_end[:nx], spec.p))
    free = ~spec.terminal.fixed
    return np.linalg.lstsq(J[:, free].T, y_end[nx:][free], rcond=None)[0]


# ------------------------------------------------------------------ seeding


def _seed(spec: OcpSpec, options: IndirectOptions, guess: Trajectory | None, t: np.ndarray):
    """States and costates at times ``t``; and a note of where they came from."""
    lay = spec.layout
    if guess is not None:
        if guess.x.shape[0] != lay.nx:
            raise InputError(f"guess has {guess.x.shape[0]} states, this model has {lay.nx}")
        # cubic through every point: the stiff modes oscillate, and linear interpolation onto a mesh a few
        # nodes off the guess's own left Newton a collocation defect of order 1 (measured, one mode per link)
        tg = guess.t * (spec.tf / guess.tf)
        note = f"{guess.method.value} solution ({guess.link_model.value}, {guess.payload_kg:g} kg)"
        x = CubicSpline(tg, guess.x, axis=1)(t)
        lam = np.zeros_like(x) if guess.lam is None else CubicSpline(tg, guess.lam, axis=1)(t)
        return x, lam, note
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


# ------------------------------------------------------------------ one BVP solve


def collocation_closures(spec, fns: TpbvpFunctions, bcs: BoundaryFunctions, p: np.ndarray, s: float):
    """(fun, jac_t, bc_a, bc_b) of the TPBVP at parameters ``p`` and saturation width ``s``, as
    :func:`~madl.ocp.indirect.collocation.solve_collocation` takes them."""
    n = 2 * spec.layout.nx
    nx = n // 2
    k = bcs.n_params
    x0 = spec.x0

    def fun(yy):
        return fns.columns("ode", yy, p, s)

    def jac_t(yy):  # (M, n, n) with [k] = J_kᵀ: the compiled output's own memory layout, no copy
        return fns.columns("ode_jac", yy, p, s).T.reshape(yy.shape[1], n, n)

    def bc_b(yb, pp):
        nu_ = pp if k else np.zeros(0)
        res = np.array(bcs.bc_b(yb, nu_, p)).ravel()
        db, dp = bcs.bc_b_jac(yb, nu_, p)
        return res, np.array(db), np.array(dp).reshape(res.size, k)

    da = np.zeros((nx, n))
    da[:, :nx] = np.eye(nx)

    def bc_a(ya):
        return ya[:nx] - x0, da

    return fun, jac_t, bc_a, bc_b


def payload_slope(spec, fns: TpbvpFunctions, bcs: BoundaryFunctions, sol: BvpResult, s: float, *,
                  rtol: float = 1e-4, max_iter: int = 12) -> np.ndarray | None:
    """dy/dm at the nodes of the converged ``sol`` (n, M), from the solver's last factorised Newton matrix.

    J·ẏ = −R_m, R_m the forward difference of the residual in the payload (as :class:`PayloadBranch` takes
    it). The LU the solver kept is of the matrix at its last fresh Jacobian, a chord step or more before the
    solution; iterative refinement, xₖ₊₁ = xₖ + LU⁻¹(R_m − J·xₖ) with J·xₖ a forward difference of the
    residual, removes the difference where that LU is close enough to the solution's matrix. Each iteration costs
    a residual and a solve with the LU instead of a new Newton matrix. None when there is no LU (another engine,
    a failure), or the refinement stops contracting or does not reach ``rtol`` in ``max_iter`` iterations
    (measured, damped two-mode touch search on case 1: 9 of 29 solves, those that had ended on long runs of chord
    steps; the caller then computes the tangent afresh).
    """
    if sol.lu is None or not sol.success:
        return None
    m = float(spec.payload[0])
    dm = 1e-5 * max(1.0, abs(m))
    p0 = spec.p
    p1 = spec.model.parameters([m + dm, float(spec.payload[1])])
    fun0, _, bc_a0, bc_b0 = collocation_closures(spec, fns, bcs, p0, s)
    fun1, _, bc_a1, bc_b1 = collocation_closures(spec, fns, bcs, p1, s)
    n, M = sol.y.shape
    nu = sol.p if bcs.n_params else np.zeros(0)
    z = np.concatenate([sol.y.ravel(order="F"), nu])

    def residual(zz, fun, bc_a, bc_b):
        return residual_vector(fun, bc_a, bc_b, sol.x, zz[: n * M].reshape(n, M, order="F"), zz[n * M:])

    r0 = residual(z, fun0, bc_a0, bc_b0)
    r_m = (residual(z, fun1, bc_a1, bc_b1) - r0) / dm
    x = sol.lu.solve(r_m)
    size = np.concatenate([np.tile(np.maximum(1.0, np.max(np.abs(sol.y), axis=1)), M), np.ones(nu.size)])
    last = np.inf
    for _ in range(max_iter):
        if not np.all(np.isfinite(x)):
            return None
        eps = 1e-7 / max(float(np.max(np.abs(x) / size)), 1e-300)  # a step of 1e-7 of each unknown's size
        Jx = (residual(z + eps * x, fun0, bc_a0, bc_b0) - r0) / eps
        dx = sol.lu.solve(r_m - Jx)
        change = float(np.max(np.abs(dx) / size) / max(np.max(np.abs(x) / size), 1e-300))
        x = x + dx
        if change <= rtol:
            return -x[: n * M].reshape(n, M, order="F")
        if change > last:  # not contracting: the LU is too far from the solution's matrix
            return None
        last = change
    return None


def _run_bvp(spec, fns: TpbvpFunctions, bcs: BoundaryFunctions, t, y, nu, s, options, *, warm: bool,
             refine: bool = True, tol: float | None = None) -> BvpResult:
    p = spec.p
    n = y.shape[0]
    nx = n // 2
    k = bcs.n_params
    fun, jac_t, bc_a, bc_b = collocation_closures(spec, fns, bcs, p, s)

    def jac(yy):
        return fns.columns("ode_jac", yy, p, s).reshape(n, n, yy.shape[1], order="F")

    da = np.zeros((nx, n))
    da[:, :nx] = np.eye(nx)

    # at least 1.5 times the frequency-sized mesh: three modes per link need 18,088 nodes on case 1, more
    # than 600,000 unknowns allow
    max_nodes = options.max_nodes or max(1000, 600_000 // n, int(1.5 * t.size))
    if warm and options.max_nodes is None:
        max_nodes = min(max_nodes, max(1000, NODE_GROWTH * t.size))
    if options.engine is Engine.COLLOCATION:
        # a warm start is on the guess's mesh already: when Newton fails there, finer meshes do not rescue it
        # (measured: payload steps that fail refined on to 17,000 nodes for 40 s), the caller's continuation does.
        # Near the solution its Newton matrix takes the midpoint Jacobians as the mean of the nodes' (half the
        # Jacobian evaluations; collocation.AVERAGED_MATRIX_DEFECT). A cold start keeps the exact matrix: far from
        # the solution, which basin its Newton path ends in depends on the matrix (measured: a default seed past a
        # fold converged to another extremal with the averaged one, and failed with the exact one, as before)
        return solve_collocation(fun, jac_t, bc_a, bc_b, t, y, nu if k else None, tol=tol or options.tol,
                                 refine=refine, max_nodes=max_nodes, max_iter=options.max_iter,
                                 refine_unconverged=not warm, exact_matrix=not warm)

    def bc(ya, yb, pp=None):
        return np.concatenate([bc_a(ya)[0], bc_b(yb, pp)[0]])

    def bc_jac(ya, yb, pp=None):
        _, db, dp = bc_b(yb, pp)
        ja = np.vstack([da, np.zeros((db.shape[0], n))])
        jb = np.vstack([np.zeros((nx, n)), db])
        if k:
            return ja, jb, np.vstack([np.zeros((nx, k)), dp])
        return ja, jb

    def fun_p(tt, yy, pp=None):
        return fun(yy)

    def jac_p(tt, yy, pp=None):
        J = jac(yy)
        return (J, np.zeros((n, k, yy.shape[1]))) if k else J

    kwargs = dict(fun_jac=jac_p, bc_jac=bc_jac, tol=options.tol, max_nodes=max_nodes, verbose=options.verbose)
    try:
        sol = solve_bvp(fun_p, bc, t, y, p=nu, **kwargs) if k else solve_bvp(fun_p, bc, t, y, **kwargs)
    except MemoryError:
        return BvpResult(x=t, y=y, p=nu if k else None, sol=lambda tt: np.vstack([np.interp(tt, t, row) for row in y]),
                         status=4, message=f"solve_bvp ran out of memory (n = {n} equations); use Engine.COLLOCATION",
                         success=False, niter=0, rms_residuals=np.full(max(t.size - 1, 1), np.inf))
    return BvpResult(x=sol.x, y=sol.y, p=sol.p, sol=sol.sol, status=sol.status, message=sol.message,
                     success=sol.success, niter=sol.niter, rms_residuals=sol.rms_residuals)


def solve_indirect(
    spec: OcpSpec,
    options: IndirectOptions | None = None,
    *,
    guess: Trajectory | None = None,
    raise_on_failure: bool = True,
    progress: Callable[[str], None] | None = None,
) -> Trajectory:
    """Solve the spec by Pontryagin's principle and collocation.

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
        Raise :class:`ConvergenceError` (carrying the judged result) instead of returning a failed one.
    progress
        Called with a one-line description of each stage (for a live display).
    Returns
    -------
    Trajectory
        With costates; replayed.
    """
    options = options or IndirectOptions()
    if not isinstance(options, IndirectOptions):
        raise InputError(f"options: solve_indirect takes IndirectOptions, got {type(options).__name__}")
    if spec.avoidance is not None and not spec.potential_active:
        raise InputError("task.avoidance.method = constraint: hard clearance constraints belong to the direct solver "
                         "(--method direct); the indirect solver avoids obstacles through the potential")
    if guess is None and options.seed is Seed.FORESHORTENING:
        from madl.ocp.indirect.homotopy import solve_by_foreshortening

        traj = solve_by_foreshortening(spec, options, progress)
        if raise_on_failure and not traj.success:
            raise ConvergenceError(f"indirect solve failed: {traj.message}", traj)
        return traj
    # continue in eta unless the guess was already solved clear of these obstacles (e.g. a nearby payload)
    solved_around = (guess is not None and guess.clearance is not None and not guess.clearance["collides"]
                     and guess.solver_stats.get("avoidance") == repr(spec.avoidance))
    if spec.potential_active and options.eta_continuation and not solved_around:
        traj = _solve_with_eta_continuation(spec, options, guess, progress)
    else:
        traj = _solve_once(spec, options, guess, progress)
    if raise_on_failure and not traj.success:
        raise ConvergenceError(f"indirect solve failed: {traj.message}", traj)
    return traj


def _solve_with_eta_continuation(spec, options, guess, progress) -> Trajectory:
    """The potential's weight raised in steps, each solve seeded by the last (eq. 3.11 is stiff near ρ0)."""
    say = progress or (lambda text: None)
    av = spec.avoidance
    steps, spent, iterations = [], 0.0, 0
    for frac in (*sorted(options.eta_continuation), 1.0):
        say(f"potential weight {frac:g}·eta")
        sub = spec if frac == 1.0 else dataclasses.replace(spec, avoidance=dataclasses.replace(av, eta=frac * av.eta),
                                                           _cache={})
        traj = _solve_once(sub, options, guess, progress)
        spent, iterations = spent + traj.solve_time_s, iterations + traj.iterations
        steps.append(f"{frac:g}·eta: {traj.status.value}")
        # an intermediate problem may graze the obstacle or miss its replay: it still seeds the next one
        if traj.status in (SolveStatus.NOT_CONVERGED, SolveStatus.INFEASIBLE):
            break
        guess = traj
    if frac != 1.0:  # stopped early: the result is a failure of the real problem, not a solution of a weaker one
        traj = dataclasses.replace(traj, status=SolveStatus.NOT_CONVERGED)
    return dataclasses.replace(traj, message=f"{traj.message}; continuation in eta: {', '.join(steps)}",
                               solve_time_s=spent, iterations=iterations,
                               solver_stats={**traj.solver_stats, "eta_steps": steps})


def _mesh(spec, options, omega_max: float, phase: float) -> np.ndarray:
    n = options.intervals or intervals_for(spec.tf, omega_max, phase_per_interval=phase, minimum=options.min_intervals)
    return np.linspace(0.0, spec.tf, n + 1)


def _solve_once(spec, options: IndirectOptions, guess, progress) -> Trajectory:
    say = progress or (lambda text: None)
    lay = spec.layout
    start = time.perf_counter()
    omega_max = highest_frequency(spec.model, [spec.x0, spec.terminal.x_goal], spec.payload)
    if guess is not None and guess.x.shape[0] == lay.nx and np.isfinite(guess.omega_max_path):
        # the arm stiffens as it folds (case 1: 281 -> 365 rad/s): size the mesh for the guess's path too
        omega_max = max(omega_max, float(guess.omega_max_path))
    t_fine = _mesh(spec, options, omega_max, options.phase_per_interval)
    if (guess is not None and options.intervals is None and guess.method is Method.INDIRECT
            and guess.x.shape[0] == lay.nx and guess.mesh_intervals + 1 >= 0.8 * t_fine.size):
        # a warm start continues on the guess's own (refined) mesh: it already resolves the solution's
        # features, and the guess needs no interpolation there (the refinement still adds nodes if needed)
        t_fine = guess.t[0::2] * (spec.tf / guess.tf)
    coarse = (guess is None and options.intervals is None and options.coarse_phase_per_interval is not None
              and omega_max > 0 and options.engine is Engine.COLLOCATION)
    t = _mesh(spec, options, omega_max, options.coarse_phase_per_interval) if coarse else t_fine
    if t.size >= t_fine.size:
        coarse, t = False, t_fine
    say("seeding states and costates")
    x, lam, seed_note = _seed(spec, options, guess, t)
    y = np.vstack([x, lam])
    say("building the TPBVP functions")
    fns = tpbvp_functions(spec, bounded=False, compile=options.compile)
    bcs = boundary_functions(spec)
    nu = nu_guess(spec, bcs, y[:, -1])
    stages = []
    if coarse:
        say(f"{options.engine.value} on a coarse mesh of {t.size} nodes (unbounded)")
        # only a start for the final mesh: converged to 10·tol
        pre = _run_bvp(spec, fns, bcs, t, y, nu, 1.0, options, warm=False, refine=False, tol=10 * options.tol)
        stages.append(("coarse mesh", pre.status, pre.niter, pre.x.size, pre.stats))
        pre.lu = None
        if pre.success:
            # the arm stiffens as it folds: size the final mesh for the coarse solution's path too
            samples = np.linspace(0, pre.x.size - 1, 13).astype(int)
            omega_path = highest_frequency(spec.model, [pre.y[: lay.nx, k] for k in samples], spec.payload)
            if omega_path > omega_max:
                omega_max = omega_path
                t_fine = _mesh(spec, options, omega_max, options.phase_per_interval)
        if np.all(np.isfinite(pre.y)):  # even an unconverged coarse solve is a better start than the seed
            y, nu = pre.sol(t_fine), pre.p if bcs.n_params else nu
        else:
            y = np.vstack([np.interp(t_fine, t, r) for r in y])
        t = t_fine
    s_final, bounded_used, sol = 1.0, False, None
    if _saturated_guess(spec, options, guess):  # (a guess means no coarse stage)
        # a saturated solution of a nearby problem (e.g. the last payload of a feasible continuation) starts the
        # bounded TPBVP at the final width at once: its unbounded optimum is far from it (measured, rigid case 1,
        # from 17.7 kg: the unbounded stage fails from the saturated guess at 19.6-21 kg)
        s = options.saturation_widths[-1]
        say(f"{options.engine.value} with smooth saturation width {s:g}·K1, from the saturated guess")
        bfns = tpbvp_functions(spec, bounded=True, compile=options.compile)
        warm_sol = _run_bvp(spec, bfns, bcs, t, y, nu, s, options, warm=True, refine=options.refine)
        stages.append((f"saturation width {s:g} from the saturated guess", warm_sol.status, warm_sol.niter,
                       warm_sol.x.size, warm_sol.stats))
        if warm_sol.success or not options.saturated_fallback:
            sol, fns, s_final, bounded_used = warm_sol, bfns, s, True
        else:
            warm_sol.lu = None
    if sol is None:
        say(f"{options.engine.value} on {t.size} nodes (unbounded)")
        sol = _run_bvp(spec, fns, bcs, t, y, nu, 1.0, options, warm=guess is not None, refine=options.refine)
        stages.append(("unbounded", sol.status, sol.niter, sol.x.size, sol.stats))
    if not bounded_used and sol.success and spec.impose_bounds and spec.bounds is not None:
        u = fns.columns("control", sol.y, spec.p, 1.0)
        if options.bounded_always or float(np.max(torque_ratio(u, sol.y[lay.x_actuated_speeds], spec.bounds))) > 1.0:
            bounded_used = True
            fns = tpbvp_functions(spec, bounded=True, compile=options.compile)
            for s in options.saturation_widths:
                say(f"{options.engine.value} with smooth saturation width {s:g}·K1")
                sol.lu = None  # only the last stage's factorisation is wanted (for the tangent), and it is large
                sol = _run_bvp(spec, fns, bcs, sol.x, sol.y, sol.p if bcs.n_params else None, s, options,
                               warm=guess is not None, refine=options.refine)
                stages.append((f"saturation width {s:g}", sol.status, sol.niter, sol.x.size, sol.stats))
                s_final = s
                if not sol.success:
                    break
    slope = payload_slope(spec, fns, bcs, sol, s_final) if options.payload_slope and sol.success else None
    sol.lu = None  # hundreds of MB at two modes per link: not kept beyond this solve
    wall = time.perf_counter() - start
    say("replaying the torques")
    raw = _raw_solution(spec, fns, sol, s_final, bounded_used, stages, seed_note, wall, omega_max, t_fine.size - 1,
                        options, bcs)
    traj = finish(spec, raw, do_replay=options.replay, compile=options.compile)
    return traj if slope is None or not traj.success else dataclasses.replace(traj, payload_slope=slope)


def _saturated_guess(spec, options: IndirectOptions, guess) -> bool:
    """The guess is a converged indirect solution of the same robot with its torques saturated at the final width."""
    return (guess is not None and spec.impose_bounds and spec.bounds is not None and guess.success
            and guess.method is Method.INDIRECT and guess.x.shape[0] == spec.layout.nx
            and guess.solver_stats.get("saturation_width") == options.saturation_widths[-1])


def _raw_solution(spec, fns, sol: BvpResult, s_final, bounded_used, stages, seed_note, wall, omega_max, n0,
                  options, bcs) -> RawSolution:
    """The solution at the nodes and interval midpoints (Simpson's points), its cost and the dense torques."""
    lay = spec.layout
    tn = sol.x
    tt = np.empty(2 * tn.size - 1)
    tt[0::2], tt[1::2] = tn, 0.5 * (tn[:-1] + tn[1:])
    yy = sol.sol(tt)
    yy[:, 0::2] = sol.y
    m = tt.size
    u = fns.columns("control", yy, spec.p, s_final)
    Lval = sum(spec.running_cost(yy[: lay.nx], u).values())
    hk = np.diff(tn)
    weights = np.zeros(m)
    weights[0:-1:2] += hk / 6
    weights[2::2] += hk / 6
    weights[1::2] += 4 * hk / 6
    cost = float(weights @ Lval)  # Simpson's rule, the collocation's own quadrature
    td = np.append((tn[:-1, None] + np.diff(tn)[:, None] * np.linspace(0, 1, 5)[None, :-1]).ravel(), tn[-1])
    ud = fns.columns("control", sol.sol(td), spec.p, s_final)
    collocation = float(np.max(sol.rms_residuals)) if sol.rms_residuals.size else 0.0
    stage_text = ", ".join(f"{name}: {'ok' if st == 0 else f'status {st}'}" for name, st, *_ in stages)
    engine = options.engine.value
    if sol.success:
        message = f"{engine} converged on {tn.size} nodes (max residual {collocation:.2g}); seed: {seed_note}"
        if bounded_used:
            message += f"; bounds by smooth saturation down to width {s_final:g}·K1"
    else:
        message = (f"{engine} did not converge: {sol.message} (max residual {collocation:.3g}); stages: {stage_text}; "
                   f"seed: {seed_note}")
    return RawSolution(
        method=Method.INDIRECT,
        scheme=f"hermite-simpson collocation ({engine})",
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
            "stages": [{"stage": a, "status": b, "iterations": c, "nodes": d, **(e or {})} for a, b, c, d, e in stages],
            "seed": seed_note,
            "initial_intervals": n0,
            "tip_multipliers": None if bcs.n_params == 0 or sol.p is None else np.asarray(sol.p).tolist(),
            "saturation_width": s_final if bounded_used else None,
            "quadrature_weights": weights,
        },
        replay_torques=(td, ud),
    )


def trajectory_from_bvp(spec, options: IndirectOptions, sol: BvpResult, note: str, wall: float) -> Trajectory:
    """A judged, replayed Trajectory from a converged unbounded TPBVP solution of ``spec`` (e.g. a branch point)."""
    fns = tpbvp_functions(spec, bounded=False, compile=options.compile)
    bcs = boundary_functions(spec)
    omega_max = highest_frequency(spec.model, [spec.x0, spec.terminal.x_goal], spec.payload)
    stages = [("continuation", sol.status, sol.niter, sol.x.size, sol.stats)]
    raw = _raw_solution(spec, fns, sol, 1.0, False, stages, note, wall, omega_max, sol.x.size - 1, options, bcs)
    return finish(spec, raw, do_replay=options.replay, compile=options.compile)
