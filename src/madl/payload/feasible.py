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
import math
import time

from madl.errors import InputError
from madl.ocp.direct import DirectOptions, solve_direct
from madl.payload.result import Attempt, Criterion, PayloadResult, PayloadStatus, SearchMethod, SeedRoute

__all__ = ["max_feasible_payload", "feasible_by_continuation", "WARM_START_IPOPT"]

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


def _on_bounded_branch(traj) -> bool:
    """The solution is one of the bounded TPBVP (solved with smooth saturation, at the width in its stats)."""
    return traj.solver_stats.get("saturation_width") is not None


def _damped_steps(traj) -> int:
    """Newton steps of the solve that its line search shortened."""
    return sum(st.get("damped_steps", 0) for st in traj.solver_stats.get("stages") or [])


def _widths_failed(traj) -> bool:
    """The solve's unbounded stage converged, and the continuation of the saturation width from it failed."""
    stages = traj.solver_stats.get("stages") or []
    return (any(st["stage"] == "unbounded" and st["status"] == 0 for st in stages)
            and any(st["stage"].startswith("saturation width") and st["status"] != 0 for st in stages))


def _without_slope(attempt: Attempt) -> Attempt:
    """``attempt`` with its trajectory's payload tangent dropped: only the search's current start needs it, and the
    list of attempts kept every one (2.8 MB a trajectory at two modes per link, 0.4 GB over a 143-solve search)."""
    traj = attempt.trajectory
    if traj is None or traj.payload_slope is None:
        return attempt
    return dataclasses.replace(attempt, trajectory=dataclasses.replace(traj, payload_slope=None))


# stretches of the branch a search bridges by pseudo-arclength where natural continuation failed
MAX_BRIDGES = 10

# branch points tried when a probe followed the branch to its end: the heaviest, then each at least e/4 lighter
LANDINGS = 3


def _land_heaviest(branch, m, e, solve_from):
    """The heaviest of ``branch``'s points heavier than ``m`` that a bounded solve from it confirms.

    Tried from the heaviest down, at most LANDINGS points, each at least e/4 lighter than the one before
    (at the fold itself Newton's matrix is singular). ``solve_from(point)`` is the search's solve from a branch
    point, returning its recorded Attempt; returns (the point, its trajectory, points tried), or (None, None, points
    tried) when none converges inside the envelopes and replays."""
    tried, last = 0, math.inf
    for point in sorted(branch.points[1:], key=lambda p: -p.m):
        if tried >= LANDINGS:
            break
        if point.m <= m or point.m > last - 0.25 * e:
            continue
        tried, last = tried + 1, point.m
        attempt = solve_from(point)
        if attempt.allowed:
            return point, attempt.trajectory, tried
    return None, None, tried


# |tau_m| of the unit tangent (scaled) below which a branch point that stops the arclength steps is the fold itself
FOLD_TAU_M = 1e-6


