"""The linear links' optimum reached from the nonlinear links': a homotopy in the foreshortening.

The nonlinear links without their foreshortening are the linear links: scaling the kernels S_jk by λ
(:meth:`madl.model.model.Model.with_foreshortening`) gives, at λ = 0, the linear model's f at every state
(tests/physics/test_foreshortening_limit.py). Where the default seed does not converge for linear links
but does for nonlinear ones (measured on paper case 1, three modes per link, bending damped:
docs/case-studies.md, *Damping*), :data:`Seed.FORESHORTENING <madl.ocp.indirect.solver.Seed>` solves the
nonlinear links from the default seed, continues that optimum in λ from 1 to 0 (the same derivation and
compiled functions throughout: λ is in p), and starts the linear model's own solve from the last one. Where
those steps stall, the last optimum is continued by pseudo-arclength in λ (a
:class:`~madl.ocp.indirect.branch.HomotopyBranch` on the quadratic path p(λ) takes) through a steep stretch to
λ = 0, or to a located fold, or until its steps run out; its points lead and are not replayed.

Each step is a solve of a real model (the nonlinear links with their foreshortening scaled), judged and
replayed as any other; none is reported as the answer. The steps, and where the route stopped, go into
the final trajectory's message and ``solver_stats["foreshortening_steps"]``; how the continuation in λ ended, in
``solver_stats["foreshortening_branch"]`` (:class:`ForeshorteningBranch`).
"""

from __future__ import annotations

import dataclasses
import time
from typing import Callable

from madl.config.schema import LinkModel
from madl.errors import InputError
from madl.ocp.indirect.branch import HOMOTOPY_BUDGET_S, HOMOTOPY_FIRST_STEP, HOMOTOPY_STEPS
from madl.ocp.problem import OcpSpec
from madl.ocp.result import SolveStatus, Trajectory

__all__ = ["solve_by_foreshortening", "ForeshorteningBranch", "FIRST_STEP", "MIN_STEP", "FIRST_ARCLENGTH_STEP", "ARCLENGTH_STEPS",
           "ARCLENGTH_BUDGET_S"]

# the steps in λ: halved after a failure, doubled after two successes (at most MAX_STEP). Measured on case 1,
# three modes per link, damped, 0.5 kg (docs/case-studies.md): steps of 0.25 converged from 1 to 0.5, and
# the basin narrows towards λ = 0 (0.125 -> 0 failed, 0.0625 -> 0.031 -> 0 converged)
FIRST_STEP, MAX_STEP, MIN_STEP = 0.25, 0.5, 1.0 / 64
# where those steps stall, pseudo-arclength in μ = 1 − λ/λ_stalled takes over (:func:`_follow_to_zero`), with the
# model homotopies' first step and limits (madl.ocp.indirect.branch). Measured on case 1, two modes per link,
# undamped: at 0.5 kg the branch from the stall at λ = 0.656 locates its fold within them; at 1.5 kg, where every
# step from λ = 1 fails, it does not (docs/case-studies.md)
FIRST_ARCLENGTH_STEP, ARCLENGTH_STEPS, ARCLENGTH_BUDGET_S = HOMOTOPY_FIRST_STEP, HOMOTOPY_STEPS, HOMOTOPY_BUDGET_S

def solve_by_foreshortening(spec: OcpSpec, options, progress: Callable[[str], None] | None = None) -> Trajectory:
    """Solve the linear-links ``spec`` from the nonlinear links' optimum continued to λ = 0 (see the module).

    ``options`` are the :class:`~madl.ocp.indirect.IndirectOptions` of the final solve; each step uses
    them with the default seed. If the nonlinear links' solve fails, so does this one (its message says
    so). If a step fails at the smallest step ``MIN_STEP``, pseudo-arclength in λ goes on from the last
    converged λ (:func:`_follow_to_zero`); where it does not reach 0, the linear solve starts from its furthest
    point, and the message names that λ and why the branch ended.
    """
    from madl.ocp.indirect.solver import Seed, solve_indirect

    if spec.model.link_model is not LinkModel.LINEAR:
        raise InputError(f"seed = {Seed.FORESHORTENING.value}: continues the nonlinear links' optimum to the linear "
                         f"links; this problem's links are {spec.model.link_model.value} (use seed = direct)")
    say = progress or (lambda text: None)
    step_options = dataclasses.replace(options, seed=Seed.DIRECT, payload_slope=False)
    twin = spec.model.rederived(link_model=LinkModel.NONLINEAR)
    steps: list[str] = []
    spent, iterations = 0.0, 0

    def at(scale: float, guess: Trajectory | None) -> Trajectory:
        nonlocal spent, iterations
        say(f"foreshortening homotopy: nonlinear links, foreshortening × {scale:g}")
        model = twin if scale == 1.0 else twin.with_foreshortening(scale)
        traj = solve_indirect(dataclasses.replace(spec, model=model, _cache={}), step_options, guess=guess,
                              raise_on_failure=False)
        spent, iterations = spent + traj.solve_time_s, iterations + traj.iterations
        steps.append(f"{scale:g} {traj.status.value}")
        return traj

    def text() -> str:
        return f"foreshortening homotopy from the nonlinear links (λ: {', '.join(steps)})"

    first = at(1.0, None)
    if not first.success:
        return dataclasses.replace(
            first, link_model=spec.model.link_model, status=SolveStatus.NOT_CONVERGED,
            message=f"the nonlinear links' solve that starts the foreshortening homotopy failed: {first.message}; "
                    f"{text()}", solve_time_s=spent, iterations=iterations,
            solver_stats={**first.solver_stats, "foreshortening_steps": steps})
    scale, step, good, streak = 1.0, FIRST_STEP, first, 0
    while scale > 0.0:
        trial = max(scale - step, 0.0)
        traj = at(trial, good)
        if traj.success:
            scale, good, streak = trial, traj, streak + 1
            if streak == 2:
                step, streak = min(2 * step, MAX_STEP), 0
            continue
        step, streak = step / 2, 0
        if step < MIN_STEP:
            break
    note, branched = "", None
    if scale > 0.0:
        say(f"foreshortening homotopy: pseudo-arclength in λ from {scale:g}")
        good, branched = _follow_to_zero(spec, step_options, twin, good, scale)
        spent, iterations = spent + branched.time_s, iterations + branched.iterations
        steps.append(f"pseudo-arclength from {scale:g} to {branched.foreshortening:.3g} ({branched.points} points, "
                     f"{branched.kind})")
        note = "" if branched.kind == "reached" else (f" (the steps stalled at λ = {scale:g}, a step of {2 * step:g} "
                                                       f"failed; pseudo-arclength from there: {branched.why})")
        scale = branched.foreshortening
    say("foreshortening homotopy: the linear links from its last solution")
    final = solve_indirect(spec, dataclasses.replace(options, seed=Seed.DIRECT), guess=good, raise_on_failure=False)
    return dataclasses.replace(
        final, message=f"{final.message}, reached by a {text()}{note}", solve_time_s=spent + final.solve_time_s,
        iterations=iterations + final.iterations,
        solver_stats={**final.solver_stats, "foreshortening_steps": steps, "foreshortening_reached": scale,
                      **({"foreshortening_branch": dataclasses.asdict(branched)} if branched is not None else {})})


