"""Following one extremal along the payload: pseudo-arclength continuation of the collocated TPBVP.

Symbols
-------
z = [vec Y; ν]       the collocation unknowns (Y: (n, M) states and costates at the mesh nodes, ν the tip
                     multipliers), N of them; the mesh is the start's and stays fixed along the branch
m                    the payload mass [kg]; it enters the residual through the model's parameters p(m)
R(z, m) = 0          the collocation and boundary equations (:mod:`madl.ocp.indirect.collocation`)
J = ∂R/∂z, R_m       the Newton matrix and the payload derivative (a forward difference in m)
‖(ζ, μ)‖²_W          = θ·(1/N) Σ_j (ζ_j / s_j)² + μ²: each unknown relative to its own size s_j (its largest
                     magnitude along the start), weighted by θ = 0.01 against the payload. Unweighted, a unit
                     of arclength was 0.3 kg: the fast modes' costates move by 3 times their size per kg
                     (their vibration's phase at tf shifts with the frequencies), in directions in which the
                     equations are nearly linear, so Newton's corrector does not need them predicted; θ
                     keeps the step a step in m except near a fold, where τ_m → 0 and z takes over

Keller's pseudo-arclength method (Keller, *Numerical solution of bifurcation and nonlinear eigenvalue
problems*, 1977; Allgower & Georg, *Introduction to Numerical Continuation Methods*, SIAM 2003, ch. 2).
The branch {(z, m): R(z, m) = 0} is parameterised by its arclength s. From a point (z₀, m₀) with unit
tangent τ = (τ_z, τ_m), J τ_z + R_m τ_m = 0, the predictor steps to (z₀, m₀) + Δs·τ and the corrector
solves, by Newton's method on the bordered matrix,

    R(z, m) = 0,    ⟨τ, (z − z₀, m − m₀)⟩_W = Δs.

The bordered matrix [[J, R_m], [τ_zᵀW, τ_m]] stays regular where J itself turns singular: at a turning
point (fold) of the branch in m, where τ_m changes sign. So the continuation passes a fold, and the
fold is located where τ_m = 0 (linear interpolation between the two points around it). The bordered
systems are solved by block elimination with J's banded LU (Keller's bordering algorithm): a sparse LU
of the bordered matrix itself pivots the dense border row upwards and fills the whole factor (measured:
one mode per link, 79,000 unknowns, out of memory). The smallest singular value of J (inverse
iteration with the factorisation) says how close a point is to a singular Newton matrix.
"""

from __future__ import annotations

import dataclasses
import enum
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import csc_matrix
from scipy.sparse.linalg import splu

from madl.ocp.indirect.collocation import BvpResult, _collocation, collocation_residuals, residual_vector
from madl.ocp.indirect.newton_matrix import BandLU, newton_matrix, newton_matrix_seconds
from scipy.interpolate import CubicHermiteSpline

__all__ = ["BranchPoint", "PayloadBranch", "LighterBranch", "HomotopyBranch", "path_point", "BranchEnd", "BranchEndKind", "probe", "follow_branch", "across_fold", "smallest_singular_value", "THETA", "HOMOTOPY_FIRST_STEP", "HOMOTOPY_STEPS", "HOMOTOPY_BUDGET_S",
           "tangent_guess", "tangent_predictor", "TangentPredictors"]

# the corrector goes on past its iteration limit while the squared norm of its correction falls by this factor
CONTRACTING = 0.3
# a second-order prediction is used up to this multiple of the distance between its two points. Measured, case 1,
# two modes per link, bending damped (β = 1.2e-4 s), the touch search's unbounded branch: one step on, from two
# points 0.25 kg apart, it converged with 2 Newton matrices where the tangent needed 3 (to 2.5, 3.75 and 5.0 kg);
# two steps on, once where the tangent failed (2.75 kg). The nonlinear links' search took 31 solves with 2, 35 with 1.
# Linear links did worse with it either way (touch_evaluator's second_order)
SECOND_ORDER_REACH = 2.0
THETA = 0.01  # weight of the solution's change against the payload's in the arclength (see the module docstring)
# a model homotopy's continuation (:class:`HomotopyBranch` in μ, from where a route's natural steps stall: the added
# damping of madl.payload.damping, the foreshortening of madl.ocp.indirect.homotopy): its first step, and at most this
# many steps (failed ones too) and seconds of Newton matrices as :func:`newton_matrix_seconds` counts them, whichever
# comes first. Measured on case 1, two modes per link: at 1.0 kg (from an added β of 1.78e-5 s) the damped extremal
# turns back at 1.71e-5 s, μ = 0.04 away; linear links at 1.5 kg, from the stall at 3.29e-6 s, it turns back at
# 8.77e-7 s, found at step 63 (252 s of wall time), where the payload continuation's limit of 60 steps stopped 3 short
HOMOTOPY_FIRST_STEP, HOMOTOPY_STEPS, HOMOTOPY_BUDGET_S = 0.05, 120, 480.0


class _Bordered:
    """Keller's bordering: x₂ = J⁻¹ r_m once, then per right-hand side x₁ = J⁻¹ r, ξ = (g − cᵀx₁)/(d − cᵀx₂)."""

    def __init__(self, lu, b, c, d, x2=None):
        self.lu, self.c, self.d = lu, c, d
        self.x2 = lu.solve(b) if x2 is None else x2
        self.den = d - float(c @ self.x2)

    def solve(self, rhs):
        r, g = rhs[:-1], rhs[-1]
        x1 = self.lu.solve(r)
        xi = (g - float(self.c @ x1)) / self.den
        return np.concatenate([x1 - xi * self.x2, [xi]])


@dataclass
class BranchPoint:
    """A converged point of the branch: the solution at payload ``m`` and the branch's unit tangent there."""

    m: float
    y: np.ndarray  # (n, M)
    nu: np.ndarray  # (k,)
    tau_z: np.ndarray  # (N,)
    tau_m: float
    t: np.ndarray  # (M,) mesh
    corrector_iterations: int = 0
    arclength: float = 0.0
    sol: BvpResult | None = field(default=None, repr=False)


