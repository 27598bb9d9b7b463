"""The optimal control problem, independent of how it is solved.

Symbols (seed paper, section 3):

=========  ==========================================================  ========
symbol     meaning                                                     eq.
=========  ==========================================================  ========
J          ∫ L dt, L = ½‖q‖²_Wp + ½‖v‖²_Wv + ½‖u‖²_R                   3.1
U±         ±K1 − K2·ω, ω the actuator's own speed (wheel/joint rate)   3.6
h          ½‖Φ(x(tf))‖², Φ the terminal error; h <= ε                  3.7
=========  ==========================================================  ========

X1 and X2 of eq. 3.1 are read as q and the reduced rates v. Eq. 3.7 weights
the terminal error with the cost's Wp, Wv, which makes h identically zero for
minimum effort (Wp = Wv = 0); we weight it with the identity instead, over the
components the task fixes.

The terminal conditions are Φ(x(tf)) = 0 with Φ = [x_j − x_goal,j for the fixed
components j; tip(q) − tip_goal when the goal is an end-effector position].
Free components (the wheel angles unless given; with ``goal.free`` also the
base pose and joint angles) are left to the optimiser.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from madl.config.schema import CostConfig, CostPreset, RobotConfig
from madl.errors import ConfigError, InputError
from madl.model.layout import StateLayout
from madl.model.model import Model
from madl.model.task import point_state, two_link_ik

__all__ = ["CostWeights", "MotorBounds", "Terminal", "MaxPayload", "OcpSpec", "build_spec", "torque_ratio"]


@dataclass(frozen=True)
class CostWeights:
    """Diagonals of Wp (nq,), Wv (nv,) and R (nu,) in eq. 3.1."""

    Wp: np.ndarray
    Wv: np.ndarray
    R: np.ndarray
    preset: str = "custom"

    @classmethod
    def from_config(cls, cost: CostConfig, layout: StateLayout) -> "CostWeights":
        """Preset weights, with any matrix given in ``cost`` replacing the preset's."""
        if cost.preset is CostPreset.MIN_EFFORT:
            Wp, Wv, R = np.zeros(layout.nq), np.zeros(layout.nv), np.ones(layout.nu)
        else:  # MIN_VIBRATION: section 4.2, W_V = diag(0, 0, 1, ..., 1) on the flexural rates
            Wp, Wv, R = np.zeros(layout.nq), np.zeros(layout.nv), np.full(layout.nu, 0.01)
            Wv[layout.v_flex] = 1.0
        out = {}
        for name, default, size, what in (
            ("Wp", Wp, layout.nq, "q"),
            ("Wv", Wv, layout.nv, "v"),
            ("R", R, layout.nu, "u"),
        ):
            given = getattr(cost, name)
            if given is None:
                out[name] = default
            elif isinstance(given, list):
                if len(given) != size:
                    raise ConfigError(
                        f"task.cost.{name} has {len(given)} values: must be {size} (one per entry of {what}) or one number"
                    )
                out[name] = np.asarray(given, dtype=float)
            else:
                out[name] = np.full(size, float(given))
        return cls(out["Wp"], out["Wv"], out["R"], preset=cost.preset.value)


@dataclass(frozen=True)
class MotorBounds:
    """U± = ±K1 − K2·ω per actuator (eq. 3.6), in the order of u."""

    stall_torque: np.ndarray  # K1 [N·m]
    slope: np.ndarray  # K2 [N·m·s/rad]

    def centre(self, omega: np.ndarray) -> np.ndarray:
        """−K2·ω, the middle of the envelope; omega (nu,) or (nu, N)."""
        return -self.slope.reshape(-1, *([1] * (np.ndim(omega) - 1))) * omega

    def lower(self, omega: np.ndarray) -> np.ndarray:
        return self.centre(omega) - self.stall_torque.reshape(-1, *([1] * (np.ndim(omega) - 1)))

    def upper(self, omega: np.ndarray) -> np.ndarray:
        return self.centre(omega) + self.stall_torque.reshape(-1, *([1] * (np.ndim(omega) - 1)))