@dataclasses.dataclass(frozen=True)
class ForeshorteningBranch:
    """How the pseudo-arclength continuation in λ ended (``solver_stats["foreshortening_branch"]``, as a dict)."""

    kind: str  #: "reached" (λ = 0), "fold" (the extremal turns back) or "stalled" (steps, budget or corrector)
    from_foreshortening: float  #: the λ it started from, where the steps stalled
    foreshortening: float  #: the λ reached: 0, the fold's, or the furthest point's where it stalled
    points: int  #: converged points of the branch, its start included
    steps: int  #: arclength steps tried, failed ones too
    iterations: int  #: the corrector's Newton iterations, summed over the points
    sigma_min: float | None  #: smallest singular value of the Newton matrix at the end (None where it reached 0)
    sigma_min_start: float | None  #: ... and at the start
    time_s: float
    why: str  #: why it ended ("" where it reached 0)


def _follow_to_zero(spec, options, twin, last: Trajectory, scale: float) -> tuple[Trajectory, ForeshorteningBranch]:
    """Where the λ steps stall at ``scale``: pseudo-arclength from ``last`` (the optimum of ``twin`` with its
    foreshortening × ``scale``) towards λ = 0, on the exact path of the model's parameters in λ (a quadratic:
    :class:`~madl.ocp.indirect.branch.HomotopyBranch` with ``p_mid``), so that every point is the model at its λ.

    Returns the guess for the linear links' solve (the branch's point at λ = 0, or its furthest point where it did
    not get there: at a fold the one nearest the turn) and how the branch ended.
    """
    from madl.ocp.indirect.branch import HomotopyBranch, follow_branch

    started = time.perf_counter()
    pay = spec.payload

    def describe(mu: float) -> str:
        return f"λ = {scale * (1.0 - min(mu, 1.0)):.3g}"

    def ended(kind, reached, points, steps, iterations, why, end=None):
        return ForeshorteningBranch(kind, scale, reached, points, steps, iterations,
                                    None if end is None else end.sigma_min, None if end is None else end.sigma_min_start,
                                    time.perf_counter() - started, why)

    try:
        branch = HomotopyBranch(dataclasses.replace(spec, model=twin.with_foreshortening(scale), _cache={}), options,
                                last, twin.with_foreshortening(scale).parameters(pay),
                                twin.with_foreshortening(0.0).parameters(pay), describe=describe, parameter="λ",
                                beyond="with less foreshortening",
                                p_mid=twin.with_foreshortening(0.5 * scale).parameters(pay))
        point, end, branch = follow_branch(branch, 1.0, first_step=FIRST_ARCLENGTH_STEP, max_steps=ARCLENGTH_STEPS,
                                           budget_s=ARCLENGTH_BUDGET_S, started=started)
    except RuntimeError as exc:  # the start not converged on its own mesh, or a singular Newton matrix
        return last, ended("stalled", scale, 0, 0, 0, f"it does not go on ({exc})")
    iterations = sum(p.corrector_iterations for p in branch.points)
    if point is not None:
        return branch.guess_at(point, like=last), ended("reached", 0.0, len(branch.points), len(branch.points) - 1,
                                                         iterations + point.corrector_iterations, "")
    far = max(branch.points, key=lambda p: p.m)
    at = end.payload_kg if end.kind.value == "fold" else far.m
    return (last if far.m <= 0.0 else branch.guess_at(far, like=last),
            ended(end.kind.value, scale * (1.0 - min(at, 1.0)), len(branch.points), end.steps, iterations,
                  end.message, end))
