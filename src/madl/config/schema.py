"""Pydantic schema of a madl configuration file (robot + task).

All models are frozen and reject unknown keys. Values are SI; angles are
radians except in keys that end in ``_deg``. Each physical field carries its
unit in ``json_schema_extra`` so that error messages can print it.

No physics lives here: :mod:`madl.model.params` turns a validated config into
the numeric parameters of the model.
"""

from __future__ import annotations

import enum
import math
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

__all__ = [
    "LinkModel",
    "ModeBasisKind",
    "AvoidMethod",
    "PotentialKind",
    "BaseShape",
    "ElbowBranch",
    "StrictModel",
    "MAX_COORDINATE_M",
    "BaseConfig",
    "LinkConfig",
    "ArmConfig",
    "PayloadConfig",
    "ObstacleConfig",
    "AvoidanceConfig",
    "ActuatorConfig",
    "PoseConfig",
    "TaskPointConfig",
    "CostPreset",
    "CostConfig",
    "TaskConfig",
    "RobotConfig",
]


class LinkModel(enum.Enum):
    """How the links deform: not at all, linearly, or with foreshortening (eq. 2.2–2.4)."""

    RIGID = "rigid"
    LINEAR = "linear"
    NONLINEAR = "nonlinear"


class ModeBasisKind(enum.Enum):
    """Boundary condition at the tip used to generate a link's assumed modes."""

    CLAMPED_FREE = "clamped_free"
    CLAMPED_MASS = "clamped_mass"  # clamped at the joint, carrying everything outboard as a tip mass


class AvoidMethod(enum.Enum):
    """How the solvers keep clear of the obstacles (seed paper, section 3.2)."""

    POTENTIAL = "potential"  # a repulsive potential in the running cost (eq. 3.11), both solvers
    CONSTRAINT = "constraint"  # clearance >= margin at every collocation point (direct solver)


class PotentialKind(enum.Enum):
    SMOOTH = "smooth"  # ½ηρ0(1/ρ − 1/ρ0)³: C² at ρ0
    KHATIB = "khatib"  # ½η(1/ρ − 1/ρ0)²: eq. 3.11, C¹ at ρ0


class BaseShape(enum.Enum):
    """What of the base must keep clear of the obstacles."""

    FOOTPRINT = "footprint"  # its rectangle
    CENTRE = "centre"  # its centre point only (eq. 3.9 as printed)


class ElbowBranch(enum.Enum):
    """Sign of the last joint angle chosen by two-link inverse kinematics."""

    POSITIVE = "positive"
    NEGATIVE = "negative"


def _q(unit: str, default=..., **constraints):
    """A field with a unit (shown in error messages) and numeric constraints."""
    return Field(default, json_schema_extra={"unit": unit}, **constraints)


Finite = Annotated[float, Field(allow_inf_nan=False)]

# Positions in the plane (poses, end-effector targets, obstacles) lie within ±MAX_COORDINATE_M: a workspace of
# a thousand kilometres is far beyond a mobile manipulator, and squares of larger numbers overflow the
# clearance and cost computations (1e300 m became "NaN positions").
MAX_COORDINATE_M = 1e6
Coordinate = Annotated[float, Field(allow_inf_nan=False, ge=-MAX_COORDINATE_M, le=MAX_COORDINATE_M)]


class StrictModel(BaseModel):
    """Frozen, no unknown keys, no NaN/Inf, strict types.

    Strict: a number must be a number (``"0.1"`` and ``true`` are refused), an
    integer a whole number (``modes = 2.0`` and ``modes = true`` are refused),
    a flag true or false (``1`` and ``"yes"`` are refused). Only the choices
    (enums) are read from their string values.
    """

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False, use_enum_values=False, strict=True)


