"""Several starts of the feasible NLP, and the distinct local maxima they reach.

The maximum-payload NLP is local. Measured on rigid case 1 (explicit
dynamics): from the unbounded optimum at the configured payload on the default
100-interval mesh it ends at 24.30 kg; from the same seed on 200–800
intervals, and from a straight line, at 21.27 kg. Both replay to the goal.
So a user needs the best of several starts, and to see the spread.

:func:`feasible_starts` lists the first K starts in a fixed order (the same K
always gives the same starts); :func:`solve_start` solves one of them — a
plain function of (spec, start), which is what a distributed engine calls
(:mod:`madl.sweeps` rebuilds the spec on the worker from the config);
:func:`combine_starts` takes the outcomes, in any order, to the best replayed
maximum and the list of distinct maxima.
"""

from __future__ import annotations

import enum
import time
from dataclasses import dataclass, field

import numpy as np

from madl.errors import InputError
from madl.io.jsonio import jsonable
from madl.payload.result import PayloadResult, PayloadStatus

__all__ = ["StartKind", "FeasibleStart", "StartOutcome", "LocalMaximum", "MultiStart", "feasible_starts",
           "solve_start", "combine_starts", "DISTINCT_RTOL", "MAX_STARTS"]

# two maxima are the same when their payloads agree to this (relative): the same local maximum on meshes of
# 100..800 intervals differs by 3e-6 relative (rigid case 1: 21.26834..21.26838 kg), two maxima by 13 %
DISTINCT_RTOL = 1e-3
MAX_STARTS = 64
# the perturbed starts: the seed's torques times (1 + a smooth random function of this amplitude)
PERTURBATION = 0.3
# extra payloads [kg] above the configured one at which the unbounded optimum is solved as a seed
SEED_PAYLOAD_STEPS_KG = (2.0, 8.0)


class StartKind(enum.Enum):
    """Where a start of the feasible NLP comes from."""

    UNBOUNDED = "unbounded_optimum"  # the optimal trajectory of the task without the bounds, at seed_payload_kg
    STRAIGHT = "straight_line"  # the direct solver's own rest-to-rest blend of start and goal
    PERTURBED = "perturbed"  # the unbounded optimum at the configured payload, its torques perturbed


@dataclass(frozen=True)
class FeasibleStart:
    """One start: the seed, its payload (UNBOUNDED), the mesh (a multiple of the default one), the perturbation."""

    index: int
    kind: StartKind
    mesh_factor: int = 1
    seed_payload_kg: float | None = None
    rng_seed: int | None = None

    def describe(self) -> str:
        if self.kind is StartKind.UNBOUNDED:
            what = f"unbounded optimum at {self.seed_payload_kg:g} kg"
        elif self.kind is StartKind.STRAIGHT:
            what = "straight line"
        else:
            what = f"perturbed unbounded optimum (±{PERTURBATION:g} of the torques, seed {self.rng_seed})"
        return what + ("" if self.mesh_factor == 1 else f", {self.mesh_factor}× mesh")


def feasible_starts(payload_kg: float, k: int) -> list[FeasibleStart]:
    """The first ``k`` starts, in a fixed order.

    0 the unbounded optimum at the configured payload (the single-start seed,
    :func:`madl.payload.study.feasible_seed`); 1 a straight line; 2 the
    unbounded optimum on twice the mesh; 3 the unbounded optimum 2 kg heavier;
    4 a straight line on twice the mesh; 5 the unbounded optimum on four times
    the mesh; 6 the unbounded optimum 8 kg heavier; 7 and on: perturbations of
    the unbounded optimum, alternating the default and twice the mesh.
    """
    if not isinstance(k, (int, np.integer)) or isinstance(k, bool) or k < 1 or k > MAX_STARTS:
        raise InputError(f"starts = {k!r}: must be a whole number in 1..{MAX_STARTS}")
    m0 = float(payload_kg)
    fixed = [
        (StartKind.UNBOUNDED, 1, m0, None),
        (StartKind.STRAIGHT, 1, None, None),
        (StartKind.UNBOUNDED, 2, m0, None),
        (StartKind.UNBOUNDED, 1, m0 + SEED_PAYLOAD_STEPS_KG[0], None),
        (StartKind.STRAIGHT, 2, None, None),
        (StartKind.UNBOUNDED, 4, m0, None),
        (StartKind.UNBOUNDED, 1, m0 + SEED_PAYLOAD_STEPS_KG[1], None),
    ]
    out = []
    for i in range(int(k)):
        if i < len(fixed):
            kind, mesh, m, rng = fixed[i]
        else:
            j = i - len(fixed)
            kind, mesh, m, rng = StartKind.PERTURBED, 1 + (j % 2), m0, j + 1
        out.append(FeasibleStart(i, kind, mesh, m, rng))
    return out


@dataclass(frozen=True)
class StartOutcome:
    """One start solved: the start, the mesh it ran on, its seed's note, the feasible result."""

    start: FeasibleStart
    intervals: int | None
    seed_note: str
    result: PayloadResult

    @property
    def payload_kg(self) -> float | None:
        return self.result.payload_max_kg if self.result.success else None

    def summary(self) -> dict:
        traj = self.result.trajectory
        return jsonable({"start": self.start.index, "kind": self.start.kind, "description": self.start.describe(),
                         "mesh_intervals": None if traj is None else traj.mesh_intervals,
                         "intervals_asked": self.intervals, "seed": self.seed_note,
                         "payload_kg": self.payload_kg, "status": self.result.status,
                         "binding_actuator": None if traj is None or not self.result.success else traj.binding_actuator,
                         "binding_time_s": None if traj is None or not self.result.success else traj.binding_time_s,
                         "nlp_payload_kg": self.result.nlp_payload_kg, "time_s": self.result.time_s,
                         "message": self.result.message})