def smallest_singular_value(lu, size: int, iterations: int = 6, seed: int = 0) -> float:
    """Estimate σ_min of the factorised matrix: 1/‖A⁻¹‖₂ by power iteration on A⁻ᵀA⁻¹ (two solves per step)."""
    rng = np.random.default_rng(seed)
    v = rng.standard_normal(size)
    v /= np.linalg.norm(v)
    growth = 0.0
    for _ in range(iterations):
        w = lu.solve(lu.solve(v), trans="T")
        growth = np.linalg.norm(w)
        if not np.isfinite(growth) or growth == 0.0:
            return 0.0
        v = w / growth
    return float(1.0 / np.sqrt(growth))


class PayloadBranch:
    """The branch of one extremal of ``spec``'s TPBVP as the payload changes.

    Parameters
    ----------
    spec
        The problem; its payload is the start's.
    options
        IndirectOptions (tolerance, compile).
    start
        A converged indirect solution of ``spec`` (its mesh nodes become the branch's mesh). An unbounded
        one continues the unbounded TPBVP; one with its torques saturated (``saturation_width`` in its
        solver stats) continues the bounded TPBVP at that smooth-saturation width.
    """

    def __init__(self, spec, options, start):
        from madl.ocp.indirect.solver import boundary_functions, nu_guess
        from madl.ocp.indirect.tpbvp import tpbvp_functions

        width = start.solver_stats.get("saturation_width")
        bounded = width is not None and spec.bounds is not None
        self.spec = spec.with_bounds(bounded)
        self.options = options
        self.s = float(width) if bounded else 1.0
        self.fns = tpbvp_functions(self.spec, bounded=bounded, compile=options.compile)
        self.bcs = boundary_functions(self.spec)
        lay = self.spec.layout
        self.nx = lay.nx
        self.n = 2 * lay.nx
        self.k = self.bcs.n_params
        t = start.t[0::2]
        y = np.vstack([start.x, start.lam])[:, 0::2]
        if start.solver_stats.get("tip_multipliers") is not None:
            nu = np.asarray(start.solver_stats["tip_multipliers"], dtype=float)
        else:
            nu = nu_guess(self.spec, self.bcs, y[:, -1]) if self.k else np.zeros(0)
        self.t = t
        self.M = t.size
        self.N = self.n * self.M + self.k
        self.scale_y = np.maximum(1.0, np.max(np.abs(y), axis=1))
        self.weights = THETA * np.concatenate([np.tile(1.0 / self.scale_y**2, self.M), np.ones(self.k)]) / self.N
        self.stats = {"residuals": 0, "jacobians": 0, "factorizations": 0, "time_s": 0.0}
        self._p_cache: dict = {}
        m0 = self._start_value()
        z = self._pack(y, nu)
        # the start, converged on this mesh (it is already, to its solver's tolerance), and its tangent
        self.points: list[BranchPoint] = []
        z, ok, its = self._natural_newton(z, m0)
        if not ok:
            raise RuntimeError("the start does not converge on its own mesh")
        tau_z, tau_m = self._tangent(z, m0, None)
        self.points.append(self._point(z, m0, tau_z, tau_m, its, 0.0))

    # ------------------------------------------------------------------ the parameter continued (hooks)
    #: the parameter continued, and what lies past the end of the branch, for messages
    parameter, beyond = "payload", "at heavier payloads"

    def _start_value(self) -> float:
        return float(self.spec.payload[0])

    #: where the target of :func:`follow_branch` lies from the start's value, for messages
    ahead = "above"

    def describe(self, value: float) -> str:
        """A value of the continued parameter, for messages."""
        return f"{value:.5g} kg"

    def _admissible(self, value: float) -> bool:
        """Whether the continued parameter may take ``value`` (a payload, μ: not below 0)."""
        return value >= 0.0

    def _out_of_range(self, last: float) -> str:
        return f"the branch reaches the parameter's 0 (at {self.describe(last)} it heads below)"

    # ------------------------------------------------------------------ pieces
    def _pack(self, y, nu):
        return np.concatenate([y.ravel(order="F"), nu])

    def _unpack(self, z):
        return z[: self.n * self.M].reshape(self.n, self.M, order="F"), z[self.n * self.M :]

    def _p(self, m: float) -> np.ndarray:
        key = round(m, 12)
        if key not in self._p_cache:
            if len(self._p_cache) > 64:
                self._p_cache.clear()
            self._p_cache[key] = self.spec.model.parameters([m, float(self.spec.payload[1])])
        return self._p_cache[key]

    def _funs(self, m: float):
        from madl.ocp.indirect.solver import collocation_closures

        return collocation_closures(self.spec, self.fns, self.bcs, self._p(m), self.s)

    def _residual(self, z, m):
        fun, _, bc_a, bc_b = self._funs(m)
        y, nu = self._unpack(z)
        self.stats["residuals"] += 1
        return residual_vector(fun, bc_a, bc_b, self.t, y, nu)

    def _defects(self, z, m):
        """(max scaled collocation defect, max boundary residual) — the Newton engine's own test."""
        fun, _, bc_a, bc_b = self._funs(m)
        y, nu = self._unpack(z)
        c, f, _, _ = _collocation(fun, self.t, y)
        scale = 1.0 + np.max(np.abs(f), axis=1, keepdims=True)
        col = float(np.max(np.abs(c) / np.diff(self.t) / scale))
        ra = bc_a(y[:, 0])[0]
        rb = bc_b(y[:, -1], nu)[0]
        return col, max(np.max(np.abs(ra), initial=0.0), np.max(np.abs(rb), initial=0.0))

    def _jacobian(self, z, m) -> csc_matrix:
        fun, jac_t, bc_a, bc_b = self._funs(m)
        y, nu = self._unpack(z)
        _, _, ym, _ = _collocation(fun, self.t, y)
        Ja = bc_a(y[:, 0])[1]
        _, Jb, Jp = bc_b(y[:, -1], nu)
        self.stats["jacobians"] += 1
        return newton_matrix(jac_t, self.t, y, ym, Ja, Jb, Jp)

    def _r_m(self, z, m, r0=None):
        dm = 1e-5 * max(1.0, abs(m))
        r0 = self._residual(z, m) if r0 is None else r0
        return (self._residual(z, m + dm) - r0) / dm

    def _factorized(self, z, m):
        """The LU of J at (z, m): LAPACK's band without tip multipliers (:class:`BandLU`), else SuperLU."""
        self.stats["factorizations"] += 1
        if self.k == 0:
            fun, jac_t, bc_a, bc_b = self._funs(m)
            y, nu = self._unpack(z)
            _, _, ym, _ = _collocation(fun, self.t, y)
            self.stats["jacobians"] += 1
            return BandLU(jac_t, self.t, y, ym, bc_a(y[:, 0])[1], bc_b(y[:, -1], nu)[1])
        return splu(self._jacobian(z, m), permc_spec="NATURAL", diag_pivot_thresh=1.0)

    def _bordered_lu(self, z, m, r_m, row_z, row_m):
        """A solver of [[J, r_m], [row_zᵀ, row_m]]·[x; ξ] = [r; g] at (z, m) by block elimination with J's LU."""
        return _Bordered(self._factorized(z, m), r_m, row_z, row_m)

    def _tangent(self, z, m, previous):
        """The unit tangent at (z, m), oriented like ``previous`` (or towards larger values of the parameter, e.g.
        heavier payloads, at the start).

        Where J is regular the tangent is along (−J⁻¹R_m, 1); the factorisation and J⁻¹R_m are kept for the
        next corrector, bordered with the new tangent.
        """
        r_m = self._r_m(z, m)
        # the last point's factorisation goes first (0.47 GB at two modes per link, 1.5 GB at three); where this one
        # fails, the next step refactorises the last point (:meth:`_step`)
        self._lu = None
        lu = self._factorized(z, m)
        x2 = lu.solve(r_m)
        tau_z, tau_m = -x2, 1.0
        norm = np.sqrt(float(np.sum(self.weights * tau_z**2)) + tau_m**2)
        tau_z, tau_m = tau_z / norm, tau_m / norm
        if previous is not None and float(np.sum(self.weights * tau_z * previous[0])) + tau_m * previous[1] < 0:
            tau_z, tau_m = -tau_z, -tau_m  # keep the direction of travel: past a fold, m decreases
        self._lu = _Bordered(lu, r_m, self.weights * tau_z, tau_m, x2=x2)
        return tau_z, tau_m

    def _natural_newton(self, z, m, max_iter: int = 20):
        """Newton at fixed m (for the start, and to land exactly on a payload)."""
        tol = 1e-3 * self.options.tol
        its = 0
        lu = None
        for its in range(max_iter + 1):
            col, bcr = self._defects(z, m)
            if col <= tol and bcr <= 1e-8:
                return z, True, its
            if lu is None or its % 3 == 0:
                lu = None  # (freed before the next is built)
                lu = self._factorized(z, m)
            step = lu.solve(self._residual(z, m))
            if not np.all(np.isfinite(step)):
                return z, False, its
            alpha, cost = 1.0, float(step @ step)
            for _ in range(8):
                trial = z - alpha * step
                r_new = self._residual(trial, m)
                if np.all(np.isfinite(r_new)):
                    s_new = lu.solve(r_new)
                    if float(s_new @ s_new) < (1 - 0.4 * alpha) * cost:
                        break
                alpha *= 0.5
            else:
                return z, False, its
            z = trial
        return z, False, its

    def _point(self, z, m, tau_z, tau_m, its, s) -> BranchPoint:
        y, nu = self._unpack(z)
        return BranchPoint(m=m, y=y.copy(), nu=nu.copy(), tau_z=tau_z, tau_m=tau_m, t=self.t, corrector_iterations=its,
                           arclength=s)

    # ------------------------------------------------------------------ the continuation
    def step(self, ds: float, max_iter: int = 8, max_contracting: int = 16) -> tuple[BranchPoint | None, str]:
        """One predictor–corrector step of arclength ``ds`` from the last point; (the new point, or None; why).

        The corrector stops after ``max_iter`` iterations unless its correction still shrinks fast (its squared
        norm by CONTRACTING a step), then after ``max_contracting``; and at once where it diverges: from its 3rd
        iteration on the correction is 10 times the smallest one so far, or from its 5th larger than it. Measured
        near the fold of case 1 (one mode per link): of 19 failed steps, 4 were contracting by 0.17-0.24 at their
        8th iteration, and 9 were growing to 10^2-10^3 times their smallest correction, at 0.3 s a fresh bordered
        matrix each; converging ones had grown by at most 3.3 times before they fell.
        """
        try:
            return self._step(ds, max_iter, max_contracting)
        except RuntimeError as exc:  # a singular Newton matrix at an iterate (at a fold, J itself is singular)
            return None, f"the corrector met a singular Newton matrix ({exc})"

    def _step(self, ds: float, max_iter: int, max_contracting: int) -> tuple[BranchPoint | None, str]:
        start = time.perf_counter()
        last = self.points[-1]
        z0 = self._pack(last.y, last.nu)
        z, m = z0 + ds * last.tau_z, last.m + ds * last.tau_m
        if not self._admissible(m):
            return None, self._out_of_range(last.m)
        # the bordered matrix of the last point's tangent, refreshed when the corrector struggles
        if self._lu is None:  # (a factorisation failed after the last point's: its own, again)
            self._tangent(z0, last.m, (last.tau_z, last.tau_m))
        lu = self._lu
        tol = 1e-3 * self.options.tol
        row = self.weights * last.tau_z
        prev_cost = best = None
        for its in range(1, max(max_iter, max_contracting) + 1):
            r = self._residual(z, m)
            g = float(row @ (z - z0)) + last.tau_m * (m - last.m) - ds
            if not np.all(np.isfinite(r)):
                self.stats["time_s"] += time.perf_counter() - start
                return None, "the residual became NaN or Inf"
            delta = lu.solve(np.concatenate([r, [g]]))
            cost = float(delta @ delta)
            if prev_cost is not None and cost > 0.5 * prev_cost and its > 2:
                # slow: a fresh bordered matrix at the current iterate (an earlier fresh one freed first; the last
                # point's stays, for a shorter step should this one fail)
                lu = None
                lu = self._bordered_lu(z, m, self._r_m(z, m, r), row, last.tau_m)
                delta = lu.solve(np.concatenate([r, [g]]))
                cost = float(delta @ delta)
            if (its >= 5 and cost > best) or (its >= 3 and cost > 10.0 * best):
                self.stats["time_s"] += time.perf_counter() - start
                return None, (f"the corrector diverges (arclength step {ds:.3g}: its correction at iteration {its} is "
                              f"larger than its smallest)")
            if its > max_iter and cost > CONTRACTING * prev_cost:
                break
            prev_cost, best = cost, cost if best is None else min(best, cost)
            z, m = z - delta[:-1], m - float(delta[-1])
            if not (np.isfinite(m) and self._admissible(m) and abs(m - last.m) <= 4.0 * abs(ds) + 1e-9):
                # the corrector left the step's neighbourhood (measured: a diverging corrector reached −698 kg)
                self.stats["time_s"] += time.perf_counter() - start
                return None, f"the corrector left the step's neighbourhood (at {self.describe(m)})"
            col, bcr = self._defects(z, m)
            if col <= tol and bcr <= 1e-8:
                lu = None  # (a fresh bordered matrix of this step's: freed before the new point's is built)
                tau_z, tau_m = self._tangent(z, m, (last.tau_z, last.tau_m))
                point = self._point(z, m, tau_z, tau_m, its, last.arclength + ds)
                self.points.append(point)
                self.stats["time_s"] += time.perf_counter() - start
                return point, ""
        self.stats["time_s"] += time.perf_counter() - start
        return None, f"the corrector did not converge in {its} iterations (arclength step {ds:.3g})"

    def land(self, m_target: float, max_iter: int = 20, near: BranchPoint | None = None) -> BranchPoint | None:
        """The branch's solution at exactly ``m_target``, from the nearest point's tangent prediction (or from
        ``near``'s: past a fold the branch has points near ``m_target`` on both of its sides).

        The point is not added to the branch (it may lie between two of its points).
        """
        near = min(self.points, key=lambda pt: abs(pt.m - m_target)) if near is None else near
        if abs(near.tau_m) < 1e-12:
            return None
        ds = (m_target - near.m) / near.tau_m
        z = self._pack(near.y, near.nu) + ds * near.tau_z
        z, ok, its = self._natural_newton(z, m_target, max_iter)
        if not ok:
            return None
        y, nu = self._unpack(z)
        return BranchPoint(m=m_target, y=y, nu=nu, tau_z=near.tau_z, tau_m=near.tau_m, t=self.t,
                           corrector_iterations=its, arclength=near.arclength + ds)

    def sigma_min(self, point: BranchPoint) -> float:
        """Smallest singular value of the Newton matrix ∂R/∂z at ``point`` (scaled unknowns)."""
        z = self._pack(point.y, point.nu)
        J = self._jacobian(z, point.m)
        # in the scaled unknowns z/s, so that the value compares across the branch and does not mix units
        s = np.concatenate([np.tile(self.scale_y, self.M), np.ones(self.k)])
        try:
            lu = splu(csc_matrix(J @ csc_matrix((s, (np.arange(self.N), np.arange(self.N))), shape=(self.N, self.N))),
                      permc_spec="NATURAL", diag_pivot_thresh=1.0)
        except RuntimeError:  # an exactly zero pivot: singular to working precision (met at a fold's vertical point)
            return 0.0
        return smallest_singular_value(lu, self.N)

    def guess_at(self, point: BranchPoint, like):
        """The Trajectory ``like`` (a solution on this branch) with its states and costates those of ``point``:
        a ``guess=`` for a solve at ``point.m``."""
        from scipy.interpolate import CubicSpline

        y = CubicSpline(self.t, point.y, axis=1)(like.t)
        return dataclasses.replace(like, x=y[: self.nx], lam=y[self.nx :],
                                   message=f"{like.message}; moved to {self.describe(point.m)} along its branch by "
                                           f"pseudo-arclength")

    def result_of(self, point: BranchPoint) -> BvpResult:
        """The point as a BvpResult (for madl.ocp.indirect.solver's trajectory assembly)."""
        fun = self._funs(point.m)[0]
        f = fun(point.y)
        res = collocation_residuals(fun, point.t, point.y, f)
        return BvpResult(x=point.t, y=point.y, p=point.nu if self.k else None,
                         sol=CubicHermiteSpline(point.t, point.y, f, axis=1), status=0,
                         message="converged by pseudo-arclength continuation", success=True,
                         niter=point.corrector_iterations, rms_residuals=res,
                         stats={"residual_max": float(np.max(res))})