def torque_ratio(u: np.ndarray, omega: np.ndarray, bounds: MotorBounds) -> np.ndarray:
    """|u + K2·ω| / K1: 0 at the envelope's middle, 1 on either bound, > 1 outside.

    At ω = 0 it is |τ|/K1; in general it is the fraction of the half-width of
    the speed-dependent envelope that the torque uses.
    """
    shape = (-1, *([1] * (np.ndim(u) - 1)))
    return np.abs(u - bounds.centre(omega)) / bounds.stall_torque.reshape(shape)


@dataclass(frozen=True)
class Terminal:
    """Terminal conditions Φ(x(tf)) = 0.

    Attributes
    ----------
    x_goal : (nx,)
        Target state (its free components are only a guess).
    fixed : (nx,) bool
        Components of x fixed at tf.
    tip_goal : (2,) or None
        End-effector target [m] when the goal is an end-effector position.
    """

    x_goal: np.ndarray
    fixed: np.ndarray
    tip_goal: np.ndarray | None = None

    @property
    def n_conditions(self) -> int:
        return int(self.fixed.sum()) + (0 if self.tip_goal is None else 2)


@dataclass(frozen=True)
class MaxPayload:
    """The objective "maximise the payload" (the feasible MADL) in place of minimising J.

    m_p becomes a decision variable in [m_min, m_max] kg, the motor envelopes are constraints, and
    ``effort_weight``·J is added to make the torques unique: minimise −m_p + effort_weight·J.
    Only the direct method solves it (:func:`madl.ocp.direct.solve_direct`).
    """

    m_min: float = 0.0
    m_max: float = 200.0
    effort_weight: float = 1e-3

    def __post_init__(self):
        for name in ("m_min", "m_max", "effort_weight"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value >= 0):
                raise InputError(f"MaxPayload.{name} = {value!r}: must be a finite number >= 0")
        if self.effort_weight == 0:
            # without the effort term the torques are not unique, and the NLP's J is read from its objective
            raise InputError("MaxPayload.effort_weight = 0: must be > 0 (the effort term makes the torques unique)")
        if not self.m_max > self.m_min:
            raise InputError(f"MaxPayload.m_max = {self.m_max} kg: must be > m_min = {self.m_min} kg")


