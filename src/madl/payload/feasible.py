"""The feasible MADL: the largest payload for which *some* trajectory meets the
boundary conditions inside the motor envelopes.

One direct NLP (Hermite–Simpson, :mod:`madl.ocp.direct`) with m_p as a
decision variable, maximised, the envelopes as hard constraints and a small
effort term (``effort_weight``·J) to make the torques unique. The NLP's
m_p is then *polished*: a fixed-payload bounded direct solve at that payload
(minimum effort inside the bounds) gives the reported trajectory, and it is
replayed like every trajectory. This maximum is an upper bound on the touch
payload (whose trajectory is one candidate of this NLP).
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
                         effort_weight: float = 1e-3, guess=None, polish_margin: float = 1e-4) -> PayloadResult:
    """Maximise m_p subject to the dynamics, the boundary conditions and the motor envelopes.

    Parameters
    ----------
    spec
        The problem (its bounds are imposed whatever ``spec.impose_bounds`` says).
    m_max
        Upper limit of the search [kg].
    effort_weight
        Weight of the effort cost against m_p in the NLP.
    polish_margin
        Relative margin below the NLP's m_p for the polishing solve, so that
        the polished trajectory is strictly inside the feasible set.
    guess
        A trajectory to start from (e.g. the touch trajectory, which is inside
        the bounds). With a guess and no IPOPT options of its own in
        ``options``, IPOPT starts warm (:data:`WARM_START_IPOPT`), and the
        mesh is sized for the guess's highest frequency along its path too.
    """
    if spec.bounds is None:
        raise InputError("actuators: the feasible criterion needs motor envelopes ([actuators] stall_torque, slope)")
    if spec.potential_active:
        raise InputError("task.avoidance.method = potential: the feasible criterion maximises the payload, so a cost "
                         "term cannot keep the robot clear; use hard clearance constraints (--avoid constraint)")
    start = time.perf_counter()
    bounded = spec.with_bounds(True)
    opts = options or DirectOptions()
    if guess is not None and not opts.ipopt:
        opts = dataclasses.replace(opts, ipopt=WARM_START_IPOPT)
    nlp = solve_direct(bounded, opts, guess=guess, payload_range=(0.0, m_max), effort_weight=effort_weight,
                       raise_on_failure=False)
    attempts = [Attempt.of(nlp.payload_kg, nlp, SeedRoute.NLP)]
    if nlp.solver_stats.get("return_status") != "Solve_Succeeded":
        return PayloadResult(None, Criterion.FEASIBLE, SearchMethod.NLP, 0.0, attempts, time.perf_counter() - start,
                             PayloadStatus.NLP_FAILED, f"the maximum-payload NLP failed: {nlp.message}", nlp)
    m_found = nlp.payload_kg * (1.0 - polish_margin)
    polished = solve_direct(bounded.with_payload(m_found), opts, guess=nlp, raise_on_failure=False)
    attempts.append(Attempt.of(m_found, polished, SeedRoute.POLISH, continued_from_kg=nlp.payload_kg))
    wall = time.perf_counter() - start
    if not polished.success:
        return PayloadResult(None, Criterion.FEASIBLE, SearchMethod.NLP, nlp.payload_kg * polish_margin, attempts,
                             wall, PayloadStatus.NLP_FAILED, f"the NLP found {nlp.payload_kg:.4g} kg but the polishing "
                             f"solve failed: {polished.message}", polished, nlp_payload_kg=nlp.payload_kg)
    msg = (f"{m_found:.4g} kg (feasible, one NLP; NLP optimum {nlp.payload_kg:.5g} kg): {polished.binding_actuator} "
           f"at {polished.max_torque_ratio:.3f} of its envelope at t = {polished.binding_time_s:.3f} s")
    return PayloadResult(m_found, Criterion.FEASIBLE, SearchMethod.NLP, nlp.payload_kg * polish_margin, attempts,
                         wall, PayloadStatus.BOUND, msg, polished, nlp_payload_kg=nlp.payload_kg)
