"""A Newton solver for large two-point boundary-value problems by Hermite–Simpson collocation.

The same collocation as ``scipy.integrate.solve_bvp`` (three-stage Lobatto
IIIA: cubic, fourth order), on a mesh t_0 < … < t_{m−1}:

    y_m = (y_k + y_{k+1})/2 − h/8·(f_{k+1} − f_k)
    c_k = y_{k+1} − y_k − h/6·(f_k + 4 f(y_m) + f_{k+1}) = 0,

with *separated* boundary conditions (rows that depend on y(0) only, and rows
that depend on y(tf) and the parameters only). Ordering the unknowns
[y_0 … y_{m−1}, p] and the equations [bc_a, c_0 … c_{m−2}, bc_b] makes the
Newton matrix block-banded, so an LU factorisation without column reordering
(SuperLU, NATURAL, partial pivoting) stays inside the band: O(m·n³) time and
O(m·n²) memory. solve_bvp's general sparse LU runs out of memory there
(measured: the paper's robot with two modes per link, 38 equations on ~10⁴ nodes).

The CSC arrays are written straight from the blocks (one copy, no sort), and
the Newton iteration reuses a factorisation while full steps keep reducing
the residual (chord steps).

Accuracy: the residual S' − f(S) of the collocation polynomial S is measured
between the collocation points, at the interior points τ = ½ ± √(3/28) of the
five-point Lobatto rule (where solve_bvp measures it too), each component
relative to its own scale 1 + max_t |f_i| over the mesh. (solve_bvp divides by
1 + |f_i(t)| pointwise instead, which for an oscillating component is harsh
wherever f_i crosses zero: on paper case 1 its measure stays at 0.03–0.3 for
meshes whose replays reach the goal to h = 2e-7–2e-5.) Where it exceeds
``residual_tol`` the interval is split (two nodes where it exceeds
100·residual_tol, one otherwise) and Newton continues from the interpolated
solution, up to ``max_nodes`` (``refine=False``: a fixed mesh).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy.interpolate import CubicHermiteSpline
from scipy.sparse.linalg import splu

from madl.ocp.indirect.newton_matrix import BandLU, newton_matrix

__all__ = ["BvpResult", "solve_collocation", "collocation_residuals", "residual_vector"]


@dataclass
class BvpResult:
    """What :func:`solve_collocation` returns (named like solve_bvp's result)."""

    x: np.ndarray
    y: np.ndarray
    p: np.ndarray | None
    sol: Callable
    status: int
    message: str
    success: bool
    niter: int
    rms_residuals: np.ndarray
    stats: dict = field(default_factory=dict)
    lu: object | None = field(default=None, repr=False)  # the last factorised Newton matrix (SuperLU)


_TAU = (0.5 - np.sqrt(3.0 / 28.0), 0.5 + np.sqrt(3.0 / 28.0))


def _collocation(fun, t, y):
    h = np.diff(t)
    f = fun(y)
    ym = 0.5 * (y[:, :-1] + y[:, 1:]) - h / 8 * (f[:, 1:] - f[:, :-1])
    fm = fun(ym)
    c = y[:, 1:] - y[:, :-1] - h / 6 * (f[:, :-1] + 4 * fm + f[:, 1:])
    return c, f, ym, fm


def residual_vector(fun, bc_a, bc_b, t, y, p) -> np.ndarray:
    """The Newton system's right-hand side [bc_a; c_0 … c_{m−2}; bc_b] at (y, p), ordered as the matrix's rows."""
    c = _collocation(fun, t, y)[0]
    return np.concatenate([bc_a(y[:, 0])[0], c.ravel(order="F"), bc_b(y[:, -1], p)[0]])


def collocation_residuals(fun, t, y, f) -> np.ndarray:
    """Largest scaled residual |S'_i − f_i(S)| / (1 + max_t |f_i|) of the cubic Hermite interpolant per interval.

    Measured at τ = ½ ± √(3/28) of each interval (between the collocation points), max over the components.
    """
    spline = CubicHermiteSpline(t, y, f, axis=1)
    h = np.diff(t)
    scale = 1.0 + np.max(np.abs(f), axis=1, keepdims=True)
    worst = np.zeros(t.size - 1)
    for tau in _TAU:
        tt = t[:-1] + tau * h
        s, ds = spline(tt), spline(tt, 1)
        worst = np.maximum(worst, np.max(np.abs(ds - fun(s)) / scale, axis=0))
    return worst


def _refine(t: np.ndarray, residuals: np.ndarray, tol: float) -> np.ndarray:
    """The mesh with one node added in each interval whose residual exceeds tol, two above 100·tol."""
    new = [t[:1]]
    for k in range(t.size - 1):
        a, b = t[k], t[k + 1]
        if residuals[k] > 100 * tol:
            new.append(np.array([a + (b - a) / 3, a + 2 * (b - a) / 3]))
        elif residuals[k] > tol:
            new.append(np.array([0.5 * (a + b)]))
        new.append(np.array([b]))
    return np.concatenate(new)


def solve_collocation(
    fun: Callable[[np.ndarray], np.ndarray],
    jac_t: Callable[[np.ndarray], np.ndarray],
    bc_a: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    bc_b: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]],
    t: np.ndarray,
    y: np.ndarray,
    p: np.ndarray | None = None,
    *,
    tol: float = 1e-4,
    bc_tol: float = 1e-8,
    max_iter: int = 30,
    refine: bool = True,
    max_nodes: int = 100_000,
    refine_unconverged: bool = True,
    exact_matrix: bool = False,
) -> BvpResult:
    """Solve y' = fun(y) with separated boundary conditions by collocation on ``t`` (refined where needed).

    Parameters
    ----------
    fun, jac_t
        (n, M) -> (n, M) and (n, M) -> (M, n, n): the ODE, and its Jacobian at M columns, *transposed*
        ([k] = J(y_k)ᵀ; see :func:`madl.ocp.indirect.newton_matrix.newton_matrix`).
    bc_a
        y(0) -> (residual (n_a,), d/dy(0) (n_a, n)).
    bc_b
        (y(tf), p) -> (residual (n_b,), d/dy(tf) (n_b, n), d/dp (n_b, k)); n_a + n_b = n + k.
    t : (m,)
        Initial mesh.
    y : (n, m)
        Initial guess.
    p : (k,), optional
        Unknown parameters (only in bc_b).
    tol
        The largest scaled residual of the interpolant between the points (see the module docstring):
        the mesh is refined until it is met. Newton stops when the collocation equations hold to a
        thousandth of it, |c_k|/h_k <= 1e-3·tol·(1 + max|f_i|) componentwise: on rigid case 1 a tenth
        left the cost 2e-6 (relative) off the converged one, a thousandth 1e-9 off.
    bc_tol
        Boundary conditions: max residual.
    refine, max_nodes
        Refine the mesh where the residual exceeds ``tol``, up to ``max_nodes`` nodes.
    refine_unconverged
        When Newton does not converge on a mesh, refine it where the residual is large and go on
        (at most three times in a row), as solve_bvp does for an initial mesh too coarse for the solution.
    exact_matrix
        Newton's matrix with the Jacobian evaluated at every interval's midpoint (True), or (False, the default)
        with the midpoint Jacobian taken as the mean of its two nodes' wherever the iterate's largest scaled defect
        is at most ``AVERAGED_MATRIX_DEFECT`` (:func:`~madl.ocp.indirect.newton_matrix._blocks`; ``solve_indirect``
        asks for it on warm starts only). The residual, and so the answer to ``tol``, is the same either way; the
        averaged matrix costs 1.71 s instead of 2.10 s at two modes per link on paper case 1, 6.4 s instead of 8.1 s
        at three (``benchmarks/bench_chord_cost.py``).

    Returns
    -------
    BvpResult
    """
    t = np.asarray(t, dtype=float)
    y = np.array(y, dtype=float)
    p = np.zeros(0) if p is None else np.array(p, dtype=float)
    stats = {"jacobians": 0, "factorizations": 0, "residuals": 0, "jacobian_s": 0.0, "lu_s": 0.0,
             "residual_s": 0.0, "refinements": 0, "damped_steps": 0, "one_piece_after_split": 0}
    total_iter = 0
    unconverged_rounds = 0
    while True:
        lu = None  # (the last mesh's factorisation is not needed on the next: freed before that one's is built)
        status, message, it, y, p, parts, lu = _newton(fun, jac_t, bc_a, bc_b, t, y, p, tol, bc_tol, max_iter, stats,
                                                       stall=None if refine_unconverged else 4,
                                                       exact_matrix=exact_matrix)
        total_iter += it
        f = parts[1]
        finite = np.all(np.isfinite(y)) and np.all(np.isfinite(f))
        if status != 0 and not (refine and refine_unconverged and finite and status in (1, 4) and unconverged_rounds < 3):
            break
        # not converged on this mesh (too coarse for the solution, as solve_bvp also assumes): refine where
        # the residual is large and go on, at most three times in a row
        unconverged_rounds = unconverged_rounds + 1 if status != 0 else 0
        tr = time.perf_counter()
        res = collocation_residuals(fun, t, y, f)
        stats["residual_s"] += time.perf_counter() - tr
        if status == 0 and (not refine or np.max(res) <= tol):
            break
        t_new = _refine(t, res, tol)
        if t_new.size == t.size:  # nothing left to refine where the residual is: a failure of Newton, not of the mesh
            break
        if t_new.size > max_nodes:
            status, message = 1, f"the maximum number of mesh nodes ({max_nodes}) is exceeded"
            break
        y = CubicHermiteSpline(t, y, f, axis=1)(t_new)
        t = t_new
        stats["refinements"] += 1
    c, f = parts[0], parts[1]
    h = np.diff(t)
    if np.all(np.isfinite(y)) and np.all(np.isfinite(f)):
        spline = CubicHermiteSpline(t, y, f, axis=1)
    else:  # a failed iteration: keep what there is, interpolated linearly (the result says it failed)
        def spline(tt, nu=0, _t=t, _y=y):
            return np.vstack([np.interp(tt, _t, row) for row in _y])
    with np.errstate(invalid="ignore"):
        rms = (collocation_residuals(fun, t, y, f) if status == 0
               else np.max(np.abs(c) / h / (1.0 + np.max(np.abs(f), axis=1, keepdims=True)), axis=0))
    return BvpResult(x=t, y=y, p=p if p.size else None, sol=spline, status=status, message=message,
                     success=status == 0, niter=total_iter, rms_residuals=rms, stats=stats,
                     lu=lu if status == 0 else None)