class LighterBranch(PayloadBranch):
    """The branch of one extremal of ``spec``'s TPBVP towards lighter payloads, from the start's payload m₀.

    The value continued is the payload shed, s = m₀ − m ≥ 0 (``m`` of a :class:`BranchPoint` and of
    :func:`follow_branch`'s :class:`BranchEnd` is s; ``describe(s)`` gives the payload m₀ − s). Each point solves the
    problem at the payload m₀ − s itself, its parameters p(m₀ − s) as a :class:`PayloadBranch`'s, so a fold located
    here is a fold of the payload branch. Where a heavier start's extremal is followed down to a payload whose own
    solve failed, say, or to see where that extremal begins.
    """

    beyond = "at lighter payloads"

    def __init__(self, spec, options, start):
        self._m0 = float(spec.payload[0])
        super().__init__(spec, options, start)

    def _start_value(self) -> float:
        return 0.0

    def describe(self, value: float) -> str:
        return f"{self._m0 - value:.5g} kg"

    def payload_at(self, value: float) -> float:
        """The payload [kg] at the value ``value`` of the payload shed."""
        return self._m0 - float(value)

    def _p(self, s: float) -> np.ndarray:
        return super()._p(self._m0 - s)

    # the ahead/range hooks: any payload shed (a negative one is heavier than the start) while the payload stays
    # positive, with room for the forward difference of the payload derivative (``_r_m``: s + 1e-5·max(1, |s|))
    ahead = "below"

    def _admissible(self, value: float) -> bool:
        return self._m0 - value >= 2e-5 * max(1.0, abs(value))

    def _out_of_range(self, last: float) -> str:
        return f"the branch reaches no payload (at {self.describe(last)} it heads below 0 kg)"


