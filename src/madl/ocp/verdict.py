"""From a solver's raw output to a judged :class:`~madl.ocp.result.Trajectory`.

:func:`judge` is the rule that decides a solve's status, alone and testable:

1. the solver did not converge: its own failure (``not_converged``, ``infeasible``);
2. the replayed torques miss the goal: ``replay_miss`` (h_replay > ε, or the replay failed);
3. a part of the robot enters an obstacle (on the grid or, replayed, between its points): ``collision``;
4. the bounds were imposed but a torque leaves its envelope by more than 0.1 %: ``bound_violated``;
5. otherwise ``success``.

:func:`finish` computes what the rule needs (the replay, the clearance, the
torque ratios, the cost terms) and assembles the Trajectory.
"""

from __future__ import annotations

import numpy as np

from madl.ocp.replay import replay
from madl.ocp.result import RawSolution, Replay, SolveStatus, Trajectory

__all__ = ["judge", "finish", "BOUND_SLACK"]

# the smooth saturation ends at width 1e-3·K1, so a bounded indirect torque may exceed its bound by
# s·ln 2 = 0.07 % of K1; IPOPT meets its bounds to its tolerance. Above 0.1 % the bound is not kept.
BOUND_SLACK = 1e-3


def judge(*, converged: bool, failure: SolveStatus, epsilon: float, replay_h: float | None, collides: bool,
          bounds_imposed: bool, max_ratio: float | None) -> SolveStatus:
    """The status of a solve from the facts about it (see the module docstring for the order).

    Parameters
    ----------
    converged
        The solver's own success flag.
    failure
        What to report when it did not converge.
    epsilon
        Terminal accuracy ε of h = ½‖Φ‖².
    replay_h
        Replayed h (inf when the replay failed); None when no replay was asked for.
    collides
        Some part's clearance is negative.
    bounds_imposed, max_ratio
        Whether the envelopes were constraints, and the largest torque ratio.
    """
    if not converged:
        return failure
    if replay_h is not None and not replay_h <= epsilon:
        return SolveStatus.REPLAY_MISS
    if collides:
        return SolveStatus.COLLISION
    if bounds_imposed and max_ratio is not None and max_ratio > 1.0 + BOUND_SLACK:
        return SolveStatus.BOUND_VIOLATED
    return SolveStatus.SUCCESS


def _binding(spec, t, x, u):
    """Envelopes, torque ratios, the largest ratio and where it is (NaN-safe; None without actuators)."""
    if spec.bounds is None:
        return None, None, None, None, None, None
    from madl.ocp.problem import torque_ratio

    layout = spec.layout
    omega = x[layout.x_actuated_speeds]
    ratio = torque_ratio(u, omega, spec.bounds)
    if not np.any(np.isfinite(ratio)):
        return spec.bounds.lower(omega), spec.bounds.upper(omega), ratio, None, None, None
    i, k = np.unravel_index(int(np.nanargmax(ratio)), ratio.shape)
    return (spec.bounds.lower(omega), spec.bounds.upper(omega), ratio, float(ratio[i, k]), layout.u_names[i],
            float(t[k]))


def _clearance(spec, t, x, rep: Replay | None) -> dict:
    """Each part's smallest clearance on the solver's grid and, between its points, on the replayed motion."""
    from madl.ocp.avoidance import clearance_report

    on_grid = clearance_report(spec.model, spec.avoidance, t, x, spec.payload)
    if rep is None or rep.x_between is None or not np.all(np.isfinite(rep.x_between)):
        why = "not checked (no replay)" if rep is None else "not checked: the replay failed"
        return {**on_grid, "between_points": why, "min_clearance_on_grid_m": on_grid["min_clearance_m"]}
    t_mid = 0.5 * (t[:-1] + t[1:])
    between = clearance_report(spec.model, spec.avoidance, t_mid, rep.x_between, spec.payload)
    worst = between if between["min_clearance_m"] < on_grid["min_clearance_m"] else on_grid
    parts = {name: min(on_grid["parts"][name], between["parts"][name], key=lambda r: r["min_clearance_m"])
             for name in on_grid["parts"]}
    return {**worst, "parts": parts, "between_points": "checked on the replayed motion at interval midpoints",
            "min_clearance_on_grid_m": on_grid["min_clearance_m"], "min_clearance_between_m": between["min_clearance_m"]}