# The averaged-midpoint Newton matrix (``exact_matrix=False``) is built only where the iterate's largest scaled
# collocation defect is at most this: near a solution the iterate is smooth and the mean of the node Jacobians is
# the midpoint one to O(h²); far from one it need not be, and which basin Newton's damped path ends in depends on the
# matrix (measured, paper case 1, one mode per link: with the averaged matrix at every defect, the touch search's
# 0.5 kg warm starts failed from 0.5 to 1.0 kg and it took 39 solves instead of 18). The payload steps that converge
# build their first matrix at defects of 1e-3 to 7e-3 (two modes per link, 1/8 kg steps, damped).
AVERAGED_MATRIX_DEFECT = 1e-2


def jacobian_cost_in_steps(n: int, exact_matrix: bool = True) -> float:
    """What a fresh Newton matrix (Jacobian blocks and LU) costs, in chord steps, for ``n`` ODE components.

    Measured on paper case 1 (nonlinear links, the 2-core machine; a chord step is a residual and a solve with
    the LU; ``python benchmarks/bench_chord_cost.py --modes 1,2,3``): with the exact matrix 6.4, 9.7 and 12.6
    chord steps at one, two and three modes per link (n = 30, 38, 46), with the averaged-midpoint matrix
    (``exact_matrix=False``) 5.8, 8.0 and 10.0. Both grow about linearly in n (the LU's n³ against the solve's
    n² and the Jacobian's n²-sized output): 0.39·n − 5.3 and 0.26·n − 2 (6.4, 9.5, 12.6 and 5.8, 7.9, 10.0),
    at least 3. (The n³/4500 used before matched one mode only, and put two and three at 12.2 and 21.6.)
    """
    return max(3.0, 0.39 * n - 5.3 if exact_matrix else 0.26 * n - 2.0)


