"""A banded LU in two halves, factorised and solved on two cores at once (the collocation Newton matrix's).

LAPACK's band LU (dgbtrf) and its solve (dgbtrs) run on one core: on paper case 1 with two modes per
link they take 0.54-0.65 s and 0.11-0.13 s and, with the chord steps' solves, were about three quarters of a
payload search's wall time (py-spy, ``bench_speed.py --only touch-2-kv``, 2026-12-24). Here the band
matrix A (N × N, kl sub- and ku super-diagonals) is split at K into

    A = [A1  B]    A1 = A[:K, :K],  B = A[:K, K:]  (nonzero in its last ku rows and first ku columns),
        [C  A2]    A2 = A[K:, K:],  C = A[K:, :K]  (nonzero in its first kl rows and last kl columns).

A1 is factorised top-down (dgbtrf), and A2 *bottom-up*, as the dgbtrf of its reversal A2f = J·A2·J
(rows and columns in reverse order: a band of ku sub- and kl super-diagonals), both at once on two
threads (ctypes releases the GIL). The two halves meet in their tails, the last kl unknowns of x1 (a)
and the first ku of x2 (b):

    a = (A1⁻¹ f1)[-kl:] − P·B_blk·b,    P = (A1⁻¹)[-kl:, -ku:],
    b = (A2⁻¹ f2)[:ku] − Q·C_blk·a,     Q = (A2⁻¹)[:ku, :kl],

a (kl + ku)-sized system. P and Q are corners of the inverses, which the factors give cheaply: L⁻¹P of
a vector that vanishes above its last ku entries vanishes above its last kl + ku (the earlier steps of
the forward sweep swap and update zeros only), and the tail of U⁻¹z needs only U's tail block. So a
solve is, on each half and at once, a forward sweep, the tails' small system, a correction of the
forward sweep's result in its tail, and a back sweep. The sweeps are a few lines of C
(:data:`_SWEEPS`, compiled once and cached like the model's functions); the factorisations are LAPACK's.

The answer is the one-piece LU's to rounding (tests/ocp/test_collocation.py checks both against the assembled
matrix). A1 and A2 are principal blocks of A: either may be singular, or nearly, where A is not; then ``info``
(dgbtrf's) or ``growth`` (the largest of ‖P·B_blk‖ and ‖Q·C_blk‖, and ‖C_blk·P‖ and ‖B_blk·Q‖ of the transposed
solves, which grows with the half's condition number, above ``SPLIT_MAX_GROWTH``) says so, ``sound`` is then
False, and :class:`~madl.ocp.indirect.newton_matrix.BandLU` factorises A in one piece instead. A nearly singular
A with sound halves (near a fold of the solutions) is not such a case: its tails' system is then nearly singular
too, but the one piece faces the same A. On case 1's Newton matrices the split's residuals are 2e-11 to 3e-9 of
the right-hand side's norm, the one piece's 4e-12 to 8e-9, the two solutions the same to 4e-11. Transposed
solves (the σ_min estimate of :func:`madl.ocp.indirect.branch.smallest_singular_value`) use the same corners,
with two dgbtrs half solves on each side.

Measured (``python benchmarks/bench_band_lu.py``, in turn in one process): see docs/optimal-control.md, *Speed*.
"""

from __future__ import annotations

import ctypes
import warnings

import numpy as np
from scipy.linalg import LinAlgWarning, lu_factor, lu_solve, solve_triangular

__all__ = ["SplitBandLU", "split_band", "available", "SPLIT_MIN_UNKNOWNS", "SPLIT_MAX_GROWTH"]

# above this growth (SplitBandLU.growth) a half is taken as singular. The split's solves lose accuracy with it: on a
# band with a nearly singular half the residuals were 7e-18-2e-16 of the growth times the right-hand side (see where
# it is computed). On case 1's Newton matrices the growth was at most 2.7e8 (the 1-mode feasible search; 2.2e6 in the
# damped 2-mode touch search), where the split's step was the one piece's to 5e-9 of its norm; at 1e9, if that grows
# with the growth, about 2e-8 (an extrapolation). Newton's residual is computed exactly, so a less accurate step costs
# iterations, not the answer; the same holds for the corrector steps of the branch-following code (branch.py)
SPLIT_MAX_GROWTH = 1e9

# the split from this many unknowns: every flexible mesh of case 1 (78,690 unknowns at one mode per link, where
# it factorises in 0.044 s against 0.083 s); the rigid meshes (a few thousand) stay in one piece
SPLIT_MIN_UNKNOWNS = 20_000

