"""Touch evaluations of lightly damped flexible links, reached through damped ones.

Undamped, with two modes per link, paper case 1's optimum moves so fast with the payload that warm starts
fail from 1/64 kg away, at 0.5 kg and at 3 kg alike (docs/optimal-control.md, *Speed*), so a search that
continues it in the payload stalls. With the links' bending damped (Kelvin–Voigt β = 1.2·10⁻⁴ s) the same
continuation takes steps of 1/4 kg, and at a fixed payload the damped optimum continues to the undamped
one as β goes to 0 (measured: 4 solves at 3 kg).

So :func:`damped_touch_evaluator` follows the *damped* branch in the payload with the ordinary touch
evaluator (:func:`madl.payload.search.touch_evaluator`), and at each payload the search asks for it
descends the added damping to zero (:func:`descend_damping`; geometric steps, the model's own damping at
the end). The attempt is the solve of the problem as configured at the end of that descent, judged and
replayed like any other; the damped solves only lead there, and are counted in its solves and time. Its
route is :attr:`SeedRoute.DAMPING <madl.payload.result.SeedRoute>`; where the damped continuation or the
descent fails, the attempt fails, and its message says which and where.
"""

from __future__ import annotations

import dataclasses
import math
import time

from madl.errors import InputError
from madl.ocp.indirect.branch import HOMOTOPY_BUDGET_S, HOMOTOPY_FIRST_STEP, HOMOTOPY_STEPS
from madl.ocp.result import SolveStatus, Trajectory
from madl.payload.result import Attempt, SeedRoute

__all__ = ["damped_touch_evaluator", "descend_damping", "solve_configured", "damping_twin", "FIRST_RATIO", "SMALLEST_RATIO", "NEGLIGIBLE_FRACTION"]

# the descent β → r·β: r = FIRST_RATIO first, squared after each converged step (down to SMALLEST_RATIO), its
# square root after a failure; it fails once r would exceed STALLED_RATIO. Below NEGLIGIBLE_FRACTION of the start,
# the next step is to the model's own damping. Measured on case 1, two modes per link, from β = 1.2e-4 s at 3 kg:
# 3e-5, 1.9e-6, 9.4e-8 and 0 s converged, 4 solves (with r = 0.5 first: 5)
FIRST_RATIO, SMALLEST_RATIO, STALLED_RATIO, NEGLIGIBLE_FRACTION = 0.25, 0.05, 0.97, 2e-4
# where those steps stall, pseudo-arclength in μ = 1 − β/β_stalled takes over (:func:`_follow_to_zero`), with the
# model homotopies' first step and limits (measured here: madl.ocp.indirect.branch)
FIRST_ARCLENGTH_STEP, ARCLENGTH_STEPS, ARCLENGTH_BUDGET_S = HOMOTOPY_FIRST_STEP, HOMOTOPY_STEPS, HOMOTOPY_BUDGET_S
# the last solve's tolerance when it converged and missed the replay (:func:`solve_configured`)
REPLAY_TOLERANCE_FACTOR = 0.25
# ... on at most this many times the mesh nodes of the solve that missed (the solver's own limit, 600,000 unknowns,
# is 15,789 nodes at two modes per link, which that refinement outgrew from 9259 at 0.75 kg on case 1)
REPLAY_NODE_GROWTH = 2.5


def damping_twin(model):
    """``model`` itself when its equations carry the damping terms of every flexible link, else the same robot
    derived with them (:meth:`~madl.model.model.Model.rederived`), which
    :meth:`~madl.model.model.Model.with_added_damping` needs."""
    return model if model.has_damping_terms else model.rederived(damping_terms=True)


def descend_damping(spec, options, damped: Trajectory, added: float):
    """The optimum of ``spec`` from ``damped``, the optimum of ``spec`` with ``added`` [s] Kelvin–Voigt damping.

    The steps in between solve :func:`damping_twin` of ``spec.model`` with the added β, not replayed (they only
    lead to the last; convergence is what they need); the last one solves ``spec`` itself, replayed
    (:func:`solve_configured`). Where the geometric steps stall, pseudo-arclength in β continues the extremal from
    the last converged β: through a steep stretch to 0 and the solve of ``spec`` from there, or to the fold where
    the damped extremal turns back (it does not reach the links as configured).

    Returns (Trajectory, solves, steps): that solve, or the failed one where the descent stalled (its message names
    the added β it stalled at, and the fold's; its ``solver_stats["damping_branch_end"]`` the kind of end, fold or
    stalled, its added β [s], σ_min there and at the start of that continuation, steps and time); ``steps`` lists
    each β tried and its status (the arclength continuation counts as one solve).
    """
    from madl.ocp.solve import solve

    twin = damping_twin(spec.model)
    leading = dataclasses.replace(options, replay=False)
    beta, ratio, last, solves, steps = added, FIRST_RATIO, damped, 0, []
    while beta > 0.0:
        nxt = beta * ratio if beta * ratio > NEGLIGIBLE_FRACTION * added else 0.0
        if nxt == 0.0:
            traj, n = solve_configured(spec, options, last, steps)
            solves += n
            if n == 2:  # converged and missed the replay: reached, and closer steps in β would not change that
                return traj, solves, steps
        else:
            traj = solve(dataclasses.replace(spec, model=twin.with_added_damping(nxt), _cache={}), leading, guess=last,
                         raise_on_failure=False)
            solves += 1
            steps.append(f"{nxt:.3g} s {traj.status.value}")
        if traj.success:
            beta, last, ratio = nxt, traj, max(ratio * ratio, SMALLEST_RATIO)
            continue
        ratio = math.sqrt(ratio)
        if ratio > STALLED_RATIO:
            return _follow_to_zero(spec, options, twin, last, beta, traj, solves, steps)
    return last, solves, steps


