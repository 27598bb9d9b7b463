"""Speed of madl's solvers and payload searches on the paper's case 1, against a hand-written baseline.

Each problem runs in its own child process (so that its peak memory and compile
cache state are its own); inside that process madl solves the problem and then,
for the single solves, the baseline solves the same OCP:

    the same minimum-effort problem transcribed directly with CasADi ``Opti`` and
    IPOPT on madl's own ``f`` (``model.functions.f``), Hermite–Simpson on a uniform
    mesh sized by the same rule madl uses (ω_max·h ≤ 0.25, ω_max the highest rest
    frequency along madl's solution), started from the straight-line blend, IPOPT
    defaults (MUMPS) and a wall-time limit.

Every row but the compile row is also given in reference solves (column "in ref"): its time divided by
that of the 1-mode solve (``solve-1``) timed in the same process before and after it, because the machine's
speed varies between runs (:func:`reference_solve_s`). On the idle 2-core machine the reference solve took
1.15 s; on the slower machines of the same kind since, 1.5–2.9 s idle (docs/optimal-control.md, *Speed*).

Both answers are replayed through the same forward simulation (CVODES) and the
table shows the wall times, the ratio baseline/madl (the JSON's ``baseline.ratio``; shown as ">r" and
``ratio_is_lower_bound`` where the baseline did not converge), both costs and both replay
accuracies h = ½‖Φ(x_sim(tf))‖² (eq. 3.7). madl's figures are from a warm compile
cache (the functions a solve compiles, compiled first, their -O2 libraries waited for, and one warm-up
solve at another payload; the JSON's ``compiles_while_timed`` counts anything compiled after that, and the
table says so when it is not 0); the compile row times an
empty cache in a fresh process: the -O1 compile a first solve waits for, and (``upgraded_s``, in the result
column) when the background -O2 compiles that replace it had finished.

Usage::

    python benchmarks/bench_speed.py                     # solves and 1-mode touch MADL (~10 min)
    python benchmarks/bench_speed.py --full              # + 2-mode touch, feasible MADLs (long)
    python benchmarks/bench_speed.py --only solve-1 --baseline-limit 600
    python benchmarks/bench_speed.py --json speed.json

Case 1, tf = 1.9 s, nonlinear links, bounds not imposed for the solves
(the payload searches use the motor envelopes as the paper does).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time

PROBLEMS = {
    # name: (kind, link model, modes per link, target [s] from issue 13)
    "solve-rigid": ("solve", "rigid", 0, None),
    "solve-1": ("solve", "nonlinear", 1, 1.5),
    "solve-2": ("solve", "nonlinear", 2, 10.0),
    "solve-3": ("solve", "nonlinear", 3, None),  # mode convergence (issue 13, item 3); not in the default set
    "touch-1": ("touch", "nonlinear", 1, 30.0),
    "touch-2": ("touch", "nonlinear", 2, 180.0),
    # the same with the links' bending damped (Kelvin–Voigt, zeta = 1 % at the lowest robot mode): the undamped
    # two-mode optimum moves too fast with the payload for the search (docs/optimal-control.md, Speed)
    "touch-2-kv": ("touch", "nonlinear", 2, 180.0),
    "touch-3-kv": ("touch", "nonlinear", 3, None),  # mode convergence (issue 13, item 3); not in the default set
    "feasible-1": ("feasible", "nonlinear", 1, 120.0),
    # the same criterion by continuation of bounded indirect solves to their branch's fold (--feasible-search)
    "feasible-1-cont": ("feasible-cont", "nonlinear", 1, 120.0),
    "feasible-2-cont": ("feasible-cont", "nonlinear", 2, 600.0),
    "feasible-2-kv-cont": ("feasible-cont", "nonlinear", 2, 600.0),
    "feasible-2": ("feasible", "nonlinear", 2, 600.0),
    "compile-2": ("compile", "nonlinear", 2, 60.0),
}
DEFAULT = ["solve-rigid", "solve-1", "solve-2", "touch-1", "compile-2"]
KELVIN_VOIGT_S = {"touch-2-kv": 1.2e-4, "touch-3-kv": 1.2e-4, "feasible-2-kv-cont": 1.2e-4}  # arm.links[*].kelvin_voigt of a problem (0 when not listed)


def _spec(link_model: str, modes: int, *, payload: float = 0.5, impose_bounds: bool = False,
          kelvin_voigt: float = 0.0):
    import copy

    from madl.config.load import config_to_dict, load_config, parse_config
    from madl.config.schema import LinkModel
    from madl.model.model import build_model
    from madl.ocp.problem import build_spec

    data = copy.deepcopy(config_to_dict(load_config("paper-case1")))
    if modes:
        for link in data["arm"]["links"]:
            link["modes"] = modes
            link["kelvin_voigt"] = kelvin_voigt
    model = build_model(parse_config(data), LinkModel(link_model))
    return build_spec(model, payload_mass=payload, impose_bounds=impose_bounds)


def baseline_solve(spec, omega_max: float, wall_limit_s: float, min_intervals: int) -> dict:
    """The OCP as an expert writes it by hand: Opti, Hermite–Simpson, IPOPT, madl's f."""
    import casadi as ca
    import numpy as np

    from madl.ocp.direct import initial_guess
    from madl.ocp.mesh import intervals_for
    from madl.ocp.method import Method
    from madl.ocp.result import RawSolution, SolveStatus
    from madl.ocp.verdict import finish

    lay, model = spec.layout, spec.model
    n = intervals_for(spec.tf, omega_max, phase_per_interval=0.25, minimum=min_intervals)
    m = 2 * n + 1
    h = spec.tf / n
    t = np.linspace(0.0, spec.tf, m)
    start = time.perf_counter()
    opti = ca.Opti()
    X = opti.variable(lay.nx, m)
    U = opti.variable(lay.nu, m)
    P = ca.repmat(ca.DM(spec.p), 1, m)
    F = model.functions.f.map(m)(X, U, P)
    L = spec.functions()["running_cost"].map(m)(X, U, P)
    k, mid, k1 = slice(0, m - 1, 2), slice(1, m, 2), slice(2, m, 2)
    opti.subject_to(ca.vec(X[:, mid] - 0.5 * (X[:, k] + X[:, k1]) - h / 8 * (F[:, k] - F[:, k1])) == 0)
    opti.subject_to(ca.vec(X[:, k1] - X[:, k] - h / 6 * (F[:, k] + 4 * F[:, mid] + F[:, k1])) == 0)
    opti.subject_to(X[:, 0] == spec.x0)
    opti.subject_to(spec.functions()["Phi"](X[:, -1], spec.p) == 0)
    w = np.zeros(m)
    w[0:-1:2] += h / 6
    w[2::2] += h / 6
    w[1::2] += 4 * h / 6
    opti.minimize(ca.dot(L, ca.DM(w).T))
    x0, u0 = initial_guess(spec, t)
    opti.set_initial(X, x0)
    opti.set_initial(U, u0)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "max_wall_time": wall_limit_s})
    build_s = time.perf_counter() - start
    try:
        sol = opti.solve()
        x, u, ok = sol.value(X), sol.value(U), True
    except RuntimeError:
        x, u, ok = opti.debug.value(X), opti.debug.value(U), False
    stats = opti.stats()
    wall = time.perf_counter() - start
    raw = RawSolution(
        method=Method.DIRECT, scheme="hermite-simpson", t=t, x=np.atleast_2d(x), u=np.atleast_2d(u), lam=None,
        cost=float(np.dot(w, np.ravel(spec.functions()["running_cost"].map(m)(x, u, P)))),
        collocation_residual=float("nan"), converged=ok, failure=SolveStatus.NOT_CONVERGED,
        message=str(stats.get("return_status")), iterations=int(stats.get("iter_count", 0)),
        solve_time_s=wall, mesh_intervals=n, omega_max=omega_max, solver_stats={"quadrature_weights": w},
    )
    traj = finish(spec, raw)
    return {
        "time_s": wall, "build_s": build_s, "intervals": n, "iterations": raw.iterations,
        "status": str(stats.get("return_status")), "cost": raw.cost,
        "replay_h": traj.replay.h if traj.replay is not None else float("nan"),
        "success": bool(ok),
    }


