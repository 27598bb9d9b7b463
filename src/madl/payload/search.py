"""The maximum allowable dynamic load: searches over the payload mass.

Two criteria (issue 4):

* **touch** (the seed paper's, section 3.1): the largest payload for which the
  optimal trajectory of the chosen cost, solved *without* the motor bounds,
  keeps every actuator inside its envelope U± = ±K1 − K2·ω (eq. 3.6) and
  reaches the goal within ε (eq. 3.7). It depends on the cost's weights.
* **feasible**: the largest payload for which *some* trajectory meets the
  boundary conditions inside the envelopes — :func:`madl.payload.feasible.max_feasible_payload`.

The touch payload is searched through an *evaluator*, m_p -> Attempt, so the
search logic is testable on its own (a fixed trajectory gives torques affine in
m_p and a touch payload known in closed form):

* :func:`search_two_stage` — Fig. 3: raise m_p by ``step`` until a bound is
  crossed or the accuracy is lost, then lower it by ``e`` until it is allowed.
* :func:`search_bisection` — bracket by doubling steps, then regula falsi on
  the largest torque ratio with a bisection safeguard, until the bracket is
  narrower than ``e``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Callable

import numpy as np

from madl.errors import InputError
from madl.ocp.result import SolveStatus
from madl.payload.result import Attempt, Criterion, PayloadResult, PayloadStatus, SearchMethod, SeedRoute

__all__ = ["search_two_stage", "search_bisection", "touch_evaluator", "default_max_jump", "FLEXIBLE_MAX_JUMP_KG",
           "Evaluator", "ARCLENGTH_STEPS", "ARCLENGTH_BUDGET_S"]


# Flexible links: warm starts of the indirect solver from 1 kg away fail (measured, paper case 1, one
# mode per link: 2.5 -> 3.5 kg with solve_bvp), from 0.5 kg away they converge in ~6 s. A failed
# solve costs 20 s or more, so the searches continue the payload in steps of at most this.
FLEXIBLE_MAX_JUMP_KG = 0.5


def default_max_jump(model) -> float | None:
    """The continuation step the searches use by default: none for rigid links, 0.5 kg for flexible ones."""
    return FLEXIBLE_MAX_JUMP_KG if model.layout.n_flex else None

Evaluator = Callable[[float, "Attempt | None"], Attempt]


def _check(m_min: float, e: float, step: float, m_max: float, max_jump: float | None = None) -> None:
    if max_jump is not None and not (math.isfinite(max_jump) and max_jump > 0):
        raise InputError(f"max_jump = {max_jump} kg: must be a finite number > 0 (or None)")
    for name, value in (("m_min", m_min), ("e", e), ("step", step), ("m_max", m_max)):
        if not math.isfinite(value):
            raise InputError(f"{name} = {value} kg: must be finite")
    if m_min < 0:
        raise InputError(f"m_min = {m_min} kg: must be >= 0")
    if e <= 0 or step <= 0:
        raise InputError(f"e = {e} kg, step = {step} kg: must be > 0")
    if m_max <= m_min:
        raise InputError(f"m_max = {m_max} kg: must be > m_min = {m_min} kg")


def _nearest(attempts: list[Attempt], m: float) -> Attempt | None:
    ok = [a for a in attempts if a.converged and a.trajectory is not None]
    return min(ok, key=lambda a: abs(a.payload_kg - m)) if ok else None


def _recorder(evaluate: Evaluator, attempts: list[Attempt], progress, max_jump: float | None = None) -> Callable[[float], Attempt]:
    """m -> Attempt: evaluate warm-started from the nearest converged attempt, and record it.

    With ``max_jump``, a payload farther than that from every converged
    attempt is reached by continuation: equal steps of at most ``max_jump``,
    each a recorded attempt warm-started from the last. The march stops at the
    first step that is not allowed and returns it (its payload is then below
    the one asked for, and the searches use it as the new upper end).
    ``run(m, march=False)`` evaluates m alone (a search stepping over a failed solve).
    """

    def one(m: float) -> Attempt:
        a = evaluate(m, _nearest(attempts, m))
        attempts.append(a)
        if progress:
            progress(a, len(attempts))
        return a

    def run(m: float, march: bool = True) -> Attempt:
        near = _nearest(attempts, m)
        if march and max_jump is not None and near is not None and abs(m - near.payload_kg) > max_jump * (1 + 1e-9):
            n = math.ceil(abs(m - near.payload_kg) / max_jump)
            for m_k in near.payload_kg + (m - near.payload_kg) * np.arange(1, n) / n:
                a = one(float(m_k))
                if not a.allowed:
                    return a
        return one(m)

    return run


def _failure_why(failed: Attempt) -> str:
    """What is known of why ``failed`` did not converge, as '; ...' clauses: the end of the branch it was continued on,
    and the damping route's end in β."""
    why = f"; {failed.branch_end.message}" if failed.branch_end is not None else ""
    damped_end = failed.damping_branch_end
    if damped_end is not None:
        how = ("turns back" if damped_end["kind"] == "fold" else "stalls")
        why += (f"; the damped extremal leading there {how} at an added β = {damped_end['added_kelvin_voigt_s']:.3g} s "
                f"(pseudo-arclength in β), before the links as configured")
    return why


