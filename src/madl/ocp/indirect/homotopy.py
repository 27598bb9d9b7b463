"""The linear links' optimum reached from the nonlinear links': a homotopy in the foreshortening.

The nonlinear links without their foreshortening are the linear links: scaling the kernels S_jk by λ
(:meth:`madl.model.model.Model.with_foreshortening`) gives, at λ = 0, the linear model's f at every state
(tests/physics/test_foreshortening_limit.py). Where the default seed does not converge for linear links
but does for nonlinear ones (measured on paper case 1, three modes per link, bending damped:
docs/case-studies.md, *Damping*), :data:`Seed.FORESHORTENING <madl.ocp.indirect.solver.Seed>` solves the
nonlinear links from the default seed, continues that optimum in λ from 1 to 0 (the same derivation and
compiled functions throughout: λ is in p), and starts the linear model's own solve from the last one.

Each step is a solve of a real model (the nonlinear links with their foreshortening scaled), judged and
replayed as any other; none is reported as the answer. The steps, and where the route stopped, go into
the final trajectory's message and ``solver_stats["foreshortening_steps"]``.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

from madl.config.schema import LinkModel
from madl.errors import InputError
from madl.ocp.problem import OcpSpec
from madl.ocp.result import SolveStatus, Trajectory

__all__ = ["solve_by_foreshortening", "FIRST_STEP", "MIN_STEP"]

# the steps in λ: halved after a failure, doubled after two successes (at most MAX_STEP). Measured on case 1,
# three modes per link, damped, 0.5 kg (docs/case-studies.md): steps of 0.25 converged from 1 to 0.5, and
# the basin narrows towards λ = 0 (0.125 -> 0 failed, 0.0625 -> 0.031 -> 0 converged)
FIRST_STEP, MAX_STEP, MIN_STEP = 0.25, 0.5, 1.0 / 64

def solve_by_foreshortening(spec: OcpSpec, options, progress: Callable[[str], None] | None = None) -> Trajectory:
    """Solve the linear-links ``spec`` from the nonlinear links' optimum continued to λ = 0 (see the module).

    ``options`` are the :class:`~madl.ocp.indirect.IndirectOptions` of the final solve; each step uses
    them with the default seed. If the nonlinear links' solve fails, so does this one (its message says
    so). If a step fails at the smallest step ``MIN_STEP``, the linear solve starts from the last
    converged λ instead, and the message names that λ.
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
    note = "" if scale == 0.0 else f" (stopped at λ = {scale:g}: a step of {2 * step:g} failed)"
    say("foreshortening homotopy: the linear links from its last solution")
    final = solve_indirect(spec, dataclasses.replace(options, seed=Seed.DIRECT), guess=good, raise_on_failure=False)
    return dataclasses.replace(
        final, message=f"{final.message}, reached by a {text()}{note}", solve_time_s=spent + final.solve_time_s,
        iterations=iterations + final.iterations,
        solver_stats={**final.solver_stats, "foreshortening_steps": steps, "foreshortening_reached": scale})
