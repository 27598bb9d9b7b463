"""A touch search that starts on another extremal: the one across a fold of the first payload's branch (issue 16).

Minimum effort with flexible links has several extremals at one payload, and the touch search follows the one its
first solve lands on. At two modes per link on case 1 (bundled basis, nonlinear links) the default seed at 1.5 kg
lands on a smooth extremal; followed lighter, its branch turns back at 1.2684 kg, and back at 1.5 kg on the fold's
far side lies a vibrating extremal, 0.43 % cheaper (docs/case-studies.md, *Which extremal carries 3.648 kg*). The
paper's MADL is that of the optimal motion, so a user needs the touch MADL of that one too.

:func:`switched_evaluator` wraps a touch evaluator: its first payload is solved as usual, that solution's branch is
followed past its first fold in the direction asked for and back to the same payload on the far side
(:func:`madl.ocp.indirect.branch.across_fold`), and the problem is solved there from the branch's point. Every later
payload is the wrapped evaluator's, warm-started from the attempts so far, which start on the far side's extremal.
The first attempt's route is ``SeedRoute.ACROSS_FOLD``, and its trajectory's ``solver_stats["fold_switch"]`` says
where the fold was and how the two extremals compare at the first payload (:func:`switch_record`).
"""

from __future__ import annotations

import dataclasses
import enum
import time

import numpy as np

from madl.errors import InputError, MadlError
from madl.payload.result import Attempt, PayloadResult, SeedRoute

__all__ = ["FoldSide", "SwitchError", "switched_evaluator", "switch_record", "with_switch_note", "fold_payload_kg",
           "same_solution", "SWITCH_FIRST_STEP", "SWITCH_MAX_STEPS", "SWITCH_BUDGET_S"]

# the arclength limits of the switch: measured on case 1, two modes per link, the 1.5 kg smooth extremal needs 113
# points (20 min) to pass its fold at 1.2684 kg and come back (`benchmarks/undamped_branch.py --across-fold`)
SWITCH_FIRST_STEP = 1.0 / 64
SWITCH_MAX_STEPS = 400
SWITCH_BUDGET_S = 5000.0
# the far side's solve is the start's own solution again when the costs agree to this (relative) and the initial
# costates to SAME_COSTATES of their scale: the two sides of test_branches.py's fold differ by 6.6e-5 and 7.8e-3, the
# case-1 extremals at 1.5 kg by 4.3e-3 in cost
SAME_COST, SAME_COSTATES = 1e-8, 1e-4


class FoldSide(enum.Enum):
    """Which way the first payload's branch is followed to find the fold to switch at."""

    LIGHTER = "lighter"
    HEAVIER = "heavier"


class SwitchError(MadlError):
    """No other extremal was reached across a fold: the branch met no fold within its limits, or turned again, or
    came back onto the start's own solution (the message says which)."""


def switch_record(fold_kg: float, side: FoldSide, points: int, start: Attempt, far: Attempt) -> dict:
    """What the switch did: the fold's payload [kg], the side followed, the branch's points, and the start's and
    far side's costs and flexural-energy ratios ρ at the first payload (the far side cheaper when ``cost_change``
    < 0)."""
    def rho(a):
        return None if a.extremal is None else a.extremal.ratio

    return {"fold_payload_kg": fold_kg, "side": side.value, "points": points, "start_cost": start.cost,
            "start_extremal_ratio": rho(start), "start_max_torque_ratio": start.max_torque_ratio,
            "cost": far.cost, "cost_change": far.cost - start.cost, "extremal_ratio": rho(far)}


def fold_payload_kg(branch, side: FoldSide) -> float:
    """The payload [kg] of the fold ``branch`` turned at (the vertex of its value through the points near the turn):
    the value itself for a heavier branch, and for a lighter one, whose value is the payload shed, m₀ − that."""
    from madl.ocp.indirect.branch import fold_value

    value = fold_value(branch.points)
    return branch.payload_at(value) if side is FoldSide.LIGHTER else value


def same_solution(a, b) -> bool:
    """``a`` and ``b`` (trajectories at one payload) are one extremal: costs within SAME_COST (relative) and initial
    costates within SAME_COSTATES of their scale."""
    scale = max(float(np.max(np.abs(b.lam[:, 0]))), 1e-300)
    return (abs(a.cost - b.cost) <= SAME_COST * abs(b.cost)
            and float(np.max(np.abs(a.lam[:, 0] - b.lam[:, 0]))) <= SAME_COSTATES * scale)