class BaseConfig(StrictModel):
    """Differential-drive base (eq. 2.7–2.11), or a fixed pedestal."""

    fixed: bool = Field(False, description="arm on a fixed pedestal at the origin, heading +x")
    wheel_radius: float | None = _q("m", None, gt=0, description="r, radius of the driving wheels")
    half_track: float | None = _q("m", None, gt=0, description="b, half the distance between the wheels")
    mount_offset: float | None = _q(
        "m", None, description="d, offset of the arm's mounting point F ahead of the wheel-axle midpoint"
    )
    mass: float | None = _q("kg", None, gt=0, description="base mass (wheels included)")
    yaw_inertia: float | None = _q("kg·m²", None, gt=0, description="base inertia about the vertical axis through its mass centre")
    com_offset: float | None = _q(
        "m", None, description="mass centre ahead of the wheel-axle midpoint; omitted: at F (= mount_offset)"
    )
    wheel_inertia: float = _q("kg·m²", 0.0, ge=0, description="spin inertia of each driving wheel")
    length: float = _q("m", 0.4, gt=0, description="body length along the heading (drawing, clearance)")
    width: float = _q("m", 0.3, gt=0, description="body width (drawing, clearance)")

    @model_validator(mode="after")
    def _mobile_needs_geometry(self):
        if not self.fixed:
            missing = [
                name
                for name in ("wheel_radius", "half_track", "mount_offset", "mass", "yaw_inertia")
                if getattr(self, name) is None
            ]
            if missing:
                raise ValueError(
                    "a mobile base (fixed = false) needs " + ", ".join(missing)
                )
        return self


class LinkConfig(StrictModel):
    """One uniform Euler–Bernoulli link."""

    length: float = _q("m", gt=0)
    mass: float = _q("kg", gt=0)
    EI: float | None = _q("N·m²", None, gt=0, description="flexural rigidity; or give E and I")
    E: float | None = _q("Pa", None, gt=0, description="Young's modulus (with I)")
    I: float | None = _q("m⁴", None, gt=0, description="area moment of the cross-section (with E)")
    modes: int = _q("", ge=0, le=10, description="number of assumed modes (0 = rigid link)")
    hub_mass: float = _q("kg", 0.0, ge=0, description="hub/motor mass at this link's joint")
    hub_inertia: float = _q("kg·m²", 0.0, ge=0, description="hub/rotor inertia turning with this link")
    damping_ratio: float | list[Finite] = _q(
        "", 0.0, description="modal damping ratio, one value or one per mode (default 0, as in the paper)"
    )
    kelvin_voigt: float = _q(
        "s", 0.0, ge=0, allow_inf_nan=False,
        description=("Kelvin–Voigt bending damping β: bending moment EI·(κ + β·κ̇), a damping ratio β·ω/2 at every "
                     "frequency ω of the robot at rest, whatever the modes (default 0, as in the paper)"),
    )

    @field_validator("damping_ratio")
    @classmethod
    def _damping_nonnegative(cls, value):
        values = value if isinstance(value, list) else [value]
        for z in values:
            if not (0.0 <= z < 1.0) or not math.isfinite(z):
                raise ValueError(f"each damping ratio must be in [0, 1), got {z}")
        return value

    @model_validator(mode="after")
    def _rigidity_given_once(self):
        has_ei = self.EI is not None
        has_ei_parts = self.E is not None or self.I is not None
        if has_ei and has_ei_parts:
            raise ValueError("give either EI or both E and I, not both")
        if not has_ei and (self.E is None or self.I is None):
            raise ValueError("flexural rigidity missing: give EI (N·m²) or both E (Pa) and I (m⁴)")
        if isinstance(self.damping_ratio, list) and len(self.damping_ratio) != self.modes:
            raise ValueError(
                f"damping_ratio has {len(self.damping_ratio)} values for {self.modes} modes"
            )
        return self

    @property
    def flexural_rigidity(self) -> float:
        """EI [N·m²]."""
        return float(self.EI) if self.EI is not None else float(self.E) * float(self.I)

    @property
    def damping_ratios(self) -> tuple[float, ...]:
        """One damping ratio per mode."""
        if isinstance(self.damping_ratio, list):
            return tuple(float(z) for z in self.damping_ratio)
        return (float(self.damping_ratio),) * self.modes


