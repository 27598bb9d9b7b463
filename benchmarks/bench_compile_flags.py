"""gcc flags for the TPBVP Jacobian: compile time against evaluation time, in one process.

madl compiles its CasADi functions with ``-O1`` (``madl.codegen.OPTIMISATION``; ``MADL_CFLAGS`` chooses others). The
largest of them, the TPBVP's Jacobian (``ode_jac``: ∂[ẋ; λ̇]/∂y, evaluated at every mesh node and midpoint for
each exact Newton matrix), sets most of the first compile's time and about 40 % of a Newton matrix's. This script
generates that function's C source as madl does (the function and its ``_columns`` loop), compiles it with each
flag set into a temporary directory, and times the compile and, on one thread, the evaluation at the nodes and
midpoints of a converged solution (rounds of one evaluation of each set, the median). It prints each set's times
and ratios against the first, and whether the outputs are the same to the bit as the first set's (flags that
reorder floating-point arithmetic, like -ffast-math, would change them).

Usage::

    python benchmarks/bench_compile_flags.py                     # two modes per link: -O1, -O1 -fgcse, -O2
    python benchmarks/bench_compile_flags.py --modes 1 --flags="-O1,-O2"

Case 1, nonlinear links, bending damped (β = 1.2e-4 s, as the two-mode touch search of bench_speed.py),
0.5 kg. Measured on the 2-core machine (2026-12-22, --repeats 7): compile 22.9 / 25.7 / 38.5 s, evaluation
1.235 / 1.125 / 1.067 s for 18,213 points; an earlier round, each set timed on its own, 0.80 and 0.61 of -O1's.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MADL_THREADS", "1")  # one thread: the per-point cost, not the machine's core count

import numpy as np


def measure(modes: int, flag_sets: list[list[str]], repeats: int) -> list[dict]:
    sys.path.insert(0, str(Path(__file__).parent))
    import bench_speed

    from madl.codegen import BUILD, NativeFunction, _columns_source, _dense_outputs, _source, compiler_available
    from madl.ocp.indirect import IndirectOptions
    from madl.ocp.indirect.tpbvp import tpbvp_functions
    from madl.ocp.solve import solve

    cc = compiler_available()
    if cc is None:
        raise SystemExit("bench_compile_flags: no C compiler (gcc) found, or MADL_COMPILE=0")
    spec = bench_speed._spec("nonlinear", modes, kelvin_voigt=1.2e-4)
    traj = solve(spec, IndirectOptions(), raise_on_failure=False)
    if not traj.success:
        raise SystemExit(f"bench_compile_flags: the solve at 0.5 kg failed ({traj.message})")
    Y = np.asfortranarray(np.vstack([traj.x, traj.lam]))  # the nodes and midpoints of the converged mesh
    fns = tpbvp_functions(spec, bounded=False, compile=True)
    dense = _dense_outputs(fns.ode_jac)
    source = _source(dense) + _columns_source(dense.name())
    p, s = np.asarray(spec.p, dtype=float), np.array([1.0])
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / f"{dense.name()}.c"
        src.write_bytes(source)
        loaded = []
        for k, flags in enumerate(flag_sets):
            lib = Path(tmp) / f"variant{k}.so"
            start = time.perf_counter()
            proc = subprocess.run([cc, *flags, *BUILD, str(src), "-o", str(lib), "-lm"], capture_output=True, text=True)
            compile_s = time.perf_counter() - start
            if proc.returncode != 0:
                raise SystemExit(f"bench_compile_flags: gcc {' '.join(flags)} failed: {proc.stderr.strip()[:300]}")
            fn = NativeFunction(dense, lib, parallel=False)
            fn.columns(Y, p, s)  # (its library loaded: the first call is not a load)
            loaded.append((flags, compile_s, fn))
        # the evaluations interleaved, one of each set per round, so that a drift of the machine's speed falls on all
        times: list[list[float]] = [[] for _ in loaded]
        outs = [None] * len(loaded)
        for _ in range(repeats):
            for k, (_, _, fn) in enumerate(loaded):
                start = time.perf_counter()
                outs[k] = fn.columns(Y, p, s)[0]
                times[k].append(time.perf_counter() - start)
        for (flags, compile_s, _), t, out in zip(loaded, times, outs):
            rows.append({"flags": " ".join(flags), "compile_s": compile_s, "eval_s": float(np.median(t)),
                         "points": Y.shape[1], "same_bits": bool(np.array_equal(out, outs[0]))})
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--modes", type=int, default=2, help="assumed modes per link (default 2)")
    parser.add_argument("--flags", default="-O1,-O1 -fgcse,-O2",
                        help="comma-separated flag sets to compare, the first the baseline, given with '=' "
                             "(default: --flags=\"-O1,-O1 -fgcse,-O2\")")
    parser.add_argument("--repeats", type=int, default=5,
                        help="rounds of evaluations, one of each flag set per round (default 5)")
    args = parser.parse_args()
    if args.modes < 1:
        parser.error(f"--modes {args.modes}: must be a whole number >= 1")
    if args.repeats < 1:
        parser.error(f"--repeats {args.repeats}: must be >= 1")
    sets = [f.split() for f in args.flags.split(",")]
    if any(not s for s in sets):
        parser.error("--flags: a flag set is empty")
    rows = measure(args.modes, sets, args.repeats)
    base = rows[0]
    print(f"{'flags':32s} {'compile [s]':>11s} {'ratio':>6s} {'eval [s]':>9s} {'ratio':>6s}  points  same bits")
    for r in rows:
        print(f"{r['flags']:32s} {r['compile_s']:11.1f} {r['compile_s'] / base['compile_s']:6.2f} {r['eval_s']:9.3f} "
              f"{r['eval_s'] / base['eval_s']:6.2f}  {r['points']:6d}  {r['same_bits']}")


if __name__ == "__main__":
    try:
        main()
    except KeyboardInterrupt:  # Ctrl-C: gcc, a child of this process, got it too
        print("bench_compile_flags: interrupted", file=sys.stderr)
        sys.exit(130)