@dataclass(frozen=True)
class OcpSpec:
    """A point-to-point optimal control problem (what, not how).

    Attributes
    ----------
    model
        The robot model.
    x0 : (nx,)
        Initial state (rest).
    terminal
        Terminal conditions.
    tf
        Horizon [s].
    weights
        Cost weights (eq. 3.1).
    bounds
        Motor envelopes (eq. 3.6), or None when the config has no actuators.
    impose_bounds
        Whether the solvers enforce the envelopes (else they only report them).
    payload : (2,)
        [m_p, J_p] [kg, kg·m²].
    epsilon
        Terminal accuracy: h <= epsilon (eq. 3.7).
    avoidance
        Obstacles and the way to avoid them (:mod:`madl.ocp.avoidance`), or None.
    max_payload
        None: minimise J (eq. 3.1) at ``payload``. A :class:`MaxPayload`: maximise the payload instead
        (``payload`` is then the start of the search and J_p stays fixed).
    """

    model: Model
    x0: np.ndarray
    terminal: Terminal
    tf: float
    weights: CostWeights
    bounds: MotorBounds | None
    impose_bounds: bool
    payload: np.ndarray
    epsilon: float = 1e-4
    avoidance: object | None = None  # madl.ocp.avoidance.Avoidance
    max_payload: MaxPayload | None = None
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def layout(self) -> StateLayout:
        return self.model.layout

    @property
    def basis_payload_kg(self) -> float | None:
        """The payload the clamped-mass modes are built for in this problem (None: no such modes)."""
        return self.model.basis_payload_kg(float(self.payload[0]))

    def with_payload(self, payload_mass: float, payload_inertia: float | None = None) -> "OcpSpec":
        """The same problem with another payload."""
        return replace(self, payload=self.model.payload_vector(payload_mass, payload_inertia), _cache={})

    def with_avoidance(self, avoidance) -> "OcpSpec":
        """The same problem with other obstacles or avoidance settings (None: no obstacles).

        Raises ConfigError when an obstacle already touches the robot at the start or at a fixed
        goal pose, or (hard constraints) lies within the margin there.
        """
        if avoidance is not None:
            _check_poses(self, avoidance)
        return replace(self, avoidance=avoidance, _cache={})

    @property
    def potential_active(self) -> bool:
        from madl.ocp.avoidance import AvoidMethod

        return self.avoidance is not None and self.avoidance.method is AvoidMethod.POTENTIAL

    def maximizing_payload(self, m_max: float = 200.0, effort_weight: float = 1e-3, m_min: float = 0.0) -> "OcpSpec":
        """The feasible-MADL problem: maximise m_p in [m_min, m_max] inside the motor envelopes."""
        if self.bounds is None:
            raise InputError("actuators: the feasible criterion needs motor envelopes ([actuators] stall_torque, slope)")
        return replace(self, impose_bounds=True, max_payload=MaxPayload(m_min, m_max, effort_weight), _cache={})

    def minimizing_cost(self) -> "OcpSpec":
        """The same task with the usual objective (minimise J at ``payload``)."""
        return replace(self, max_payload=None, _cache={})

    def with_bounds(self, impose: bool) -> "OcpSpec":
        if impose and self.bounds is None:
            raise ConfigError("actuators: imposing motor bounds needs an [actuators] section (stall_torque, slope)")
        return replace(self, impose_bounds=impose, _cache={})

    # ----------------------------------------------------------- symbolic
    @property
    def p(self) -> np.ndarray:
        """The model's parameter vector for this problem's payload (the mode basis built for it)."""
        if "p" not in self._cache:
            self._cache["p"] = self.model.parameters(self.payload)
        return self._cache["p"]

    def running_cost_sx(self, x: ca.SX, u: ca.SX, p) -> ca.SX:
        """L(x, u) of eq. 3.1 (symbolic; p, the model's parameters, enters the obstacle potential)."""
        lay, w = self.layout, self.weights
        q, v = x[: lay.nq], x[lay.nq :]
        cost = 0.5 * (ca.dot(ca.DM(w.Wp) * q, q) + ca.dot(ca.DM(w.Wv) * v, v) + ca.dot(ca.DM(w.R) * u, u))
        if self.potential_active:
            from madl.ocp.avoidance import potential_sx

            cost = cost + potential_sx(self.model, self.avoidance, q, p)  # eq. 3.11
        return cost

    def omega_sx(self, x: ca.SX) -> ca.SX:
        lay = self.layout
        return x[lay.x_actuated_speeds]

    def terminal_error_sx(self, x: ca.SX, p) -> ca.SX:
        """Φ(x) (symbolic), zero at the goal; p (the model's parameters) enters an end-effector goal."""
        T = self.terminal
        idx = np.flatnonzero(T.fixed)
        parts = [x[[int(i) for i in idx]] - ca.DM(T.x_goal[idx])]
        if T.tip_goal is not None:
            parts.append(self.model.functions.tip(x[: self.layout.nq], p) - ca.DM(T.tip_goal))
        return ca.vertcat(*parts)

    def terminal_names(self) -> list[str]:
        names = [self.layout.x_names[i] for i in np.flatnonzero(self.terminal.fixed)]
        if self.terminal.tip_goal is not None:
            names += ["tip_x", "tip_y"]
        return names

    def functions(self) -> dict[str, ca.Function]:
        """Cached CasADi Functions: L(x, u, p), Phi(x, p), dPhi/dx(x, p) (p: the model's parameters)."""
        if "running_cost" not in self._cache:
            lay = self.layout
            x, u = ca.SX.sym("x", lay.nx), ca.SX.sym("u", lay.nu)
            p = ca.SX.sym("p", self.model.parameter_layout.n_p)
            phi = self.terminal_error_sx(x, p)
            self._cache["running_cost"] = ca.Function("running_cost", [x, u, p], [self.running_cost_sx(x, u, p)])
            self._cache["Phi"] = ca.Function("terminal_error", [x, p], [phi])
            self._cache["dPhi"] = ca.Function("terminal_jacobian", [x, p], [ca.jacobian(phi, x)])
        return self._cache

    # ------------------------------------------------------------ numeric
    def terminal_error(self, x_final: np.ndarray) -> np.ndarray:
        """Φ(x_final) (n_conditions,)."""
        return np.array(self.functions()["Phi"](np.asarray(x_final, dtype=float), self.p)).ravel()

    def accuracy(self, x_final: np.ndarray) -> float:
        """h = ½‖Φ(x_final)‖² (eq. 3.7 with unit weights)."""
        e = self.terminal_error(x_final)
        return 0.5 * float(e @ e)

    def running_cost(self, x: np.ndarray, u: np.ndarray) -> dict[str, np.ndarray]:
        """Integrand split into its terms (effort, position, rate), each (N,)."""
        lay, w = self.layout, self.weights
        q, v = x[: lay.nq], x[lay.nq :]
        terms = {
            "effort": 0.5 * np.einsum("i,in->n", w.R, u * u),
            "position": 0.5 * np.einsum("i,in->n", w.Wp, q * q),
            "rate": 0.5 * np.einsum("i,in->n", w.Wv, v * v),
        }
        if self.potential_active:
            if "U_obs" not in self._cache:
                from madl.ocp.avoidance import potential_sx

                qs = ca.SX.sym("q", lay.nq)
                ps = ca.SX.sym("p", self.model.parameter_layout.n_p)
                self._cache["U_obs"] = ca.Function("obstacle_potential", [qs, ps],
                                                   [potential_sx(self.model, self.avoidance, qs, ps)])
            n = q.shape[1]
            terms["obstacle"] = np.array(self._cache["U_obs"].map(n)(q, np.repeat(self.p[:, None], n, axis=1))).ravel()
        return terms


