"""A block-banded Newton solver for large two-point boundary value problems.

The same collocation as ``scipy.integrate.solve_bvp`` (three-stage Lobatto
IIIA, i.e. Hermite–Simpson: cubic, fourth order):

    y_m = (y_k + y_{k+1})/2 − h/8·(f_{k+1} − f_k)
    c_k = y_{k+1} − y_k − h/6·(f_k + 4 f(y_m) + f_{k+1}) = 0,

on a fixed mesh, with *separated* boundary conditions (rows that depend on
y(0) only, and rows that depend on y(tf) and the parameters only). Ordering
the unknowns [y_0 … y_{m−1}, p] and the equations [bc_a, c_0 … c_{m−2}, bc_b]
makes the Newton matrix block-banded, so an LU factorisation without column
reordering stays inside the band: O(m·n³) time and O(m·n²) memory. This is
where solve_bvp's general sparse LU runs out of memory (measured: the paper's
robot with two modes per link, 38 equations on ~10⁴ nodes).

There is no mesh adaptation here: the mesh comes from the model's frequencies
(:mod:`madl.ocp.mesh`), and every solution is replayed through the forward
simulation anyway.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.interpolate import CubicHermiteSpline
from scipy.sparse import csc_matrix
from scipy.sparse.linalg import splu

__all__ = ["BandedResult", "solve_banded_bvp"]


@dataclass
class BandedResult:
    """What :func:`solve_banded_bvp` returns (named like solve_bvp's result)."""

    x: np.ndarray
    y: np.ndarray
    p: np.ndarray | None
    sol: Callable
    status: int
    message: str
    success: bool
    niter: int
    rms_residuals: np.ndarray


def _collocation(fun, t, y):
    h = np.diff(t)
    f = fun(y)
    ym = 0.5 * (y[:, :-1] + y[:, 1:]) - h / 8 * (f[:, 1:] - f[:, :-1])
    fm = fun(ym)
    c = y[:, 1:] - y[:, :-1] - h / 6 * (f[:, :-1] + 4 * fm + f[:, 1:])
    return c, f, ym, fm


_PATTERNS: dict = {}


def _pattern(n: int, m: int, n_a: int, n_b: int, n_p: int):
    """CSC structure of the Newton matrix and the map from our value order to CSC data order."""
    key = (n, m, n_a, n_b, n_p)
    if key in _PATTERNS:
        return _PATTERNS[key]
    ii, jj = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    k = np.arange(m - 1)
    row0 = n_a + n * k
    rows, cols = [], []
    for col0 in (n * k, n * (k + 1)):  # d c_k / d y_k, d c_k / d y_{k+1}; values ordered (k, i, j)
        rows.append((row0[:, None, None] + ii[None]).ravel())
        cols.append((col0[:, None, None] + jj[None]).ravel())
    ra, ca_ = np.meshgrid(np.arange(n_a), np.arange(n), indexing="ij")
    rows.append(ra.ravel())
    cols.append(ca_.ravel())
    rb0 = n_a + n * (m - 1)
    rb, cb = np.meshgrid(np.arange(n_b), np.arange(n), indexing="ij")
    rows.append(rb0 + rb.ravel())
    cols.append(n * (m - 1) + cb.ravel())
    if n_p:
        rp, cp = np.meshgrid(np.arange(n_b), np.arange(n_p), indexing="ij")
        rows.append(rb0 + rp.ravel())
        cols.append(n * m + cp.ravel())
    size = n * m + n_p
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    order = np.lexsort((rows, cols))  # CSC: by column, then row
    indptr = np.zeros(size + 1, dtype=np.int64)
    np.add.at(indptr, cols + 1, 1)
    indptr = np.cumsum(indptr)
    _PATTERNS.clear()
    _PATTERNS[key] = (rows[order].astype(np.int32), indptr, order, size)
    return _PATTERNS[key]


def _jacobian(jac, t, y, ym, n_a, bc_jac_a, bc_jac_b, bc_jac_p):
    """The banded Newton matrix (rows: bc_a, c_0.., bc_b; columns: y_0.., p) as CSC."""
    n, m = y.shape
    h = np.diff(t)[:, None, None]
    F = np.moveaxis(jac(y), 2, 0)  # (m, n, n)
    Fm = np.moveaxis(jac(ym), 2, 0)  # (m-1, n, n)
    I = np.eye(n)[None]
    Fk, Fk1 = F[:-1], F[1:]
    dc_dk = -I - h / 6 * (Fk + 4 * np.matmul(Fm, 0.5 * I + h / 8 * Fk))
    dc_dk1 = I - h / 6 * (Fk1 + 4 * np.matmul(Fm, 0.5 * I - h / 8 * Fk1))
    n_b, n_p = bc_jac_b.shape[0], bc_jac_p.shape[1]
    indices, indptr, order, size = _pattern(n, m, n_a, n_b, n_p)
    if n_a + n_b != n + n_p:
        raise ValueError(f"boundary conditions: {n_a + n_b} rows for {n + n_p} unknowns at the ends")
    vals = [dc_dk.ravel(), dc_dk1.ravel(), bc_jac_a.ravel(), bc_jac_b.ravel()]
    if n_p:
        vals.append(bc_jac_p.ravel())
    data = np.concatenate(vals)[order]
    return csc_matrix((data, indices, indptr), shape=(size, size))


def solve_banded_bvp(
    fun: Callable[[np.ndarray], np.ndarray],
    jac: Callable[[np.ndarray], np.ndarray],
    bc_a: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    bc_b: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]],
    t: np.ndarray,
    y: np.ndarray,
    p: np.ndarray | None = None,
    *,
    tol: float = 1e-6,
    bc_tol: float = 1e-8,
    max_iter: int = 30,
) -> BandedResult:
    """Solve y' = fun(y) with separated boundary conditions on the fixed mesh ``t``.

    Parameters
    ----------
    fun, jac
        (n, M) -> (n, M) and (n, M) -> (n, n, M): the ODE and its Jacobian at M columns.
    bc_a
        y(0) -> (residual (n_a,), d/dy(0) (n_a, n)).
    bc_b
        (y(tf), p) -> (residual (n_b,), d/dy(tf) (n_b, n), d/dp (n_b, k)); n_a + n_b = n + k.
    t : (m,)
        Mesh.
    y : (n, m)
        Initial guess.
    p : (k,), optional
        Unknown parameters (only in bc_b).
    tol
        Collocation: max_k |c_k| / h_k <= tol·(1 + |f(y_m)|) componentwise.
    bc_tol
        Boundary conditions: max residual.

    Returns
    -------
    BandedResult
    """
    y = np.array(y, dtype=float)
    p = np.zeros(0) if p is None else np.array(p, dtype=float)
    n, m = y.shape
    h = np.diff(t)

    def residual(y, p):
        c, f, ym, fm = _collocation(fun, t, y)
        ra, Ja = bc_a(y[:, 0])
        rb, Jb, Jp = bc_b(y[:, -1], p)
        r = np.concatenate([ra, c.ravel(order="F"), rb])
        return r, (c, f, ym, fm, Ja, Jb, Jp, ra, rb)

    def converged(parts):
        c, f, ym, fm, _, _, _, ra, rb = parts
        col = np.abs(c) / h / (1.0 + np.abs(fm))
        bc_res = max(np.max(np.abs(ra), initial=0.0), np.max(np.abs(rb), initial=0.0))
        return float(np.max(col)), bc_res

    r, parts = residual(y, p)
    status, message, it = 1, "maximum number of iterations reached", 0
    lu = None
    recompute = True
    for it in range(1, max_iter + 1):
        if not np.all(np.isfinite(r)):
            status, message = 2, "the residual became NaN or Inf"
            break
        if recompute:
            _, _, ym, _, Ja, Jb, Jp, _, _ = parts
            J = _jacobian(jac, t, y, ym, Ja.shape[0], Ja, Jb, Jp)
            try:
                lu = splu(J, permc_spec="NATURAL", diag_pivot_thresh=1.0)
            except RuntimeError as exc:
                status, message = 3, f"singular Newton matrix ({exc})"
                break
        step = lu.solve(r)
        cost = float(step @ step)
        alpha = 1.0
        for _ in range(8):
            step_y = step[: n * m].reshape(n, m, order="F")
            y_new, p_new = y - alpha * step_y, p - alpha * step[n * m :]
            r_new, parts_new = residual(y_new, p_new)
            if np.all(np.isfinite(r_new)):
                step_new = lu.solve(r_new)
                if float(step_new @ step_new) < (1 - 2 * alpha * 0.2) * cost:
                    break
            alpha *= 0.5
        y, p, r, parts = y_new, p_new, r_new, parts_new
        col, bcr = converged(parts)
        if col <= tol and bcr <= bc_tol:
            status, message = 0, "the collocation and boundary residuals are within tolerance"
            break
        recompute = alpha < 1.0 or it % 3 == 0  # chord steps while full steps are accepted
    col, bcr = converged(parts)
    f = parts[1]
    spline = CubicHermiteSpline(t, y, f, axis=1)
    rms = np.sqrt(np.mean((parts[0] / h / (1.0 + np.abs(parts[3]))) ** 2, axis=0))
    return BandedResult(
        x=np.asarray(t, float),
        y=y,
        p=p if p.size else None,
        sol=spline,
        status=status,
        message=f"{message} (max collocation residual {col:.2g}, max boundary residual {bcr:.2g})",
        success=status == 0,
        niter=it,
        rms_residuals=rms,
    )