def _reason(status: SolveStatus, spec, rep: Replay | None, clearance: dict | None, ratio_at: tuple) -> str:
    """Why a converged solve was not believed (empty for success and for the solver's own failures)."""
    if status is SolveStatus.REPLAY_MISS:
        if not np.isfinite(rep.h):
            text = "but the replay of its torques failed"
        else:
            worst = int(np.argmax(np.abs(rep.terminal_error)))
            text = (f"but the replayed torques miss the goal: h = {rep.h:.3g} > epsilon = {spec.epsilon:g} "
                    f"(worst {spec.terminal_names()[worst]} off by {rep.terminal_error[worst]:.3g})")
        if clearance is not None and clearance["collides"]:
            text += f"; it also enters obstacles[{clearance['parts'][clearance['part']]['obstacle']}]"
        return text
    if status is SolveStatus.COLLISION:
        c = clearance
        return (f"but the robot's {c['part']} enters obstacles[{c['parts'][c['part']]['obstacle']}] "
                f"(clearance {c['min_clearance_m']:.3g} m at t = {c['time_s']:.3f} s)")
    if status is SolveStatus.BOUND_VIOLATED:
        rmax, actuator, t_bind = ratio_at
        return f"but {actuator} uses {rmax:.4f} of its envelope at t = {t_bind:.3f} s"
    return ""


def finish(spec, raw: RawSolution, *, do_replay: bool = True, compile: bool = True) -> Trajectory:
    """Replay ``raw``, measure what :func:`judge` needs, and assemble the judged Trajectory.

    Arrays the solver left non-finite stay NaN (a failed solve is not dressed up as zeros).
    """
    x, u, t = raw.x, raw.u, raw.t
    converged, message = raw.converged, raw.message
    failure = raw.failure
    for name, arr in (("x", x), ("u", u)):
        if not np.all(np.isfinite(arr)):
            if converged:
                converged, failure = False, SolveStatus.NOT_CONVERGED
            message = f"{message}; the solution contains NaN/Inf in {name}"
    from madl.ocp.mesh import highest_frequency

    omega_path = float("nan")
    if converged:
        samples = np.linspace(0, t.size - 1, 13).astype(int)
        omega_path = highest_frequency(spec.model, [x[:, k] for k in samples], spec.payload)
    weights = raw.solver_stats.get("quadrature_weights")
    terms_t = spec.running_cost(x, u)
    if weights is not None and np.size(weights) == t.size:
        terms = {k: float(np.dot(weights, v)) for k, v in terms_t.items()}  # the solver's own quadrature
    else:
        terms = {k: float(np.trapezoid(v, t)) for k, v in terms_t.items()}
    e = spec.terminal_error(x[:, -1]) if np.all(np.isfinite(x[:, -1])) else np.full(spec.terminal.n_conditions, np.nan)
    lower, upper, ratio, rmax, actuator, t_bind = _binding(spec, t, x, u)
    rep = None
    if do_replay and converged:
        tr, ur = raw.replay_torques if raw.replay_torques is not None else (t, u)
        t_between = 0.5 * (t[:-1] + t[1:]) if spec.avoidance is not None else None  # the clearance between points
        rep = replay(spec, tr, ur, x, t_eval=t, compile=compile, t_between=t_between)
    clearance = _clearance(spec, t, x, rep) if spec.avoidance is not None and converged else None
    status = judge(converged=converged, failure=failure, epsilon=spec.epsilon, replay_h=None if rep is None else rep.h,
                   collides=bool(clearance is not None and clearance["collides"]), bounds_imposed=spec.impose_bounds,
                   max_ratio=rmax)
    reason = _reason(status, spec, rep, clearance, (rmax, actuator, t_bind))
    if reason:
        message = f"{message}; {reason}"
    stats = {k: v for k, v in raw.solver_stats.items() if k != "quadrature_weights"}
    layout = spec.layout
    return Trajectory(
        method=raw.method,
        scheme=raw.scheme,
        link_model=spec.model.link_model,
        payload=np.asarray(spec.payload[:2], float).copy(),
        t=t,
        x=x,
        u=u,
        lam=raw.lam,
        lower=lower,
        upper=upper,
        torque_ratio=ratio,
        cost=float(raw.cost),
        cost_terms=terms,
        terminal_error=e,
        h=0.5 * float(e @ e),
        collocation_residual=float(raw.collocation_residual),
        max_torque_ratio=rmax,
        binding_actuator=actuator,
        binding_time_s=t_bind,
        bounds_imposed=spec.impose_bounds,
        status=status,
        message=message,
        iterations=int(raw.iterations),
        solve_time_s=float(raw.solve_time_s),
        mesh_intervals=int(raw.mesh_intervals),
        omega_max=float(raw.omega_max),
        omega_max_path=float(omega_path),
        epsilon=spec.epsilon,
        x_names=list(layout.x_names),
        x_units=list(layout.q_units()) + list(layout.v_units()),
        u_names=list(layout.u_names),
        terminal_names=spec.terminal_names(),
        basis_payload_kg=spec.basis_payload_kg,
        replay=rep,
        solver_stats={**stats, "avoidance": None if spec.avoidance is None else repr(spec.avoidance)},
        clearance=clearance,
    )
