"""Benchmark of the MADL searches on the paper's case 1 (issue 4, section 5).

In one process, on one model (default: nonlinear links, one mode per link):

1. the touch MADL by the paper's two-stage search (Fig. 3);
2. the touch MADL by bracketing + regula falsi (``bisection``);
3. the feasible MADL: one direct NLP with the payload as a variable, polished;
4. the baseline of the NLP's cost: one fixed-payload bounded direct solve at
   the configured payload, same mesh and options (both seeded from the
   indirect optimum at the configured payload, IPOPT warm-started).

Both touch searches use the same accuracy e, step, evaluator and continuation
step (max_jump). It prints the MADL, the trajectory solves and the wall time
of each, and the ratios: two-stage solves / bisection solves, and feasible
NLP time / one fixed-payload direct solve. The compile cache is warmed first
(one unbounded indirect solve and one direct solve), so no search pays for a
compile.

Usage::

    python benchmarks/bench_madl.py                     # nonlinear, 1 mode per link (~30 min)
    python benchmarks/bench_madl.py --link-model rigid  # seconds
    python benchmarks/bench_madl.py --skip-feasible --skip-two-stage
"""

from __future__ import annotations

import argparse
import copy
import json
import time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--modes", type=int, default=1)
    parser.add_argument("--link-model", default="nonlinear")
    parser.add_argument("--accuracy", type=float, default=0.1, help="accuracy e of both touch searches [kg]")
    parser.add_argument("--step", type=float, default=1.0, help="two-stage step / bracketing step [kg]")
    parser.add_argument("--skip-two-stage", action="store_true")
    parser.add_argument("--skip-feasible", action="store_true")
    parser.add_argument("--json", action="store_true", help="print the results as one JSON object too")
    args = parser.parse_args()

    from madl import build_model
    from madl.config.load import config_to_dict, load_config, parse_config
    from madl.config.schema import LinkModel
    from madl.ocp.direct import DirectOptions, solve_direct
    from madl.ocp.indirect import IndirectOptions, solve_indirect
    from madl.ocp.problem import build_spec
    from madl.payload import default_max_jump, max_feasible_payload, search_bisection, search_two_stage, touch_evaluator
    from madl.payload.feasible import WARM_START_IPOPT

    data = copy.deepcopy(config_to_dict(load_config("paper-case1")))
    for link in data["arm"]["links"]:
        link["modes"] = args.modes
    model = build_model(parse_config(data), LinkModel(args.link_model))
    spec = build_spec(model, impose_bounds=False)
    jump = default_max_jump(model)
    print(f"paper-case1, {args.link_model} links, {args.modes} mode(s) per link; e = {args.accuracy} kg, "
          f"step = {args.step} kg, max_jump = {jump} kg")

    t0 = time.perf_counter()
    warm = solve_indirect(spec, IndirectOptions())
    print(f"warm-up (compile cache) indirect solve: {time.perf_counter() - t0:.1f} s, {warm.status.value}")

    rows = {}

    def touch(name, search):
        ev = touch_evaluator(spec, IndirectOptions())
        res = search(ev, m_min=0.5, step=args.step, e=args.accuracy, max_jump=jump)
        rows[name] = {"payload_max_kg": res.payload_max_kg, "solves": res.solves, "payloads_tried": len(res.attempts),
                      "time_s": res.time_s, "success": res.success, "limited_by": res.notes.get("limited_by"),
                      "message": res.message}
        print(f"touch, {name}: {res.payload_max_kg} kg, {res.solves} solves, {res.time_s:.1f} s — {res.message}")

    touch("bisection", search_bisection)
    if not args.skip_two_stage:
        touch("two-stage", search_two_stage)
    if not args.skip_feasible:
        # both seeded from the warm-up indirect solution at the configured payload, both warm-started IPOPT
        opts = DirectOptions(ipopt=WARM_START_IPOPT)
        bounded = spec.with_bounds(True)
        t0 = time.perf_counter()
        one = solve_direct(bounded, opts, guess=warm)
        t_one = time.perf_counter() - t0
        rows["one fixed-payload direct solve"] = {"payload_kg": one.payload_kg, "time_s": t_one,
                                                  "status": one.status.value, "intervals": one.mesh_intervals}
        print(f"one bounded direct solve at {one.payload_kg:g} kg: {t_one:.1f} s ({one.status.value}, "
              f"{one.mesh_intervals} intervals)")
        feas = max_feasible_payload(spec, opts, guess=warm)
        rows["feasible"] = {"payload_max_kg": feas.payload_max_kg, "time_s": feas.time_s, "success": feas.success,
                            "message": feas.message}
        print(f"feasible NLP: {feas.payload_max_kg} kg, {feas.time_s:.1f} s — {feas.message}")

    print()
    print("ratios (same process):")
    if "two-stage" in rows:
        r = rows["two-stage"]["solves"] / rows["bisection"]["solves"]
        print(f"  two-stage solves / bisection solves = {rows['two-stage']['solves']} / {rows['bisection']['solves']} "
              f"= {r:.2f} (target >= 3)")
        print(f"  two-stage time / bisection time = {rows['two-stage']['time_s'] / rows['bisection']['time_s']:.2f}")
    if "feasible" in rows:
        r = rows["feasible"]["time_s"] / rows["one fixed-payload direct solve"]["time_s"]
        print(f"  feasible NLP time / one fixed-payload direct solve = {r:.2f} (target <= 3)")
    print(f"  touch (bisection) total: {rows['bisection']['time_s']:.1f} s (target < 120 s)")
    if args.json:
        print(json.dumps(rows, indent=2, default=str))


if __name__ == "__main__":
    main()