class HomotopyBranch(PayloadBranch):
    """The branch of one extremal of ``spec``'s TPBVP along a path in the model's parameters, at a fixed payload.

    p(μ) = p_from + μ·(p_to − p_from), a straight line: ``start`` solves the problem with p_from (μ = 0), and the
    branch heads towards p_to (μ = 1). With ``p_mid``, the parameters at μ = ½, the path is the quadratic through
    the three. ``spec.model`` must be the derivation the vectors belong to. Every point is a solution of the
    problem with p(μ). Where a model's homotopy parameter enters p linearly (the added Kelvin–Voigt β through
    C = C₀ + β·K, :meth:`~madl.model.model.Model.with_added_damping`), the line is the model at the parameter in
    between; the foreshortening scale λ enters p as a quadratic (the kernels S_jk scale g, and G = ρ∫g gᵀ dx has
    their products: :meth:`~madl.model.model.Model.with_foreshortening`), so its path needs ``p_mid``. A step a
    little past μ = 1 is the path's extension (e.g. a slightly negative added β), which only the corrector
    visits. Here ``m`` of a :class:`BranchPoint`, of
    :meth:`land` and of :func:`follow_branch`'s :class:`BranchEnd` (``payload_kg``) is μ, and ``τ_m`` its
    tangent component; ``describe(μ)``, ``parameter`` and ``beyond`` name it, and what lies past a fold, for
    messages.
    """

    parameter, beyond = "homotopy", "further along the homotopy"

    def __init__(self, spec, options, start, p_from, p_to, describe=None, parameter: str | None = None,
                 beyond: str | None = None, p_mid=None):
        self.parameter = self.parameter if parameter is None else parameter
        self.beyond = self.beyond if beyond is None else beyond
        self._p_from = np.asarray(p_from, dtype=float)
        self._p_to = np.asarray(p_to, dtype=float)
        self._p_mid = None if p_mid is None else np.asarray(p_mid, dtype=float)
        given = [self._p_from, self._p_to] + ([] if self._p_mid is None else [self._p_mid])
        if any(v.shape != self._p_from.shape or not np.all(np.isfinite(v)) for v in given):
            raise ValueError(f"HomotopyBranch: p_from and p_to (and p_mid, if given) must be finite parameter vectors "
                             f"of one shape (shapes {', '.join(str(v.shape) for v in given)})")
        self._describe = describe
        super().__init__(spec, options, start)

    def _start_value(self) -> float:
        return 0.0

    def describe(self, value: float) -> str:
        return f"μ = {value:.5g}" if self._describe is None else self._describe(value)

    def _p(self, mu: float) -> np.ndarray:
        return path_point(self._p_from, self._p_to, mu, self._p_mid)