def feasible_by_continuation(spec, options=None, *, m_min: float = 0.5, step: float = 1.0, e: float = 0.1,
                             m_max: float = 200.0, progress=None) -> PayloadResult:
    """The feasible MADL by continuation: bounded minimum-effort solves, heavier and heavier, to where they end.

    Every payload is an indirect solve with the motor envelopes imposed (smooth saturation). Below
    saturation it starts from the last converged one and from that one moved along its branch's tangent
    (:func:`madl.ocp.indirect.branch.tangent_predictor`), first from the one of the two that last converged
    where the other had failed (the plain one at first); from a saturated one only from the prediction, on the
    last one's mesh, refined only when the replay misses. Where a step from an unsaturated one converges
    unbounded and fails in the widths' continuation, that start is solved again on the bounded TPBVP
    (``bounded_always``) and the steps follow its branch (measured: linear links, one mode per link, from
    5.229 kg ``failed_solve`` to the fold at 17.825 kg). Each converged solve is replayed: a trajectory
    that keeps every motor inside its envelope, so its payload is feasible; the reported one is solved
    again on a refined mesh when its own mesh misses the solver's tolerance (route ``polish``). The step
    grows by 1.5 after a success, except after one from a saturated start whose Newton iterations needed
    damping (then it stays), and is halved after a failure; each start's tangent is computed once, for all
    the steps tried from it (capping the step at 0.8 of the last failed one, relaxed by 1.2 per success,
    took 80 solves and 433 s instead of 74 and 469 s, before the steps were made cheaper: no clear gain);
    when it falls below ``e`` the branch is followed by pseudo-arclength
    (:func:`madl.ocp.indirect.branch.probe`) towards the payload that failed. Where the branch gets there,
    a bounded solve from its point (route ``arclength``) continues the search, at most ``MAX_BRIDGES``
    times (measured: linear links, one mode per link, natural continuation fails from 0.625 kg at 0.8125 kg,
    and pseudo-arclength passes it). Where natural continuation fails again right after such a bridge, the
    next probe follows the branch towards its end (or ``m_max``), and a bounded solve from its heaviest point
    (route ``arclength``; then from up to two lighter ones, each e/4 apart) lands it. At a fold that is the
    search's last payload; where the probe stalled on the way (its steps or budget spent), it was a long
    bridge, and natural continuation is tried again from there (measured: nonlinear links, one mode per link,
    damped, β = 1.2e-4 s: the saturated steps failed at 0.1 kg from 19.3 kg on, and ten bridges of 0.1 kg
    had ended at 20.23 kg, a lower bound, after 88 solves and 596 s; now six probes, their steps 1-5 cg and
    then 1-3 g, reach the fold at 21.139 kg, 79 solves, 34 min on cores shared with another search).
    Where it turns back (a fold)
    the family of minimum-effort trajectories ends: at the fold the feasible set of that family shrinks to
    one trajectory, so the fold is a local maximum of the payload, as the NLP's optimum of
    :func:`max_feasible_payload` is. The result is then ``BOUND``, its payload the heaviest converged one
    (the fold's own payload is in the last attempt's ``branch_end``); when the branch stalls instead, it is
    ``FAILED_SOLVE`` (a lower bound).

    Measured on paper case 1, nonlinear links, one mode per link (``benchmarks/bench_speed.py --only
    feasible-1-cont``): 21.423 kg, fold at 21.529 kg located, 46 solves, 142-178 s on a machine whose speed
    varied by 25 %, 0.69 GB; 0.75 of the time of 54 solves with a tangent per step, run in turn (and 74
    solves and 469 s with a plain retry and the cold route after each failed step, and the mesh refined at
    every step). The NLP did not finish in 25 minutes there: it raises m_p by about 0.007 kg per IPOPT
    iteration of 6 s.
    """
    from madl.ocp.indirect import IndirectOptions
    from madl.ocp.indirect.branch import BranchEndKind, TangentPredictors, probe
    from madl.ocp.result import SolveStatus
    from madl.ocp.solve import solve

    if spec.bounds is None:
        raise InputError("actuators: the feasible criterion needs motor envelopes ([actuators] stall_torque, slope)")
    if spec.avoidance is not None and not spec.potential_active:
        raise InputError("task.avoidance.method = constraint: the continuation's solves are indirect and cannot "
                         "impose hard clearance constraints; use the feasible NLP (--feasible-search nlp)")
    for name, value in (("m_min (--m-min)", m_min), ("step (--step)", step), ("e (--accuracy)", e),
                        ("m_max (--m-max)", m_max)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise InputError(f"{name} = {value!r}: must be a finite number > 0 kg")
    if not m_max > m_min:
        raise InputError(f"m_max (--m-max) = {m_max} kg: must be > m_min (--m-min) = {m_min} kg")
    # a failed step is halved at once: the cold route from a saturated guess (unbounded first) never rescued one
    # (and every converged solve brings its own tangent, from the solver's last LU)
    opts = dataclasses.replace(options or IndirectOptions(), saturated_fallback=False, payload_slope=True)
    say = progress or (lambda text: None)
    base = spec.with_bounds(True)
    model = spec.model
    started = time.perf_counter()

    def result(payload, status, message, traj, failed_at=None):
        # the reported trajectory is its recorded attempt's (the same arrays, kept without the tangent)
        traj = next((a.trajectory for a in reversed(attempts) if a.trajectory is not None and a.trajectory.x is traj.x),
                    traj)
        return PayloadResult(payload, Criterion.FEASIBLE, SearchMethod.CONTINUATION, e, attempts,
                             time.perf_counter() - started, status, message, traj, failed_at_kg=failed_at)

    say(f"feasible: bounded solve at {m_min:g} kg")
    traj = solve(base.with_payload(m_min), opts, raise_on_failure=False)
    attempts = [_without_slope(Attempt.of(m_min, traj, SeedRoute.DEFAULT, model=model))]

    def record(attempt: Attempt) -> Attempt:
        """``attempt`` kept in the list without its tangent, and returned with it (it may be the next start)."""
        attempts.append(_without_slope(attempt))
        return attempt

    if not attempts[0].allowed:
        return result(None, PayloadStatus.NONE_ALLOWED, f"the bounded solve at {m_min:g} kg did not converge: "
                      f"{traj.message}", traj, failed_at=m_min)
    unrefined = dataclasses.replace(opts, refine=False)

    def bounded_step(m_new, guess):
        # from a saturated neighbour, on its mesh: refined only when the replay says the mesh is too coarse
        # (measured, case 1, one mode per link: 4-6 refinements a step otherwise, 195 s of solves against 150 s)
        out = solve(base.with_payload(m_new), unrefined, guess=guess, raise_on_failure=False)
        if out.status is SolveStatus.REPLAY_MISS:
            return solve(base.with_payload(m_new), opts, guess=guess, raise_on_failure=False), 2
        return out, 1

    # traj moved to m_new along its tangent (None: no tangent), one Newton matrix per start however many steps fail
    predicted = TangentPredictors(opts)

    m, h, failed_at, end, bridges, polish_note, rebound_at = m_min, step, None, None, 0, "", None
    prefer_prediction = False  # below saturation: the prediction before the plain solution (see the steps)
    bridged_in_vain = False  # the last bridge was not followed by a converged natural step
    followed_from = None  # the payload from which a probe followed the branch to its end
    unlanded = False  # the branch was followed to its end, but no bounded solve from its heaviest points converged
    while m < m_max:
        if h < e:
            # natural continuation failed down to e: follow the branch by pseudo-arclength to the payload that
            # failed; where it gets there, the bounded solve from its point goes on, else the branch ends here.
            # Where natural continuation failed again right after a bridge, it is not a local difficulty: the
            # branch is followed to its end (or to m_max) at once
            to_end = bridged_in_vain
            say(f"feasible: following the branch from {m:.4g} kg by pseudo-arclength"
                + (" to its end" if to_end else ""))
            t0 = time.perf_counter()
            point, end, branch = probe(base.with_payload(m), opts, traj, m_max if to_end else failed_at,
                                       first_step_kg=max(h, 1e-3), max_steps=200, vertical_tau_m=FOLD_TAU_M)

            def solve_from(pt, m_from=m, like=traj, t0=t0):  # a bounded solve from a branch point, recorded
                out = solve(base.with_payload(pt.m), opts, guess=branch.guess_at(pt, like), raise_on_failure=False)
                return record(Attempt.of(pt.m, out, SeedRoute.ARCLENGTH, solve_time_s=time.perf_counter() - t0,
                                         continued_from_kg=m_from, model=model))

            if to_end and point is None and branch is not None:
                # the heaviest points the branch reached, solved (and replayed) as the search's own solves do
                followed_from = m
                landed, out, tried = _land_heaviest(branch, m, e, solve_from)
                if landed is not None:
                    m, traj = landed.m, out
                unlanded = landed is None and tried > 0
                if end.kind is BranchEndKind.FOLD or landed is None or bridges >= MAX_BRIDGES:
                    break
                # the probe stalled (its steps or its budget spent) after some way: a long bridge. Natural
                # continuation gets another chance from where it landed (measured, damped, one mode per link:
                # six probes of 200 steps gained 1.08, 0.34, 0.10, 0.12 and 0.14 kg, their steps 1-5 cg, then
                # 1-3 g, and the sixth located the fold; a rule that stopped at a gain below e would have
                # stopped at the third)
                bridges += 1
                h, end, followed_from = 2 * e, None, None
                continue
            if point is None or bridges >= MAX_BRIDGES:
                break
            bridges += 1
            bridged_in_vain = True
            attempt = solve_from(point)
            if not attempt.allowed:
                failed_at = point.m
                break
            m, traj, h = point.m, attempt.trajectory, 2 * e
            continue
        m_new = min(m + h, m_max)
        t0 = time.perf_counter()
        rebound = False
        saturated_start = _on_bounded_branch(traj)
        if not saturated_start:
            # below saturation two starts, first the one that last converged where the other had failed (at first
            # the plain solution). Measured on case 1: one mode per link (0.5-6.8 kg, steps of 0.5-2.5 kg), the plain
            # one converged 5 times where the prediction had failed, the prediction once where the plain one failed;
            # two modes per link, damped (0.5-6 kg), the plain one never converged (0 of 39), the prediction 24 of 39
            out, n, tried = None, 0, []
            for kind in (("prediction", "plain") if prefer_prediction else ("plain", "prediction")):
                guess = traj if kind == "plain" else predicted(base.with_payload(m), traj, m_new)
                if guess is None:  # (no tangent, a singular Newton matrix)
                    continue
                out, n = solve(base.with_payload(m_new), opts, guess=guess, raise_on_failure=False), n + 1
                tried.append(out)
                if out.success:
                    if n == 2:  # the second start converged where the first had failed: it goes first from now on
                        prefer_prediction = kind == "prediction"
                    break
            rebound = not out.success and any(_widths_failed(o) for o in tried)
        else:
            # from a saturated start only the prediction: the plain solution never converged where the
            # prediction had failed (case 1, one mode per link: 20 of 20, and 0 of 4 from 13 kg with steps of
            # 0.3-1.4 kg that the prediction passed)
            guess = predicted(base.with_payload(m), traj, m_new)
            out, n = bounded_step(m_new, traj if guess is None else guess)  # (no tangent: the plain solution)
        attempt = Attempt.of(m_new, out, SeedRoute.CONTINUATION, n_solves=n, solve_time_s=time.perf_counter() - t0,
                             continued_from_kg=m, model=model)
        record(attempt)
        say(f"feasible: {sum(a.n_solves for a in attempts)} solves; last {m_new:.4g} kg "
            f"({'converged' if attempt.allowed else attempt.status.value})")
        if attempt.allowed:
            # from a saturated start, a step whose Newton iterations needed damping was near the edge of Newton's
            # basin: the next one is no longer (measured, case 1, one mode per link: of 15 steps grown by 1.5
            # after such a step, 12 failed; after a step without damping, 4 of 8)
            grow = 1.0 if saturated_start and _damped_steps(out) > 0 else 1.5
            m, traj, h = m_new, out, h * grow
            bridged_in_vain = False
            continue
        failed_at = m_new
        if rebound and rebound_at != m:  # (only a start below saturation sets rebound)
            rebound_at = m  # once per start
            # the unbounded optimum at m_new leaves an envelope and the widths' continuation fails there (measured:
            # linear links, one mode per link, at 5.40-5.57 kg, just above their touch MADL of 5.26 kg): the start
            # solved again on the bounded TPBVP at its own payload, whose branch the next steps follow smoothly
            # through the payload where the motor starts to saturate; the same step is then tried from it
            say(f"feasible: the {m:.4g} kg solution on the bounded TPBVP")
            t0 = time.perf_counter()
            # at the final width at once: inside the envelopes the unbounded solution is already the bounded one
            # to within the width's effect (from a torque ratio of 0.977, the widths from 0.1 failed)
            out = solve(base.with_payload(m), dataclasses.replace(opts, bounded_always=True,
                                                                  saturation_widths=opts.saturation_widths[-1:]),
                        guess=traj, raise_on_failure=False)
            record(Attempt.of(m, out, SeedRoute.CONTINUATION, solve_time_s=time.perf_counter() - t0,
                              continued_from_kg=m, model=model))
            if attempts[-1].allowed and _on_bounded_branch(out):
                traj = out
                continue
        h *= 0.5
    if end is not None:
        attempts[-1] = dataclasses.replace(attempts[-1], branch_end=end)
    if traj.collocation_residual > opts.tol:
        # the steps' carried meshes can miss the solver's tolerance between their points; the reported trajectory
        # must meet it: solved again with the mesh refined
        say(f"feasible: refining the mesh of the {m:.4g} kg solution")
        t0 = time.perf_counter()
        refined = solve(base.with_payload(m), opts, guess=traj, raise_on_failure=False)
        record(Attempt.of(m, refined, SeedRoute.POLISH, solve_time_s=time.perf_counter() - t0,
                          continued_from_kg=m, model=model))
        if attempts[-1].allowed:
            traj = refined
        else:
            polish_note = (f"; solved again on a refined mesh it ended {refined.status.value} ({refined.message}), "
                           f"so the trajectory is on its own mesh (max residual {traj.collocation_residual:.2g} > "
                           f"tol {opts.tol:g}), replayed with h = {traj.replay.h:.2g}")
    if m >= m_max:
        return result(m, PayloadStatus.M_MAX, f"feasible at m_max = {m_max:g} kg (continuation; the MADL is at least "
                      f"that){polish_note}", traj)
    where = (f"{traj.binding_actuator} at {traj.max_torque_ratio:.3f} of its envelope at t = "
             f"{traj.binding_time_s:.3f} s")
    # the arclength steps can creep up to the turn without passing it: a tangent with no payload component
    # (and a singular Newton matrix) is the fold itself (measured, rigid case 1: tau_m = 3e-9 at 21.8223 kg, where
    # the NLP of max_feasible_payload with effort weight 1e-6, seeded there, finds 21.8206 kg)
    if end is not None and end.kind is BranchEndKind.FOLD and not unlanded:
        return result(m, PayloadStatus.BOUND, f"{m:.4g} kg (feasible, continuation of bounded solves): {where}; "
                      f"the bounded minimum-effort trajectories end at a fold, a local maximum of the payload: "
                      f"{end.message}{polish_note}", traj)
    if followed_from is not None:
        # the branch was followed to its end from followed_from: a stall there (or no landing) leaves a lower bound
        landed = (f"a bounded solve from its heaviest point confirms {m:.4g} kg" if m > followed_from else
                  "no bounded solve from its heaviest points converged and replayed" if unlanded else
                  "it got no further than that")
        if bridges >= MAX_BRIDGES:
            landed += f"; {MAX_BRIDGES} stretches were bridged by pseudo-arclength already"
        return result(m, PayloadStatus.FAILED_SOLVE, f"{m:.4g} kg is feasible ({where}); natural continuation failed "
                      f"again after a bridge, and pseudo-arclength followed the branch from {followed_from:.4g} kg: "
                      f"{end.message}; {landed}. A lower bound of the feasible "
                      f"MADL{polish_note}", traj, failed_at=end.payload_kg)
    why = end.message if end is not None else (f"pseudo-arclength reached {failed_at:.4g} kg, but the bounded solve "
                                               f"from its point failed" if bridges < MAX_BRIDGES else
                                               f"{MAX_BRIDGES} stretches were bridged by pseudo-arclength already")
    return result(m, PayloadStatus.FAILED_SOLVE, f"{m:.4g} kg is feasible ({where}), but the continuation stopped "
                  f"below {failed_at:.4g} kg without a located fold: {why}. A lower bound of the feasible "
                  f"MADL{polish_note}",
                  traj, failed_at=failed_at)
