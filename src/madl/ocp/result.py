"""What a trajectory solve returns: :class:`Trajectory`, its :class:`Replay` and :class:`SolveStatus`.

Both solvers first produce a :class:`RawSolution` (what the numerics gave);
:func:`madl.ocp.verdict.finish` replays it and judges it into a Trajectory.
Saving and loading are in :mod:`madl.io.trajectory`, generated from the
fields below (``metadata["csv"]`` marks the time series and their column
prefix), so a new field is one edit here.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np

from madl.config.schema import LinkModel
from madl.io.jsonio import jsonable
from madl.ocp.method import Method

__all__ = ["SolveStatus", "Replay", "RawSolution", "Trajectory"]


class SolveStatus(enum.Enum):
    """The verdict on a solve (:func:`madl.ocp.verdict.judge`)."""

    SUCCESS = "success"
    NOT_CONVERGED = "not_converged"  # the solver itself failed
    INFEASIBLE = "infeasible"  # the NLP reports the constraints cannot be met
    REPLAY_MISS = "replay_miss"  # converged, but the replayed torques miss the goal
    COLLISION = "collision"  # converged, but a part of the robot enters an obstacle
    BOUND_VIOLATED = "bound_violated"  # bounds imposed, yet the torques leave the envelope


@dataclass(frozen=True)
class Replay:
    """Forward simulation of a trajectory's torques from the start state.

    Attributes
    ----------
    h
        ½‖Φ(x_sim(tf))‖², the replayed terminal accuracy (eq. 3.7, unit weights); inf when it failed.
    terminal_error : (n_conditions,)
        Φ(x_sim(tf)), named as ``Trajectory.terminal_names``.
    max_state_deviation
        max over the grid of |x_sim − x| (mixed units; a shape check).
    time_s
        Wall time of the replay.
    x_final : (nx,)
        Replayed final state (NaN when the replay failed).
    x_between : (nx, M) or None
        Replayed states at the extra times asked for (``t_between`` of :func:`madl.ocp.replay.replay`;
        not saved).
    """

    h: float
    terminal_error: np.ndarray
    max_state_deviation: float
    time_s: float
    x_final: np.ndarray
    x_between: np.ndarray | None = field(default=None, repr=False, compare=False)


@dataclass(frozen=True)
class RawSolution:
    """A solver's output before the replay and the verdict.

    Attributes
    ----------
    t : (N,)
        Times [s].
    x : (nx, N), u : (nu, N), lam : (nx, N) or None
        States, torques, costates (NaN where the solver produced none).
    converged
        The solver's own success flag.
    failure
        The status to report when ``converged`` is False.
    replay_torques
        (t, u) sampled densely from the solver's own control representation
        (the replay interpolates linearly); None: (t, u).
    """

    method: Method
    scheme: str
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    lam: np.ndarray | None
    cost: float
    collocation_residual: float
    converged: bool
    failure: SolveStatus
    message: str
    iterations: int
    solve_time_s: float
    mesh_intervals: int
    omega_max: float
    solver_stats: dict = field(default_factory=dict)
    replay_torques: tuple[np.ndarray, np.ndarray] | None = None


def _csv(prefix: str, names: str) -> dict:
    """Field metadata of a time series: CSV column ``prefix + name`` for each name in ``Trajectory.<names>``."""
    return {"csv": prefix, "names": names}


@dataclass(frozen=True)
class Trajectory:
    """An optimal (or failed) trajectory. Time is on the last axis.

    Attributes
    ----------
    t : (N,)
        Times [s].
    x : (nx, N)
        States [q; v] (SI, radians).
    u : (nu, N)
        Torques [N·m].
    lam : (nx, N) or None
        Costates (indirect; the direct solver's multiplier estimate).
    lower, upper : (nu, N) or None
        Motor envelopes U± along the path (eq. 3.6) [N·m].
    torque_ratio : (nu, N) or None
        |u + K2·ω|/K1: 1 on a bound.
    payload : (2,)
        [m_p, J_p] solved for [kg, kg·m²].
    basis_payload_kg
        The payload the clamped-mass modes were built for (None: no flexible modes or clamped-free).
    cost, cost_terms
        J and its effort / position / rate (/ obstacle) parts (eq. 3.1), each by the solver's own quadrature.
    terminal_error : (n_conditions,)
        Φ at tf of the solution itself; ``h`` = ½‖Φ‖².
    collocation_residual
        Largest collocation residual the solver reported.
    omega_max, omega_max_path
        Highest rest frequency [rad/s] at start and goal (the mesh was sized
        from it) and along the solution (13 samples; NaN when not converged).
    """

    method: Method
    scheme: str
    link_model: LinkModel
    payload: np.ndarray
    t: np.ndarray = field(metadata=_csv("", "t"))
    x: np.ndarray = field(metadata=_csv("", "x_names"))
    u: np.ndarray = field(metadata=_csv("u_", "u_names"))
    lam: np.ndarray | None = field(metadata=_csv("lam_", "x_names"))
    lower: np.ndarray | None = field(metadata=_csv("lower_", "u_names"))
    upper: np.ndarray | None = field(metadata=_csv("upper_", "u_names"))
    torque_ratio: np.ndarray | None = field(metadata=_csv("ratio_", "u_names"))
    cost: float
    cost_terms: dict
    terminal_error: np.ndarray
    h: float
    collocation_residual: float
    max_torque_ratio: float | None
    binding_actuator: str | None
    binding_time_s: float | None
    bounds_imposed: bool
    status: SolveStatus
    message: str
    iterations: int
    solve_time_s: float
    mesh_intervals: int
    omega_max: float
    omega_max_path: float
    epsilon: float
    x_names: list
    u_names: list
    terminal_names: list
    x_units: list
    basis_payload_kg: float | None = None
    replay: Replay | None = None
    solver_stats: dict = field(default_factory=dict)
    clearance: dict | None = None  # madl.ocp.avoidance.clearance_report, with obstacles
    # dy/dm at the mesh nodes t[0::2] (indirect, IndirectOptions.payload_slope): the payload searches' next
    # prediction; neither saved nor compared
    payload_slope: np.ndarray | None = field(default=None, repr=False, compare=False, metadata={"transient": True})

    @property
    def success(self) -> bool:
        return self.status is SolveStatus.SUCCESS

    @property
    def tf(self) -> float:
        return float(self.t[-1])

    @property
    def payload_kg(self) -> float:
        return float(self.payload[0])

    def summary(self) -> dict:
        """JSON-ready numbers (what ``--json`` prints); a number the solve did not produce is None."""
        rep = self.replay
        err = self.terminal_error
        return jsonable({
            "status": self.status,
            "success": self.success,
            "message": self.message,
            "method": self.method,
            "scheme": self.scheme,
            "link_model": self.link_model,
            "payload_kg": self.payload_kg,
            "payload_inertia_kgm2": float(self.payload[1]),
            "basis_payload_kg": self.basis_payload_kg,
            "tf_s": self.tf,
            "cost": self.cost,
            "cost_terms": {k: float(v) for k, v in self.cost_terms.items()},
            "terminal_residual": float(np.max(np.abs(err))) if err.size else 0.0,
            "h": self.h,
            "epsilon": self.epsilon,
            "replay_h": None if rep is None else rep.h,
            "min_clearance_m": None if self.clearance is None else self.clearance["min_clearance_m"],
            "clearance": self.clearance,
            "replay_terminal_residual": None if rep is None else float(np.max(np.abs(rep.terminal_error))),
            "collocation_residual": self.collocation_residual,
            "max_torque_ratio": self.max_torque_ratio,
            "binding_actuator": self.binding_actuator,
            "binding_time_s": self.binding_time_s,
            "bounds_imposed": self.bounds_imposed,
            "iterations": self.iterations,
            "solve_time_s": self.solve_time_s,
            "mesh_intervals": self.mesh_intervals,
            "mesh_points": int(self.t.size),
            "omega_max_rad_s": self.omega_max,
            "omega_max_path_rad_s": self.omega_max_path,
        })