def _neighbours(attempts: list[Attempt], failed: Attempt) -> str:
    """'; the converged payloads next to it: ...': those nearest below and above ``failed``, and their largest
    torque ratios."""
    ok = [a for a in attempts if a.converged]
    below = max((a for a in ok if a.payload_kg < failed.payload_kg), key=lambda a: a.payload_kg, default=None)
    above = min((a for a in ok if a.payload_kg > failed.payload_kg), key=lambda a: a.payload_kg, default=None)
    sides = [f"{a.payload_kg:.4g} kg at {a.max_torque_ratio:.3f}" for a in (below, above) if a is not None]
    return f"; the converged payloads next to it: {' and '.join(sides)} of an envelope" if sides else ""


def _result(criterion, method, e, attempts, start, note="", max_jump: float | None = None,
            reached_max: bool = False) -> PayloadResult:
    allowed = [a for a in attempts if a.allowed]
    wall = time.perf_counter() - start
    if not allowed:
        first = attempts[0]
        why = (f"did not converge ({first.status.value}{_failure_why(first)})" if not first.converged
               else f"uses {first.max_torque_ratio:.3f} of an envelope")
        return PayloadResult(None, criterion, method, e, attempts, wall, PayloadStatus.NONE_ALLOWED,
                             f"even the smallest payload {first.payload_kg:g} kg {why}", None, max_jump_kg=max_jump)
    best = max(allowed, key=lambda a: a.payload_kg)
    above = [a for a in attempts if a.payload_kg > best.payload_kg and not a.allowed]
    stop = min(above, key=lambda a: a.payload_kg) if above else None
    status, failed_at = (PayloadStatus.M_MAX if reached_max else PayloadStatus.BOUND), None
    fold = None if stop is None else stop.branch_end
    if stop is not None and not stop.converged and fold is not None and fold.kind.value == "fold":
        status, failed_at = PayloadStatus.BRANCH_END, stop.payload_kg
        note = (f"the MADL of the extremal followed, a lower bound of the problem's: {fold.message}; no other "
                f"extremal was found at {stop.payload_kg:.4g} kg, and the largest torque ratio at "
                f"{best.payload_kg:.4g} kg is {best.max_torque_ratio:.3f}" + (f"; {note}" if note else ""))
    elif stop is not None and not stop.converged:
        # the paper counts a lost accuracy as the limit too, but the user must see it was not a bound
        status, failed_at = PayloadStatus.FAILED_SOLVE, stop.payload_kg
        note = (f"only a lower bound: a trajectory solve failed at {stop.payload_kg:.4g} kg ({stop.status.value}{_failure_why(stop)}), "
                f"and the largest torque ratio at {best.payload_kg:.4g} kg is only {best.max_torque_ratio:.3f}"
                + (f"; {note}" if note else ""))
    unsolved = sorted({a.payload_kg: a for a in attempts if not a.converged and a.payload_kg < best.payload_kg}.values(),
                      key=lambda a: a.payload_kg)  # each payload once
    if unsolved:
        if status in (PayloadStatus.BOUND, PayloadStatus.M_MAX):
            status = PayloadStatus.PAST_FAILURES
        gaps = "; ".join(f"{a.payload_kg:.4g} kg ({a.status.value}{_failure_why(a)}{_neighbours(attempts, a)})"
                         for a in unsolved)
        note = (f"it holds only if the optima stay inside the envelopes at the lighter payloads the search stepped "
                f"over, whose solves failed: {gaps}" + (f"; {note}" if note else ""))
    ends = [a for a in attempts if a.branch_end is not None and a.converged]
    if ends:
        switched = ", ".join(f"at {a.payload_kg:.4g} kg ({a.branch_end.message})" for a in ends)
        note = f"the extremal followed changed {switched}" + (f"; {note}" if note else "")
    msg = (f"{best.payload_kg:.4g} kg ({criterion.value}, {method.value}, accuracy {e:g} kg): "
           f"{best.binding_actuator} at {best.max_torque_ratio:.3f} of its envelope at t = {best.binding_time_s:.3f} s"
           + (f"; {note}" if note else ""))
    return PayloadResult(best.payload_kg, criterion, method, e, attempts, wall, status, msg, best.trajectory,
                         failed_at_kg=failed_at, max_jump_kg=max_jump,
                         unsolved_below_kg=tuple(a.payload_kg for a in unsolved))


