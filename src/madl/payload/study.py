"""``find_madl``: the whole maximum-payload study of one problem, as ``madl payload`` runs it.

It chooses the search for the criterion, the feasible NLP's seed
(:func:`feasible_seed`, the one place that choice is made), and optionally a
scan of the largest torque ratio over a grid of payloads first, or for the
feasible criterion ``starts`` > 1 starts of its NLP
(:mod:`madl.payload.multistart`; solved here one after the other, or on a
cluster by :func:`madl.sweeps.run_starts`). The command
line only parses, calls this, prints and writes the folder
(:func:`madl.io.folders.write_payload_folder`).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable

import numpy as np

from madl.errors import InputError
from madl.io.jsonio import jsonable
from madl.ocp.method import Method
from madl.ocp.problem import OcpSpec
from madl.ocp.result import Trajectory
from madl.payload.feasible import max_feasible_payload
from madl.payload.result import Attempt, Criterion, PayloadResult, SearchMethod
from madl.payload.search import (check_past_failures, default_max_jump, search_bisection, search_two_stage,
                                 touch_evaluator)

if TYPE_CHECKING:
    from madl.payload.extremals import ExtremalComparison
    from madl.payload.multistart import MultiStart

__all__ = ["PayloadStudy", "find_madl", "compare_searches", "check_switch", "NO_CHEAPEST", "feasible_seed", "study_of_starts", "TOUCH_NOTE"]

# the study's status with compare_extremals when neither extremal is the cheaper at every payload compared
NO_CHEAPEST = "no_cheapest_extremal"
# the summary's keys that describe the problem and the search asked for, not one search's outcome
_ABOUT_THE_PROBLEM = ("criterion", "search", "accuracy_kg", "config", "link_model", "cost_preset", "avoidance", "note")
TOUCH_NOTE = ("touch depends on the cost weights: the optimal trajectory of this cost, solved without the bounds, "
              "is what must stay inside them")


@dataclass(frozen=True)
class PayloadStudy:
    """A maximum-payload study: the search's result, the scan before it, the feasible NLP's seed, and (touch,
    ``compare_extremals``) the two extremals' searches compared, ``result`` being the cheapest's."""

    spec: OcpSpec
    result: PayloadResult
    scan: list[Attempt] = field(default_factory=list)
    seed: Trajectory | None = field(default=None, repr=False)
    seed_note: str | None = None
    starts: "MultiStart | None" = field(default=None, repr=False)
    extremals: "ExtremalComparison | None" = field(default=None, repr=False)

    @property
    def success(self) -> bool:
        if self.extremals is not None:
            return self.extremals.success
        return self.result.success

    def summary(self) -> dict:
        """JSON-ready: the result's summary with the problem's description, the seed and the scan."""
        spec, res = self.spec, self.result
        out = res.summary()
        cfg = spec.model.config
        out.update({"config": cfg.name if cfg is not None else None, "link_model": spec.model.link_model.value,
                    "cost_preset": spec.weights.preset})
        if spec.avoidance is not None:
            clear = None if res.trajectory is None else res.trajectory.clearance
            out.update({"avoidance": spec.avoidance.method.value,
                        "min_clearance_m": None if clear is None else clear["min_clearance_m"], "clearance": clear})
        if res.criterion is Criterion.FEASIBLE:
            out["nlp_seed"] = self.seed_note
            if self.starts is not None:
                out["multi_start"] = self.starts.summary()
        else:
            out["note"] = TOUCH_NOTE
        if self.scan:
            out["scan"] = [{"payload_kg": a.payload_kg, "max_torque_ratio": a.max_torque_ratio, "converged": a.converged}
                           for a in self.scan]
        if self.extremals is not None:
            ex = self.extremals
            if ex.cheapest is None:  # nothing at the top is the start's search's: it is under extremals.start
                out = {k: v if k in _ABOUT_THE_PROBLEM else [] if isinstance(v, list) else None for k, v in out.items()}
                out.update({"status": NO_CHEAPEST, "message": res.message})
            # the study's answer is the cheapest extremal's: without one, no MADL; every solve is counted
            out.update({"extremals": ex.summary(), "success": self.success, "payload_max_kg": ex.payload_max_kg,
                        "solves": ex.solves, "time_s": ex.time_s})
        return jsonable(out)


def feasible_seed(spec: OcpSpec, compile: bool = True, known: list[Attempt] | tuple = ()) -> tuple[Trajectory | None, str]:
    """The start of the feasible NLP: the unbounded optimum of the task at the spec's payload.

    Measured on rigid case 1: from this seed the NLP finds 24.30 kg, from the
    touch trajectory or a straight line 21.27 kg (both replay to the goal; the
    NLP is local). With hard clearance constraints the seed is a direct solve
    (the indirect method cannot impose them). A converged unbounded solve at
    that payload among ``known`` (e.g. a touch search's first attempt) is
    reused instead of solving again.

    Returns
    -------
    (trajectory or None, a one-line note of where the seed came from)
    """
    from madl.ocp.solve import options_for, solve

    m = float(spec.payload[0])
    for a in known:
        if a.converged and a.trajectory is not None and abs(a.payload_kg - m) <= 1e-12 and not a.trajectory.bounds_imposed:
            traj = a.trajectory
            return traj, f"unbounded {traj.method.value} optimum at {m:g} kg"
    hard = spec.avoidance is not None and not spec.potential_active
    method = Method.DIRECT if hard else Method.INDIRECT
    traj = solve(spec.with_bounds(False), options_for(method, compile=compile), raise_on_failure=False)
    if traj.success:
        return traj, f"unbounded {method.value} optimum at {m:g} kg"
    return None, f"straight line (the unbounded {method.value} solve at {m:g} kg did not converge: {traj.status.value})"


def study_of_starts(spec: OcpSpec, starts: "MultiStart") -> PayloadStudy:
    """The study of a multi-start: the best start's result (the first start's failure when none succeeded)."""
    pick = starts.best or starts.outcomes[0]
    res = pick.result
    n, found = len(starts.outcomes), ", ".join(
        f"{m.payload_kg:.4g} kg (start{'s' if len(m.starts) > 1 else ''} {', '.join(map(str, m.starts))})"
        for m in starts.maxima)
    note = (f"best of {n} starts: start {pick.start.index} ({pick.start.describe()}); "
            f"{len(starts.maxima)} distinct maxima" + (f": {found}" if found else ""))
    res = dataclasses.replace(res, message=f"{res.message}; {note}")
    return PayloadStudy(spec, res, seed=None, seed_note=f"{pick.seed_note} (start {pick.start.index} of {n})",
                        starts=starts)


def check_switch(criterion: Criterion, method: Method, switch_at_fold, compare_extremals: bool = False,
                 damping_homotopy: float | None = None, scan: int = 0) -> None:
    """Raise InputError unless ``switch_at_fold`` (a FoldSide or None) and ``compare_extremals`` fit the study: a
    touch search with the indirect method, without a damping route or a scan; the comparison needs the switch."""
    if switch_at_fold is not None:
        from madl.payload.switch import FoldSide

        if not isinstance(switch_at_fold, FoldSide):
            raise InputError(f"switch_at_fold = {switch_at_fold!r}: must be a madl.payload.switch.FoldSide "
                             f"(lighter or heavier), or None")
        if not (criterion is Criterion.TOUCH and method is Method.INDIRECT):
            raise InputError(f"switch_at_fold = {switch_at_fold.value}: a start of the touch search with the indirect "
                             f"method (criterion = touch, method = indirect)")
        if damping_homotopy is not None or scan:
            what = (f"damping_homotopy = {damping_homotopy} s" if damping_homotopy is not None
                    else f"scan = {scan}")
            raise InputError(f"switch_at_fold = {switch_at_fold.value} with {what}: the switch starts the plain "
                             f"search's first payload; use one or the other")
    if not isinstance(compare_extremals, bool):
        raise InputError(f"compare_extremals = {compare_extremals!r}: must be True or False")
    if compare_extremals and switch_at_fold is None:
        raise InputError("compare_extremals = True: compares the extremal the first solve lands on with the one "
                         "across a fold of its branch; give switch_at_fold (lighter or heavier)")


def find_madl(
    spec: OcpSpec,
    criterion: Criterion = Criterion.TOUCH,
    *,
    search: SearchMethod = SearchMethod.BISECTION,
    method: Method = Method.INDIRECT,
    m_min: float = 0.5,
    step: float = 1.0,
    e: float = 0.1,
    m_max: float = 200.0,
    max_jump: float | None = None,
    scan: int = 0,
    scan_max: float = 10.0,
    compile: bool = True,
    intervals: int | None = None,
    starts: int = 1,
    seed=None,
    damping_homotopy: float | None = None,
    past_failures: int = 0,
    switch_at_fold=None,
    compare_extremals: bool = False,
    arclength_steps: int | None = None,
    arclength_budget_s: float | None = None,
    progress: Callable[[str], None] | None = None,
) -> PayloadStudy:
    """The maximum allowable dynamic load of ``spec``'s task.

    Parameters
    ----------
    criterion
        TOUCH (the paper's) or FEASIBLE (one NLP with m_p as a variable).
    search, method
        Touch: the search (two-stage or bisection) and the trajectory solver. Feasible: CONTINUATION
        follows bounded indirect solves from m_min to the fold of their branch
        (:func:`~madl.payload.feasible.feasible_by_continuation`); anything else is the NLP.
    m_min, step, e, m_max
        Smallest payload, first step, accuracy and largest payload [kg].
    max_jump
        Touch: largest payload change of a warm start [kg]; default
        :func:`~madl.payload.search.default_max_jump`.
    scan, scan_max
        Touch: first solve ``scan`` payloads evenly from m_min to scan_max
        [kg] (0: no scan), for a plot of the largest torque ratio.
    starts
        Feasible: solve the NLP from this many starts
        (:func:`~madl.payload.multistart.feasible_starts`, one after the
        other) and keep the best replayed maximum; the study's ``starts``
        lists every distinct maximum. 1: the single seed of :func:`feasible_seed`.
    seed
        A :class:`~madl.ocp.indirect.Seed` for the indirect solves that start without a guess (touch, and
        feasible by continuation); None: the solver's default.
    damping_homotopy
        Touch, indirect: reach each payload's optimum from the links with this Kelvin–Voigt β [s] added, whose
        branch is continued in the payload, and take the added damping to zero there
        (:func:`~madl.payload.damping.damped_touch_evaluator`). None: continue the problem's own branch.
    past_failures
        Touch, bisection: step over at most this many payloads whose solves fail while bracketing
        (:func:`~madl.payload.search.search_bisection`); the result is then ``PAST_FAILURES``, not a success,
        and names them. 0 (the paper's): a failed solve ends the bracket.
    switch_at_fold
        Touch, indirect: a :class:`~madl.payload.switch.FoldSide`. The search starts on the extremal across the
        first fold of the m_min solution's branch on that side, back at m_min on the fold's far side
        (:func:`~madl.payload.switch.switched_evaluator`), and goes on from there; the result's ``fold_switch``
        compares the two extremals at m_min. None (the default): the extremal the first solve lands on.
    compare_extremals
        With ``switch_at_fold``: run the search on the extremal the first solve lands on too, and compare the two
        payload by payload (:func:`~madl.payload.extremals.compare_extremals`). The study's ``result`` is then the
        search on the extremal that is the cheaper at every payload compared (the paper's MADL, as far as these two
        go), or the start's when neither is; ``extremals`` holds both and the comparison, and the study succeeds
        only when a cheapest extremal is known and its search ended on a bound (or m_max).
    arclength_steps, arclength_budget_s
        Touch, indirect: the limits of each pseudo-arclength continuation in the payload
        (:func:`~madl.payload.search.touch_evaluator`); None: its defaults (60 steps, 180 s of Newton matrices by
        the reference machine's count). Raise them for a branch that needs many points per payload step.
    """
    from madl.ocp.solve import options_for

    say = progress or (lambda text: None)
    if not isinstance(criterion, Criterion):
        raise InputError(f"criterion = {criterion!r}: must be a madl.payload.Criterion (touch or feasible)")
    if criterion is Criterion.TOUCH and search in (SearchMethod.NLP, SearchMethod.CONTINUATION):
        raise InputError(f"search = {search.value}: a search of the feasible criterion; use two-stage or bisection "
                         f"for touch")
    indirect_solves = (criterion is Criterion.TOUCH and method is Method.INDIRECT) or (
        criterion is Criterion.FEASIBLE and search is SearchMethod.CONTINUATION)
    if seed is not None and not indirect_solves:
        raise InputError(f"seed = {getattr(seed, 'value', seed)}: seeds the indirect solves (touch with the indirect "
                         f"method, or feasible by continuation); this search has none")
    seeded = {} if seed is None else {"seed": seed}
    check_past_failures(past_failures)
    if past_failures and not (criterion is Criterion.TOUCH and search is SearchMethod.BISECTION):
        raise InputError(f"past_failures = {past_failures!r}: a choice of the touch bisection (criterion = touch, "
                         f"search = bisection)")
    if damping_homotopy is not None and not (criterion is Criterion.TOUCH and method is Method.INDIRECT):
        raise InputError(f"damping_homotopy = {damping_homotopy} s: a route of the touch search with the indirect "
                         f"method (criterion = touch, method = indirect)")
    check_switch(criterion, method, switch_at_fold, compare_extremals, damping_homotopy, scan)
    limits = {k: v for k, v in (("arclength_steps", arclength_steps), ("arclength_budget_s", arclength_budget_s))
              if v is not None}
    if limits and not (criterion is Criterion.TOUCH and method is Method.INDIRECT):
        name, value = next(iter(limits.items()))
        raise InputError(f"{name} = {value}: a limit of the touch search's continuation with the indirect method "
                         f"(criterion = touch, method = indirect)")
    if criterion is Criterion.FEASIBLE and search is SearchMethod.CONTINUATION:
        if starts != 1:
            raise InputError(f"starts = {starts}: the continuation has one start (the smallest payload); starts are "
                             f"of the feasible NLP")
        from madl.payload.feasible import feasible_by_continuation

        result = feasible_by_continuation(spec, options_for(Method.INDIRECT, compile=compile, intervals=intervals,
                                                            **seeded),
                                          m_min=m_min, step=step, e=e, m_max=m_max, progress=progress)
        return PayloadStudy(spec, result, seed_note=f"bounded solves continued from {m_min:g} kg")
    if scan and not (np.isfinite(scan_max) and scan_max > m_min):
        raise InputError(f"scan_max = {scan_max} kg: must be > m_min = {m_min} kg")

    def report(attempt: Attempt, n: int) -> None:
        say(f"{criterion.value}: {n} solves; last {attempt.payload_kg:.4g} kg, torque ratio "
            f"{attempt.max_torque_ratio:.3f}" + ("" if attempt.converged else f" ({attempt.status.value})"))

    if starts != 1 or criterion is Criterion.FEASIBLE:
        from madl.payload.multistart import MAX_STARTS

        if not isinstance(starts, int) or isinstance(starts, bool) or not 1 <= starts <= MAX_STARTS:
            raise InputError(f"starts = {starts!r}: must be a whole number in 1..{MAX_STARTS}")
        if starts > 1 and criterion is not Criterion.FEASIBLE:
            raise InputError(f"starts = {starts}: only the feasible criterion has several starts (touch is a search)")
    if criterion is Criterion.FEASIBLE and starts > 1:
        from madl.payload.multistart import combine_starts, feasible_starts, solve_start

        outcomes = []
        for start in feasible_starts(float(spec.payload[0]), starts):
            say(f"feasible: start {start.index + 1} of {starts} ({start.describe()})")
            outcomes.append(solve_start(spec, start, compile=compile, m_max=m_max))
        return study_of_starts(spec, combine_starts(outcomes))
    if criterion is Criterion.FEASIBLE:
        say("feasible: seeding from the unbounded optimum at the configured payload")
        seed, note = feasible_seed(spec, compile)
        say("feasible: maximising the payload in one NLP")
        result = max_feasible_payload(spec, options_for(Method.DIRECT, compile=compile, intervals=intervals),
                                      m_max=m_max, guess=seed)
        return PayloadStudy(spec, result, seed=seed, seed_note=note)
    solve_options = options_for(method, compile=compile, intervals=intervals, **seeded)

    jump = default_max_jump(spec.model) if max_jump is None else max_jump

    def run(evaluate):
        if search is SearchMethod.TWO_STAGE:
            return search_two_stage(evaluate, m_min=m_min, step=step, e=e, m_max=m_max, max_jump=jump,
                                    progress=report)
        return search_bisection(evaluate, m_min=m_min, step=step, e=e, m_max=m_max, max_jump=jump, progress=report,
                                past_failures=past_failures)

    if compare_extremals:
        return _compared(spec, solve_options, switch_at_fold, limits, run, say)
    if damping_homotopy is not None:
        from madl.payload.damping import damped_touch_evaluator

        evaluate = damped_touch_evaluator(spec, solve_options, added_kelvin_voigt=damping_homotopy, **limits)
    else:
        evaluate = touch_evaluator(spec, solve_options, **limits)
    if switch_at_fold is not None:
        from madl.payload.switch import switched_evaluator

        say(f"touch: the extremal across a fold of the {m_min:g} kg branch ({switch_at_fold.value})")
        evaluate = switched_evaluator(evaluate, spec, solve_options, switch_at_fold)
    scanned: list[Attempt] = []
    for m in np.linspace(m_min, scan_max, scan) if scan else ():
        attempt = evaluate(float(m), scanned[-1] if scanned and scanned[-1].converged else None)
        scanned.append(attempt)
        report(attempt, len(scanned))
    result = run(evaluate)
    if switch_at_fold is not None:
        from madl.payload.switch import with_switch_note

        result = with_switch_note(result)
    return PayloadStudy(spec, result, scan=scanned)


def _compared(spec, solve_options, side, limits, run, say) -> PayloadStudy:
    """``find_madl`` with ``compare_extremals``, in this process: the search on the start's extremal, the one
    switched at its fold (from the same first solve), then :func:`compare_searches`."""
    from madl.payload.switch import SwitchError, switched_evaluator, with_switch_note

    started = time.perf_counter()
    say("touch: the extremal the first solve lands on")
    start = run(touch_evaluator(spec, solve_options, **limits))
    say(f"touch: the extremal across a fold of the {start.attempts[0].payload_kg:g} kg branch ({side.value})")
    other, why = None, ""
    try:
        other = with_switch_note(run(switched_evaluator(touch_evaluator(spec, solve_options, **limits), spec,
                                                        solve_options, side, first=start.attempts[0])))
    except SwitchError as exc:
        why = str(exc)
    return compare_searches(spec, start, other, why, solve_options=solve_options, limits=limits, progress=say,
                            started_s=started)


def compare_searches(spec: OcpSpec, start: PayloadResult, other: PayloadResult | None, why_no_other: str = "", *,
                     solve_options=None, limits: dict | None = None, progress: Callable[[str], None] | None = None,
                     started_s: float | None = None) -> PayloadStudy:
    """The study of two touch searches of ``spec``, on the start's extremal and across its fold (``other``; None
    when the switch reached nothing, for the reason ``why_no_other``): each extremal solved where the other's
    verdict is decided, and the comparison (:func:`~madl.payload.extremals.compare_extremals`).

    ``solve_options`` (IndirectOptions) and ``limits`` (``arclength_steps``, ``arclength_budget_s``) are the
    searches' own; ``started_s``, the ``time.perf_counter()`` when the study began (its time includes the searches).
    The study's ``result`` is the cheapest extremal's search, or the start's when none is the cheaper everywhere.
    """
    from madl.ocp.solve import options_for
    from madl.payload.extremals import Side, compare_extremals

    say = progress or (lambda text: None)
    started = time.perf_counter() if started_s is None else started_s
    solve_options = solve_options or options_for(Method.INDIRECT)
    # (one evaluator for each extremal: what one learns of its branch, its folds and steps, is not the other's;
    # without the routes that start from no neighbour, whose answer may be a third extremal)
    fills = {k: touch_evaluator(spec, solve_options, other_extremal=False, **(limits or {})) for k in Side}
    say("touch: each extremal at the payloads that set the other's MADL")
    comparison = compare_extremals(start, other, lambda k, m, near: fills[k](m, near), why_no_other=why_no_other)
    comparison = dataclasses.replace(comparison, time_s=time.perf_counter() - started)
    chosen = comparison.result or start
    result = dataclasses.replace(chosen, message=f"{chosen.message}. Two extremals compared: {comparison.message}")
    return PayloadStudy(spec, result, extremals=comparison)
