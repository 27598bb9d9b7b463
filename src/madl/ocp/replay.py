"""The replay: a solution's torques re-simulated from the start state before it is believed.

A trajectory is only reported after its torques have been replayed through the
forward simulation (CVODES through CasADi, exact Jacobian) from the start state:
the final miss h_replay = ½‖Φ(x_sim(tf))‖² must be <= ε, whatever the solver said.
"""

from __future__ import annotations

import time

import numpy as np

from madl.ocp.result import Replay

__all__ = ["replay", "REPLAY_RTOL", "REPLAY_ATOL"]

REPLAY_RTOL, REPLAY_ATOL = 1e-8, 1e-9  # far below what epsilon = 1e-4 on h resolves


def replay(
    spec, t: np.ndarray, u: np.ndarray, x: np.ndarray | None = None, t_eval: np.ndarray | None = None,
    compile: bool = True, t_between: np.ndarray | None = None,
) -> Replay:
    """Simulate the torques (linear interpolation of ``u`` on ``t``) from spec.x0 with CVODES.

    Parameters
    ----------
    spec
        The problem (model, start state, payload, terminal conditions).
    t : (M,), u : (nu, M)
        The torques to replay.
    x : (nx, K), optional
        The solver's states on ``t_eval`` (default ``t``), for the deviation measure.
    t_between : (J,), optional
        Further times whose replayed states are returned as ``x_between``
        (the same integration, e.g. for the clearance between the solver's points).
    """
    from madl.sim.simulate import Integrator, TorqueTable, simulate

    start = time.perf_counter()
    t_eval = t if t_eval is None else t_eval
    extra = np.zeros(0) if t_between is None else np.asarray(t_between, dtype=float)
    t_all = np.concatenate([t_eval, extra])
    order = np.argsort(t_all, kind="stable")
    # CVODES runs in C (no Python call per step): 11x faster than LSODA on paper case 1, same tolerances
    sim = simulate(spec.model, spec.x0, TorqueTable(t, u), float(t[-1]), payload=spec.payload, t_eval=t_all[order],
                   method=Integrator.CVODES, rtol=REPLAY_RTOL, atol=REPLAY_ATOL, compile=compile,
                   diagnostics=False)
    if not sim.success:
        err = np.full(spec.terminal.n_conditions, np.inf)
        return Replay(h=float("inf"), terminal_error=err, max_state_deviation=float("inf"),
                      time_s=time.perf_counter() - start, x_final=np.full(spec.layout.nx, np.nan))
    xs = np.empty_like(sim.x)
    xs[:, order] = sim.x  # back to the order asked for: t_eval first, then t_between
    x_eval, x_between = xs[:, : t_eval.size], xs[:, t_eval.size :]
    e = spec.terminal_error(x_eval[:, -1])
    dev = float(np.max(np.abs(x_eval - x))) if x is not None else float("nan")
    return Replay(h=0.5 * float(e @ e), terminal_error=e, max_state_deviation=dev, time_s=time.perf_counter() - start,
                  x_final=x_eval[:, -1], x_between=None if t_between is None else x_between)