def path_point(p_from, p_to, mu: float, p_mid=None) -> np.ndarray:
    """The point μ of :class:`HomotopyBranch`'s path: the line from p_from (μ = 0) to p_to (μ = 1), or with
    ``p_mid`` the quadratic through p_from, p_mid (μ = ½) and p_to (Lagrange's form)."""
    mu = float(mu)
    if p_mid is None:
        return p_from + mu * (p_to - p_from)
    return (1.0 - mu) * (1.0 - 2.0 * mu) * p_from + 4.0 * mu * (1.0 - mu) * p_mid + mu * (2.0 * mu - 1.0) * p_to


class BranchEndKind(enum.Enum):
    FOLD = "fold"  # the payload turns back: τ_m changed sign; this extremal does not exist beyond
    STALLED = "stalled"  # the corrector failed even at the smallest arclength step, before any fold


@dataclass(frozen=True)
class BranchEnd:
    """Where the continuation of one extremal in the payload ends, and why.

    Attributes
    ----------
    kind
        FOLD or STALLED.
    payload_kg
        FOLD: the fold's payload (the largest m of the branch, from a parabola through the three points
        around the turn); STALLED: the last converged payload.
    sigma_min
        Smallest singular value of the scaled Newton matrix at the branch point nearest ``payload_kg``, and
        ``sigma_min_start`` the same at the probe's start (a fold drives the ratio towards 0).
    tau_m
        The payload component of the unit tangent there (0 at a fold).
    steps, time_s
        Pseudo-arclength steps tried and their wall time.
    """

    kind: BranchEndKind
    payload_kg: float
    sigma_min: float
    sigma_min_start: float
    tau_m: float
    steps: int
    time_s: float
    message: str

    def summary(self) -> dict:
        return {"kind": self.kind.value, "payload_kg": self.payload_kg, "sigma_min": self.sigma_min,
                "sigma_min_start": self.sigma_min_start, "tau_m": self.tau_m, "steps": self.steps,
                "time_s": self.time_s, "message": self.message}


def fold_value(points: list[BranchPoint]) -> float:
    """The largest value of the branch near its turn: the vertex of the parabola m(s) through 3 points (a payload
    for a PayloadBranch, the payload shed for a LighterBranch)."""
    i = max(range(len(points)), key=lambda k: points[k].m)
    lo, hi = max(0, i - 1), min(len(points), i + 2)
    pts = points[lo:hi]
    if len(pts) < 3:
        return points[i].m
    s = np.array([p.arclength for p in pts])
    m = np.array([p.m for p in pts])
    a, b, c = np.polyfit(s - s[1], m, 2)
    if a >= 0:
        return float(m.max())
    return float(max(m.max(), c - b * b / (4 * a)))  # m at the vertex s* = −b/2a


