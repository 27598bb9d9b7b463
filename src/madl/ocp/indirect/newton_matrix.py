"""The Newton matrix of the Hermite–Simpson collocation equations: its blocks, as CSC, and as a LAPACK band.

Rows [bc_a; c_0 … c_{m−2}; bc_b] (boundary conditions at 0, the collocation defects of the m − 1
intervals, the boundary conditions at tf), columns [y_0 … y_{m−1}; p] (the n = 2·nx unknowns at each
of the m nodes, then the unknown parameters). Used by the collocation Newton engine
(:mod:`madl.ocp.indirect.collocation`) and the payload continuation (:mod:`madl.ocp.indirect.branch`).
"""

from __future__ import annotations

import time

import numpy as np
from scipy.sparse import csc_matrix

from madl.ocp.indirect import band

__all__ = ["newton_matrix", "BandLU", "newton_matrix_seconds"]


class _Pattern:
    """CSC structure of the Newton matrix for (n, m, n_a, n_b, n_p), built once per shape."""

    def __init__(self, n: int, m: int, n_a: int, n_b: int, n_p: int):
        self.key = (n, m, n_a, n_b, n_p)
        # column j of node k holds the rows of c_{k-1} (via d/dy_{k}) then of c_k (via d/dy_k);
        # node 0 has bc_a's rows first, node m-1 has bc_b's rows last.
        counts = np.full(m, 2 * n)
        counts[0] = n_a + n
        counts[-1] = n + n_b
        col_nnz = np.repeat(counts, n)
        if n_p:
            col_nnz = np.concatenate([col_nnz, np.full(n_p, n_b)])
        self.indptr = np.zeros(col_nnz.size + 1, dtype=np.int64)
        np.cumsum(col_nnz, out=self.indptr[1:])
        # written in place, int32 throughout: the middle nodes' rows are 2·n²·m entries (26 M at two modes)
        self.indices = np.empty(int(self.indptr[-1]), dtype=np.int32)
        first = np.tile(np.concatenate([np.arange(n_a), n_a + np.arange(n)]), n)
        k0 = first.size
        self.indices[:k0] = first
        k1 = k0 + (m - 2) * n * 2 * n
        middle = self.indices[k0:k1].reshape(m - 2, n, 2 * n)
        mid_rows = (n_a + n * (np.arange(1, m - 1, dtype=np.int32)[:, None] - 1)
                    + np.arange(2 * n, dtype=np.int32)[None, :])  # (m-2, 2n)
        middle[...] = mid_rows[:, None, :]
        last = np.tile(np.concatenate([n_a + n * (m - 2) + np.arange(n), n_a + n * (m - 1) + np.arange(n_b)]), n)
        self.indices[k1 : k1 + last.size] = last
        if n_p:
            self.indices[k1 + last.size :] = np.tile(n_a + n * (m - 1) + np.arange(n_b), n_p)
        self.size = n * m + n_p
        self.middle = (k0, k1)


_PATTERNS: dict = {}


def _pattern(*key) -> _Pattern:
    if key not in _PATTERNS:
        while len(_PATTERNS) >= 2:  # a solve alternates between its coarse and fine meshes
            _PATTERNS.pop(next(iter(_PATTERNS)))
        _PATTERNS[key] = _Pattern(*key)
    return _PATTERNS[key]


# intervals per chunk of the threaded Newton-matrix assembly: a chunk's blocks and temporaries stay in the cache
# (measured, two modes per link, 9107 nodes, one thread: blocks and band writes 0.22 s a matrix at 128, 0.37-0.45 s
# at 1024; the same band to the bit)
_CHUNK = 128


