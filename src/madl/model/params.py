"""Numeric robot parameters (SI), built once from a validated config.

The model (constants) is kept apart from per-call work: a :class:`RobotParams`
holds every number the Lagrangian needs except those that depend on the
payload. The clamped-mass mode basis is such a number: each link's modes are
those of the link clamped at its joint and carrying everything outboard —
the later links, their hubs *and the payload* (seed paper, section 2). So by
default the basis follows the payload being solved (:meth:`RobotParams.bases`),
and its numbers are parameters of the compiled functions
(:mod:`madl.model.parameters`), so a payload change rebuilds and recompiles
nothing. ``arm.basis_payload`` freezes the basis at one payload instead
(any admissible Ritz basis is valid; only its accuracy changes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from madl.config.schema import LinkModel, ModeBasisKind, RobotConfig
from madl.errors import ConfigError, InputError
from madl.model.modes import ModeBasis, build_mode_basis

__all__ = ["BaseParams", "LinkParams", "RobotParams", "build_params", "outboard_tip_load", "check_payload"]


def check_payload(payload_mass, payload_inertia=0.0, where: str = "payload") -> tuple[float, float]:
    """The one payload check, wherever a payload enters: finite numbers >= 0.

    Returns the pair as floats; raises :class:`InputError` naming the value,
    its unit and the rule (``payload.mass = -1 kg: must be a finite number >= 0``).
    """
    out = []
    for name, value, unit in (("mass", payload_mass, "kg"), ("inertia", payload_inertia, "kg·m²")):
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise InputError(f"{where}.{name} = {value!r}: must be a number ({unit})") from None
        if not (math.isfinite(v) and v >= 0):
            raise InputError(f"{where}.{name} = {value} {unit}: must be a finite number >= 0")
        out.append(v)
    return out[0], out[1]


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
    """One uniform link; its assumed modes come from :meth:`RobotParams.bases` (0 modes: rigid)."""

    length: float
    mass: float
    EI: float
    hub_mass: float
    hub_inertia: float
    damping_ratio: tuple[float, ...]
    n_modes: int
    kelvin_voigt: float = 0.0  # β [s]: bending moment EI·(κ + β·κ̇)

    @property
    def damped(self) -> bool:
        """Whether the link's modes carry any damping (modal ratios or Kelvin–Voigt)."""
        return self.n_modes > 0 and (any(z > 0 for z in self.damping_ratio) or self.kelvin_voigt > 0)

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
        Configured payload [kg], [kg·m²]: the default payload of the model.
    mode_basis
        Tip condition of the assumed modes.
    basis_payload
        Payload mass [kg] the clamped-mass modes are frozen at, or None: they
        follow the payload solved (the default).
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
    mode_basis: ModeBasisKind
    basis_payload: float | None
    gravity: float
    stall_torque: np.ndarray | None
    slope: np.ndarray | None
    _bases: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def n_links(self) -> int:
        """Number of links N."""
        return len(self.links)

    @property
    def n_modes(self) -> tuple[int, ...]:
        """Modes per link."""
        return tuple(link.n_modes for link in self.links)

    @property
    def payload_dependent(self) -> bool:
        """Whether the mode basis changes with the payload (clamped-mass modes that are not frozen)."""
        return (self.mode_basis is ModeBasisKind.CLAMPED_MASS and self.basis_payload is None
                and any(link.n_modes for link in self.links))

    @property
    def basis_follows_payload(self) -> bool:
        """Whether the clamped-mass modes are rebuilt for the payload solved (False: frozen or clamped-free)."""
        return self.payload_dependent

    def basis_payload_kg(self, payload_mass: float) -> float | None:
        """The payload the clamped-mass modes are built for when ``payload_mass`` is solved (None: no such modes)."""
        if self.mode_basis is not ModeBasisKind.CLAMPED_MASS or not any(link.n_modes for link in self.links):
            return None
        return float(self.basis_payload if self.basis_payload is not None else payload_mass)

    def bases(self, payload_mass: float | None = None, payload_inertia: float | None = None) -> tuple[ModeBasis, ...]:
        """Each link's assumed modes when this payload is carried (the configured one when None).

        Clamped-mass modes are built for the tip load of everything outboard
        (:func:`outboard_tip_load`) with the payload solved, or with
        ``basis_payload`` when frozen; clamped-free modes do not depend on it.
        """
        m, j = check_payload(self.payload_mass if payload_mass is None else payload_mass,
                             self.payload_inertia if payload_inertia is None else payload_inertia)
        if self.basis_payload is not None:
            m, j = self.basis_payload, self.payload_inertia
        if not self.payload_dependent and self.basis_payload is None:
            m, j = 0.0, 0.0  # clamped-free or rigid: the payload does not enter
        key = (m, j)
        if key not in self._bases:
            raw = [(lk.length, lk.mass, lk.hub_mass, lk.hub_inertia) for lk in self.links]
            out = []
            for i, lk in enumerate(self.links):
                try:
                    tip_mass, tip_inertia = outboard_tip_load(raw, i, m, j)
                except OverflowError:
                    tip_mass, tip_inertia = math.inf, math.inf
                if not (math.isfinite(tip_mass) and math.isfinite(tip_inertia)):
                    raise ConfigError(
                        f"arm.links[{i}]: the load it carries at its tip (everything outboard and the payload) is "
                        f"beyond floating point (M_t = {tip_mass:g} kg, J_t = {tip_inertia:g} kg·m²): the outboard "
                        "lengths, masses or the payload are too large")
                out.append(build_mode_basis(lk.n_modes, lk.length, lk.mass, lk.EI, self.mode_basis, tip_mass,
                                            tip_inertia, field_path=f"arm.links[{i}]"))
            if len(self._bases) > 256:  # a long search: keep memory bounded
                self._bases.clear()
            self._bases[key] = tuple(out)
        return self._bases[key]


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
        ``RIGID`` every link has no modes.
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
    links = []
    for i, lk in enumerate(config.arm.links):
        n = 0 if model is LinkModel.RIGID else lk.modes
        if not (math.isfinite(lk.flexural_rigidity) and lk.flexural_rigidity > 0):
            raise ConfigError(f"arm.links[{i}]: EI = E·I = {lk.flexural_rigidity:g} N·m² is beyond floating point "
                              f"(E = {lk.E} Pa, I = {lk.I} m⁴)")
        links.append(LinkParams(length=lk.length, mass=lk.mass, EI=lk.flexural_rigidity, hub_mass=lk.hub_mass,
                                hub_inertia=lk.hub_inertia, damping_ratio=lk.damping_ratios[:n], n_modes=n,
                                kelvin_voigt=lk.kelvin_voigt))
    act = config.actuators
    params = RobotParams(
        base=base,
        links=tuple(links),
        link_model=model,
        payload_mass=config.payload.mass,
        payload_inertia=config.payload.inertia,
        mode_basis=config.arm.mode_basis,
        basis_payload=config.arm.basis_payload,
        gravity=config.gravity,
        stall_torque=None if act is None else np.array(act.stall_torque, dtype=float),
        slope=None if act is None else np.array(act.slopes, dtype=float),
    )
    params.bases()  # the configured payload's modes: a config whose basis cannot be built fails here
    return params