def _ratio(sig: float, sigma0: float) -> float:
    return sig / sigma0 if sigma0 > 0 else float("nan")


def probe(spec, options, start, target_kg: float, *, first_step_kg: float, max_steps: int = 60,
          min_step: float = 1e-6, budget_s: float = 180.0,
          vertical_tau_m: float | None = None) -> tuple[BranchPoint | None, BranchEnd | None, "PayloadBranch | None"]:
    """Follow the extremal of the converged indirect solution ``start`` (at ``spec``'s payload) towards ``target_kg``.

    Pseudo-arclength steps, halved when the corrector fails and grown by 1.3 after a success, until
    the branch passes ``target_kg`` (then (the point at target_kg, None, branch)), turns back at a fold,
    or stalls ((None, BranchEnd, branch)). It stalls after ``max_steps`` steps, or when its Newton matrices
    have cost ``budget_s`` seconds of the reference machine by
    :func:`~madl.ocp.indirect.newton_matrix.newton_matrix_seconds`: a count, not the clock, so the outcome
    does not depend on the machine's load (measured with the clock, two modes per link, on a loaded machine:
    the probe stopped at 8.6042 kg, 1.5 g short of the payload it had to reach, where an earlier run had
    passed it). Measured on a one-link linear arm (EI = 60 N·m², one mode;
    tests/payload/test_branches.py): natural continuation stalls at 1.367 kg with 1/128 kg steps; the
    arclength steps shrink to 1e-4 around the turn at 1.3722 kg, where τ_m changes sign and the scaled
    σ_min falls from 2.5e-4 to 4e-6, and then follow the other side of the fold back to lighter payloads.
    With ``vertical_tau_m``, a point whose tangent's payload component is that small is taken as the fold
    itself: the steps can creep up to a turn without passing it (measured, the bounded branch of rigid
    case 1: 200 steps to τ_m = 3e-9 at 21.8223 kg, σ_min 1.6e-9 of its start's, never negative).
    """
    started = time.perf_counter()
    try:
        branch = PayloadBranch(spec, options, start)
    except RuntimeError as exc:
        return None, BranchEnd(BranchEndKind.STALLED, float(spec.payload[0]), float("nan"), float("nan"),
                               float("nan"), 0, time.perf_counter() - started, str(exc)), None
    return follow_branch(branch, target_kg, first_step=first_step_kg, max_steps=max_steps, min_step=min_step,
                         budget_s=budget_s, vertical_tau_m=vertical_tau_m, started=started)


def follow_branch(branch: PayloadBranch, target: float, *, first_step: float, max_steps: int = 60,
                  min_step: float = 1e-6, budget_s: float = 180.0, vertical_tau_m: float | None = None,
                  started: float | None = None) -> tuple[BranchPoint | None, BranchEnd | None, PayloadBranch]:
    """:func:`probe`'s continuation on a branch already started: towards ``target``, a value of its parameter
    above the start's (a payload, or μ = 1 of a :class:`HomotopyBranch`). Same steps, outcomes and messages."""
    started = time.perf_counter() if started is None else started
    first = branch.points[0]  # its tangent points to larger values of the parameter (PayloadBranch orients it so)
    if target <= first.m:
        raise ValueError(f"probe: target {branch.describe(target)} must be {branch.ahead} the start's "
                         f"{branch.describe(first.m)}")
    target_kg, at = target, branch.describe  # (a payload for a PayloadBranch, μ for a HomotopyBranch)
    sigma0 = branch.sigma_min(first)
    stepper = _Steps(branch, first_step, max_steps, budget_s, min_step)
    ended = None  # why the loop stopped before its steps or budget ran out
    for point in stepper:
        steps = stepper.steps
        if point.m >= target_kg and point.tau_m > 0:
            landed = branch.land(target_kg)
            if landed is not None:
                return landed, None, branch
            ended = f"the branch passes {at(target_kg)} but Newton does not land on it"
            break
        if vertical_tau_m is not None and 0 <= point.tau_m <= vertical_tau_m:  # at the turn itself
            sig = branch.sigma_min(point)
            return None, BranchEnd(
                BranchEndKind.FOLD, float(point.m), sig, sigma0, float(point.tau_m), steps,
                time.perf_counter() - started,
                f"the extremal's branch turns vertical at {at(point.m)} (tangent's {branch.parameter} component "
                f"{point.tau_m:.1e}; smallest singular value of the Newton matrix {sig:.2e}, "
                f"{_ratio(sig, sigma0):.2g} of its value at {at(first.m)}): it does not exist {branch.beyond}"), branch
        if point.tau_m < 0:  # the payload turned back: a fold
            m_fold = fold_value(branch.points)
            near = min(branch.points, key=lambda p: abs(p.m - m_fold))
            sig = branch.sigma_min(near)
            return None, BranchEnd(
                BranchEndKind.FOLD, float(m_fold), sig, sigma0, float(near.tau_m), steps, time.perf_counter() - started,
                f"the extremal's branch turns back at {at(m_fold)} (tangent's {branch.parameter} component changed sign; "
                f"smallest singular value of the Newton matrix {sig:.2e}, {_ratio(sig, sigma0):.2g} of its value at "
                f"{at(first.m)}): it does not exist {branch.beyond}"), branch
    last, steps = branch.points[-1], stepper.steps
    if ended is None:  # its steps or its budget ran out, or its step fell below min_step
        ended = stepper.ended()
    sig = branch.sigma_min(last)
    return None, BranchEnd(
        BranchEndKind.STALLED, float(last.m), sig, sigma0, float(last.tau_m), steps, time.perf_counter() - started,
        f"the arclength continuation stalls at {at(last.m)} ({ended}; smallest "
        f"singular value of the Newton matrix {sig:.2e}, {_ratio(sig, sigma0):.2g} of its value at {at(first.m)})"), branch