_SWEEPS = rb"""
#include <stddef.h>

/* The two sweeps of LAPACK's dgbtrs (no transpose, one right-hand side) on dgbtrf's output: ab is the
   (2kl+ku+1) x n band in column-major order with leading dimension ldab, ipiv its 1-based pivots. */

/* b <- L^-1 P b: the steps j0 <= j < min(j1, n-1) of the forward sweep (all of them: j0 = 0, j1 = n). */
void madl_band_forward(long n, long kl, long ku, const double *ab, long ldab, const int *ipiv,
                       double *b, long j0, long j1) {
    long kd = kl + ku;
    if (j1 > n - 1) j1 = n - 1;
    for (long j = j0; j < j1; j++) {
        long l = ipiv[j] - 1;
        if (l != j) { double t = b[l]; b[l] = b[j]; b[j] = t; }
        double bj = b[j];
        if (bj != 0.0) {
            long km = kl < n - 1 - j ? kl : n - 1 - j;
            const double *restrict col = ab + (size_t)j * ldab + kd + 1;
            double *restrict out = b + j + 1;
            for (long i = 0; i < km; i++) out[i] -= bj * col[i];
        }
    }
}

/* b <- U^-1 b, U upper triangular with k = kl + ku super-diagonals in rows 0..k of the band. */
void madl_band_back(long n, long k, const double *ab, long ldab, double *b) {
    for (long j = n - 1; j >= 0; j--) {
        if (b[j] != 0.0) {
            const double *col = ab + (size_t)j * ldab;
            double bj = b[j] / col[k];
            b[j] = bj;
            long i0 = j - k > 0 ? j - k : 0;
            const double *restrict u = col + k - j;  /* u[i] = U[i, j] */
            double *restrict out = b;
            for (long i = i0; i < j; i++) out[i] -= bj * u[i];
        }
    }
}
"""

_LIB = None  # the compiled sweeps, or False when there is no compiler


def _sweeps():
    global _LIB
    if _LIB is None:
        from madl.codegen import compile_source

        path = compile_source("band_sweeps", _SWEEPS, optimisation=("-O3",))
        if path is None:
            _LIB = False
        else:
            lib = ctypes.CDLL(str(path))
            long, ptr = ctypes.c_long, ctypes.c_void_p
            lib.madl_band_forward.argtypes = [long, long, long, ptr, long, ptr, ptr, long, long]
            lib.madl_band_forward.restype = None
            lib.madl_band_back.argtypes = [long, long, ptr, long, ptr]
            lib.madl_band_back.restype = None
            _LIB = lib
    return _LIB


def available() -> bool:
    """Whether the split can be used here (the sweeps compile: a C compiler is there)."""
    return bool(_sweeps())


_LAPACK = {}


def _lapack(name: str):
    """SciPy's own LAPACK routine ``name`` as a ctypes function (which releases the GIL while it runs)."""
    if name not in _LAPACK:
        import scipy.linalg.cython_lapack as cl

        capsule = cl.__pyx_capi__[name]
        get_name = ctypes.pythonapi.PyCapsule_GetName
        get_name.restype, get_name.argtypes = ctypes.c_char_p, [ctypes.py_object]
        get_pointer = ctypes.pythonapi.PyCapsule_GetPointer
        get_pointer.restype, get_pointer.argtypes = ctypes.c_void_p, [ctypes.py_object, ctypes.c_char_p]
        address = get_pointer(capsule, get_name(capsule))
        _LAPACK[name] = ctypes.CFUNCTYPE(None, *([ctypes.c_void_p] * {"dgbtrf": 8, "dgbtrs": 11}[name]))(address)
    return _LAPACK[name]


def _int(value: int):
    return ctypes.byref(ctypes.c_int(int(value)))


def _dgbtrf(ab: np.ndarray, n: int, kl: int, ku: int, ipiv: np.ndarray) -> int:
    """dgbtrf of the n × n band ``ab`` (in place); LAPACK's info."""
    info = ctypes.c_int(0)
    ldab = ab.shape[0]
    _lapack("dgbtrf")(_int(n), _int(n), _int(kl), _int(ku), ctypes.c_void_p(ab.ctypes.data), _int(ldab),
                      ctypes.c_void_p(ipiv.ctypes.data), ctypes.byref(info))
    return info.value


def _dgbtrs_t(ab, kl, ku, ipiv, b) -> None:
    """b <- (LU)⁻ᵀ b in place, with dgbtrf's factors in the band ``ab``."""
    info = ctypes.c_int(0)
    ldab, n = ab.shape
    _lapack("dgbtrs")(ctypes.c_char_p(b"T"), _int(n), _int(kl), _int(ku), _int(1), ctypes.c_void_p(ab.ctypes.data),
                      _int(ldab), ctypes.c_void_p(ipiv.ctypes.data), ctypes.c_void_p(b.ctypes.data), _int(n),
                      ctypes.byref(info))
    if info.value != 0:
        raise RuntimeError(f"dgbtrs: argument {-info.value} had an illegal value")


