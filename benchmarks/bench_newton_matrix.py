"""Assembly of the collocation Newton matrix into LAPACK band storage: chunk sizes against each other.

The Hermite–Simpson blocks are computed and written in chunks of intervals
(``madl.ocp.indirect.newton_matrix._CHUNK``). This times the assembly of one
band matrix (blocks and band writes, without the Jacobian evaluations, which
are given, and without the LU, reported apart) for the sizes of paper case 1
with one and two modes per link, at several chunk sizes, in one process, and
prints each as a ratio to the first size given. It also checks that every
chunk size writes the same band to the bit.

Usage::

    python benchmarks/bench_newton_matrix.py                   # chunks 1024 (the old size) and 128
    python benchmarks/bench_newton_matrix.py --chunks 1024,256,128,64
    MADL_THREADS=1 OPENBLAS_NUM_THREADS=1 python benchmarks/bench_newton_matrix.py   # one thread

Measured on the 2-core machine, one thread (2026-12-18): two modes per link
(9107 nodes, n = 38) 0.37-0.45 s at 1024 and 0.22 s at 128; one mode
(2623 nodes, n = 30) 0.07 s and 0.037 s.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

# (label, nodes, unknowns per node, boundary conditions at t = 0): paper case 1 at 0.5 kg, its frequency-sized mesh
SIZES = [("1 mode per link", 2623, 30, 15), ("2 modes per link", 9107, 38, 19)]


def assembly_seconds(nodes: int, n: int, n_a: int, chunk: int, repeats: int = 3):
    """Best of ``repeats`` assemblies at this chunk size: (seconds without the LU, LU seconds, the band)."""
    import madl.ocp.indirect.newton_matrix as nm

    rng = np.random.default_rng(0)
    FT, FmT = rng.standard_normal((nodes, n, n)), rng.standard_normal((nodes - 1, n, n))
    t, y = np.linspace(0.0, 1.9, nodes), rng.standard_normal((n, nodes))
    Ja = np.hstack([np.eye(n_a), np.zeros((n_a, n - n_a))])
    Jb = rng.standard_normal((n - n_a, n))

    def jac_t(yy):
        return FT if yy.shape[1] == nodes else FmT

    saved, nm._CHUNK = nm._CHUNK, chunk
    try:
        best, lu_s, band = np.inf, np.nan, None
        for _ in range(repeats):
            started = time.perf_counter()
            lu = nm.BandLU(jac_t, t, y, y[:, :-1], Ja, Jb, split=False)  # the one-piece band, compared to the bit
            spent = time.perf_counter() - started - lu.factor_s
            if spent < best:
                best, lu_s, band = spent, lu.factor_s, lu.lub
        return best, lu_s, band
    finally:
        nm._CHUNK = saved


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--chunks", default="1024,128", help="chunk sizes in intervals, the first is the baseline")
    args = parser.parse_args()
    try:
        chunks = [int(c) for c in args.chunks.split(",")]
    except ValueError:
        parser.error(f"--chunks {args.chunks!r}: comma-separated whole numbers of intervals, e.g. 1024,128")
    if not chunks or any(c < 1 for c in chunks):
        parser.error(f"--chunks {args.chunks!r}: each chunk must be at least 1 interval")
    print(f"{'problem':18s} {'chunk':>6s} {'assembly [s]':>13s} {'ratio':>6s} {'LU [s]':>7s}  same band")
    for label, nodes, n, n_a in SIZES:
        base, reference = None, None
        for chunk in chunks:
            spent, lu_s, band = assembly_seconds(nodes, n, n_a, chunk)
            base = spent if base is None else base
            reference = band if reference is None else reference
            same = "yes" if np.array_equal(band, reference) else "NO"
            print(f"{label:18s} {chunk:6d} {spent:13.3f} {base / spent:6.2f} {lu_s:7.3f}  {same}")


if __name__ == "__main__":
    main()
