"""Benchmark of the optimal-control solvers on the paper's case 1.

Runs in one process, on one model (default: nonlinear links, two modes per link):

1. the indirect solve as madl runs it: compiled, vectorised CasADi RHS and
   Jacobians, seeded from a coarse direct solve;
2. the direct Hermite–Simpson solve (compiled f with derivatives, IPOPT);
3. the naive baseline: the same indirect solve (same seed, mesh and
   tolerance) with solve_bvp's own finite-difference Jacobians and a Python
   loop calling the uncompiled CasADi RHS once per node.

It prints wall times, the ratios against the baseline, mesh sizes, the compile
times (first, into an empty cache, and cached) and the replay miss beside each.

Usage::

    python benchmarks/bench_ocp.py               # nonlinear, 2 modes per link (minutes)
    python benchmarks/bench_ocp.py --modes 1     # smaller model
    python benchmarks/bench_ocp.py --skip-baseline
"""

from __future__ import annotations

import argparse
import copy
import os
import tempfile
import time

import numpy as np
from scipy.integrate import solve_bvp


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--modes", type=int, default=2)
    parser.add_argument("--link-model", default="nonlinear")
    parser.add_argument("--tol", type=float, default=1e-3, help="solve_bvp tolerance (both indirect runs)")
    parser.add_argument("--skip-baseline", action="store_true")
    parser.add_argument("--skip-direct", action="store_true")
    parser.add_argument("--fresh-cache", action="store_true", help="compile into an empty cache (first-compile time)")
    args = parser.parse_args()
    if args.fresh_cache:
        os.environ["MADL_CACHE_DIR"] = tempfile.mkdtemp(prefix="madl-bench-cache-")

    from madl import build_model
    from madl.codegen import _loaded, compile_stats
    from madl.config.load import config_to_dict, load_config, parse_config
    from madl.config.schema import LinkModel
    from madl.ocp.direct import DirectOptions, solve_direct
    from madl.ocp.indirect import IndirectOptions, _seed, hamiltonian_functions, solve_indirect
    from madl.ocp.mesh import highest_frequency, intervals_for
    from madl.ocp.problem import build_spec
    from madl.ocp.replay import replay

    data = copy.deepcopy(config_to_dict(load_config("paper-case1")))
    for link in data["arm"]["links"]:
        link["modes"] = args.modes
    model = build_model(parse_config(data), LinkModel(args.link_model))
    spec = build_spec(model, impose_bounds=False)
    L = model.layout
    print(f"paper case 1, {args.link_model}, {args.modes} mode(s) per link: nx = {L.nx}, 2nx = {2 * L.nx}, "
          f"payload {spec.payload[0]} kg, f has {model.functions.n_ops_f} operations")

    # compile times ----------------------------------------------------------
    t0 = time.perf_counter()
    before = compile_stats.compile_time_s
    hamiltonian_functions(spec, bounded=False, compile=True)
    first = time.perf_counter() - t0
    compiled_now = compile_stats.compile_time_s - before
    _loaded.clear()
    spec._cache.clear()
    t0 = time.perf_counter()
    hamiltonian_functions(spec, bounded=False, compile=True)
    cached = time.perf_counter() - t0
    print(f"TPBVP functions: first build {first:.1f} s (of which gcc {compiled_now:.1f} s), "
          f"cached build {cached:.2f} s")

    rows = []
    opts = IndirectOptions(tol=args.tol)
    traj = solve_indirect(spec, opts)
    rows.append(("indirect (compiled, vectorised)", traj.solve_time_s, traj.mesh_intervals, traj.cost,
                 traj.replay.h if traj.replay else float("nan"), traj.status.value))
    if not args.skip_direct:
        t0 = time.perf_counter()
        direct = solve_direct(spec, DirectOptions())
        rows.append((f"direct Hermite–Simpson (compile {direct.solver_stats['compile_time_s']:.1f} s)",
                     direct.solve_time_s, direct.mesh_intervals, direct.cost,
                     direct.replay.h if direct.replay else float("nan"), direct.status.value))

    if not args.skip_baseline:
        # naive: same seed, mesh, tolerance; FD Jacobians; one CasADi call per node
        fns = hamiltonian_functions(spec, bounded=False, compile=False)
        omega_max = highest_frequency(model, [spec.x0, spec.terminal.x_goal], spec.payload)
        n0 = intervals_for(spec.tf, omega_max)
        t = np.linspace(0.0, spec.tf, n0 + 1)
        start = time.perf_counter()
        x, lam, _ = _seed(spec, opts, None, t)
        y = np.vstack([x, lam])
        p = spec.payload
        ode = fns.ode

        def fun(tt, yy):
            return np.column_stack([np.array(ode(yy[:, k], p, 1.0)).ravel() for k in range(yy.shape[1])])

        def bc(ya, yb):
            return np.array(fns.bc(ya, yb, np.zeros(0))).ravel()

        sol = solve_bvp(fun, bc, t, y, tol=args.tol, max_nodes=opts.max_nodes)
        wall = time.perf_counter() - start
        tn = sol.x
        u = np.array(fns.control.map(tn.size)(sol.y, np.tile(p[:, None], (1, tn.size)), 1.0))
        rep = replay(spec, tn, u, sol.y[: L.nx]) if sol.success else None
        Lval = np.array(spec.functions()["running_cost"].map(tn.size)(sol.y[: L.nx], u)).ravel()
        rows.append(("indirect naive (FD Jacobian, per-node RHS)", wall, tn.size - 1, float(np.trapezoid(Lval, tn)),
                     rep.h if rep else float("nan"), "success" if sol.success else f"failed: {sol.message}"))

    base = rows[-1][1] if not args.skip_baseline else None
    print(f"\n{'solver':48s} {'time [s]':>9s} {'ratio':>8s} {'intervals':>9s} {'cost':>12s} {'replay h':>10s}  status")
    for name, wall, n, cost, h, status in rows:
        ratio = f"{base / wall:7.1f}x" if base else "   —   "
        print(f"{name:48s} {wall:9.2f} {ratio:>8s} {n:9d} {cost:12.6f} {h:10.2e}  {status}")
    if base:
        print("\nratio = baseline time / this time (higher is faster)")


if __name__ == "__main__":
    main()
