"""What a fresh Newton matrix costs in chord steps: the number behind the collocation Newton's chord rule.

The collocation Newton (``madl.ocp.indirect.collocation._newton``) keeps taking chord steps on an old
factorisation while they are cheaper than a fresh matrix; it models a fresh matrix as
``jacobian_cost_in_steps(n, exact_matrix)`` chord steps. This measures that ratio on paper case 1
(nonlinear links, 0.5 kg; one mode per link undamped, two and three damped, β = 1.2e-4 s): it solves
the problem once, then, at the solution, times the Newton matrix (Jacobian blocks, band assembly and LU)
with the exact midpoint Jacobians and with the averaged ones, and one chord step (the collocation
residual with the boundary conditions, and a solve with the LU), the median of ``--repeats``. Prints the
ratios beside the model's.

Usage::

    python benchmarks/bench_chord_cost.py              # 1 and 2 modes per link
    python benchmarks/bench_chord_cost.py --modes 1,2,3   # three modes: a 1.4 GB band and ~1 min more

Measured on the 2-core machine, idle (2026-12-21): exact 6.4 / 9.7 / 12.6, averaged 5.8 / 8.0 / 10.0
chord steps at 1 / 2 / 3 modes per link (matrices 0.29 / 2.10 / 8.11 s exact, 0.26 / 1.71 / 6.40 s
averaged; chord steps 0.046 / 0.215 / 0.642 s).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np


def measure(modes: int, repeats: int) -> dict:
    sys.path.insert(0, str(Path(__file__).parent))
    import bench_speed

    from madl.ocp.indirect.collocation import _collocation, jacobian_cost_in_steps
    from madl.ocp.indirect.newton_matrix import BandLU
    from madl.ocp.indirect.solver import boundary_functions, collocation_closures
    from madl.ocp.indirect.tpbvp import tpbvp_functions
    from madl.ocp.solve import solve

    spec = bench_speed._spec("nonlinear", modes, kelvin_voigt=1.2e-4 if modes > 1 else 0.0)
    traj = solve(spec)
    fns, bcs = tpbvp_functions(spec, bounded=False, compile=True), boundary_functions(spec)
    fun, jac_t, bc_a, bc_b = collocation_closures(spec, fns, bcs, spec.p, 1.0)
    t, y = traj.t[0::2], np.vstack([traj.x[:, 0::2], traj.lam[:, 0::2]])
    Ja, Jb = bc_a(y[:, 0])[1], bc_b(y[:, -1], np.zeros(0))[1]
    times = {"exact": [], "averaged": [], "chord": []}
    for _ in range(repeats):
        _, _, ym, _ = _collocation(fun, t, y)
        for key, exact in (("exact", True), ("averaged", False)):
            started = time.perf_counter()
            lu = BandLU(jac_t, t, y, ym, Ja, Jb, midpoints=exact)
            times[key].append(time.perf_counter() - started)
        started = time.perf_counter()
        c, _, _, _ = _collocation(fun, t, y)
        ra, rb = bc_a(y[:, 0])[0], bc_b(y[:, -1], np.zeros(0))[0]
        step = lu.solve(np.concatenate([ra, c.ravel(order="F"), rb]))
        float(step @ step)
        times["chord"].append(time.perf_counter() - started)
        del lu
    med = {k: float(np.median(v)) for k, v in times.items()}
    n = y.shape[0]
    return {"modes": modes, "n": n, "nodes": y.shape[1], **{f"{k}_s": v for k, v in med.items()},
            "exact_steps": med["exact"] / med["chord"], "averaged_steps": med["averaged"] / med["chord"],
            "model_exact": jacobian_cost_in_steps(n, True), "model_averaged": jacobian_cost_in_steps(n, False)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--modes", default="1,2", help="modes per link, comma-separated (default 1,2)")
    parser.add_argument("--repeats", type=int, default=4)
    args = parser.parse_args()
    try:
        modes = [int(m) for m in args.modes.split(",")]
    except ValueError:
        parser.error(f"--modes {args.modes!r}: must be whole numbers of modes per link, comma-separated (e.g. 1,2,3)")
    if any(m < 1 for m in modes):
        parser.error(f"--modes {args.modes!r}: each must be at least 1")
    if args.repeats < 1:
        parser.error(f"--repeats {args.repeats}: must be at least 1")
    print("| modes | n | nodes | matrix, exact | matrix, averaged | chord step | exact / chord (model) "
          "| averaged / chord (model) |")
    print("|---|---|---|---|---|---|---|---|")
    for m in modes:
        r = measure(m, args.repeats)
        print(f"| {r['modes']} | {r['n']} | {r['nodes']} | {r['exact_s']:.3f} s | {r['averaged_s']:.3f} s "
              f"| {r['chord_s']:.3f} s | {r['exact_steps']:.1f} ({r['model_exact']:.1f}) "
              f"| {r['averaged_steps']:.1f} ({r['model_averaged']:.1f}) |", flush=True)


if __name__ == "__main__":
    main()