_BLAS_LOCAL = None


def _blas_threads_local() -> list:
    """``openblas_set_num_threads_local`` of each OpenBLAS loaded in this process (Linux; [] elsewhere or if none).

    Two dgbtrf at once must not each start OpenBLAS's own threads: measured at three modes per link, the two
    halves took 1.8-3.0 s that way against 0.58-0.90 s with one OpenBLAS thread each (the one piece 1.37 s).
    """
    global _BLAS_LOCAL
    if _BLAS_LOCAL is None:
        found = []
        try:
            with open("/proc/self/maps") as maps:
                paths = sorted({line.split()[-1] for line in maps if "openblas" in line.lower() and ".so" in line})
        except OSError:
            paths = []
        for path in paths:
            try:
                fn = ctypes.CDLL(path).openblas_set_num_threads_local
            except (OSError, AttributeError):
                continue
            fn.argtypes, fn.restype = [ctypes.c_int], ctypes.c_int
            found.append(fn)
        _BLAS_LOCAL = found
    return _BLAS_LOCAL


def _both(first, second) -> None:
    """Run the two halves' work at once, ``second`` on the compiled functions' thread pool, with OpenBLAS on one
    thread meanwhile (in turn on one thread, or when called from a pool thread, which would wait for itself)."""
    import threading
    from concurrent.futures import wait

    from madl.codegen import THREADS, _pool

    if THREADS == 1 or threading.current_thread().name.startswith("madl-columns"):
        first()
        second()
        return
    # openblas_set_num_threads_local sets the whole process's count in some builds (measured here: the main
    # thread reads 1 after the pool thread set it), the calling thread's in others: so it is set in both, and
    # restored by the caller only, once both halves are done
    setters = _blas_threads_local()
    before = [fn(1) for fn in setters]

    def pooled():
        for fn in setters:
            fn(1)
        second()

    try:
        job = _pool().submit(pooled)
        try:
            first()
        finally:
            wait([job])  # the pool's half is done (even when the first failed) before the count is restored
        job.result()
    finally:
        for fn, n in zip(setters, before):
            fn(n)


def _dense(ab: np.ndarray, kl: int, ku: int, rows: range, cols: range) -> np.ndarray:
    """A[rows, cols] of the (unfactored) band in ``ab`` (A[i, j] at ab[kl + ku + i − j, j]; zero off the band)."""
    out = np.zeros((len(rows), len(cols)))
    for c, j in enumerate(cols):
        for r, i in enumerate(rows):
            if -ku <= i - j <= kl:
                out[r, c] = ab[kl + ku + i - j, j]
    return out