def solve_configured(spec, options, guess: Trajectory, steps: list) -> tuple[Trajectory, int]:
    """The descent's last solve: ``spec`` itself from ``guess``, replayed; (Trajectory, solves).

    Where it converges and misses the replay, it is solved once more from that solution with the tolerance
    ``REPLAY_TOLERANCE_FACTOR`` times tighter (the mesh refines where the residual is largest), and that solve is
    the answer, replayed again; solves = 2 says so. Its mesh may grow to ``REPLAY_NODE_GROWTH`` times the first's. Measured at 0.75 kg, paper case 1, two undamped modes per link: converged on 9259
    nodes (residual 1e-4) and missed by h = 1.9e-4 > ε = 1e-4. On the one-link arm of tests/payload/test_damping_fold.py
    the replay's h fell from 9.5e-3 to 5.7e-4 as the tolerance went from 1e-2 to 3e-3, and met ε at 1e-4.
    """
    from madl.ocp.solve import solve

    traj = solve(spec, options, guess=guess, raise_on_failure=False)
    steps.append(f"0 s {traj.status.value}")
    if traj.status is not SolveStatus.REPLAY_MISS:
        return traj, 1
    nodes = traj.t.size // 2 + 1  # (the Trajectory holds the mesh nodes and the midpoints between them)
    tighter = dataclasses.replace(options, tol=options.tol * REPLAY_TOLERANCE_FACTOR,
                                  max_nodes=max(options.max_nodes or 0, int(REPLAY_NODE_GROWTH * nodes)))
    again = solve(spec, tighter, guess=traj, raise_on_failure=False)
    steps.append(f"0 s at tolerance {tighter.tol:.2g} {again.status.value}")
    missed = traj.message.rsplit("; ", 1)[-1]
    if again.success:
        message = (f"{again.message}; solved again at tolerance {tighter.tol:.2g} after the solve at {options.tol:.2g} "
                   f"missed the replay ({missed})")
    else:
        message = (f"the damping homotopy reached the problem as configured, whose solution converges and misses the "
                   f"replay ({missed}); solved again at tolerance {tighter.tol:.2g}: {again.message}")
    return dataclasses.replace(again, message=message), 2


def _follow_to_zero(spec, options, twin, last: Trajectory, beta: float, failed: Trajectory, solves: int, steps: list):
    """Where the geometric steps stall at ``beta``: pseudo-arclength from ``last`` (the optimum with ``beta`` added)
    along the added damping, through a steep stretch to 0 (then the solve of ``spec`` itself from there), or to the
    fold where the damped extremal turns back (a failure, located: its β and the Newton matrix's σ_min)."""
    from madl.ocp.indirect.branch import BranchEndKind, HomotopyBranch, follow_branch

    def at(mu: float) -> str:
        return f"an added β = {beta * (1.0 - mu):.3g} s"

    started = time.perf_counter()
    damped = twin.with_added_damping(beta)
    try:
        branch = HomotopyBranch(dataclasses.replace(spec, model=damped, _cache={}), options, last,
                                damped.parameters(spec.payload), twin.parameters(spec.payload), describe=at,
                                parameter="β", beyond="with less damping")
    except RuntimeError as exc:
        point, end, why = None, None, f"pseudo-arclength does not start ({exc})"
    else:
        point, end, branch = follow_branch(branch, 1.0, first_step=FIRST_ARCLENGTH_STEP, max_steps=ARCLENGTH_STEPS,
                                           budget_s=ARCLENGTH_BUDGET_S, started=started)
        why = "" if end is None else end.message
    solves += 1
    spent = time.perf_counter() - started
    stats = {} if end is None else {"damping_branch_end": {
        "kind": end.kind.value, "added_kelvin_voigt_s": beta * (1.0 - end.payload_kg), "from_added_kelvin_voigt_s": beta,
        "sigma_min": end.sigma_min, "sigma_min_start": end.sigma_min_start, "steps": end.steps, "time_s": end.time_s}}
    if point is None:
        kind = "the damped extremal turns back" if end is not None and end.kind is BranchEndKind.FOLD else "it stalls"
        steps.append(f"pseudo-arclength from {beta:.3g} s: {kind} ({spent:.0f} s)")
        message = (f"the damping homotopy stalled at an added β = {beta:.3g} s (added: {', '.join(steps)}); "
                   f"pseudo-arclength in β from there: {why}. The last geometric step: {failed.message}")
        return dataclasses.replace(failed, status=SolveStatus.NOT_CONVERGED, message=message,
                                   solver_stats={**failed.solver_stats, **stats}), solves, steps
    steps.append(f"pseudo-arclength from {beta:.3g} s to 0 s ({len(branch.points)} points, {spent:.0f} s)")
    traj, n = solve_configured(spec, options, branch.guess_at(point, like=last), steps)
    solves += n
    if not traj.success:
        message = f"the damping homotopy reached 0 s by pseudo-arclength, but its solve failed (added: {', '.join(steps)}): {traj.message}"
        return dataclasses.replace(traj, status=SolveStatus.NOT_CONVERGED, message=message), solves, steps
    return traj, solves, steps