def _goal_guess_free(model: Model, cfg: RobotConfig, x_start: np.ndarray) -> np.ndarray:
    """A guess of the final state for a free goal: the start's base shifted with the tip."""
    lay = model.layout
    goal = cfg.task.goal
    q = x_start[: lay.nq].copy()
    q[lay.q_flex] = 0.0
    tip_start = model.tip(x_start[: lay.nq])  # at the configured payload: only a guess
    target = np.asarray(goal.end_effector, dtype=float)
    lengths = tuple(link.length for link in model.params.links)
    if lay.fixed_base:
        root, heading = (0.0, 0.0), 0.0
    elif goal.base is not None:
        q[0], q[1], q[2] = goal.base.x, goal.base.y, goal.base.heading
        root, heading = (goal.base.x, goal.base.y), goal.base.heading
    else:
        q[0:2] += target - tip_start
        root, heading = (q[0], q[1]), q[2]
    q[lay.q_joints] = two_link_ik(tuple(target), root, heading, lengths, goal.elbow, "task.goal.end_effector")
    return np.concatenate([q, np.zeros(lay.nv)])


def build_spec(
    model: Model,
    *,
    payload_mass: float | None = None,
    impose_bounds: bool = True,
    config: RobotConfig | None = None,
) -> OcpSpec:
    """The optimal control problem of the model's configured task.

    Parameters
    ----------
    model
        Built from a config with a [task] section.
    payload_mass
        [kg]; the configured payload when None.
    impose_bounds
        Enforce the motor envelopes (needs [actuators]).
    config
        Overrides ``model.config``.
    """
    cfg = config if config is not None else model.config
    if cfg is None or cfg.task is None:
        raise ConfigError("task: this configuration has no [task] section (tf, start, goal)")
    lay = model.layout
    goal_cfg = cfg.task.goal
    x0 = point_state(model, cfg.task.start, "start").x(lay.nv)
    if goal_cfg.free:
        x_goal = _goal_guess_free(model, cfg, x0)
        fixed = np.zeros(lay.nx, dtype=bool)
        fixed[lay.q_flex] = True
        fixed[lay.nq :] = True
        if goal_cfg.wheels is not None:
            x_goal[lay.q_wheels] = goal_cfg.wheels
            fixed[lay.q_wheels] = True
        terminal = Terminal(x_goal=x_goal, fixed=fixed, tip_goal=np.asarray(goal_cfg.end_effector, dtype=float))
    else:
        goal = point_state(model, goal_cfg, "goal")
        x_goal = goal.x(lay.nv)
        fixed = np.ones(lay.nx, dtype=bool)
        if not goal.wheels_given and not lay.fixed_base:
            fixed[lay.q_wheels] = False
            x_goal[lay.q_wheels] = _wheel_guess(model, x0, x_goal)  # free: only a guess
        terminal = Terminal(x_goal=x_goal, fixed=fixed)
    bounds = None
    if cfg.actuators is not None:
        bounds = MotorBounds(np.asarray(cfg.actuators.stall_torque, float), np.asarray(cfg.actuators.slopes, float))
    if impose_bounds and bounds is None:
        impose_bounds = False
    spec = OcpSpec(
        model=model,
        x0=x0,
        terminal=terminal,
        tf=float(cfg.task.tf),
        weights=CostWeights.from_config(cfg.task.cost, lay),
        bounds=bounds,
        impose_bounds=impose_bounds,
        payload=model.payload_vector(payload_mass),
        epsilon=float(cfg.task.epsilon),
    )
    if not np.all(np.isfinite(spec.x0)) or not np.all(np.isfinite(spec.terminal.x_goal)):
        raise InputError("task: start or goal state is not finite")
    from madl.ocp.avoidance import Avoidance

    return spec.with_avoidance(Avoidance.from_config(cfg))