def _newton(fun, jac, bc_a, bc_b, t, y, p, tol, bc_tol, max_iter, stats, stall=None, exact_matrix=False):
    """Damped Newton with chord steps on one mesh; (status, message, iterations, y, p, parts, last LU)."""
    n, m = y.shape
    h = np.diff(t)

    def residual(y, p):
        tr = time.perf_counter()
        c, f, ym, fm = _collocation(fun, t, y)
        ra, Ja = bc_a(y[:, 0])
        rb, Jb, Jp = bc_b(y[:, -1], p)
        stats["residuals"] += 1
        stats["residual_s"] += time.perf_counter() - tr
        return np.concatenate([ra, c.ravel(order="F"), rb]), (c, f, ym, fm, Ja, Jb, Jp, ra, rb)

    def converged(parts):
        c, f, ym, fm, _, _, _, ra, rb = parts
        scale = 1.0 + np.max(np.abs(f), axis=1, keepdims=True)  # each component's scale, as the residual's
        col = np.abs(c) / h / scale
        bc_res = max(np.max(np.abs(ra), initial=0.0), np.max(np.abs(rb), initial=0.0))
        return float(np.max(col)), bc_res

    r, parts = residual(y, p)
    status, message, it = 1, "maximum number of Newton iterations reached", 0
    lu = None
    recompute = True
    step_next = None  # the acceptance test's solve, reused as the next chord step
    damped = 0  # consecutive damped steps
    col_start = converged(parts)[0]
    for it in range(1, max_iter + 1):
        if not np.all(np.isfinite(r)):
            status, message = 2, "the residual became NaN or Inf"
            break
        col, bcr = converged(parts)
        if col <= 1e-3 * tol and bcr <= bc_tol:
            status, message = 0, "the collocation and boundary residuals are within tolerance"
            it -= 1
            break
        if recompute:
            # the old factorisation goes before the new one is built: a band LU is 0.47 GB at two modes per link
            # and 1.5 GB at three, and two of them were the solve's peak memory
            lu = step_next = None
            tj = time.perf_counter()
            _, _, ym, _, Ja, Jb, Jp, _, _ = parts
            exact = exact_matrix or col > AVERAGED_MATRIX_DEFECT  # (col: this iterate's defect, above)
            if Jp.shape[1] == 0:  # no unknown parameters: a pure band (LAPACK), Jacobian and LU in one
                try:
                    lu = BandLU(jac, t, y, ym, Ja, Jb, midpoints=exact)
                except RuntimeError as exc:
                    status, message = 3, str(exc)
                    break
                stats["jacobians"] += 1
                stats["factorizations"] += 1
                stats["one_piece_after_split"] += int(lu.split_singular)
                stats["jacobian_s"] += time.perf_counter() - tj - lu.factor_s
                stats["lu_s"] += lu.factor_s
            else:
                J = newton_matrix(jac, t, y, ym, Ja, Jb, Jp, midpoints=exact)
                stats["jacobians"] += 1
                stats["jacobian_s"] += time.perf_counter() - tj
                tl = time.perf_counter()
                try:
                    lu = splu(J, permc_spec="NATURAL", diag_pivot_thresh=1.0, options={"SymmetricMode": False})
                except RuntimeError as exc:
                    status, message = 3, f"singular Newton matrix ({exc})"
                    break
                stats["factorizations"] += 1
                stats["lu_s"] += time.perf_counter() - tl
            fresh = True
            step_next = None
        step = lu.solve(r) if step_next is None else step_next
        cost = float(step @ step)  # natural monotonicity (Deuflhard): ‖J⁻¹r‖ must fall along the step
        alpha = 1.0
        accepted = False
        for _ in range(10):
            y_new, p_new = y - alpha * step[: n * m].reshape(n, m, order="F"), p - alpha * step[n * m :]
            r_new, parts_new = residual(y_new, p_new)
            if np.all(np.isfinite(r_new)):
                step_new = lu.solve(r_new)
                if float(step_new @ step_new) < (1 - 2 * alpha * 0.2) * cost:
                    accepted = True
                    break
            alpha *= 0.5
        if not accepted and not fresh:  # a stale factorisation: refresh it and try again from the same point
            recompute = True
            step_next = None
            continue
        if not accepted:
            status, message = 4, "no damped Newton step reduces the residual (the line search failed)"
            break
        y, p, r, parts = y_new, p_new, r_new, parts_new
        damped = damped + 1 if alpha < 1.0 else 0
        stats["damped_steps"] += int(alpha < 1.0)
        if stall is not None and damped >= stall and converged(parts)[0] > 0.1 * col_start:
            # four damped steps in a row that have not cut the defect tenfold: outside Newton's basin. A warm
            # start stops here (measured: such starts went on for 6+ iterations at 1 s each and failed anyway),
            # and the caller's continuation takes a shorter step
            status, message = 5, f"Newton stalls: {damped} damped steps in a row outside its basin"
            break
        # chord steps while they are cheaper than a fresh Jacobian: with the measured contraction ρ of the last
        # step, the chord needs log(target/defect)/log ρ more steps; a Jacobian costs as much as
        # jacobian_cost_in_steps(n) of them. A model of the cost, not a timing, so that the iterates (and the answer)
        # do not depend on the machine's load: results are bit-identical from run to run and worker to worker
        rho = np.sqrt(float(step_new @ step_new) / cost) if cost > 0 else 0.0
        col_now = converged(parts)[0]
        if rho <= 0.0 or col_now <= 1e-3 * tol:
            chords_needed = 0.0
        else:
            chords_needed = np.log(1e-3 * tol / col_now) / np.log(min(rho, 0.999))
        jacobian_steps = jacobian_cost_in_steps(n, exact_matrix or col_now > AVERAGED_MATRIX_DEFECT)  # the next one's
        recompute = alpha < 1.0 or rho > 0.9 or chords_needed > jacobian_steps + 2
        step_next = None if recompute else step_new
        fresh = False
    else:
        col, bcr = converged(parts)
        if col <= 1e-3 * tol and bcr <= bc_tol:
            status, message = 0, "the collocation and boundary residuals are within tolerance"
    col, bcr = converged(parts)
    message = f"{message} (max collocation residual {col:.2g}, max boundary residual {bcr:.2g})"
    return status, message, it, y, p, parts, lu