def across_fold(branch: PayloadBranch, *, first_step: float, max_steps: int = 400, budget_s: float = 5000.0,
                min_step: float = 1e-6) -> tuple[BranchPoint | None, str]:
    """Another extremal at the start's own value, by switching at a fold: the branch followed past its first fold
    and back to the start's value on the fold's far side (issue 16: "or by switching at a fold").

    The steps are :func:`follow_branch`'s (halved after a failure down to ``min_step``, longer by 1.3 after a
    success) within ``max_steps`` and the Newton-matrix ``budget_s`` (the branch's factorizations so far count).
    Returns (the far side's point at the start's value, "") or (None, why not: the steps or budget spent, the step
    below ``min_step``, a second fold before the start's value, Newton not landing, or landing on the start's own
    solution). The point solves the collocation equations on the branch's mesh; solve the problem from it
    (:meth:`PayloadBranch.guess_at`) to judge and replay it.
    """
    if not (first_step > 0 and max_steps >= 1 and budget_s > 0 and min_step > 0):
        raise ValueError(f"across_fold: first_step = {first_step}, max_steps = {max_steps}, budget_s = {budget_s}, "
                         f"min_step = {min_step}: must be > 0 (max_steps >= 1)")
    start = branch.points[0]
    at = branch.describe
    turned = False
    stepper = _Steps(branch, first_step, max_steps, budget_s, min_step)
    for point in stepper:
        if turned and point.tau_m > 0:  # the far side turned again before it came back
            return None, f"a second fold near {at(point.m)}, before the far side reached {at(start.m)}"
        turned = turned or point.tau_m < 0
        if turned and point.m <= start.m:
            # the last two points bracket the start's value on the far side: land from the nearer, then the other
            for near in sorted(branch.points[-2:], key=lambda p: abs(p.m - start.m)):
                if near.tau_m >= 0:
                    continue
                landed = branch.land(start.m, near=near)
                if landed is not None:
                    break
            else:
                return None, f"the far side passes {at(start.m)} but Newton does not land on it"
            gap = float(np.sqrt(np.sum(branch.weights[: branch.n * branch.M] *
                                       (landed.y.ravel(order="F") - start.y.ravel(order="F")) ** 2)))
            if gap < 1e-6:
                return None, f"the far side lands on the start's own solution at {at(start.m)} (distance {gap:.1e})"
            return landed, ""
    return None, (f"{stepper.ended()} (at {at(branch.points[-1].m)}, "
                  f"{'past the fold' if turned else 'no fold met'})")


class _Steps:
    """The arclength steps of :func:`follow_branch` and :func:`across_fold`: iterating gives each converged point;
    a failed step is halved (the iteration ends below ``min_step``), a converged one makes the next 1.3 times
    longer, and it ends after ``max_steps`` steps or ``budget_s`` of Newton matrices (the branch's factorizations
    so far counted at :func:`~madl.ocp.indirect.newton_matrix.newton_matrix_seconds` each). ``steps`` counts the
    steps tried, failed ones too; :meth:`ended` says which limit ended it."""

    def __init__(self, branch, first_step: float, max_steps: int, budget_s: float, min_step: float):
        self.branch, self.ds, self.max_steps = branch, abs(first_step), max_steps
        self.budget_s, self.min_step = budget_s, min_step
        self.per_matrix = newton_matrix_seconds(branch.t.size, branch.n)
        self.steps, self.why, self._below = 0, "", False

    def __iter__(self):
        branch = self.branch
        while self.steps < self.max_steps and branch.stats["factorizations"] * self.per_matrix < self.budget_s:
            self.steps += 1
            point, self.why = branch.step(self.ds)
            if point is None:
                self.ds *= 0.5
                if self.ds < self.min_step:
                    self._below = True
                    return
                continue
            yield point
            self.ds *= 1.3

    def ended(self) -> str:
        if self._below:
            return f"the arclength step fell below {self.min_step:g}; {self.why}"
        return (f"{self.steps} steps, the most allowed" if self.steps >= self.max_steps else
                f"{self.branch.stats['factorizations']} Newton matrices, a budget of {self.budget_s:g} s at "
                f"{self.per_matrix:.2g} s each") + (f"; its last step failed: {self.why}" if self.why else "")


