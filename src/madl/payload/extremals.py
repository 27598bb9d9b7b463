"""The touch MADL of the cheapest of two extremals: the paper's definition, beside the start's (issue 16, item 2).

The paper's MADL is the largest payload whose *optimal* motion stays inside the motors' envelopes. With flexible
links minimum effort has several extremals at one payload, and a touch search follows the one its first solve lands
on. :func:`compare_extremals` takes two searches over the same payloads, one on the extremal the first solve landed
on (the *start*) and one started across a fold of that solution's branch (the *other*,
:func:`madl.payload.switch.switched_evaluator`), and compares their costs payload by payload.

Where each search decides its MADL (its largest allowed payload and the first one above it not allowed), the other
extremal is solved too, continued from that search's nearest attempt on its own extremal, so that each verdict is
compared at the payloads that set it. An extremal is the cheapest when it costs less at every payload where both
were solved; its touch MADL is then the cheapest extremal's, as far as these two go. Where the order changes
between payloads, no cheapest-extremal MADL is claimed: the rows say where each is the cheaper.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Callable

from madl.io.jsonio import jsonable
from madl.payload.result import Attempt, PayloadResult

__all__ = ["Side", "ComparedPayload", "ExtremalComparison", "compare_extremals", "decisive_payloads", "on_extremal",
           "FIRST_SOLVE_AGREEMENT"]


class Side(enum.Enum):
    """Which of the two searches an extremal is followed by."""

    START = "start"  # the extremal the first solve lands on
    OTHER = "other"  # the one across a fold of the first solve's branch


@dataclass(frozen=True)
class ComparedPayload:
    """The two extremals at one payload: each one's attempt (None where it was not solved on its extremal, and
    ``missing`` then says why)."""

    payload_kg: float
    start: Attempt | None
    other: Attempt | None
    same: bool = False  # both solves are one solution (madl.payload.switch.same_solution): the searches met
    missing: str = ""

    @property
    def tie(self) -> bool:
        """Two solutions whose costs agree to SAME_COST (relative): neither is the cheaper here."""
        from madl.payload.switch import SAME_COST

        return (not self.same and self.start is not None and self.other is not None
                and abs(self.other.cost - self.start.cost) <= SAME_COST * abs(self.start.cost))

    @property
    def cheaper(self) -> Side | None:
        """The side that costs less here; None when one side is missing, both are the same solution, or a tie."""
        if self.same or self.start is None or self.other is None or self.tie:
            return None
        return Side.START if self.start.cost < self.other.cost else Side.OTHER

    def summary(self) -> dict:
        def side(a):
            return None if a is None else {"cost": a.cost, "allowed": a.allowed, "max_torque_ratio": a.max_torque_ratio,
                                           "binding_actuator": a.binding_actuator, "route": a.route,
                                           "extremal_ratio": None if a.extremal is None else a.extremal.ratio}

        cheaper = self.cheaper
        return jsonable({"payload_kg": self.payload_kg, "start": side(self.start), "other": side(self.other),
                         "same_solution": self.same, "tie": self.tie,
                         "cheaper": None if cheaper is None else cheaper.value,
                         # (J_other - J_start) / |J_start|: negative where the extremal across the fold is cheaper
                         "other_minus_start_relative": None if cheaper is None
                         else (self.other.cost - self.start.cost) / abs(self.start.cost),
                         "missing": self.missing or None})


@dataclass(frozen=True)
class ExtremalComparison:
    """Two touch searches on two extremals, compared payload by payload.

    Attributes
    ----------
    start, other
        The search on the extremal the first solve lands on, and the one started across a fold (None when the
        switch reached no other extremal; ``message`` says why).
    rows
        The payloads where either extremal was solved on its own branch, or where one was wanted and not solved
        (``missing`` says why), increasing.
    cheapest
        The side that costs less at every row where both were solved, and was compared at its own decisive payloads;
        or None (the order changes, a tie, a decisive payload not compared, no payload with both, or the two
        searches' first solves disagree: ``message`` says which).
    message
        What was compared and what it means, in words.
    solves
        Trajectory solves of the two searches and of the solves made for the comparison, all counted.
    time_s
        Wall time of the whole study [s] (set by its caller; 0 when not measured).
    """

    start: PayloadResult
    other: PayloadResult | None
    rows: tuple[ComparedPayload, ...]
    cheapest: Side | None
    message: str
    solves: int = 0
    time_s: float = 0.0

    @property
    def result(self) -> PayloadResult | None:
        """The cheapest extremal's search (None when no extremal is the cheaper at every compared payload)."""
        if self.cheapest is None:
            return None
        return self.start if self.cheapest is Side.START else self.other

    @property
    def payload_max_kg(self) -> float | None:
        """The touch MADL of the cheapest extremal (None: not determined, or no payload allowed on it)."""
        result = self.result
        return None if result is None else result.payload_max_kg

    @property
    def success(self) -> bool:
        """A cheapest extremal is known and its search ended on a bound (or at m_max)."""
        return self.result is not None and self.result.success

    def summary(self) -> dict:
        def brief(res):
            return None if res is None else {"payload_max_kg": res.payload_max_kg, "status": res.status,
                                             "solves": res.solves, "message": res.message,
                                             "attempts": [a.summary() for a in res.attempts]}

        return jsonable({"cheapest": None if self.cheapest is None else self.cheapest.value,
                         "payload_max_kg": self.payload_max_kg, "success": self.success, "solves": self.solves,
                         "time_s": self.time_s,
                         "start": brief(self.start), "other": brief(self.other),
                         "compared": [row.summary() for row in self.rows], "message": self.message})


def on_extremal(result: PayloadResult) -> list[Attempt]:
    """The converged attempts of ``result`` that lie on the extremal its search follows: not those decided by a
    solve from no neighbour (the default seed after failures, the direct solver), which may lie on another, nor
    those continued from them (``continued_from_kg``), in the order tried."""
    off: list[float] = []
    out = []
    for a in result.attempts:
        if not a.converged:
            continue
        if a.route.from_no_neighbour or (a.continued_from_kg is not None and _near(off, a.continued_from_kg)):
            off.append(a.payload_kg)
        else:
            out.append(a)
    return out


def decisive_payloads(result: PayloadResult) -> list[float]:
    """The payloads [kg] that set ``result``'s verdict: its largest allowed payload, and the lightest one above it
    that is not allowed (for a search that allowed none, its first payload)."""
    m_star = result.payload_max_kg
    if m_star is None:
        return [result.attempts[0].payload_kg] if result.attempts else []
    above = [a.payload_kg for a in result.attempts if not a.allowed and a.payload_kg > m_star]
    return [m_star] + ([min(above)] if above else [])


def _same_payload(a: float, b: float) -> bool:
    return abs(a - b) <= 1e-12 * max(1.0, abs(b))


def _near(payloads: list[float], m: float) -> bool:
    return any(_same_payload(p, m) for p in payloads)


def _at(attempts: list[Attempt], m: float) -> Attempt | None:
    return next((a for a in attempts if _same_payload(a.payload_kg, m)), None)


# the two searches' first solves (the same problem from the same seed) agree to this, relative, or the comparison is
# refused: on one machine they are the same computation; on a cluster whose workers differ they might not be
FIRST_SOLVE_AGREEMENT = 1e-6


def compare_extremals(start: PayloadResult, other: PayloadResult | None,
                      solve_on: Callable[[Side, float, Attempt], Attempt], *, why_no_other: str = "",
                      same: Callable[[object, object], bool] | None = None) -> ExtremalComparison:
    """Compare the searches ``start`` and ``other`` payload by payload (module docstring).

    ``solve_on(side, m, near)`` solves the problem at m continued from the converged attempt ``near`` of that side's
    search (a touch evaluator, one for each side). It is called for each decisive payload of one search
    (:func:`decisive_payloads`) at which the other has no attempt on its extremal (:func:`on_extremal`), from that
    one's nearest. An answer that failed, or was decided from no neighbour (it may lie on a third extremal), is not
    compared, and its row says so. ``same(a, b)`` says two trajectories are one solution (default
    :func:`madl.payload.switch.same_solution`). ``other`` None: the switch reached no other extremal, for the
    reason ``why_no_other``.

    A cheapest extremal is claimed only when it costs less at every payload where both were solved (same solutions
    not counted, ties refusing the claim), and both were solved at each of its own decisive payloads.
    """
    if same is None:
        from madl.payload.switch import same_solution as same
    if other is None:
        return ExtremalComparison(start, None, (), None, (
            f"no other extremal to compare: {why_no_other}; the MADL of the extremal the search started on: "
            f"{_verdict(start)}"), solves=start.solves)
    found = {Side.START: on_extremal(start), Side.OTHER: on_extremal(other)}
    searches = {Side.START: start, Side.OTHER: other}
    # first: where a search's own verdict is not on its extremal (nothing there to compare the other with)
    missing: list[tuple[Side, float, str]] = []
    for side, res in searches.items():
        for m in decisive_payloads(res):
            if _at(found[side], m) is None:
                own = _at(res.attempts, m)
                missing.append((side, m, "its search's solve here did not converge" if own is None or not own.converged
                                else f"its search's solve here is off its extremal (route {own.route.value}, or "
                                     f"continued from such a solve)"))
    # then: each extremal at the other's decisive payloads that are on that one's extremal
    filled: dict[Side, list[Attempt]] = {Side.START: [], Side.OTHER: []}
    solves = start.solves + other.solves
    for side, res in searches.items():
        twin = Side.OTHER if side is Side.START else Side.START
        for m in decisive_payloads(res):
            if (_at(found[side], m) is None or _at(found[twin], m) is not None or _at(filled[twin], m) is not None
                    or _gap(missing, twin, m)):
                continue
            if not found[twin]:
                missing.append((twin, m, "its search has no converged solve on its extremal to continue from"))
                continue
            near = min(found[twin], key=lambda a: abs(a.payload_kg - m))
            attempt = solve_on(twin, m, near)
            solves += attempt.n_solves
            if not attempt.converged:
                missing.append((twin, m, f"continued from {near.payload_kg:.4g} kg, its solve did not converge "
                                         f"({attempt.status.value})"))
            elif attempt.route.from_no_neighbour:
                missing.append((twin, m, f"continued from {near.payload_kg:.4g} kg, it was decided from no "
                                         f"neighbour (route {attempt.route.value}): maybe another extremal"))
            else:
                filled[twin].append(attempt)
    rows = []
    pool = {side: found[side] + filled[side] for side in Side}
    payloads = sorted({a.payload_kg for side in Side for a in pool[side]} | {m for _, m, _ in missing})
    for m in _distinct(payloads):
        a, b = _at(pool[Side.START], m), _at(pool[Side.OTHER], m)
        one = a is not None and b is not None and a.trajectory is not None and b.trajectory is not None \
            and same(a.trajectory, b.trajectory)
        why = "; ".join(f"{side.value}: {text}" for side, p, text in missing if _same_payload(p, m))
        rows.append(ComparedPayload(m, a, b, one, why))
    cheapest, refused = _cheapest(start, other, rows, found)
    return ExtremalComparison(start, other, tuple(rows), cheapest,
                              _message(start, other, rows, cheapest, refused), solves=solves)


def _gap(missing, side: Side, m: float) -> bool:
    return any(s is side and _same_payload(p, m) for s, p, _ in missing)


def _distinct(payloads: list[float]) -> list[float]:
    out: list[float] = []
    for m in payloads:
        if not _near(out, m):
            out.append(m)
    return out


def _cheapest(start, other, rows, found) -> tuple[Side | None, str]:
    """The side cheaper at every compared row, checked at its own decisive payloads (its own search's solve there,
    on its extremal, against the other extremal's); else None and why not."""
    order = {row.cheaper for row in rows if row.cheaper is not None}
    if len(order) != 1:
        return None, ""
    side = next(iter(order))
    ties = [row.payload_kg for row in rows if row.tie]
    if ties:
        return None, (f"the two cost the same (to the solver's tolerance) at {', '.join(f'{m:.4g}' for m in ties)} kg, "
                      f"so neither is the cheaper everywhere")
    record = other.fold_switch
    first = start.attempts[0] if start.attempts else None
    if record is not None and first is not None and first.converged and not (
            abs(record["start_cost"] - first.cost) <= FIRST_SOLVE_AGREEMENT * abs(first.cost)):
        return None, (f"the two searches' first solves disagree (J = {first.cost:.9g} and {record['start_cost']:.9g}), "
                      f"so they did not start from one extremal")
    chosen = start if side is Side.START else other
    unchecked = [m for m in decisive_payloads(chosen)
                 if _at(found[side], m) is None
                 or not any(_same_payload(row.payload_kg, m) and row.cheaper is side for row in rows)]
    if unchecked:
        return None, (f"it was not compared at {', '.join(f'{m:.4g}' for m in unchecked)} kg, which decide"
                      f"{'s' if len(unchecked) == 1 else ''} its own MADL (the rows say why; where the two are one "
                      f"solution, the other extremal was not found there)")
    return side, ""


def _verdict(res: PayloadResult) -> str:
    if res.payload_max_kg is None:
        return f"none allowed ({res.status.value})"
    return f"{res.payload_max_kg:.4g} kg ({res.status.value})"


def _message(start, other, rows, cheapest, refused) -> str:
    both = [row for row in rows if row.cheaper is not None]
    met = [row.payload_kg for row in rows if row.same]
    text = (f"the extremal the search started on: {_verdict(start)}; the extremal across the fold: "
            f"{_verdict(other)}")
    order = {row.cheaper for row in both}
    name = {Side.START: "the start's extremal", Side.OTHER: "the extremal across the fold"}
    solved = [row for row in rows if row.start is not None and row.other is not None]
    if not solved:
        text += "; no payload where both were solved on their own extremals, so the cheapest is not known"
    elif not both:
        text += ("; at every payload where both were solved they cost the same or are one solution, so the cheapest "
                 "is not known")
    elif len(order) > 1:
        by = {side: [f"{row.payload_kg:.4g}" for row in both if row.cheaper is side] for side in Side}
        text += (f"; neither is the cheaper everywhere: the start's extremal at {', '.join(by[Side.START])} kg, the "
                 f"other at {', '.join(by[Side.OTHER])} kg, so no cheapest-extremal MADL is claimed")
    else:
        side = next(iter(order))
        gaps = [abs(row.other.cost - row.start.cost) / abs(row.start.cost) for row in both]
        text += (f"; {name[side]} is the cheaper at every payload where both were solved ({len(both)}, "
                 f"{min(r.payload_kg for r in both):.4g} to {max(r.payload_kg for r in both):.4g} kg, by "
                 f"{100 * min(gaps):.2g} to {100 * max(gaps):.2g} %)")
        if cheapest is None:
            text += f", but no cheapest-extremal MADL is claimed: {refused}"
        else:
            text += (f": the touch MADL of the cheapest of these two extremals is "
                     f"{_verdict(start if cheapest is Side.START else other)}")
    if met:
        text += (f"; at {', '.join(f'{m:.4g}' for m in met)} kg the two searches found the same solution (there they "
                 f"are on one extremal)")
    gaps = [f"{row.payload_kg:.4g} kg ({row.missing})" for row in rows if row.missing]
    if gaps:
        text += f"; not compared at {'; '.join(gaps)}"
    return text
