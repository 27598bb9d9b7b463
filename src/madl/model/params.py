"""Numeric robot parameters (SI), built once from a validated config.

The model (constants) is kept apart from per-call work: a :class:`RobotParams`
holds every number the Lagrangian needs, including each link's assumed-mode
basis. The basis is generated for the *configured* payload and kept when the
payload changes later (the payload is a symbolic parameter of the dynamics):
any admissible Ritz basis stays valid, only its accuracy changes slightly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from madl.config.schema import LinkModel, RobotConfig
from madl.model.modes import ModeBasis, build_mode_basis

__all__ = ["BaseParams", "LinkParams", "RobotParams", "build_params", "outboard_tip_load"]


@dataclass(frozen=True)
class BaseParams:
    """Differential-drive base; ``fixed`` means a pedestal at the origin."""

    fixed: bool
    wheel_radius: float = 0.0  # r [m]
    half_track: float = 0.0  # b [m]
    mount_offset: float = 0.0  # d [m]
    com_offset: float = 0.0  # mass centre ahead of the axle midpoint [m]
    mass: float = 0.0  # [kg]
    yaw_inertia: float = 0.0  # about the mass centre [kg m^2]
    wheel_inertia: float = 0.0  # spin inertia of each wheel [kg m^2]
    length: float = 0.4  # body length [m]
    width: float = 0.3  # body width [m]


@dataclass(frozen=True)
class LinkParams:
    """One uniform link and its assumed modes (empty basis: rigid)."""

    length: float
    mass: float
    EI: float
    hub_mass: float
    hub_inertia: float
    damping_ratio: tuple[float, ...]
    basis: ModeBasis

    @property
    def n_modes(self) -> int:
        """Number of flexible coordinates of this link."""
        return self.basis.n

    @property
    def rho(self) -> float:
        """Mass per unit length [kg/m]."""
        return self.mass / self.length


@dataclass(frozen=True)
class RobotParams:
    """Everything the model needs, in SI units.

    Attributes
    ----------
    base, links
        Base and links (links[0] is mounted on the base at F).
    link_model
        Rigid, linear or nonlinear (foreshortening) links.
    payload_mass, payload_inertia
        Configured payload [kg], [kg·m²]: the default value of the model's
        symbolic payload parameter, and the payload the mode basis was built for.
    gravity
        g [m/s²] along −y (fixed base only).
    stall_torque, slope
        K1 [N·m] and K2 [N·m·s/rad] per actuator in the order of u (eq. 3.6),
        or ``None`` when the config has no actuators.
    """

    base: BaseParams
    links: tuple[LinkParams, ...]
    link_model: LinkModel
    payload_mass: float
    payload_inertia: float
    gravity: float
    stall_torque: np.ndarray | None
    slope: np.ndarray | None

    @property
    def basis_follows_payload(self) -> bool:
        """Whether the clamped-mass modes are rebuilt for the payload solved (False: built once, for the config's)."""
        return False

    @property
    def n_links(self) -> int:
        """Number of links N."""
        return len(self.links)

    @property
    def n_modes(self) -> tuple[int, ...]:
        """Modes per link."""
        return tuple(link.n_modes for link in self.links)


def outboard_tip_load(
    links: list[tuple[float, float, float, float]], index: int, payload_mass: float, payload_inertia: float
) -> tuple[float, float]:
    """Mass and rotary inertia carried at the tip of link ``index``.

    Everything outboard (later links as uniform rods, their hubs, the payload)
    with the outboard arm stretched straight; the inertia is about the tip of
    link ``index`` (the next joint's axis).

    Parameters
    ----------
    links
        (length, mass, hub_mass, hub_inertia) per link.
    index
        The link whose tip load is wanted (0-based).

    Returns
    -------
    (M_t [kg], J_t [kg·m²])
    """
    mass, inertia, s = 0.0, 0.0, 0.0
    for length, link_mass, hub_mass, hub_inertia in links[index + 1 :]:
        mass += hub_mass + link_mass
        inertia += hub_inertia + hub_mass * s**2 + link_mass * (s**2 + s * length + length**2 / 3.0)
        s += length
    mass += payload_mass
    inertia += payload_inertia + payload_mass * s**2
    return mass, inertia


def build_params(config: RobotConfig, link_model: LinkModel | None = None) -> RobotParams:
    """Numeric parameters from a validated config.

    Parameters
    ----------
    config
        Validated configuration.
    link_model
        Overrides ``config.link_model`` (e.g. from ``--link-model``). With
        ``RIGID`` every link gets an empty mode basis.
    """
    model = link_model if link_model is not None else config.link_model
    b = config.base
    if b.fixed:
        base = BaseParams(fixed=True, length=b.length, width=b.width)
    else:
        base = BaseParams(
            fixed=False,
            wheel_radius=float(b.wheel_radius),
            half_track=float(b.half_track),
            mount_offset=float(b.mount_offset),
            com_offset=float(b.mount_offset if b.com_offset is None else b.com_offset),
            mass=float(b.mass),
            yaw_inertia=float(b.yaw_inertia),
            wheel_inertia=float(b.wheel_inertia),
            length=b.length,
            width=b.width,
        )
    kind = config.arm.mode_basis
    raw = [(lk.length, lk.mass, lk.hub_mass, lk.hub_inertia) for lk in config.arm.links]
    links = []
    for i, lk in enumerate(config.arm.links):
        n = 0 if model is LinkModel.RIGID else lk.modes
        tip_mass, tip_inertia = outboard_tip_load(raw, i, config.payload.mass, config.payload.inertia)
        basis = build_mode_basis(
            n,
            lk.length,
            lk.mass,
            lk.flexural_rigidity,
            kind,
            tip_mass,
            tip_inertia,
            field_path=f"arm.links[{i}]",
        )
        links.append(
            LinkParams(
                length=lk.length,
                mass=lk.mass,
                EI=lk.flexural_rigidity,
                hub_mass=lk.hub_mass,
                hub_inertia=lk.hub_inertia,
                damping_ratio=lk.damping_ratios[:n],
                basis=basis,
            )
        )
    act = config.actuators
    return RobotParams(
        base=base,
        links=tuple(links),
        link_model=model,
        payload_mass=config.payload.mass,
        payload_inertia=config.payload.inertia,
        gravity=config.gravity,
        stall_torque=None if act is None else np.array(act.stall_torque, dtype=float),
        slope=None if act is None else np.array(act.slopes, dtype=float),
    )