def switched_evaluator(evaluate, spec, options, side: FoldSide, *, first_step: float = SWITCH_FIRST_STEP,
                       max_steps: int = SWITCH_MAX_STEPS, budget_s: float = SWITCH_BUDGET_S,
                       first: Attempt | None = None):
    """The touch evaluator ``evaluate`` whose first payload is the extremal across a fold (module docstring).

    ``spec`` is the touch problem (its bounds are dropped for the branch), ``options`` the IndirectOptions of the
    solves. The first call without a converged neighbour does the switch; if the first solve fails, that attempt
    is returned as it is, and if the far side's solve fails, that one (the search then reports it, and
    :func:`with_switch_note` says which solve it was). Raises :class:`SwitchError` when no far side is reached, or
    when its solve converges back onto the start's solution: the switch never hands the search the start's
    extremal instead. ``first``: the first payload's attempt, already solved (by a search on the start's extremal,
    :mod:`madl.payload.extremals`); it is not solved again. Later payloads are ``evaluate``'s, continued from the attempts so far; where one of them is
    decided from no neighbour, it may lie on another extremal, and :func:`with_switch_note` says so. Switched
    heavier, the far side's extremal exists only below the fold, where it meets the start's.
    """
    from madl.ocp.indirect.branch import LighterBranch, PayloadBranch, across_fold
    from madl.ocp.solve import solve

    if not isinstance(side, FoldSide):
        raise InputError(f"side = {side!r}: must be a madl.payload.switch.FoldSide (lighter or heavier)")
    if not (first_step > 0 and budget_s > 0) or isinstance(max_steps, bool) or not isinstance(max_steps, int) \
            or max_steps < 1:
        raise InputError(f"first_step = {first_step}, max_steps = {max_steps!r}, budget_s = {budget_s} s: must be "
                         f"> 0 (max_steps a whole number >= 1)")
    base = spec.with_bounds(False)
    done = False
    given = first

    def switched(m: float, near: Attempt | None) -> Attempt:
        nonlocal done
        if done or near is not None:
            return evaluate(m, near)
        started = time.perf_counter()
        reused = given is not None and abs(given.payload_kg - m) <= 1e-12 * max(1.0, m)
        first = given if reused else evaluate(m, None)
        if not first.converged:
            return first
        kind = LighterBranch if side is FoldSide.LIGHTER else PayloadBranch
        try:
            branch = kind(base.with_payload(m), options, first.trajectory)
        except RuntimeError as exc:
            raise SwitchError(f"switch at a fold from {m:g} kg ({side.value}): the continuation does not start: "
                              f"{exc}") from None
        point, why = across_fold(branch, first_step=first_step, max_steps=max_steps, budget_s=budget_s)
        if point is None:
            raise SwitchError(f"switch at a fold from {m:g} kg ({side.value}): no other extremal reached: {why}")
        fold_kg = fold_payload_kg(branch, side)
        # with its payload tangent, as the touch evaluator's own solves (the next warm start is predicted along it)
        traj = solve(base.with_payload(m), dataclasses.replace(options, payload_slope=True),
                     guess=branch.guess_at(point, like=first.trajectory), raise_on_failure=False)
        if traj.success and same_solution(traj, first.trajectory):
            raise SwitchError(f"switch at a fold from {m:g} kg ({side.value}): the solve from the far side's point "
                              f"(fold at {fold_kg:.5g} kg) converged back onto the start's own solution "
                              f"(J = {traj.cost:.9g})")
        done = True
        far = Attempt.of(m, traj, SeedRoute.ACROSS_FOLD, n_solves=(0 if reused else first.n_solves) + 1,
                         solve_time_s=time.perf_counter() - started, model=spec.model)
        record = switch_record(fold_kg, side, len(branch.points), first, far)
        traj = dataclasses.replace(traj, solver_stats={**traj.solver_stats, "fold_switch": record})
        return dataclasses.replace(far, trajectory=traj)

    return switched


def with_switch_note(result: PayloadResult) -> PayloadResult:
    """``result`` with its message saying which extremal the search ran on (when its first attempt switched)."""
    record = result.fold_switch
    if record is None:
        return result
    first = result.attempts[0]
    if not first.converged:
        return dataclasses.replace(result, message=(
            f"{result.message}; that is the solve on the far side of the fold at {record['fold_payload_kg']:.5g} kg "
            f"({record['side']}) of the first payload's branch, from the branch's point"))
    change = record["cost_change"]
    rel = change / record["start_cost"] if record["start_cost"] else float("nan")
    note = (f"on the extremal across the fold at {record['fold_payload_kg']:.5g} kg ({record['side']}) of the first "
            f"payload's branch: at {first.payload_kg:g} kg it costs {record['cost']:.6g}, "
            f"{'less' if change < 0 else 'more'} than the first solve's {record['start_cost']:.6g} by "
            f"{abs(rel):.2%}")
    # a payload whose continuation failed and which a solve from no neighbour decided may lie on another extremal
    # (the touch evaluator's default seed or direct solver): the user must see that the search may have left it
    left = [a for a in result.attempts if a.converged and a.route.from_no_neighbour]
    if left:
        where = min(left, key=lambda a: a.payload_kg)
        note += (f"; it may have left that extremal at {where.payload_kg:.4g} kg, where the continuation failed and "
                 f"a solve from no neighbour decided (route {where.route.value}): from there on the payloads may lie "
                 f"on another extremal")
    return dataclasses.replace(result, message=f"{result.message}; {note}")