@dataclass(frozen=True)
class LocalMaximum:
    """A distinct maximum: its payload (the largest of its group), the starts that reached it, their meshes."""

    payload_kg: float
    starts: tuple[int, ...]
    binding_actuator: str | None
    mesh_intervals: tuple[int, ...]

    def summary(self) -> dict:
        return jsonable({"payload_kg": self.payload_kg, "starts": list(self.starts),
                         "binding_actuator": self.binding_actuator, "mesh_intervals": list(self.mesh_intervals)})


@dataclass(frozen=True)
class MultiStart:
    """K starts of the feasible NLP: every outcome (by start index), the best, the distinct maxima (largest first)."""

    outcomes: tuple[StartOutcome, ...]
    best: StartOutcome | None
    maxima: tuple[LocalMaximum, ...] = field(default=())

    def summary(self) -> dict:
        return jsonable({"starts": len(self.outcomes), "best_start": None if self.best is None else self.best.start.index,
                         "maxima": [m.summary() for m in self.maxima],
                         "outcomes": [o.summary() for o in self.outcomes]})


def _default_intervals(spec) -> int:
    from madl.ocp.direct import DIRECT_PHASE_PER_INTERVAL
    from madl.ocp.mesh import highest_frequency, intervals_for

    omega = highest_frequency(spec.model, [spec.x0, spec.terminal.x_goal], spec.payload)
    return intervals_for(spec.tf, omega, phase_per_interval=DIRECT_PHASE_PER_INTERVAL, minimum=100)


def _perturbed(traj, rng_seed: int):
    """``traj`` with u·(1 + PERTURBATION·s(t)), s a smooth random function (5 sines) per actuator, |s| <= 1."""
    import dataclasses

    rng = np.random.default_rng(rng_seed)
    tau = traj.t / traj.tf
    s = np.zeros_like(traj.u)
    for k in range(1, 6):
        s += rng.uniform(-1, 1, (traj.u.shape[0], 1)) * np.sin(np.pi * k * tau)[None, :] / k
    s /= max(float(np.max(np.abs(s))), 1e-12)
    return dataclasses.replace(traj, u=traj.u * (1.0 + PERTURBATION * s))


def solve_start(spec, start: FeasibleStart, *, compile: bool = True, m_max: float = 200.0) -> StartOutcome:
    """The feasible NLP of ``spec`` from ``start`` (a failed seed or NLP is a failed outcome, never another start)."""
    from madl.ocp.direct import DirectOptions
    from madl.payload.feasible import max_feasible_payload
    from madl.payload.result import Criterion, SearchMethod
    from madl.payload.study import feasible_seed

    t0 = time.perf_counter()
    intervals = None if start.mesh_factor == 1 else start.mesh_factor * _default_intervals(spec)
    options = DirectOptions(compile=compile, intervals=intervals)
    guess, note = None, "straight line"
    if start.kind is not StartKind.STRAIGHT:
        m_seed = float(spec.payload[0]) if start.seed_payload_kg is None else start.seed_payload_kg
        guess, note = feasible_seed(spec.with_payload(m_seed), compile)
        if guess is None:  # the seed itself failed: this start did not run (no silent straight line instead)
            failed = PayloadResult(None, Criterion.FEASIBLE, SearchMethod.NLP, 0.0, [], time.perf_counter() - t0,
                                   PayloadStatus.NLP_FAILED, f"start {start.index} ({start.describe()}): the seed "
                                   f"did not converge; {note}")
            return StartOutcome(start, intervals, note, failed)
        if start.kind is StartKind.PERTURBED:
            guess = _perturbed(guess, start.rng_seed)
            note += f", torques perturbed by ±{PERTURBATION:g} (seed {start.rng_seed})"
    result = max_feasible_payload(spec, options, m_max=m_max, guess=guess)
    return StartOutcome(start, intervals, note, result)


def combine_starts(outcomes) -> MultiStart:
    """The best replayed maximum and the distinct maxima (payloads within :data:`DISTINCT_RTOL` are one)."""
    outs = tuple(sorted(outcomes, key=lambda o: o.start.index))
    ok = [o for o in outs if o.result.success and o.payload_kg is not None]
    best = max(ok, key=lambda o: (o.payload_kg, -o.start.index)) if ok else None
    groups: list[list[StartOutcome]] = []
    for o in sorted(ok, key=lambda o: -o.payload_kg):
        for g in groups:
            if abs(g[0].payload_kg - o.payload_kg) <= DISTINCT_RTOL * g[0].payload_kg:
                g.append(o)
                break
        else:
            groups.append([o])
    maxima = tuple(LocalMaximum(g[0].payload_kg, tuple(sorted(x.start.index for x in g)),
                                g[0].result.trajectory.binding_actuator,
                                tuple(sorted({x.result.trajectory.mesh_intervals for x in g}))) for g in groups)
    return MultiStart(outs, best, maxima)