class ArmConfig(StrictModel):
    """Planar serial arm of N >= 1 links."""

    links: list[LinkConfig] = Field(min_length=1, max_length=6)
    mode_basis: ModeBasisKind = Field(
        ModeBasisKind.CLAMPED_MASS, strict=False,
        description="clamped_free, or clamped_mass: clamped at the joint carrying everything outboard",
    )
    basis_payload: float | None = _q(
        "kg", None, ge=0, allow_inf_nan=False,
        description=("clamped-mass basis only: build the modes for this payload and keep them whatever payload is "
                     "solved; omitted (the default): the modes follow the payload being solved"),
    )


class PayloadConfig(StrictModel):
    """Payload at the tip of the last link."""

    mass: float = _q("kg", 0.0, ge=0)
    inertia: float = _q("kg·m²", 0.0, ge=0, description="rotary inertia about the tip")


class ActuatorConfig(StrictModel):
    """DC-motor speed–torque envelopes U± = ±K1 − K2·ω (eq. 3.6), ordered as u.

    ``u`` is ordered wheels (right, left) then joints 1..N on a mobile base,
    joints only on a fixed base.
    """

    stall_torque: list[Finite] = _q("N·m", description="K1, one per actuator")
    slope: list[Finite] | None = _q("N·m·s/rad", None, description="K2 = tau_s / omega_m, one per actuator")
    no_load_speed: list[Finite] | None = _q("rad/s", None, description="omega_m, one per actuator")

    @model_validator(mode="after")
    def _one_slope_source(self):
        if (self.slope is None) == (self.no_load_speed is None):
            raise ValueError("give exactly one of slope (K2, N·m·s/rad) and no_load_speed (rad/s)")
        for k, value in enumerate(self.stall_torque):
            if value <= 0:
                raise ValueError(f"stall_torque[{k}] = {value} N·m: must be > 0")
        other = self.slope if self.slope is not None else self.no_load_speed
        name = "slope" if self.slope is not None else "no_load_speed"
        unit = "N·m·s/rad" if self.slope is not None else "rad/s"
        if len(other) != len(self.stall_torque):
            raise ValueError(
                f"{name} has {len(other)} values, stall_torque has {len(self.stall_torque)}"
            )
        for k, value in enumerate(other):
            if name == "slope" and value < 0:
                raise ValueError(f"slope[{k}] = {value} {unit}: must be >= 0")
            if name == "no_load_speed" and value <= 0:
                raise ValueError(f"no_load_speed[{k}] = {value} {unit}: must be > 0")
        return self

    @property
    def slopes(self) -> tuple[float, ...]:
        """K2 [N·m·s/rad], one per actuator."""
        if self.slope is not None:
            return tuple(float(s) for s in self.slope)
        return tuple(float(t) / float(w) for t, w in zip(self.stall_torque, self.no_load_speed))


class PoseConfig(StrictModel):
    """Planar pose of the mounting point F and the base heading."""

    x: float = _q("m", ge=-MAX_COORDINATE_M, le=MAX_COORDINATE_M)
    y: float = _q("m", ge=-MAX_COORDINATE_M, le=MAX_COORDINATE_M)
    phi_deg: float | None = _q("deg", None)
    phi: float | None = _q("rad", None)

    @model_validator(mode="after")
    def _one_heading(self):
        if (self.phi is None) == (self.phi_deg is None):
            raise ValueError("give exactly one of phi (rad) and phi_deg (deg)")
        return self

    @property
    def heading(self) -> float:
        """phi [rad]."""
        return float(self.phi) if self.phi is not None else math.radians(float(self.phi_deg))