def reference_solve_s() -> float:
    """Wall time of one reference solve in this process: the 1-mode solve of case 1 (``solve-1``, warm cache).

    The machine's speed varies (measured: identical 3-minute runs 25 % apart within one hour), so every row
    is also given in units of this solve, timed in the same process before and after the problem (the
    mean of the two): ``madl_s / reference_s`` compares across machines and loads.
    """
    from madl.ocp.indirect import IndirectOptions
    from madl.ocp.solve import solve

    spec = _spec("nonlinear", 1)
    start = time.perf_counter()
    solve(spec, IndirectOptions(), raise_on_failure=False)
    return time.perf_counter() - start


def _compile_what_a_solve_compiles(spec) -> None:
    """The TPBVP functions, unbounded and bounded, and f with its Jacobian (the replay's and the seed's)."""
    from madl.codegen import compiled_with_jacobian
    from madl.ocp.indirect.tpbvp import tpbvp_functions

    tpbvp_functions(spec, bounded=False, compile=True)
    tpbvp_functions(spec, bounded=True, compile=True)
    compiled_with_jacobian(spec.model.functions.f)


def run_problem(name: str, baseline_limit_s: float) -> dict:
    """Runs in the child process: madl (warm cache) and, for solves, the baseline."""
    kind, link_model, modes, target = PROBLEMS[name]
    beta = KELVIN_VOIGT_S.get(name, 0.0)
    out: dict = {"problem": name, "target_s": target, "kelvin_voigt_s": beta}
    if kind == "compile":
        os.environ["MADL_CACHE_DIR"] = tempfile.mkdtemp(prefix="madl-bench-cache-")
        from madl.ocp.indirect import IndirectOptions
        from madl.ocp.solve import solve

        from madl.codegen import wait_for_upgrades

        spec = _spec(link_model, modes)
        start = time.perf_counter()
        _compile_what_a_solve_compiles(spec)
        out["madl_s"] = time.perf_counter() - start
        # what the first solve waits for is the -O1 compile above; the -O2 libraries follow in the background
        # (madl.codegen), waited for here so that they do not share the cores with the next problem
        out["upgraded_s"] = time.perf_counter() - start if wait_for_upgrades(1800.0) else float("nan")
        del solve, IndirectOptions
    else:
        from madl.ocp.indirect import IndirectOptions
        from madl.ocp.solve import solve

        from madl.codegen import compile_stats

        # warm the compile cache (and the per-structure function caches) at another payload: what a solve compiles,
        # explicitly, and one solve. (The solve alone is not enough: undamped at two modes per link it fails at
        # 1.0 kg before its replay, and the first timed solve then compiled f with its Jacobian, 15-20 s of it)
        from madl.codegen import wait_for_upgrades

        warm_spec = _spec(link_model, modes, payload=1.0, kelvin_voigt=beta)
        _compile_what_a_solve_compiles(warm_spec)
        wait_for_upgrades(1800.0)  # a warm cache holds the -O2 libraries too (madl.codegen)
        solve(warm_spec, IndirectOptions(), raise_on_failure=False)
        reference_solve_s()  # (its functions loaded: the first timing is not a load)
        reference_before = reference_solve_s()
        compiled_before = compile_stats.compiled
        if kind == "solve":
            spec = _spec(link_model, modes)
            start = time.perf_counter()
            traj = solve(spec, IndirectOptions(), raise_on_failure=False)
            out["madl_s"] = time.perf_counter() - start
            out.update(status=traj.status.value, cost=traj.cost, intervals=traj.mesh_intervals,
                       replay_h=traj.replay.h if traj.replay is not None else float("nan"),
                       omega_max=traj.omega_max)
        else:
            from madl.payload.result import Criterion
            from madl.payload.study import find_madl

            spec = _spec(link_model, modes, impose_bounds=True, kelvin_voigt=beta)
            start = time.perf_counter()
            from madl.payload.result import SearchMethod

            search = SearchMethod.CONTINUATION if kind == "feasible-cont" else SearchMethod.BISECTION
            study = find_madl(spec, Criterion.TOUCH if kind == "touch" else Criterion.FEASIBLE, search=search)
            out["madl_s"] = time.perf_counter() - start
            res = study.result
            best = res.best
            out.update(status=res.status.value, message=res.message, madl_kg=res.payload_max_kg, solves=res.solves,
                       binding=None if best is None else best.binding_actuator,
                       replay_h=None if res.trajectory is None or res.trajectory.replay is None
                       else res.trajectory.replay.h)
    if kind != "compile":
        out["reference_s"] = 0.5 * (reference_before + reference_solve_s())
        # anything compiled after the warm-up was timed with the problem: say so (it should be none)
        out["compiles_while_timed"] = compile_stats.compiled - compiled_before
        out["madl_in_reference_solves"] = out["madl_s"] / out["reference_s"]
    out["peak_rss_gb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    out["peak_rss_children_gb"] = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 2**20
    if kind == "solve" and baseline_limit_s > 0:
        from madl.ocp.indirect import IndirectOptions

        b = out["baseline"] = baseline_solve(spec, max(out.get("omega_max") or 0.0, 0.0), baseline_limit_s,
                                             IndirectOptions().min_intervals)
        # baseline time / madl's; where the baseline did not converge (stopped by its wall limit, say), only a lower
        # bound on the ratio it would have had
        b["ratio"] = b["time_s"] / out["madl_s"]
        b["ratio_is_lower_bound"] = not b["success"]
    return out


def _fmt(v, spec="{:.3g}"):
    if v is None:
        return "-"
    if isinstance(v, float):
        return spec.format(v)
    return str(v)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--only", default="", help=f"comma-separated problems of {', '.join(PROBLEMS)}")
    parser.add_argument("--full", action="store_true", help="every problem (hours with the baselines)")
    parser.add_argument("--baseline-limit", type=float, default=1200.0, help="baseline IPOPT wall limit [s] (0: skip)")
    parser.add_argument("--json", default="benchmarks/speed.json")
    parser.add_argument("--child", default="", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(run_problem(args.child, args.baseline_limit)))
        return
    names = [n for n in args.only.split(",") if n] or (list(PROBLEMS) if args.full else DEFAULT)
    unknown = [n for n in names if n not in PROBLEMS]
    if unknown:
        parser.error(f"unknown problem(s) {unknown}; choose from {list(PROBLEMS)}")
    rows = []
    for name in names:
        proc = subprocess.run([sys.executable, __file__, "--child", name, "--baseline-limit", str(args.baseline_limit)],
                              capture_output=True, text=True)
        if proc.returncode != 0:
            rows.append({"problem": name, "error": proc.stderr.strip().splitlines()[-1:]})
        else:
            rows.append(json.loads(proc.stdout.strip().splitlines()[-1]))
        r = rows[-1]
        print(f"{name}: {json.dumps(r)}", file=sys.stderr)
    print(f"{'problem':12} {'madl [s]':>9} {'in ref':>7} {'target':>7} {'result':>22} {'replay h':>9} {'peak GB':>8} "
          f"{'baseline [s]':>12} {'ratio':>6} {'base cost':>12} {'base h':>9}")
    for r in rows:
        if "error" in r:
            print(f"{r['problem']:12} error: {r['error']}")
            continue
        if "cost" in r:
            result = f"J={r['cost']:.7g} ({r['intervals']})"
        elif "madl_kg" in r:
            result = f"{r['madl_kg'] or float('nan'):.3f} kg/{r['solves']} {r['status']}"
        else:
            result = f"-O2 after {_fmt(r.get('upgraded_s'), '{:.0f}')} s"
        b = r.get("baseline")
        peak = max(r["peak_rss_gb"], r["peak_rss_children_gb"])
        line = (f"{r['problem']:12} {r['madl_s']:9.2f} {_fmt(r.get('madl_in_reference_solves'), '{:.1f}'):>7} "
                f"{_fmt(r['target_s']):>7} {result:>22} "
                f"{_fmt(r.get('replay_h'), '{:.1e}'):>9} {peak:8.2f}")
        if b:
            ratio = (">" if b["ratio_is_lower_bound"] else "") + f"{b['ratio']:.1f}"
            line += (f" {b['time_s']:12.1f} {ratio:>6} {b['cost']:12.7g} {b['replay_h']:9.1e}"
                     f"  ({b['status']}, {b['iterations']} it, {b['intervals']} int)")
        print(line)
        if r.get("compiles_while_timed"):
            print(f"{'':12} note: {r['compiles_while_timed']} function(s) compiled while this problem was timed; "
                  f"its time includes them")
    with open(args.json, "w") as fh:
        json.dump({"machine_cores": os.cpu_count(), "rows": rows}, fh, indent=2, default=str)
    print(f"wrote {args.json}")


if __name__ == "__main__":
    try:
        main()
    except KeyboardInterrupt:  # Ctrl-C: the running problem's child got it too and stops; no JSON is written
        print("bench_speed: interrupted; no JSON written", file=sys.stderr)
        sys.exit(130)