# the most failed solves a bisection may step over (``past_failures``)
MAX_PAST_FAILURES = 10


def check_past_failures(past_failures) -> None:
    if not isinstance(past_failures, int) or isinstance(past_failures, bool) or not 0 <= past_failures <= MAX_PAST_FAILURES:
        raise InputError(f"past_failures = {past_failures!r}: must be a whole number in 0..{MAX_PAST_FAILURES}")


def search_two_stage(evaluate: Evaluator, *, m_min: float = 0.5, step: float = 1.0, e: float = 0.1,
                     m_max: float = 200.0, max_jump: float | None = None,
                     progress: Callable[[Attempt, int], None] | None = None) -> PayloadResult:
    """The paper's two-stage search (Fig. 3).

    Stage 1 raises m_p from ``m_min`` by ``step`` until a trajectory is not
    allowed (a bound crossed or the accuracy ε lost). Stage 2 lowers m_p from
    there by ``e`` until it is allowed again. Each solve is warm-started from
    the nearest converged one; with ``max_jump`` [kg], farther payloads are
    reached by continuation (every step a recorded solve).
    """
    _check(m_min, e, step, m_max, max_jump)
    start = time.perf_counter()
    attempts: list[Attempt] = []
    run = _recorder(evaluate, attempts, progress, max_jump)

    a = run(m_min)
    if not a.allowed:
        return _result(Criterion.TOUCH, SearchMethod.TWO_STAGE, e, attempts, start, max_jump=max_jump)
    m = m_min
    while True:
        m_next = m + step
        if m_next > m_max:
            return _result(Criterion.TOUCH, SearchMethod.TWO_STAGE, e, attempts, start,
                           f"stopped at m_max = {m_max:g} kg without crossing a bound", max_jump=max_jump,
                           reached_max=True)
        a = run(m_next)
        if not a.allowed:
            break
        m = m_next
    m_fail = a.payload_kg  # below m_next when a continuation step crossed first
    lowest = max(b.payload_kg for b in attempts if b.allowed)
    m = m_fail - e
    while m > lowest + 1e-12:
        if run(m).allowed:
            break
        m -= e
    return _result(Criterion.TOUCH, SearchMethod.TWO_STAGE, e, attempts, start, max_jump=max_jump)