class TaskPointConfig(StrictModel):
    """Start or goal of a point-to-point task (rest).

    The arm is given by its joint angles, or by an end-effector position that
    two-link inverse kinematics turns into angles on the chosen elbow branch.
    """

    base: PoseConfig | None = None
    joints: list[Finite] | None = _q("rad", None, description="joint angles theta_1..theta_N")
    end_effector: list[Coordinate] | None = _q("m", None, description="(x_e, y_e) of the tip")
    elbow: ElbowBranch = Field(ElbowBranch.POSITIVE, strict=False)
    wheels: list[Finite] | None = _q("rad", None, description="(theta_r, theta_l); default 0 at the start, free at the goal")
    free: bool = Field(
        False,
        description=(
            "goal only: fix the end effector alone and leave the base pose and joint angles to the "
            "optimiser (transversality conditions); base and elbow then only shape the initial guess"
        ),
    )

    @model_validator(mode="after")
    def _arm_given_once(self):
        if (self.joints is None) == (self.end_effector is None):
            raise ValueError("give exactly one of joints (rad) and end_effector (m)")
        if self.free and self.end_effector is None:
            raise ValueError("free = true needs end_effector (the only part of the goal that stays fixed)")
        if self.end_effector is not None and len(self.end_effector) != 2:
            raise ValueError(f"end_effector has {len(self.end_effector)} values: must be (x, y)")
        if self.wheels is not None and len(self.wheels) != 2:
            raise ValueError(f"wheels has {len(self.wheels)} values: must be (theta_r, theta_l)")
        return self


class CostPreset(enum.Enum):
    """Named weightings of eq. 3.1 (seed paper, eq. 4.1 and section 4.2)."""

    MIN_EFFORT = "min_effort"  # R = I, Wp = Wv = 0
    MIN_VIBRATION = "min_vibration"  # R = 0.01 I, Wp = 0, Wv = 1 on the flexural rates only


class CostConfig(StrictModel):
    """J = ∫ ½‖q‖²_Wp + ½‖v‖²_Wv + ½‖u‖²_R dt (eq. 3.1), matrices as diagonals.

    A preset sets all three; any of R, Wp, Wv given here replaces the preset's
    (a single number is used for every entry, a list gives one per entry of
    u, q or v in the model's ordering).
    """

    preset: CostPreset = Field(CostPreset.MIN_EFFORT, strict=False)
    R: Finite | list[Finite] | None = Field(None, description="effort weights, one per actuator (> 0)")
    Wp: Finite | list[Finite] | None = Field(None, description="weights on q (X1), one per coordinate (>= 0)")
    Wv: Finite | list[Finite] | None = Field(None, description="weights on v (X2), one per reduced rate (>= 0)")

    @field_validator("R", "Wp", "Wv")
    @classmethod
    def _signs(cls, value, info):
        if value is None:
            return value
        values = value if isinstance(value, list) else [value]
        for k, w in enumerate(values):
            where = f"entry {k} ({w}) " if isinstance(value, list) else ""
            if info.field_name == "R" and w <= 0:
                raise ValueError(f"{where}must be > 0 (the control law divides by R)")
            if w < 0:
                raise ValueError(f"{where}must be >= 0 (a weight)")
        return value


class ObstacleConfig(StrictModel):
    """A circular obstacle in the plane."""

    centre: list[Coordinate] = _q("m", description="(x, y)")
    radius: float = _q("m", gt=0, le=MAX_COORDINATE_M)

    @field_validator("centre")
    @classmethod
    def _two(cls, value):
        if len(value) != 2:
            raise ValueError(f"has {len(value)} values: must be (x, y)")
        return value


