"""The collocation Newton matrix's band LU: in one piece (LAPACK's dgbtrf/dgbtrs) against in two halves at once.

``madl.ocp.indirect.band.SplitBandLU`` factorises the two halves of the band on two threads at once and joins
them through their tails; ``BandLU`` uses it from ``band.SPLIT_MIN_UNKNOWNS`` unknowns. This times, in one
process and in turn, the factorisation (without the Jacobian blocks, which both share) and a solve of the
two (five solves per factorisation, as Newton's chord steps reuse one), on Hermite–Simpson matrices of paper case 1's sizes at 0.5 kg (its frequency-sized meshes at one, two
and three modes per link) with made-up Jacobians, and prints the medians and their ratio one piece / split.
It also checks that the two solve to the same answer (relative difference of the solutions).

Usage::

    python benchmarks/bench_band_lu.py                 # 1 and 2 modes per link, 5 rounds
    python benchmarks/bench_band_lu.py --modes 1,2,3 --rounds 3
    MADL_THREADS=1 python benchmarks/bench_band_lu.py  # the split on one thread (its halves in turn)
"""

from __future__ import annotations

import argparse
import time

import numpy as np

# (modes per link, nodes, unknowns per node, conditions at t = 0): paper case 1 at 0.5 kg, its frequency-sized mesh
SIZES = {1: (2623, 30, 15), 2: (9107, 38, 19), 3: (18089, 46, 23)}
SOLVES = 5  # solves timed per factorisation (the median over all of them is shown)


def problem(nodes: int, n: int, n_a: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    FT, FmT = 0.3 * rng.standard_normal((nodes, n, n)), 0.3 * rng.standard_normal((nodes - 1, n, n))
    y = rng.standard_normal((n, nodes))
    t = np.linspace(0.0, 1.9 * 2000, nodes)  # steps of ~0.4: the blocks are not near the identity
    Ja = np.hstack([np.eye(n_a), np.zeros((n_a, n - n_a))])
    Jb = rng.standard_normal((n - n_a, n))

    def jac_t(yy):
        return FT if yy.shape[1] == nodes else FmT

    return (jac_t, t, y, y[:, :-1], Ja, Jb), rng.standard_normal(n * nodes)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--modes", default="1,2", help="modes per link, comma-separated (1, 2, 3)")
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    from madl.ocp.indirect import band
    from madl.ocp.indirect.newton_matrix import BandLU

    if not band.available():
        raise SystemExit("no C compiler: the split's sweeps do not compile, and BandLU uses the one piece only")
    print(f"{'modes':>5} {'unknowns':>9} {'factor: one piece':>18} {'split':>7} {'ratio':>6} "
          f"{'solve: one piece':>17} {'split':>7} {'ratio':>6} {'max rel diff':>12}")
    for modes in [int(m) for m in args.modes.split(",")]:
        inputs, rhs = problem(*SIZES[modes])
        times = {False: ([], []), True: ([], [])}
        worst = 0.0
        for _ in range(args.rounds):
            answers = {}
            for split in (False, True):
                lu = BandLU(*inputs, split=split)
                times[split][0].append(lu.factor_s)
                for _ in range(SOLVES):  # a Newton matrix serves several chord steps
                    started = time.perf_counter()
                    answers[split] = lu.solve(rhs)
                    times[split][1].append(time.perf_counter() - started)
                del lu
            worst = max(worst, float(np.linalg.norm(answers[True] - answers[False]) / np.linalg.norm(answers[False])))
        f1, f2 = (float(np.median(times[s][0])) for s in (False, True))
        s1, s2 = (float(np.median(times[s][1])) for s in (False, True))
        print(f"{modes:>5} {rhs.size:>9} {f1:>16.3f} s {f2:>5.3f} s {f1 / f2:>6.2f} {s1:>15.4f} s {s2:>5.4f} s "
              f"{s1 / s2:>6.2f} {worst:>12.1e}")


if __name__ == "__main__":
    main()