class SplitBandLU:
    """The LU of a band matrix in two halves (module docstring), factorised in place (kl == ku).

    ``ab1`` is A1 in LAPACK band storage (2·kl + ku + 1 rows, K columns), ``ab2`` A2's reversal A2f
    (N − K columns), ``B`` = A[K−ku:K, K:K+ku] and ``C`` = A[K:K+kl, K−kl:K] the coupling blocks, dense.
    ``info`` is the two dgbtrf's: where it is not (0, 0) a half is singular and nothing else is computed.
    ``sound`` says whether the split's solves may be used: both halves factorised, the growth (module docstring)
    at most ``SPLIT_MAX_GROWTH``, and no zero pivot in the tails' system (A exactly singular).
    :func:`split_band` makes the four from a whole band.
    """

    def __init__(self, ab1: np.ndarray, ab2: np.ndarray, B: np.ndarray, C: np.ndarray, kl: int, ku: int):
        if kl != ku:
            raise ValueError(f"the split band LU needs kl == ku (got kl = {kl}, ku = {ku})")
        lib = _sweeps()
        if not lib:
            raise RuntimeError("the split band LU needs its compiled sweeps (no C compiler)")
        L, K = ab1.shape
        N2 = ab2.shape[1]
        w = kl + ku
        if min(K, N2) < w or L != 2 * kl + ku + 1 or ab2.shape[0] != L:
            raise ValueError(f"halves of {K} and {N2} unknowns (band rows {L}, kl = {kl}): each needs at least {w}")
        if not (ab1.flags.f_contiguous and ab2.flags.f_contiguous):
            raise ValueError("the halves' bands must be Fortran-ordered")
        self.kl, self.ku, self.K, self.shape = kl, ku, K, (K + N2, K + N2)
        self._lib = lib
        self._ab1, self._ab2 = ab1, ab2
        self._B, self._C = B, C
        self._p1 = np.zeros(K, dtype=np.int32)
        self._p2 = np.zeros(N2, dtype=np.int32)
        infos = [0, 0]

        def first():
            infos[0] = _dgbtrf(ab1, K, kl, ku, self._p1)

        def second():
            infos[1] = _dgbtrf(ab2, N2, ku, kl, self._p2)

        _both(first, second)
        self.info = tuple(infos)
        self.growth = np.inf
        self.sound = False  # whether the split's solves can be used (else factorise A in one piece)
        if infos[0] or infos[1]:
            return
        # the corners of the inverses: P = (A1⁻¹)[-kl:, -ku:], Pf = (A2f⁻¹)[-ku:, -kl:] (Q = Pf reversed)
        self._U1 = self._upper_tail(ab1, kl)
        self._U2 = self._upper_tail(ab2, ku)
        self._H1, self._W1 = self._forward_units(ab1, self._p1, kl, ku, ku)  # L1⁻¹P1 of A1's last ku unit vectors
        self._H2, self._W2 = self._forward_units(ab2, self._p2, ku, kl, kl)  # of A2f's last kl
        with np.errstate(all="ignore"):
            P = solve_triangular(self._U1, self._H1[-kl:], check_finite=False)  # (kl, ku)
            Pf = solve_triangular(self._U2, self._H2[-ku:], check_finite=False)  # (ku, kl)
            Q = Pf[::-1, ::-1]
            self._P, self._Q = P, Q
            PB, QC = P @ B, Q @ C
            reduced = np.block([[np.eye(kl), PB], [QC, np.eye(ku)]])
        if not np.all(np.isfinite(reduced)):  # a NaN in the matrix, or a pivot so small its corner overflows
            return  # (growth infinite, taken as singular: the one piece then gives what it gives)
        # A nearly singular half (where A is well conditioned) shows in its corner of the inverse: the tails' system's
        # coupling blocks grow as the half's condition number, and the split's residual with them
        # (tests/ocp/test_collocation.py; measured on a
        # band whose A1 is scaled towards singular: growth 1.7e7, 1.7e9, 1.7e11 gave residuals 5e-10, 3e-8, 3e-6 of
        # the right-hand side where a dense LU's were 1e-15). A nearly singular A does not: near the fold of the
        # 1-mode feasible search (37 matrices, cond(A) ~ 3e13-2e14) the growth stayed 1e5-8e5, and the split's
        # residuals were 1e-9-7e-8 of the right-hand side against the one piece's 4e-10-3e-8, the solutions ~1e9.
        # Later in that search 67 matrices had a growth of 1.0e8-2.7e8; on 20 of them the split's solutions were the
        # one piece's to 3e-10-5e-9 (residuals 5e-8-2e-6 of the right-hand side against 3e-9-1e-7).
        # The transposed solves' tails' system couples through PᵀCᵀ and QᵀBᵀ instead (norms ‖C·P‖ and ‖B·Q‖), which
        # can be far larger than these when B or C is small: the growth is the largest of the four.
        self.growth = max(float(np.linalg.norm(X, 2)) for X in (PB, QC, C @ P, B @ Q))
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", LinAlgWarning)
            self._reduced = lu_factor(reduced, check_finite=False)
        self._reduced_t = None
        # an exactly singular tails' system (A singular with sound halves) has a zero pivot: the one piece then
        # reports the singular matrix as dgbtrf's info, as it did before the split
        pivots = np.abs(np.diag(self._reduced[0]))
        self.sound = bool(self.growth <= SPLIT_MAX_GROWTH and np.all(np.isfinite(pivots)) and np.min(pivots) > 0.0)

    def _upper_tail(self, ab: np.ndarray, t: int) -> np.ndarray:
        """U[n−t:, n−t:] of a factorised half (U[i, j] at row kl + ku + i − j of column j)."""
        k = self.kl + self.ku
        n = ab.shape[1]
        U = np.zeros((t, t))
        for c in range(t):
            U[: c + 1, c] = ab[k - c : k + 1, n - t + c]
        return U

    def _forward_units(self, ab, piv, kl: int, ku: int, t: int):
        """L⁻¹P of a half (kl, ku its own) applied to its last t unit vectors: the nonzero window, and where it starts."""
        n = ab.shape[1]
        start = max(0, n - t - kl)
        scratch = np.zeros(n)
        H = np.empty((n - start, t))
        for c in range(t):
            scratch[start:] = 0.0
            scratch[n - t + c] = 1.0
            self._forward(ab, kl, ku, piv, scratch, start)
            H[:, c] = scratch[start:]
        return H, start

    def _forward(self, ab, kl, ku, piv, b, j0=0) -> None:
        n = ab.shape[1]
        self._lib.madl_band_forward(n, kl, ku, ab.ctypes.data, ab.shape[0], piv.ctypes.data, b.ctypes.data, j0, n)

    def _back(self, ab, b) -> None:
        self._lib.madl_band_back(ab.shape[1], self.kl + self.ku, ab.ctypes.data, ab.shape[0], b.ctypes.data)

    def solve(self, rhs: np.ndarray, trans: str = "N") -> np.ndarray:
        """A⁻¹·rhs (``trans="T"``: A⁻ᵀ·rhs); a 2-D ``rhs`` column by column."""
        rhs = np.asarray(rhs, dtype=float)
        if rhs.ndim == 2:
            return np.column_stack([self.solve(column, trans) for column in rhs.T] or [np.zeros((rhs.shape[0], 0))])
        if trans == "T":
            return self._solve_t(rhs)
        K, kl, ku = self.K, self.kl, self.ku
        ab1, ab2 = self._ab1, self._ab2
        f1 = np.array(rhs[:K], dtype=float)
        f2 = np.array(rhs[K:][::-1], dtype=float)
        _both(lambda: self._forward(ab1, kl, ku, self._p1, f1), lambda: self._forward(ab2, ku, kl, self._p2, f2))
        alpha = solve_triangular(self._U1, f1[-kl:])
        beta = solve_triangular(self._U2, f2[-ku:])[::-1]
        ab_ = lu_solve(self._reduced, np.concatenate([alpha, beta]))
        a, b = ab_[:kl], ab_[kl:]
        f1[self._W1 :] -= self._H1 @ (self._B @ b)
        f2[self._W2 :] -= self._H2 @ (self._C @ a)[::-1]
        _both(lambda: self._back(ab1, f1), lambda: self._back(ab2, f2))
        return np.concatenate([f1, f2[::-1]])

    def _solve_t(self, rhs: np.ndarray) -> np.ndarray:
        K, kl, ku = self.K, self.kl, self.ku
        N2 = self.shape[0] - K
        if self._reduced_t is None:
            self._reduced_t = lu_factor(np.block([[np.eye(ku), self._P.T @ self._C.T],
                                                  [self._Q.T @ self._B.T, np.eye(kl)]]))
        ab1, ab2 = self._ab1, self._ab2
        g1 = np.array(rhs[:K], dtype=float)
        g2 = np.array(rhs[K:][::-1], dtype=float)
        _both(lambda: _dgbtrs_t(ab1, kl, ku, self._p1, g1), lambda: _dgbtrs_t(ab2, ku, kl, self._p2, g2))
        gamma, delta = g1[-ku:], g2[-kl:][::-1]
        dc = lu_solve(self._reduced_t, np.concatenate([gamma, delta]))
        d, c = dc[:ku], dc[ku:]
        e1 = np.zeros(K)
        e1[-kl:] = self._C.T @ c
        e2 = np.zeros(N2)
        e2[-ku:] = (self._B.T @ d)[::-1]
        _both(lambda: _dgbtrs_t(ab1, kl, ku, self._p1, e1), lambda: _dgbtrs_t(ab2, ku, kl, self._p2, e2))
        return np.concatenate([g1 - e1, (g2 - e2)[::-1]])


def split_band(ab: np.ndarray, kl: int, ku: int, K: int):
    """(ab1, ab2, B, C) of :class:`SplitBandLU` from a whole (unfactored) band ``ab`` split at K (copies)."""
    L, N = ab.shape
    B = _dense(ab, kl, ku, range(K - ku, K), range(K, K + ku))
    C = _dense(ab, kl, ku, range(K, K + kl), range(K - kl, K))
    ab1 = np.array(ab[:, :K], order="F")
    for j in range(K - kl, K):  # C's entries (rows >= K) are not A1's
        ab1[kl + ku + (K - j):, j] = 0.0
    ab2 = np.zeros((L, N - K), order="F")
    # A2f[i, j] = A2[N2-1-i, N2-1-j] at row kl + ku + i − j: rows kl.. of the columns reversed, and the columns
    ab2[kl:, :] = ab[kl:, K:][::-1, ::-1]
    for j2 in range(N - K - ku, N - K):  # B's entries came along below row N2 − 1 of the last columns
        ab2[kl + ku + (N - K - j2):, j2] = 0.0
    return ab1, ab2, B, C