def tangent_predictor(spec, options, start, previous=None):
    """The converged indirect solution ``start`` (at ``spec``'s payload) as a function of the payload.

    Returns ``predict(m_new)``: ``start`` moved to ``m_new`` along its branch, a Trajectory for ``guess=``
    (its states and costates moved, everything else ``start``'s). To first order, along the tangent:

        y(m_new) ≈ y_b + δ·y'_b,    δ = m_new − m_b,    J·y'_b = −R_m at the start (m_b, y_b).

    The tangent costs one Newton matrix, its LU and two residuals at the start, once: every later payload is a
    multiple of the same derivative (measured, case 1, one mode per link: 0.3-0.4 s a tangent, recomputed after
    every failed step from the same start before). A start solved with ``IndirectOptions(payload_slope=True)``
    brings its own (the solver's last LU, refined: :func:`madl.ocp.indirect.solver.payload_slope`), and none is
    computed here. See :func:`tangent_guess`.

    ``previous``: a converged solution at another payload m_a on the same branch (the one ``start`` was
    continued from). Then, for |δ| <= SECOND_ORDER_REACH·|m_b − m_a|, the quadratic through y_a with the
    start's value and tangent:

        y(m_new) ≈ y_b + δ·y'_b + δ²·c,    c = (y_a − y_b − (m_a − m_b)·y'_b) / (m_a − m_b)²,

    whose error falls as δ³ instead of δ² (beyond that reach, extrapolating the curvature did more harm than
    good, and the tangent alone is used). ``previous`` is interpolated onto the start's nodes if its mesh differs. It
    is not used (first order) unless the tangent predicts it better than the start itself does (in the rms of each
    unknown relative to its size): on one smooth branch the tangent's miss falls as (m_b − m_a)², the start's as
    |m_b − m_a|.

    Raises RuntimeError when the start does not converge on its own mesh or its Newton matrix is singular
    (at a fold, where dy/dm does not exist).
    """
    from scipy.interpolate import CubicSpline

    nodes = start.t[0::2]
    nx, m0 = start.x.shape[0], float(spec.payload[0])
    dy_dm = start.payload_slope  # the solver's own (IndirectOptions.payload_slope), at the start's mesh nodes
    if dy_dm is None or dy_dm.shape != (2 * nx, nodes.size) or abs(start.payload_kg - m0) > 1e-12:
        branch = PayloadBranch(spec, options, start)
        point = branch.points[0]
        if not np.isfinite(point.tau_m) or abs(point.tau_m) < 1e-12:
            raise RuntimeError(f"the branch is vertical at {point.m:.4g} kg (a fold): no tangent in the payload")
        dy_dm, nodes = branch._unpack(point.tau_z / point.tau_m)[0], branch.t
        if not np.all(np.isfinite(dy_dm)):
            raise RuntimeError("the tangent is not finite (singular Newton matrix)")
    slope = CubicSpline(nodes, dy_dm, axis=1)(start.t)  # dy/dm on the start's nodes and midpoints
    y_b = np.vstack([start.x, start.lam])
    curvature, reach = None, 0.0
    if previous is not None and abs(previous.payload_kg - m0) > 1e-12 and previous.x.shape[0] == start.x.shape[0]:
        y_a = np.vstack([previous.x, previous.lam])
        if not np.array_equal(previous.t, start.t):
            y_a = CubicSpline(previous.t * (start.tf / previous.tf), y_a, axis=1)(start.t)
        h = previous.payload_kg - m0
        miss = y_a - y_b - h * slope  # what the tangent leaves of the way back to the previous point
        scale = np.maximum(1.0, np.max(np.abs(y_b), axis=1, keepdims=True))
        # on one smooth branch the tangent goes part of the way back (its miss falls as h², the plain start's as h;
        # measured, case 1, two modes per link, 0.125-0.25 kg apart: 0.12-0.61 of it in the rms); where it does
        # not, the two points are not on one branch: first order
        if np.all(np.isfinite(miss)) and np.sqrt(np.mean((miss / scale) ** 2)) < np.sqrt(np.mean(((y_a - y_b) / scale) ** 2)):
            curvature, reach = miss / h**2, SECOND_ORDER_REACH * abs(h)

    def predict(m_new: float):
        d = m_new - m0
        shift = d * slope
        how = "tangent"
        if curvature is not None and abs(d) <= reach * (1 + 1e-12):
            shift = shift + d**2 * curvature
            how = f"tangent and the curvature through {previous.payload_kg:g} kg"
        return dataclasses.replace(start, x=start.x + shift[:nx], lam=start.lam + shift[nx:], payload_slope=None,
                                   message=f"{start.message}; moved to {m_new:g} kg along the branch's {how}")

    return predict


class TangentPredictors:
    """The last start's :func:`tangent_predictor`, kept for every step tried from that start.

    Called with ``(spec at the start's payload, start, m_new)``: ``start`` moved to ``m_new`` along its tangent, or None
    where there is no tangent (a singular Newton matrix, or the start not converged on its mesh). A new start
    replaces the old one: the continuations step from one start until a step converges.

    ``second_order`` (an attribute a search may switch on as it goes): when the new start is at a payload predicted
    from the old start and on the old start's mesh nodes (a warm start continues on its guess's mesh, so it was
    reached from that prediction), the old start is its ``previous`` point, and the predictions are quadratic
    within reach (:func:`tangent_predictor`).
    """

    def __init__(self, options, second_order: bool = False):
        self.options = options
        self.second_order = second_order
        self._start = None
        self._predict = None
        self._asked: list[float] = []  # the payloads predicted from the current start

    def _continued_from_current(self, start) -> bool:
        """The new start is at a payload predicted from the current one, and its mesh nodes include the current
        start's (a warm start continues on its guess's mesh, refining it at most): reached from that prediction."""
        old = self._start
        return (self.second_order and old is not None and any(abs(start.payload_kg - m) <= 1e-12 for m in self._asked)
                and old.x.shape[0] == start.x.shape[0] and bool(np.all(np.isin(old.t[0::2], start.t[0::2]))))

    def __call__(self, spec, start, m_new: float):
        if start is not self._start:
            previous = self._start if self._continued_from_current(start) else None
            self._start, self._asked = start, []
            try:
                self._predict = tangent_predictor(spec, self.options, start, previous=previous)
            except RuntimeError:
                self._predict = None
        self._asked.append(float(m_new))
        return None if self._predict is None else self._predict(m_new)


def tangent_guess(spec, options, start, m_new: float):
    """The converged indirect solution ``start`` (at ``spec``'s payload) moved to ``m_new`` along its branch's tangent.

    The first-order predictor of natural continuation, y(m_new) ≈ y(m) + (m_new − m)·dy/dm with
    J·dy/dm = −R_m (one Newton matrix, its LU and two residuals at the start). A warm start from the
    plain solution has a zeroth-order error that grows with the step like the shift of the vibration's
    phase at tf, which is why it fails beyond ~1/16 kg on case 1; the tangent carries that shift to
    first order. Measured on paper case 1 (nonlinear links, one mode per link, from 5.5 kg): the plain
    solution converges from 1/16 kg away (5 Newton iterations) and fails from 1/8, 1/4 and 1/2 kg; the
    predicted one converges from all four (2, 3, 4 and 5 iterations).

    Returns a Trajectory for ``guess=`` (its states and costates moved, everything else ``start``'s).
    Raises RuntimeError when the start does not converge on its own mesh or its Newton matrix is singular
    (at a fold, where dy/dm does not exist). Several payloads from one start: :func:`tangent_predictor`.
    """
    return tangent_predictor(spec, options, start)(m_new)