class AvoidanceConfig(StrictModel):
    """How the solvers keep the robot clear of the obstacles (seed paper, section 3.2).

    The paper does not give η or ρ0; these defaults are ours (docs/case-studies.md
    shows how case 3 depends on them).
    """

    method: AvoidMethod = Field(AvoidMethod.POTENTIAL, strict=False,
                                description="potential: cost term (eq. 3.11), both solvers; constraint: clearance >= margin (direct)")
    eta: float = _q("N²·m⁴", 1.0, gt=0, description="weight of the repulsive potential")
    rho0: float = _q("m", 0.2, gt=0, description="influence distance of the potential")
    potential: PotentialKind = Field(PotentialKind.SMOOTH, strict=False,
                                     description="smooth: ½ηρ0(1/ρ − 1/ρ0)³ (C²); khatib: ½η(1/ρ − 1/ρ0)² (eq. 3.11, C¹)")
    margin: float = _q("m", 0.0, ge=0, description="smallest clearance of the hard constraints")
    base: BaseShape = Field(BaseShape.FOOTPRINT, strict=False,
                            description="footprint: the base rectangle; centre: its centre point only (eq. 3.9 as printed)")
    link_half_width: float = _q("m", 0.0, ge=0, description="half-width of the links")
    payload_radius: float = _q("m", 0.0, ge=0, description="radius of the payload disc at the tip")


class TaskConfig(StrictModel):
    """A rest-to-rest point-to-point task and its cost."""

    tf: float = _q("s", gt=0, description="duration of the manoeuvre")
    start: TaskPointConfig
    goal: TaskPointConfig
    cost: CostConfig = CostConfig()
    epsilon: float = Field(
        1e-4,
        gt=0,
        allow_inf_nan=False,
        description="final-state accuracy: h = ½‖terminal error‖² <= epsilon (eq. 3.7, unit weights)",
    )
    avoidance: AvoidanceConfig = AvoidanceConfig()

    @model_validator(mode="after")
    def _start_is_a_state(self):
        if self.start.free:
            raise ValueError("task.start.free: only the goal can be left free")
        return self


class RobotConfig(StrictModel):
    """A whole configuration file: robot and task."""

    name: str = "unnamed"
    description: str = ""
    link_model: LinkModel = Field(LinkModel.NONLINEAR, strict=False)
    gravity: float = _q("m/s²", 0.0, ge=0, description="along −y; only with a fixed base (vertical-plane arm)")
    base: BaseConfig
    arm: ArmConfig
    payload: PayloadConfig = PayloadConfig()
    actuators: ActuatorConfig | None = None
    task: TaskConfig | None = None
    obstacles: list[ObstacleConfig] = Field(default_factory=list, description="circular obstacles of the task")
    notes: dict[str, str] = Field(default_factory=dict, description="assumptions, free text per key")

    @model_validator(mode="after")
    def _consistent(self):
        n_links = len(self.arm.links)
        if self.gravity > 0 and not self.base.fixed:
            raise ValueError(
                f"gravity = {self.gravity} m/s²: only allowed with base.fixed = true "
                "(a mobile base moves in the horizontal plane)"
            )
        n_u = n_links + (0 if self.base.fixed else 2)
        if self.actuators is not None and len(self.actuators.stall_torque) != n_u:
            raise ValueError(
                f"actuators.stall_torque has {len(self.actuators.stall_torque)} values: "
                f"must be {n_u} ({'joints' if self.base.fixed else 'right wheel, left wheel, then joints'})"
            )
        if self.task is not None:
            for which in ("start", "goal"):
                point = getattr(self.task, which)
                if point.joints is not None and len(point.joints) != n_links:
                    raise ValueError(
                        f"task.{which}.joints has {len(point.joints)} values: must be {n_links} (one per link)"
                    )
                if point.end_effector is not None and n_links != 2:
                    raise ValueError(
                        f"task.{which}.end_effector needs a two-link arm for inverse kinematics "
                        f"(this arm has {n_links} links): give joints instead"
                    )
                if self.base.fixed and point.base is not None:
                    raise ValueError(f"task.{which}.base: not allowed with a fixed base")
                if not self.base.fixed and point.base is None and not point.free:
                    raise ValueError(f"task.{which}.base: required for a mobile base (x, y, phi_deg)")
        return self
