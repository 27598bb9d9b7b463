"""The feasible MADL: the largest payload for which *some* trajectory meets the
boundary conditions inside the motor envelopes.

One direct NLP (Hermite–Simpson, :mod:`madl.ocp.direct`) of the spec's
:class:`~madl.ocp.problem.MaxPayload` objective: m_p a decision variable,
maximised, the envelopes as hard constraints and a small effort term
(``effort_weight``·J) to make the torques unique. The NLP's m_p is then
*polished*: a fixed-payload bounded direct solve at that payload (minimum
effort inside the bounds) gives the reported trajectory, and it is replayed
like every trajectory. This maximum is an upper bound on the touch payload
(whose trajectory is one candidate of this NLP).

The clamped-mass basis follows the payload, but inside one NLP it is the
basis of the payload the NLP starts from. So when the basis follows the
payload the NLP is solved again, warm-started, with the basis of the payload
it found, until two rounds agree to ``basis_tolerance`` (relative): the
reported maximum is then a maximum of the model whose modes are those of its
own payload, and the polishing solve (exact basis) confirms it.
"""

from __future__ import annotations

import dataclasses
import time

from madl.errors import InputError
from madl.ocp.direct import DirectOptions, solve_direct
from madl.payload.result import Attempt, Criterion, PayloadResult, PayloadStatus, SearchMethod, SeedRoute

__all__ = ["max_feasible_payload", "WARM_START_IPOPT"]

# IPOPT from a good primal guess: start the barrier small and keep the guess's slacks. Measured on paper
# case 1 (nonlinear, 1 mode per link), a bounded direct solve seeded from the indirect optimum took 212
# iterations (406 s) with IPOPT's defaults and 47 with these.
WARM_START_IPOPT = (("mu_init", 1e-4), ("warm_start_init_point", "yes"), ("warm_start_bound_push", 1e-6),
                    ("warm_start_mult_bound_push", 1e-6))


def max_feasible_payload(spec, options: DirectOptions | None = None, *, m_max: float = 200.0,
                         effort_weight: float = 1e-3, guess=None, polish_margin: float = 1e-4,
                         basis_tolerance: float = 1e-4, max_basis_rounds: int = 5) -> PayloadResult:
    """Maximise m_p subject to the dynamics, the boundary conditions and the motor envelopes.

    Parameters
    ----------
    spec
        The problem (its bounds are imposed whatever ``spec.impose_bounds`` says); its payload is where
        the NLP starts (and whose basis the first round uses).
    m_max
        Upper limit of the search [kg].
    effort_weight
        Weight of the effort cost against m_p in the NLP.
    polish_margin
        Relative margin below the NLP's m_p for the polishing solve, so that
        the polished trajectory is strictly inside the feasible set.
    guess
        A trajectory to start from (e.g. the unbounded optimum, :func:`madl.payload.study.feasible_seed`).
        With a guess and no IPOPT options of its own in ``options``, IPOPT starts warm
        (:data:`WARM_START_IPOPT`), and the mesh is sized for the guess's highest frequency along its path too.
    basis_tolerance, max_basis_rounds
        When the basis follows the payload: rounds of the NLP until successive payloads agree to this
        relative tolerance.
    """
    if spec.bounds is None:
        raise InputError("actuators: the feasible criterion needs motor envelopes ([actuators] stall_torque, slope)")
    if spec.potential_active:
        raise InputError("task.avoidance.method = potential: the feasible criterion maximises the payload, so a cost "
                         "term cannot keep the robot clear; use hard clearance constraints (--avoid constraint)")
    start = time.perf_counter()
    problem = spec.maximizing_payload(m_max=m_max, effort_weight=effort_weight)
    opts = options or DirectOptions()
    if guess is not None and not opts.ipopt:
        opts = dataclasses.replace(opts, ipopt=WARM_START_IPOPT)
    rounds = max_basis_rounds if spec.model.params.payload_dependent else 1
    attempts: list[Attempt] = []
    nlp, m_prev = None, None
    for _ in range(rounds):
        nlp = solve_direct(problem, opts, guess=guess, raise_on_failure=False)
        attempts.append(Attempt.of(nlp.payload_kg, nlp, SeedRoute.NLP, continued_from_kg=float(problem.payload[0])))
        if nlp.solver_stats.get("return_status") != "Solve_Succeeded":
            return PayloadResult(None, Criterion.FEASIBLE, SearchMethod.NLP, 0.0, attempts, time.perf_counter() - start,
                                 PayloadStatus.NLP_FAILED, f"the maximum-payload NLP failed: {nlp.message}", nlp)
        m_prev, m_now = float(problem.payload[0]), nlp.payload_kg
        if abs(m_now - m_prev) <= basis_tolerance * max(m_now, 1e-9) or rounds == 1:
            break
        # the modes of the payload found, and the NLP again from its own optimum
        problem, guess = problem.with_payload(m_now), nlp
        if not opts.ipopt:
            opts = dataclasses.replace(opts, ipopt=WARM_START_IPOPT)
    m_found = nlp.payload_kg * (1.0 - polish_margin)
    polished = solve_direct(spec.with_bounds(True).with_payload(m_found), opts, guess=nlp, raise_on_failure=False)
    attempts.append(Attempt.of(m_found, polished, SeedRoute.POLISH, continued_from_kg=nlp.payload_kg))
    wall = time.perf_counter() - start
    basis_note = ""
    if spec.model.params.payload_dependent:
        basis_note = (f"; the mode basis followed the payload in {len([a for a in attempts if a.route is SeedRoute.NLP])} "
                      f"NLP round(s)")
    if not polished.success:
        return PayloadResult(None, Criterion.FEASIBLE, SearchMethod.NLP, nlp.payload_kg * polish_margin, attempts,
                             wall, PayloadStatus.NLP_FAILED, f"the NLP found {nlp.payload_kg:.4g} kg but the polishing "
                             f"solve failed: {polished.message}", polished, nlp_payload_kg=nlp.payload_kg)
    msg = (f"{m_found:.4g} kg (feasible, one NLP; NLP optimum {nlp.payload_kg:.5g} kg): {polished.binding_actuator} "
           f"at {polished.max_torque_ratio:.3f} of its envelope at t = {polished.binding_time_s:.3f} s{basis_note}")
    return PayloadResult(m_found, Criterion.FEASIBLE, SearchMethod.NLP, nlp.payload_kg * polish_margin, attempts,
                         wall, PayloadStatus.BOUND, msg, polished, nlp_payload_kg=nlp.payload_kg)