def search_bisection(evaluate: Evaluator, *, m_min: float = 0.5, step: float = 1.0, e: float = 0.1,
                     m_max: float = 200.0, max_jump: float | None = None, progress: Callable[[Attempt, int], None] | None = None,
                     past_failures: int = 0) -> PayloadResult:
    """Bracket the touch payload, then shrink the bracket below ``e``.

    Bracketing doubles the step from ``m_min``. Inside the bracket, the next
    payload is the regula-falsi root of (largest torque ratio − 1), kept at
    least ``e``/2 from both ends. A failed solve at a payload counts as not
    allowed with an unknown ratio, and the step falls back to bisection.
    With ``max_jump`` [kg], payloads farther than that from a converged solve
    are reached by continuation, as in :func:`search_two_stage`.

    ``past_failures``: up to this many payloads whose solves fail are stepped over. While bracketing, the next
    payload is then ``max_jump`` (or the bracketing step) above the failed one; inside the bracket, the later trials
    stay above it. A search that ends on a bound above them ends as ``PAST_FAILURES``, not a success, naming them.
    0 (the default, the paper's): a failed solve ends the bracket.
    """
    _check(m_min, e, step, m_max, max_jump)
    check_past_failures(past_failures)
    start = time.perf_counter()
    attempts: list[Attempt] = []
    run = _recorder(evaluate, attempts, progress, max_jump)

    lo = run(m_min)
    if not lo.allowed:
        return _result(Criterion.TOUCH, SearchMethod.BISECTION, e, attempts, start, max_jump=max_jump)
    width, skips = step, past_failures
    while True:
        m = min(lo.payload_kg + width, m_max)
        hi = run(m)
        while not hi.converged and skips > 0 and hi.payload_kg < m_max:
            skips -= 1
            hi = run(min(hi.payload_kg + (width if max_jump is None else min(max_jump, width)), m_max), march=False)
        if not hi.allowed:
            break
        lo = hi
        if lo.payload_kg >= m_max:
            return _result(Criterion.TOUCH, SearchMethod.BISECTION, e, attempts, start,
                           f"stopped at m_max = {m_max:g} kg without crossing a bound", max_jump=max_jump,
                           reached_max=True)
        width *= 2
    # a continuation march may have stopped below m: the bracket is the closest allowed/not-allowed pair
    lo = max((a for a in attempts if a.allowed and a.payload_kg < hi.payload_kg), key=lambda a: a.payload_kg)
    # the heaviest failed payload stepped over inside the bracket: trials stay above it (None: none)
    floor = max((a.payload_kg for a in attempts if not a.converged and lo.payload_kg < a.payload_kg < hi.payload_kg),
                default=None) if past_failures else None
    while True:
        a, b = (lo.payload_kg if floor is None else max(lo.payload_kg, floor)), hi.payload_kg
        if b - a <= e:
            break
        ra, rb = lo.max_torque_ratio, hi.max_torque_ratio
        if a == lo.payload_kg and hi.converged and np.isfinite(rb) and rb > ra:
            m = a + (1.0 - ra) / (rb - ra) * (b - a)
        else:
            m = 0.5 * (a + b)
        m = min(max(m, a + 0.5 * e), b - 0.5 * e)
        trial = run(m)
        if trial.allowed:
            lo = trial
        elif not trial.converged and skips > 0:
            skips -= 1
            floor = trial.payload_kg
        else:
            hi = trial
            lo = max((a for a in attempts if a.allowed and a.payload_kg < hi.payload_kg), key=lambda a: a.payload_kg)
            floor = None if floor is None or floor >= hi.payload_kg else floor
    return _result(Criterion.TOUCH, SearchMethod.BISECTION, e, attempts, start, max_jump=max_jump)


OTHER_EXTREMAL_ITERATIONS = 150
# the other-extremal route's direct NLP is skipped when it would need more memory than this (the peak the speed
# issue allows any solve): with two modes per link on case 1 it would need ~7.6 GB
ROUTE_MEMORY_GB = 4.0
# the pseudo-arclength continuation of one touch evaluation: at most this many steps and this many seconds of Newton
# matrices (by the reference machine's count, :func:`madl.ocp.indirect.newton_matrix.newton_matrix_seconds`), probe's
# own defaults. Measured, case 1, two undamped modes per link, the vibrating extremal from 1.5 kg (the switch at
# the 1.2684 kg fold): 7 to 79 points per 0.1 kg, and with these limits the touch search stalls at 1.7244 kg
# (docs/case-studies.md, *Which extremal carries 3.648 kg*); ``arclength_steps=400, arclength_budget_s=5000`` passes it
ARCLENGTH_STEPS = 60
ARCLENGTH_BUDGET_S = 180.0
# pseudo-arclength bridges of one touch evaluation: each passes a stretch where natural continuation fails at
# ``min_step_kg`` and lands on the payload that failed, from where natural continuation goes on
TOUCH_BRIDGES = 4