def _blocks(jac_t, t, y, ym, write, midpoints: bool = True) -> None:
    """The Hermite–Simpson Newton blocks, computed in chunks of intervals and handed to ``write(a, b, D0, D1)``.

    D0[i] = (dc_i/dy_i)ᵀ and D1[i] = (dc_i/dy_{i+1})ᵀ for the intervals a..b-1, with

        dc/dy_i = −I − h/6·F_i − h/3·F_m − h²/12·F_m F_i,  dc/dy_{i+1} = I − h/6·F_{i+1} − h/3·F_m + h²/12·F_m F_{i+1}

    (transposed: (F_m F_i)ᵀ = F_iᵀ F_mᵀ). ``jac_t`` returns the Jacobians transposed, (M, n, n) with
    [k] = J_kᵀ: that is how the compiled evaluation lays them out, and each row of a transposed block is a
    column of the matrix. The chunks run on the compiled functions' thread pool (NumPy releases the GIL in
    matmul and the element-wise steps); each writes its own part of the matrix.

    ``midpoints=False`` takes F_m as the mean of F_i and F_{i+1} instead of evaluating it at the midpoint ym:
    half the Jacobian evaluations, and a matrix that differs from the exact one by h/3·(F_m − mean) =
    O(h³·F''): for a Jacobian that oscillates at ω_max, about (ω_max·h)²/24 ≈ 3e-3 of its h·F terms on the
    frequency-sized mesh. Newton's answer is set by the residual, which stays exact; only the step is
    approximate (see ``solve_collocation``).
    """
    from madl.codegen import THREADS, _pool

    n, m = y.shape
    FT = jac_t(y)  # (m, n, n)
    FmT = jac_t(ym) if midpoints else None  # (m-1, n, n)
    idx = np.arange(n)
    hs = np.diff(t)[:, None, None]

    def chunk(a: int, b: int) -> None:
        h = hs[a:b]
        Fm = FmT[a:b] if midpoints else 0.5 * (FT[a:b] + FT[a + 1 : b + 1])
        common = Fm * (h / 3)
        D0 = np.matmul(FT[a:b], Fm)
        D0 *= -(h**2) / 12
        D0 -= (h / 6) * FT[a:b]
        D0 -= common
        D0[:, idx, idx] -= 1.0
        D1 = np.matmul(FT[a + 1 : b + 1], Fm)
        D1 *= h**2 / 12
        D1 -= (h / 6) * FT[a + 1 : b + 1]
        D1 -= common
        D1[:, idx, idx] += 1.0
        write(a, b, D0, D1)

    cuts = list(range(0, m - 1, _CHUNK)) + [m - 1]
    spans = list(zip(cuts[:-1], cuts[1:]))
    if THREADS > 1 and len(spans) > 1:
        for job in [_pool().submit(chunk, a, b) for a, b in spans]:
            job.result()
    else:
        for a, b in spans:
            chunk(a, b)


def newton_matrix(jac_t, t, y, ym, Ja, Jb, Jp, midpoints: bool = True) -> csc_matrix:
    """The banded Newton matrix (rows: bc_a, c_0.., bc_b; columns: y_0.., p), written directly as CSC."""
    n, m = y.shape
    n_a, n_b, n_p = Ja.shape[0], Jb.shape[0], Jp.shape[1]
    pat = _pattern(n, m, n_a, n_b, n_p)
    data = np.empty(pat.indptr[-1])
    k0, k1 = pat.middle
    middle = data[k0:k1].reshape(m - 2, n, 2 * n)
    first = data[:k0].reshape(n, n_a + n)
    last = data[k1 : k1 + n * (n + n_b)].reshape(n, n + n_b)
    first[:, :n_a] = Ja.T
    last[:, n:] = Jb.T
    if n_p:
        data[k1 + last.size :] = Jp.T.ravel()

    def write(a, b, D0, D1):
        # node i's columns j: row j of D1[i-1]ᵀ (rows of c_{i-1}), then row j of D0[i]ᵀ (rows of c_i)
        lo = 1 if a == 0 else a
        if a == 0:
            first[:, n_a:] = D0[0]
        middle[lo - 1 : b - 1, :, n:] = D0[lo - a :]
        hi = min(b, m - 2)
        middle[a:hi, :, :n] = D1[: hi - a]
        if b == m - 1:
            last[:, :n] = D1[-1]

    _blocks(jac_t, t, y, ym, write, midpoints)
    return csc_matrix((data, pat.indices, pat.indptr), shape=(pat.size, pat.size))