def damped_touch_evaluator(spec, options=None, *, added_kelvin_voigt: float = 1.2e-4, **evaluator_options):
    """m_p -> Attempt of ``spec``'s touch criterion, each reached from its links damped by ``added_kelvin_voigt``.

    ``spec`` is the problem as configured (e.g. the paper's undamped links); ``options`` (indirect) and
    ``evaluator_options`` go to the damped problem's :func:`~madl.payload.search.touch_evaluator`. See the
    module docstring.
    """
    from madl.ocp.indirect import IndirectOptions
    from madl.ocp.method import Method
    from madl.ocp.solve import method_of
    from madl.payload.search import touch_evaluator

    if options is not None and method_of(options) is not Method.INDIRECT:
        raise InputError("damping homotopy: follows the damped branch with the indirect solver; use method = indirect")
    if not (isinstance(added_kelvin_voigt, (int, float)) and not isinstance(added_kelvin_voigt, bool)
            and math.isfinite(added_kelvin_voigt) and added_kelvin_voigt > 0):
        raise InputError(f"damping homotopy: added Kelvin–Voigt β = {added_kelvin_voigt!r} s: must be > 0 s "
                         f"(e.g. 1.2e-4)")
    base = spec.with_bounds(False)
    damped_model = damping_twin(spec.model).with_added_damping(added_kelvin_voigt)  # refuses links without modes
    damped = touch_evaluator(dataclasses.replace(base, model=damped_model, _cache={}), options, **evaluator_options)
    descent_options = options or IndirectOptions()
    reached: list[Attempt] = []  # converged attempts of the damped problem

    def evaluate(m: float, near: Attempt | None) -> Attempt:
        # ``near`` (the search's nearest undamped attempt) is not a start: its basin is too narrow. The damped
        # branch starts from the nearest damped solution instead.
        started = time.perf_counter()
        near_damped = min(reached, key=lambda a: abs(a.payload_kg - m), default=None)
        lead = damped(m, near_damped)
        spent = lead.solve_time_s
        if not lead.converged:
            failed = dataclasses.replace(lead.trajectory, message=(
                f"the damped problem (added β = {added_kelvin_voigt:g} s) that leads to this payload failed "
                f"({lead.route.value}, {lead.n_solves} solves): {lead.trajectory.message}"))
            return Attempt.of(m, failed, SeedRoute.DAMPING, n_solves=lead.n_solves, solve_time_s=spent,
                              continued_from_kg=None if near_damped is None else near_damped.payload_kg,
                              branch_end=lead.branch_end, model=spec.model)
        reached.append(lead)
        traj, solves, steps = descend_damping(base.with_payload(m), descent_options, lead.trajectory,
                                              added_kelvin_voigt)
        if traj.success:
            traj = dataclasses.replace(traj, message=(
                f"{traj.message}; reached by the damping homotopy from added β = {added_kelvin_voigt:g} s "
                f"({lead.route.value} on the damped branch, {lead.n_solves} solves; then added {', '.join(steps)})"))
        return Attempt.of(m, traj, SeedRoute.DAMPING, n_solves=lead.n_solves + solves,
                          solve_time_s=time.perf_counter() - started,
                          continued_from_kg=None if near_damped is None else near_damped.payload_kg, model=spec.model)

    return evaluate