def touch_evaluator(spec, options=None, min_step_kg: float = 1.0 / 64, max_solves: int | None = None,
                    arclength: bool = True, other_extremal: bool = True, predictor: bool = True,
                    route_memory_gb: float | None = ROUTE_MEMORY_GB, second_order: bool = False,
                    arclength_steps: int = ARCLENGTH_STEPS, arclength_budget_s: float = ARCLENGTH_BUDGET_S) -> Evaluator:
    """m_p -> Attempt: the optimal trajectory *without* bounds at m_p, and its largest torque ratio.

    ``options`` (IndirectOptions, the default, or DirectOptions) choose the
    solver. Each solve is warm-started from the nearest converged payload; with the indirect solver and
    ``predictor``, from that solution moved along its branch's tangent to the new payload
    (:func:`madl.ocp.indirect.branch.tangent_predictor`, one tangent per start; the plain solution when the tangent does
    not exist). With ``second_order``, once a long warm start has failed and the search continues in shorter steps,
    a start continued from the one before it is predicted through both (the quadratic). Off by default: measured on
    case 1, two modes per link, bending damped, it took the nonlinear links' search from 35 solves to 31, and the
    linear links' from 43 to 56 (from points 0.125 kg apart, the 0.25 kg steps it predicted failed where the
    tangent's converged); with one mode per link, used from the first step, 18 to 20.
    The solves keep their tangent (``IndirectOptions.payload_slope``): no Newton matrix is built for it later.
    When that fails, in this order:

    1. natural continuation from there with an adaptive step: halved after a failed step (down to
       ``min_step_kg``), doubled after two converged ones in a row, for as long as its steps converge
       (``max_solves``: a cap on the solves of one evaluation; None, the default, none).
       Once a continuation has converged, a later payload farther than its longest converged step
       from every converged one skips the warm start and continues with that step at once;
    2. (indirect, ``arclength``) pseudo-arclength continuation of the same extremal
       (:func:`madl.ocp.indirect.branch.probe`): it passes a spot where the branch is steep in m,
       or locates the fold where the extremal turns back and ceases to exist at heavier payloads
       (the attempt's ``branch_end``). Towards a heavier payload it first bridges only to the payload whose
       step failed, and natural continuation goes on from there (up to ``TOUCH_BRIDGES`` times); where natural
       continuation fails again right after a bridge, the probe goes to the payload asked for. Each probe takes at
       most ``arclength_steps`` steps and ``arclength_budget_s`` seconds of Newton matrices (by the reference
       machine's count); where it runs out, its end is ``stalled``, not a fold;
    3. the default seed;
    4. (``other_extremal``) another extremal: the direct solver from the straight line, and the
       indirect solver from its answer (route OTHER_EXTREMAL). Skipped, and said so in the attempt's
       message, when the direct NLP would need more than ``route_memory_gb`` GB
       (:func:`madl.ocp.direct.direct_memory_gb`; None: no limit).

    The attempt's ``route`` says which start decided it (one attempt may cost several solves;
    ``solve_time_s`` counts them all) and ``extremal`` which extremal it is.

    Why adaptive: with flexible links the solution's vibration phase at tf moves with the payload
    (the frequencies do), and the step a warm start survives varies along the branch; measured on
    paper case 1 (one mode per link, the basis following the payload), 0.5 kg steps converge up to
    1 kg and at 5.5 kg, while 6.0 kg needs 1/16 kg steps from 5.5 kg.
    """
    from madl.ocp.method import Method
    from madl.ocp.solve import method_of, solve

    if isinstance(arclength_steps, bool) or not isinstance(arclength_steps, int) or arclength_steps < 1:
        raise InputError(f"arclength_steps = {arclength_steps!r}: must be a whole number of steps >= 1")
    if not (isinstance(arclength_budget_s, (int, float)) and math.isfinite(arclength_budget_s)
            and arclength_budget_s > 0):
        raise InputError(f"arclength_budget_s = {arclength_budget_s!r} s: must be a finite number of seconds > 0")
    if route_memory_gb is not None and not (math.isfinite(route_memory_gb) and route_memory_gb > 0):
        raise InputError(f"route_memory_gb = {route_memory_gb}: must be a finite number of GB > 0 (or None: no limit)")
    if not isinstance(second_order, bool):
        raise InputError(f"second_order = {second_order!r}: must be True or False")
    if max_solves is not None and (isinstance(max_solves, bool) or not isinstance(max_solves, int) or max_solves < 1):
        raise InputError(f"max_solves = {max_solves!r}: must be a whole number of solves >= 1 (or None: no cap)")
    if spec.bounds is None:
        raise InputError("actuators: the touch criterion needs motor envelopes ([actuators] stall_torque, slope)")
    base = spec.with_bounds(False)
    model = spec.model
    indirect = options is None or method_of(options) is Method.INDIRECT

    def run(m, guess=None, opts=None):
        return solve(base.with_payload(m), opts or options, guess=guess, raise_on_failure=False)

    if indirect:  # the last start's predictor: a step that fails is retried from the same tangent
        from madl.ocp.indirect import IndirectOptions
        from madl.ocp.indirect.branch import TangentPredictors

        # (``second_order``: the quadratic through a start and the one it was reached from, once a long warm start
        # has failed and the search continues in shorter steps; off by default, see the docstring)
        predictors = TangentPredictors(options or IndirectOptions())
        # every converged solve brings its own tangent, from the solver's last LU: no Newton matrix for it later
        options = dataclasses.replace(options or IndirectOptions(), payload_slope=True)

    def predicted(traj, m):
        """``traj`` moved to m along its branch's tangent, or ``traj`` itself where there is no tangent (at a
        fold, or the start not converged on its mesh: the plain warm start)."""
        guess = predictors(base.with_payload(traj.payload_kg), traj, m)
        return traj if guess is None else guess

    def warm(m, traj, plain_retry=True):
        """A solve at m from the converged ``traj``, predicted along its tangent; (Trajectory, seconds, solves)."""
        started = time.perf_counter()
        guess = traj
        if predictor and indirect and traj.method is Method.INDIRECT and abs(traj.payload_kg - m) > 1e-12:
            guess = predicted(traj, m)
        out, solves = run(m, guess), 1
        if not out.success and guess is not traj and plain_retry:
            # the prediction can be worse than the plain solution where the branch curves strongly (measured,
            # case 1, one mode per link: 0.5 -> 1.0 and 1.5 -> 2.0 kg converge from the plain solution only)
            out, solves = run(m, traj), 2
        return out, time.perf_counter() - started, solves

    def follow(base_m, base_traj, m, step):
        """Pseudo-arclength from the converged (base_m, base_traj) to m: (Trajectory or None, BranchEnd or None)."""
        from madl.ocp.indirect import IndirectOptions
        from madl.ocp.indirect.branch import probe
        from madl.ocp.indirect.solver import trajectory_from_bvp

        if not (arclength and indirect and base_traj.method is Method.INDIRECT and m > base_m):
            return None, None
        opts = options or IndirectOptions()
        started = time.perf_counter()
        point, end, branch = probe(base.with_payload(base_m), opts, base_traj, m, first_step_kg=max(step, min_step_kg),
                                   max_steps=arclength_steps, budget_s=arclength_budget_s)
        if point is None:
            return None, end
        traj = trajectory_from_bvp(base.with_payload(m), opts, branch.result_of(point),
                                   f"pseudo-arclength continuation from {base_m:g} kg", time.perf_counter() - started)
        return traj, None

    folds: list = []  # folds located so far (BranchEnd) on the extremal continued from the first payload
    learned_step: float | None = None  # the longest payload step of the last continuation that converged

    def beyond_a_fold(m: float, near: Attempt):
        """A located fold between ``near`` and m on the extremal ``near`` lies on, or None.

        Attempts reached by warm starts and continuation from the first payload are on one extremal;
        one found by the other-extremal route (and those continued from it) may not be, so no fold applies.
        """
        if near.route.from_no_neighbour:
            return None
        for fold in folds:
            if near.payload_kg < fold.payload_kg < m:
                return fold
        return None

    def elsewhere(m: float, near: Attempt, spent: float, n: int, end) -> Attempt:
        """The default seed, then (``other_extremal``) the direct solver from the straight line."""
        traj = run(m)
        spent, n = spent + traj.solve_time_s, n + 1
        if traj.success or not other_extremal:
            return Attempt.of(m, traj, SeedRoute.DEFAULT_AFTER_FAILURES, n_solves=n, solve_time_s=spent,
                              continued_from_kg=near.payload_kg, branch_end=end, model=model)
        return other(m, near, spent, n, end, traj)

    def other(m: float, near: Attempt | None, spent: float, n: int, end, last) -> Attempt:
        """The direct solver from the straight line, and (indirect) the indirect solver from its answer.

        ``last`` is the failed solve that sent the search here; it decides the attempt when the direct NLP would
        need more than ``route_memory_gb``.
        """
        from madl.ocp.direct import DirectOptions, direct_memory_gb

        # at most OTHER_EXTREMAL_ITERATIONS IPOPT iterations: from the straight line the NLP either converges in
        # tens (48 on case 1, one mode per link, EI = 96.5 N·m²) or wanders (measured: over 20 minutes at 3 kg,
        # linear clamped-free links), and the search must go on
        opts = DirectOptions(compile=getattr(options, "compile", True), max_iter=OTHER_EXTREMAL_ITERATIONS)
        if indirect and route_memory_gb is not None:
            need = direct_memory_gb(base.with_payload(m), opts)
            if need > route_memory_gb:
                # two modes per link on case 1: ~7.6 GB by the rule, seen at 10.1 GB; the route is skipped, and
                # the attempt keeps the failed solve that sent the search here, saying why nothing else was tried
                note = (f"; the other-extremal route (the direct solver from the straight line) was skipped: its NLP "
                        f"would need about {need:.1f} GB, more than the {route_memory_gb:g} GB allowed")
                failed = dataclasses.replace(last, message=last.message + note)
                route = SeedRoute.DEFAULT if near is None else SeedRoute.DEFAULT_AFTER_FAILURES
                return Attempt.of(m, failed, route, n_solves=n, solve_time_s=spent,
                                  continued_from_kg=None if near is None else near.payload_kg, branch_end=end,
                                  model=model)
        first = run(m, None, opts) if indirect else run(m)
        spent, n = spent + first.solve_time_s, n + 1
        traj = first
        # a direct answer that converged but misses the goal on replay (its mesh too coarse for the vibration)
        # still seeds the indirect solve, which is replayed in its turn
        if indirect and first.status in (SolveStatus.SUCCESS, SolveStatus.REPLAY_MISS):
            traj = run(m, first)
            spent, n = spent + traj.solve_time_s, n + 1
        return Attempt.of(m, traj, SeedRoute.OTHER_EXTREMAL, n_solves=n, solve_time_s=spent,
                          continued_from_kg=None if near is None else near.payload_kg, branch_end=end, model=model)

    def evaluate(m: float, near: Attempt | None) -> Attempt:
        nonlocal learned_step
        if near is None:
            traj = run(m)
            if traj.success or not other_extremal:
                return Attempt.of(m, traj, SeedRoute.DEFAULT, model=model)
            # soft links: the default seed (a coarse direct solve) can miss every extremal (measured: case 1
            # at EI <= 186 N·m², one mode per link); the direct solver from the straight line may not
            return other(m, None, traj.solve_time_s, 1, None, traj)
        fold = beyond_a_fold(m, near)
        if fold is not None:  # this extremal does not exist at m: look for another one only
            return elsewhere(m, near, 0.0, 0, fold)
        span = m - near.payload_kg
        learned = learned_step
        if learned is not None and abs(span) > learned * (1 + 1e-9):
            # a step this long failed earlier in the search, and continuation with ``learned`` converged: go on
            # with that at once (measured, case 1, two modes per link, Kelvin–Voigt β = 1.2e-4 s: every 0.5 kg
            # warm start failed, 2 solves each, and the 0.25 kg steps after it converged). Doubling it again after an
            # evaluation whose steps all converged was measured and not kept: there the 0.5 kg starts failed still,
            # 43 solves and 317.6 s against 35 and 249.7 s, run in turn (`bench_speed.py --only touch-2-kv`, 2026-12-22)
            traj, spent, n = None, 0.0, 0
            step = float(np.sign(span)) * learned
        else:
            traj, spent, n = warm(m, near.trajectory)
            if traj.success:
                return Attempt.of(m, traj, SeedRoute.WARM, n_solves=n, solve_time_s=spent,
                                  continued_from_kg=near.payload_kg, model=model)
            step = 0.5 * span
        # continue in the payload from the converged neighbour, halving the step after each failure; where the
        # halving fails below ``min_step_kg`` on the way to a heavier payload, pseudo-arclength bridges to the payload
        # that failed and natural continuation goes on from there (at most TOUCH_BRIDGES times; where natural
        # continuation fails again right after a bridge, the next probe goes to m itself)
        if indirect and second_order:
            predictors.second_order = True
        base_m, base_traj = near.payload_kg, near.trajectory
        streak, longest, bridges, stepped_since_bridge = 0, 0.0, 0, True
        while True:
            failed_m = None
            # ``min_step_kg`` bounds the halving after failures; a step cut short by the distance left is taken
            # however short (measured: three modes per link, damped, case 1: 0.0123 kg left below the last point, and
            # the search ended on a failed default seed instead of its bound). No cap on the solves while the steps
            # converge: the halving bounds the failures between two converged steps (measured, case 1, two modes per
            # link, undamped: only 1/64 kg steps converge, from 0.5 kg and again from 0.6 kg, past a near-vertical
            # stretch of the branch at 0.530 kg; a cap of 20 solves ended each 0.5 kg stretch after about 0.2 kg)
            while (abs(step) >= min_step_kg * (1 - 1e-12) or abs(base_m + step - m) <= 1e-12) and (
                    max_solves is None or n < max_solves):
                m_k = base_m + step
                # the prediction only: its error falls as the step squared, the plain solution's as the step, and
                # inside this loop the plain retry never converged where the prediction had failed (measured, case 1,
                # two modes per link, bending damped: 0.75 kg from 0.5 and 1.0 kg from 0.75, 14.5 and 21.3 s)
                traj, took, k = warm(m_k, base_traj, plain_retry=False)
                spent, n = spent + took, n + k
                if traj.success:
                    longest = max(longest, abs(step))  # the max: a last step cut short by the distance left is no measure
                    base_m, base_traj, streak, stepped_since_bridge = m_k, traj, streak + 1, True
                    if abs(m - base_m) <= 1e-12:
                        break
                    grow = 2.0 if streak >= 2 else 1.0
                    step = float(np.sign(m - base_m)) * min(grow * abs(step), abs(m - base_m))
                else:
                    failed_m, step, streak = m_k, 0.5 * step, 0
            if longest > 0.0:
                learned_step = longest
            if traj is not None and traj.success and abs(base_m - m) <= 1e-12:
                route = SeedRoute.ARCLENGTH if bridges else SeedRoute.CONTINUATION
                return Attempt.of(m, traj, route, n_solves=n, solve_time_s=spent,
                                  continued_from_kg=near.payload_kg, model=model)
            to_m = (failed_m is None or abs(failed_m - m) <= 1e-12 or not stepped_since_bridge
                    or bridges >= TOUCH_BRIDGES)
            target = m if to_m else failed_m
            started = time.perf_counter()
            traj, end = follow(base_m, base_traj, target, abs(step))
            spent, n = spent + (time.perf_counter() - started), n + 1
            if traj is not None and traj.success:
                if to_m:
                    return Attempt.of(m, traj, SeedRoute.ARCLENGTH, n_solves=n, solve_time_s=spent,
                                      continued_from_kg=near.payload_kg, model=model)
                bridges, stepped_since_bridge = bridges + 1, False
                step = min(2.0 * abs(step), m - target)  # the step that failed there, from just past the spot
                base_m, base_traj = target, traj
                continue
            break
        if end is not None and end.kind.value == "fold":
            folds.append(end)
        return elsewhere(m, near, spent, n, end)

    return evaluate
