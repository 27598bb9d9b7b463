"""What a payload search returns: one :class:`Attempt` per payload tried, and the :class:`PayloadResult`.

Both carry a status enum, as a Trajectory does; prose stays in ``message``.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

from madl.io.jsonio import jsonable
from madl.ocp.extremal import FlexuralEnergy, flexural_energy
from madl.ocp.result import SolveStatus, Trajectory

__all__ = ["Criterion", "SearchMethod", "PayloadStatus", "SeedRoute", "Attempt", "PayloadResult", "RATIO_TOLERANCE"]

# a hard-bounded NLP meets its bounds to IPOPT's tolerance, not exactly
RATIO_TOLERANCE = 1e-6


class Criterion(enum.Enum):
    """What "allowable" means (docs/theory.md, "which to use")."""

    TOUCH = "touch"  # the paper's: the unbounded optimum of the cost stays inside the envelopes
    FEASIBLE = "feasible"  # some trajectory stays inside the envelopes (one NLP, m_p a variable)


class SearchMethod(enum.Enum):
    TWO_STAGE = "two-stage"  # the paper's Fig. 3
    BISECTION = "bisection"  # bracketing, then regula falsi with a bisection safeguard
    NLP = "nlp"  # the feasible criterion: one NLP with m_p as a variable
    CONTINUATION = "continuation"  # the feasible criterion: bounded solves continued in the payload to their fold


class PayloadStatus(enum.Enum):
    """How a search ended."""

    BOUND = "bound"  # a motor bound sets the maximum: the MADL
    M_MAX = "m_max"  # still allowed at the largest payload considered: the MADL is at least m_max
    FAILED_SOLVE = "failed_solve"  # a trajectory solve failed just above: only a lower bound of the MADL
    BRANCH_END = "branch_end"  # the extremal followed turns back at a located fold below any bound, and no other
    # extremal was found beyond it: the MADL of that extremal, a lower bound of the problem's
    NONE_ALLOWED = "none_allowed"  # even the smallest payload is not allowed (or its solve failed)
    PAST_FAILURES = "past_failed_solves"  # a motor bound (or m_max) ends the search, but it stepped over lighter
    # payloads whose solves failed (``past_failures``): the MADL only if the optima there stay inside the envelopes
    NLP_FAILED = "nlp_failed"  # feasible: the maximum-payload NLP or its polishing solve failed

    @property
    def success(self) -> bool:
        return self in (PayloadStatus.BOUND, PayloadStatus.M_MAX)


class SeedRoute(enum.Enum):
    """Where the solve that decided an attempt started from."""

    DEFAULT = "default_seed"  # the solver's own default (no converged neighbour yet)
    WARM = "warm_start"  # the nearest converged payload's trajectory
    CONTINUATION = "continuation"  # substeps in the payload from the nearest converged one
    DEFAULT_AFTER_FAILURES = "default_seed_after_failures"  # the default seed, after the warm start and continuation failed
    ARCLENGTH = "arclength"  # pseudo-arclength continuation of the extremal, after natural continuation failed
    OTHER_EXTREMAL = "other_extremal"  # the direct solver from the straight line, then the indirect one from it
    ACROSS_FOLD = "across_fold"  # the first solve's branch followed past a fold and back (madl.payload.switch)
    DAMPING = "damping_homotopy"  # the damped links' branch continued in m, then the added damping taken to zero
    NLP = "nlp"  # the feasible NLP, m_p a variable
    POLISH = "polish"  # a fixed-payload bounded solve at the NLP's payload, or the continuation's last one on a refined mesh

    @property
    def from_no_neighbour(self) -> bool:
        """A touch attempt decided, after its continuation failed, by a solve that starts from no converged
        neighbour (the default seed, or the direct solver from the straight line): it may lie on another extremal
        than the one the search was following."""
        return self in (SeedRoute.OTHER_EXTREMAL, SeedRoute.DEFAULT_AFTER_FAILURES)


@dataclass(frozen=True)
class Attempt:
    """One payload tried: the solve that decided it, and its verdict.

    Attributes
    ----------
    status
        The verdict of that solve (:class:`~madl.ocp.result.SolveStatus`).
    max_torque_ratio
        Largest |u + K2·ω|/K1 of the trajectory; inf when the solve did not succeed.
    n_solves, solve_time_s
        Trajectory solves this attempt took (continuation substeps, retries) and their time.
    continued_from_kg
        The converged payload it was warm-started or continued from.
    extremal
        Which extremal the trajectory is (:mod:`madl.ocp.extremal`), or None when the solve failed.
    branch_end
        When the continuation from ``continued_from_kg`` found that extremal's branch ending before this
        payload: where and why (:class:`madl.ocp.indirect.branch.BranchEnd`).
    """

    payload_kg: float
    status: SolveStatus
    route: SeedRoute
    max_torque_ratio: float
    binding_actuator: str | None = None
    binding_time_s: float | None = None
    cost: float = float("nan")
    solve_time_s: float = 0.0
    n_solves: int = 1
    continued_from_kg: float | None = None
    extremal: FlexuralEnergy | None = None
    branch_end: object | None = None  # madl.ocp.indirect.branch.BranchEnd
    trajectory: Trajectory | None = field(default=None, repr=False, compare=False)

    @property
    def converged(self) -> bool:
        """The solve succeeded (converged, replayed to the goal, collision-free)."""
        return self.status is SolveStatus.SUCCESS

    @property
    def allowed(self) -> bool:
        return self.converged and self.max_torque_ratio <= 1.0 + RATIO_TOLERANCE

    @property
    def damping_branch_end(self) -> dict | None:
        """Route ``damping_homotopy``: where the damped extremal leading to this payload ended in the added damping
        before reaching the links as configured (kind ``fold`` or ``stalled``, its added β [s], σ_min there and at
        the start of that continuation; :func:`madl.payload.damping.descend_damping`), else None."""
        stats = {} if self.trajectory is None else self.trajectory.solver_stats
        return stats.get("damping_branch_end")

    @classmethod
    def of(cls, payload_kg: float, traj: Trajectory, route: SeedRoute, *, n_solves: int = 1,
           solve_time_s: float | None = None, continued_from_kg: float | None = None,
           branch_end=None, model=None) -> "Attempt":
        """The attempt decided by ``traj`` (``model``: the robot model, to label the extremal)."""
        ratio = traj.max_torque_ratio if traj.success and traj.max_torque_ratio is not None else math.inf
        extremal = None
        if model is not None and traj.success:
            extremal = flexural_energy(model, traj.t, traj.x, traj.u, traj.payload)
        return cls(payload_kg=float(payload_kg), status=traj.status, route=route, max_torque_ratio=float(ratio),
                   binding_actuator=traj.binding_actuator, binding_time_s=traj.binding_time_s, cost=traj.cost,
                   solve_time_s=traj.solve_time_s if solve_time_s is None else solve_time_s, n_solves=n_solves,
                   continued_from_kg=continued_from_kg, extremal=extremal, branch_end=branch_end, trajectory=traj)

    def summary(self) -> dict:
        return jsonable({"payload_kg": self.payload_kg, "status": self.status, "route": self.route,
                         "converged": self.converged, "allowed": self.allowed, "max_torque_ratio": self.max_torque_ratio,
                         "cost": self.cost, "binding_actuator": self.binding_actuator,
                         "binding_time_s": self.binding_time_s, "n_solves": self.n_solves,
                         "solve_time_s": self.solve_time_s, "continued_from_kg": self.continued_from_kg,
                         **(self.extremal.summary() if self.extremal is not None else {"extremal": None}),
                         "branch_end": None if self.branch_end is None else self.branch_end.summary(),
                         "damping_branch_end": self.damping_branch_end})


@dataclass(frozen=True)
class PayloadResult:
    """The maximum payload and how it was found.

    Attributes
    ----------
    payload_max_kg
        Largest allowed payload found (None when none is allowed or the NLP failed).
    status
        How the search ended; ``success`` only for a bound (or m_max).
    attempts
        Every payload tried, in order.
    trajectory
        The trajectory at ``payload_max_kg``.
    failed_at_kg
        With ``FAILED_SOLVE``: the payload whose solve failed.
    unsolved_below_kg
        Touch bisection with ``past_failures``: the payloads below ``payload_max_kg`` whose solves failed and which
        the search stepped over, in increasing order (the status is then ``PAST_FAILURES``, or ``FAILED_SOLVE`` /
        ``BRANCH_END`` when a later failure ended it); else empty.
    nlp_payload_kg
        Feasible criterion: the NLP's own m_p (before the polishing margin).
    """

    payload_max_kg: float | None
    criterion: Criterion
    search: SearchMethod
    accuracy_kg: float
    attempts: list[Attempt]
    time_s: float
    status: PayloadStatus
    message: str
    trajectory: Trajectory | None = None
    failed_at_kg: float | None = None
    max_jump_kg: float | None = None
    nlp_payload_kg: float | None = None
    unsolved_below_kg: tuple[float, ...] = ()

    @property
    def success(self) -> bool:
        return self.status.success

    @property
    def solves(self) -> int:
        """Trajectory solves, counting continuation substeps and retries."""
        return sum(a.n_solves for a in self.attempts)

    @property
    def best(self) -> Attempt | None:
        allowed = [a for a in self.attempts if a.allowed]
        if not allowed:
            return None
        heaviest = max(a.payload_kg for a in allowed)
        tied = [a for a in allowed if a.payload_kg == heaviest]
        # of equal payloads, the reported trajectory's attempt (e.g. the continuation's polishing solve)
        return next((a for a in tied if a.trajectory is self.trajectory), tied[0])

    @property
    def start_extremal_payload_max_kg(self) -> float | None:
        """The largest allowed payload on the extremal the search started on, when that one ended at a fold.

        Beyond the fold that extremal does not exist, so there the search's MADL (``payload_max_kg``) is
        that of another extremal; this is the one of the first, reported beside it (None: no fold). A search
        switched at a fold (``fold_switch``) started on the far side's extremal: this is that one's.
        """
        folds = [a.branch_end for a in self.attempts if a.branch_end is not None and a.branch_end.kind.value == "fold"]
        if not folds:
            return None
        first = min(folds, key=lambda end: end.payload_kg)
        on_start = [a.payload_kg for a in self.attempts
                    if a.allowed and not a.route.from_no_neighbour and a.payload_kg <= first.payload_kg]
        return max(on_start) if on_start else None

    @property
    def fold_switch(self) -> dict | None:
        """When the search started across a fold (:mod:`madl.payload.switch`): the fold's payload, and the two
        extremals' costs at the first payload (:func:`~madl.payload.switch.switch_record`); else None."""
        first = self.attempts[0] if self.attempts else None
        if first is None or first.route is not SeedRoute.ACROSS_FOLD or first.trajectory is None:
            return None
        return first.trajectory.solver_stats.get("fold_switch")

    def summary(self) -> dict:
        best = self.best
        return jsonable({
            "payload_max_kg": self.payload_max_kg,
            "status": self.status,
            "success": self.success,
            "criterion": self.criterion,
            "search": self.search,
            "accuracy_kg": self.accuracy_kg,
            "binding_actuator": None if best is None else best.binding_actuator,
            "binding_time_s": None if best is None else best.binding_time_s,
            "max_torque_ratio": None if best is None else best.max_torque_ratio,
            "extremal": None if best is None or best.extremal is None else best.extremal.summary(),
            "branch_ends": [end.summary() for end in dict.fromkeys(  # each located end once, in order
                a.branch_end for a in self.attempts if a.branch_end is not None)],
            "start_extremal_payload_max_kg": self.start_extremal_payload_max_kg,
            "fold_switch": self.fold_switch,
            "extremals_met": sorted({a.extremal.kind.value for a in self.attempts if a.extremal is not None}),
            "failed_at_kg": self.failed_at_kg,
            "unsolved_below_kg": list(self.unsolved_below_kg),
            "max_jump_kg": self.max_jump_kg,
            "nlp_payload_kg": self.nlp_payload_kg,
            "basis_payload_kg": None if self.trajectory is None else self.trajectory.basis_payload_kg,
            "solves": self.solves,
            "payloads_tried": len(self.attempts),
            "time_s": self.time_s,
            "message": self.message,
            "attempts": [a.summary() for a in self.attempts],
        })