class BandLU:
    """LAPACK's banded LU (dgbtrf, partial pivoting) of the Newton matrix, for problems without unknown parameters.

    Rows [bc_a; c_0 … c_{m−2}; bc_b] against columns [y_0 … y_{m−1}] form a band of kl = n_a + n − 1
    sub- and ku = 2n − 1 − n_a super-diagonals. Stored as LAPACK's band (2·kl + ku + 1 rows, row
    kl + ku + i − j holding A[i, j]), each block is one strided copy: the entries of node k's block lie at
    offset + k·n·L + j·(L − 1) + i in the column-major band (L its rows). Measured against SuperLU on the
    same matrices (NATURAL order, the 2-core machine): 0.47 s against 0.87 s for two modes per link
    (347,358 unknowns), 0.07 s against 0.16 s for one; and SuperLU fails with "not enough memory" on the
    three-mode matrix, whose band takes 1.4 GB.

    ``split`` (None: from ``band.SPLIT_MIN_UNKNOWNS`` unknowns, when kl == ku and the sweeps compile): factorise
    the band in two halves at once (:class:`madl.ocp.indirect.band.SplitBandLU`), its blocks written straight
    into them; ``lub`` and ``piv`` are then None. Where a half is singular, or nearly (``band.SPLIT_MAX_GROWTH``),
    the matrix is built again and factorised in one piece, and ``split_singular`` says so (the Newton engine counts these in its stats).
    """

    def __init__(self, jac_t, t, y, ym, Ja, Jb, midpoints: bool = True, split: bool | None = None):
        n, m = y.shape
        n_a = Ja.shape[0]
        kl, ku = n_a + n - 1, 2 * n - 1 - n_a
        self.kl, self.ku, self.shape = kl, ku, (n * m, n * m)
        self.lub = self.piv = None
        self._split = None
        self.split_singular = False  # a half of the split was singular or nearly, and A was factorised in one piece
        splittable = kl == ku and min(n_a + (m // 2) * n, n * m - n_a - (m // 2) * n) >= kl + ku
        if split is None:
            split = splittable and n * m >= band.SPLIT_MIN_UNKNOWNS and band.available()
        elif split and not splittable:
            raise ValueError(f"the split band LU needs kl == ku and at least {kl + ku} unknowns in each half "
                             f"(n = {n}, n_a = {n_a}, {m} nodes)")
        split_s = 0.0
        if split:
            ab1, ab2, B, C = self._assemble_split(jac_t, t, y, ym, Ja, Jb, midpoints)
            started = time.perf_counter()
            lu = band.SplitBandLU(ab1, ab2, B, C, kl, ku)
            self.factor_s = split_s = time.perf_counter() - started
            if lu.sound:
                self._split = lu
                return
            del ab1, ab2, lu
            self.split_singular = True
        self._one_piece(jac_t, t, y, ym, Ja, Jb, midpoints)
        self.factor_s += split_s

    @staticmethod
    def _view(flat, offset: int, count: int, n: int, rows: int, L: int, sign: int = 1, cols: int | None = None):
        """(count, cols, rows) view of the band's flat storage: [k, j, i] = the entry (row i, column j) of block k.

        Blocks of consecutive nodes lie n·L apart and a block's columns L − 1 apart (one column on, one row up);
        ``sign`` = −1 walks the reversed band of :class:`madl.ocp.indirect.band.SplitBandLU`'s second half.
        """
        from numpy.lib.stride_tricks import as_strided

        item = flat.itemsize
        return as_strided(flat[offset:], shape=(count, n if cols is None else cols, rows),
                          strides=(sign * n * L * item, sign * (L - 1) * item, sign * item), writeable=True)

    def _assemble_split(self, jac_t, t, y, ym, Ja, Jb, midpoints):
        """The blocks written straight into the two halves of :class:`~madl.ocp.indirect.band.SplitBandLU`.

        The split is at K = n_a + s·n, s = m // 2: A1 holds the rows bc_a, c_0 … c_{s−1} and the columns
        y_0 … y_{s−1} and y_s's first n_a; A2, the rest, is stored reversed (row and column N − 1 − i of A at
        i). Only two blocks straddle it: D1[s−1] (A1's columns, then B's) and D0[s] (C's, then A2's).
        """
        n, m = y.shape
        n_a, n_b = Ja.shape[0], Jb.shape[0]
        kl, ku = self.kl, self.ku
        L, N = 2 * kl + ku + 1, n * m
        s = m // 2
        K = n_a + s * n
        ab1 = np.zeros((L, K), order="F")
        ab2 = np.zeros((L, N - K), order="F")
        B, C = np.zeros((ku, ku)), np.zeros((kl, kl))
        f1, f2 = ab1.ravel(order="F"), ab2.ravel(order="F")  # views (Fortran-contiguous)
        base = kl + ku
        view = self._view
        # A1 as in the one-piece band (its columns are A's first K)
        view(f1, base, 1, n, n_a, L)[0] = Ja.T
        d0_1 = view(f1, base + n_a, s, n, n, L)  # D0[k], k < s
        d1_1 = view(f1, base + n_a - n + n * L, s - 1, n, n, L)  # D1[k], k < s − 1
        d1_1p = view(f1, base + n_a - n + n * L + (s - 1) * n * L, 1, n, n, L, cols=n_a)[0]  # D1[s−1], y_s[:n_a]
        # A2 reversed: A's entry (r, c) at column N − 1 − c, row base + c − r
        end = (N - 1) * L + base - n_a
        d0_2 = view(f2, end - (s + 1) * n * L, m - 2 - s, n, n, L, sign=-1)  # D0[k], k > s
        d0_2p = view(f2, end - s * n * L - n_a * (L - 1), 1, n, n, L, sign=-1, cols=n - n_a)[0]  # D0[s], y_s[n_a:]
        d1_2 = view(f2, (N - 1 - n) * L + base + n - n_a - s * n * L, m - 1 - s, n, n, L, sign=-1)  # D1[k], k >= s
        view(f2, (n - 1) * L + base - n_a, 1, n, n_b, L, sign=-1)[0] = Jb.T

        def write(a, b, D0, D1):
            hi = min(b, s)
            if a < hi:
                d0_1[a:hi] = D0[: hi - a]
            if a <= s < b:
                C[:n, kl - n_a :] = D0[s - a][:n_a].T  # C[i, kl − n_a + j]: row c_s[i], column y_s[j]
                d0_2p[...] = D0[s - a][n_a:]
            lo = max(a, s + 1)
            if lo < b:
                d0_2[lo - s - 1 : b - s - 1] = D0[lo - a :]
            hi = min(b, s - 1)
            if a < hi:
                d1_1[a:hi] = D1[: hi - a]
            if a <= s - 1 < b:
                d1_1p[...] = D1[s - 1 - a][:n_a]
                B[ku - n :, : n - n_a] = D1[s - 1 - a][n_a:].T  # B[ku − n + i, j − n_a]: row c_{s−1}[i], y_s[j]
            lo = max(a, s)
            if lo < b:
                d1_2[lo - s : b - s] = D1[lo - a :]

        _blocks(jac_t, t, y, ym, write, midpoints)
        return ab1, ab2, B, C

    def _one_piece(self, jac_t, t, y, ym, Ja, Jb, midpoints):
        from scipy.linalg import lapack

        n, m = y.shape
        n_a, n_b = Ja.shape[0], Jb.shape[0]
        kl, ku = self.kl, self.ku
        L = 2 * kl + ku + 1
        N = n * m
        ab = np.zeros((L, N), order="F")
        flat = ab.ravel(order="F")  # a view (Fortran-contiguous)
        view = self._view
        base = kl + ku
        view(flat, base, 1, n, n_a, L)[0] = Ja.T
        view(flat, base + n_a + (m - 1) * n * L, 1, n, n_b, L)[0] = Jb.T
        d0 = view(flat, base + n_a, m - 1, n, n, L)
        d1 = view(flat, base + n_a - n + n * L, m - 1, n, n, L)

        def write(a, b, D0, D1):
            d0[a:b] = D0
            d1[a:b] = D1

        _blocks(jac_t, t, y, ym, write, midpoints)
        started = time.perf_counter()
        self.lub, self.piv, info = lapack.dgbtrf(ab, kl, ku, overwrite_ab=True)
        self.factor_s = time.perf_counter() - started
        if info > 0:
            raise RuntimeError(f"singular Newton matrix (dgbtrf: U[{info - 1}, {info - 1}] = 0)")
        if info < 0:
            raise RuntimeError(f"dgbtrf: argument {-info} had an illegal value")
        self._dgbtrs = lapack.dgbtrs

    def solve(self, rhs: np.ndarray, trans: str = "N") -> np.ndarray:
        if self._split is not None:
            return self._split.solve(rhs, trans)
        x, info = self._dgbtrs(self.lub, self.kl, self.ku, rhs, self.piv, trans={"N": 0, "T": 1}[trans])
        if info != 0:
            raise RuntimeError(f"dgbtrs: argument {-info} had an illegal value")
        return x


def newton_matrix_seconds(nodes: int, n: int) -> float:
    """What one Newton matrix (its Jacobian blocks and band LU) costs, in seconds of the 2-core reference machine.

    A model, not a timing (so that a budget of them does not depend on the machine's load): the band LU grows
    as nodes·n³. Measured on paper case 1: about 2 s for 9107 nodes of n = 38 (two modes per link) and
    0.25 s for 2623 nodes of n = 30 (one); 4e-9·nodes·n³ gives 2.0 and 0.28 s. (The Newton iteration's chord
    rule models the same matrix in chord steps instead: :func:`madl.ocp.indirect.collocation.jacobian_cost_in_steps`.)
    """
    return 4.0e-9 * nodes * n**3