def _check_poses(spec: "OcpSpec", av) -> None:
    """Refuse obstacles that already touch the robot at the start or at a fixed goal pose (or within the margin)."""
    from madl.ocp.avoidance import AvoidMethod, clearance_report

    poses = [("start", spec.x0)]
    if spec.terminal.tip_goal is None:  # a free goal's pose is only a guess: only its tip is fixed
        poses.append(("goal", spec.terminal.x_goal))
    for which, x in poses:
        rep = clearance_report(spec.model, av, np.zeros(1), x[:, None], spec.payload)
        part = rep["part"]
        k = rep["parts"][part]["obstacle"]
        o = av.obstacles[k]
        if rep["min_clearance_m"] <= 0.0:
            raise ConfigError(
                f"obstacles[{k}] (centre {tuple(o.centre)} m, radius {o.radius} m) overlaps the robot's {part} "
                f"at the task's {which} pose (clearance {rep['min_clearance_m']:.3g} m): move or shrink it"
            )
        if av.method is AvoidMethod.CONSTRAINT and rep["min_clearance_m"] < av.margin:
            raise ConfigError(
                f"task.avoidance.margin = {av.margin} m: the {which} pose is only {rep['min_clearance_m']:.3g} m "
                f"from obstacles[{k}] ({part}); the margin must be below that"
            )


def _wheel_guess(model: Model, x0: np.ndarray, x_goal: np.ndarray) -> np.ndarray:
    """Wheel angles after driving straight then turning (only a guess for free wheels)."""
    p = model.params.base
    dist = float(np.hypot(x_goal[0] - x0[0], x_goal[1] - x0[1]))
    dphi = float(x_goal[2] - x0[2])
    r, b = p.wheel_radius, p.half_track
    return x0[3:5] + np.array([dist + b * dphi, dist - b * dphi]) / r
