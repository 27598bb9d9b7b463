"""The undamped extremal's largest torque ratio along its branch, payload by payload.

The damping route (``madl.payload.damping``) gives the optimum at the first payload (or, with ``--start default``,
the ordinary solve from the default seed). From there the extremal is continued in the payload by pseudo-arclength
(``madl.ocp.indirect.branch.probe``, or :class:`~madl.ocp.indirect.branch.LighterBranch` when the payloads
decrease), with no damping. At each next
payload the problem as configured is solved from the branch's point and replayed, and its cost, largest torque
ratio and binding actuator are printed. With ``--compare-route`` the damping route is also solved at each payload,
and its cost and ratio are printed beside. Where they agree, the route's attempts lie on the continued extremal.

Measured (docs/case-studies.md, *Undamped at two modes per link*), case 1 with clamped-free modes, nonlinear links,
two modes per link, 7 min on one core:

    python benchmarks/undamped_branch.py CONFIG_WITH_CLAMPED_FREE 1.5 1.55 1.6 1.65 1.7025 1.75 1.8025 1.85

the bundled config's vibrating extremal at 1.5 kg, from switching at the 1.5 kg extremal's fold at 1.2684 kg
(``--across-fold``: followed lighter past the fold and back on its far side), then continued heavier:

    python benchmarks/undamped_branch.py paper-case1 1.5 1.6 --start default --across-fold --max-steps 400 --budget-s 5000

and the bundled config's 1.5 kg extremal followed down towards 1.0 kg (it turns back at a fold at 1.2684 kg;
8 min; with --max-steps 120 the steps run out at 1.269 kg, just short of the turn):

    python benchmarks/undamped_branch.py paper-case1 1.5 1.0 --start default --max-steps 400 --budget-s 5000

Not a timing: the figures are the branch's, and the times printed are only for orientation.
"""

from __future__ import annotations

import argparse
import sys
import time


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("config", help="config file or bundled example name")
    parser.add_argument("payloads", nargs="+", type=float, help="payloads [kg], increasing or decreasing; the "
                        "first is reached by the damping route (or --start default)")
    parser.add_argument("--start", choices=("route", "default"), default="route",
                        help="how the first payload is solved: the damping route, or the default seed")
    parser.add_argument("--link-model", default=None, help="rigid, linear or nonlinear (default: the config's)")
    parser.add_argument("--damping-homotopy", type=float, default=1.2e-4, help="added Kelvin–Voigt β [s] of the route")
    parser.add_argument("--max-steps", type=int, default=60, help="arclength steps of each continuation (probe's 60)")
    parser.add_argument("--budget-s", type=float, default=180.0,
                        help="Newton-matrix seconds of each continuation, by the reference machine's count (probe's 180)")
    parser.add_argument("--compare-route", action="store_true", help="also solve each payload by the damping route")
    parser.add_argument("--across-fold", action="store_true",
                        help="switch at a fold first: follow the first payload's extremal to lighter payloads past its "
                             "fold and back to the first payload on the far side, and continue that extremal instead "
                             "(its own --max-steps and --budget-s)")
    args = parser.parse_args(argv)

    from madl.config.schema import LinkModel
    from madl.errors import InputError, MadlError
    from madl.model.model import build_model
    from madl.config.load import load_config
    from madl.ocp.indirect import IndirectOptions
    from madl.ocp.indirect.branch import LighterBranch, across_fold, follow_branch, probe
    from madl.ocp.problem import build_spec
    from madl.ocp.solve import solve
    from madl.payload.damping import damped_touch_evaluator
    from madl.payload.result import Attempt, SeedRoute

    ms = args.payloads
    if args.max_steps < 1 or not args.budget_s > 0:
        print(f"error: --max-steps {args.max_steps}, --budget-s {args.budget_s}: must be >= 1 and > 0", file=sys.stderr)
        return 2
    up = all(b > a for a, b in zip(ms, ms[1:]))
    if not (up or all(b < a for a, b in zip(ms, ms[1:]))) or min(ms) < 0 or (not up and ms[-1] <= 0):
        print(f"error: payloads {ms}: must be increasing from >= 0 kg, or decreasing to > 0 kg", file=sys.stderr)
        return 2
    try:
        link_model = None if args.link_model is None else LinkModel(args.link_model)
    except ValueError:
        print(f"error: --link-model {args.link_model}: must be rigid, linear or nonlinear", file=sys.stderr)
        return 2
    try:
        spec = build_spec(build_model(load_config(args.config), link_model), impose_bounds=False)
        options = IndirectOptions()
        # (built only where it is used: the damped twin is a model of its own)
        route = (damped_touch_evaluator(spec, options, added_kelvin_voigt=args.damping_homotopy)
                 if args.start == "route" or args.compare_route else None)
        started = time.perf_counter()
        if args.start == "route":
            here = route(ms[0], None)
        else:
            first = solve(spec.with_payload(ms[0]), options, raise_on_failure=False)
            here = Attempt.of(ms[0], first, SeedRoute.DEFAULT, model=spec.model)
    except (MadlError, InputError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2

    def show(m: float, how: str, a: Attempt, spent: float, extra: str = "") -> None:
        print(f"{m:8.4f} kg  {how:<18} J = {a.trajectory.cost:.6f}  ratio {a.max_torque_ratio:.4f} "
              f"({a.binding_actuator} at {a.binding_time_s:.3f} s){extra}  [{spent:.0f} s]", flush=True)

    if not here.converged:
        how = "the damping route" if args.start == "route" else "the solve from the default seed"
        print(f"{ms[0]:8.4f} kg  {how} failed: {here.trajectory.message}", file=sys.stderr)
        return 1
    show(ms[0], "damping route" if args.start == "route" else "default seed", here, time.perf_counter() - started)
    base = spec.with_bounds(False)
    if args.across_fold:
        started = time.perf_counter()
        try:
            branch = LighterBranch(base.with_payload(ms[0]), options, here.trajectory)
        except RuntimeError as exc:
            print(f"{ms[0]:8.4f} kg  the continuation does not start: {exc}", file=sys.stderr)
            return 1
        point, why = across_fold(branch, first_step=1 / 64, max_steps=args.max_steps, budget_s=args.budget_s)
        if point is None:
            print(f"{ms[0]:8.4f} kg  no switch at a fold: {why}", file=sys.stderr)
            return 1
        turn = min(branch.points, key=lambda p: abs(p.tau_m))
        traj = solve(base.with_payload(ms[0]), options, guess=branch.guess_at(point, like=here.trajectory),
                     raise_on_failure=False)
        far = Attempt.of(ms[0], traj, SeedRoute.ARCLENGTH, model=spec.model)
        if not far.converged:
            print(f"{ms[0]:8.4f} kg  the solve on the far side failed ({traj.status.value}): {traj.message}",
                  file=sys.stderr)
            return 1
        show(ms[0], "across the fold", far, time.perf_counter() - started,
             f"; {len(branch.points)} points, turning near {branch.describe(turn.m)}; "
             f"ΔJ = {far.trajectory.cost - here.trajectory.cost:+.6f}; ρ {_rho(here)} -> {_rho(far)}")
        here = far
    for m_from, m_to in zip(ms, ms[1:]):
        started = time.perf_counter()
        if up:
            point, end, branch = probe(base.with_payload(m_from), options, here.trajectory, m_to, first_step_kg=1 / 64,
                                       max_steps=args.max_steps, budget_s=args.budget_s)
        else:  # the payload shed, m_from - m, is the value continued
            try:
                branch = LighterBranch(base.with_payload(m_from), options, here.trajectory)
            except RuntimeError as exc:
                print(f"{m_to:8.4f} kg  the continuation does not start: {exc}", file=sys.stderr)
                return 1
            point, end, branch = follow_branch(branch, m_from - m_to, first_step=1 / 64, max_steps=args.max_steps,
                                               budget_s=args.budget_s)
        if point is None:
            print(f"{m_to:8.4f} kg  the branch ends before it: {end.message}", file=sys.stderr)
            return 1
        traj = solve(base.with_payload(m_to), options, guess=branch.guess_at(point, like=here.trajectory),
                     raise_on_failure=False)
        here = Attempt.of(m_to, traj, SeedRoute.ARCLENGTH, model=spec.model)
        if not here.converged:
            print(f"{m_to:8.4f} kg  the solve on the branch failed ({traj.status.value}): {traj.message}",
                  file=sys.stderr)
            return 1
        extra = ""
        if args.compare_route:
            other = route(m_to, None)
            extra = (f"; route: J = {other.trajectory.cost:.6f}, ratio {other.max_torque_ratio:.4f}" if other.converged
                     else f"; route failed ({other.status.value})")
        show(m_to, f"arclength ({len(branch.points)} pts)", here, time.perf_counter() - started, extra)
    return 0


def _rho(attempt) -> str:
    return "—" if attempt.extremal is None else f"{attempt.extremal.ratio:.3g}"


if __name__ == "__main__":
    try:
        sys.exit(main())
    except KeyboardInterrupt:  # Ctrl-C: stop without a traceback
        print("interrupted", file=sys.stderr)
        sys.exit(130)
