"""Obstacle avoidance for the whole robot (seed paper, section 3.2; issue 5).

The robot's parts, from the model's body-point function (one derivation, see
:mod:`madl.model.dynamics`):

* ``base``: the footprint rectangle (length × width, centred on the axle
  midpoint P, along the heading φ), or with ``base = "centre"`` only that
  centre point (the seed paper's eq. 3.9);
* ``joint_i``: the joint origins (points);
* ``link_i``: the deflected link, as the polyline through its 11 sample points
  (foreshortened in the nonlinear model), with ``link_half_width``;
* ``payload``: the tip, a disc of ``payload_radius``.

Each part's clearance to each obstacle is a true distance: point–segment for
the link chords (not the infinite line of eq. 3.10), minus the obstacle's
radius and the part's half-width (:mod:`madl.ocp.obstacles`).

Two ways to avoid:

* ``potential`` (the paper's, eq. 3.8–3.11): Σ U(ρ) over every part element
  and obstacle is added to the running cost L of eq. 3.1, with Khatib's
  ½η(1/ρ − 1/ρ0)² or its C² variant ½ηρ0(1/ρ − 1/ρ0)³ (default: the C² one,
  for the collocation Newton steps). Both solvers see the same L. Below
  ρ0/4 the potential continues as its quadratic Taylor polynomial (finite
  at and beyond contact).
* ``constraint``: clearance >= ``margin`` at every collocation point of the
  direct solver (hard path constraints).

Whatever the method, every trajectory is checked afterwards on its own time
grid (:func:`clearance_report`); a collision makes it fail.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from madl.config.schema import AvoidMethod, BaseShape, PotentialKind
from madl.errors import InputError
from madl.model.parameters import SAMPLES_PER_LINK
from madl.ocp.obstacles import (Obstacle, clearance_point, clearance_rectangle, khatib_potential,
                                segment_clearances, smooth_potential)

__all__ = ["AvoidMethod", "PotentialKind", "Avoidance", "part_clearances", "clearance_function",
           "potential_sx", "clearance_report"]


RHO_MIN_FRACTION = 0.25  # start of the potential's quadratic extension, relative to rho0


@dataclass(frozen=True)
class Avoidance:
    """Obstacles and how the solvers keep clear of them.

    Attributes
    ----------
    obstacles
        Circles (centre [m], radius [m]).
    method
        Potential-field cost or hard clearance constraints (direct solver).
    eta, rho0
        Weight [N²·m⁴] and influence distance [m] of the potential (eq. 3.11).
    potential
        Which potential.
    margin
        Smallest clearance the constraints allow [m].
    link_half_width, payload_radius
        Sizes of the parts [m].
    base_footprint
        The base as its rectangle (True) or its centre point (False, eq. 3.9).
    """

    obstacles: tuple[Obstacle, ...]
    method: AvoidMethod = AvoidMethod.POTENTIAL
    eta: float = 1.0
    rho0: float = 0.2
    potential: PotentialKind = PotentialKind.SMOOTH
    margin: float = 0.0
    link_half_width: float = 0.0
    payload_radius: float = 0.0
    base_footprint: bool = True  # False: the base is its centre point (eq. 3.9 as printed)

    def __post_init__(self):
        if not self.obstacles:
            raise InputError("obstacles: an avoidance needs at least one obstacle")
        for name in ("eta", "rho0"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InputError(f"task.avoidance.{name} = {value}: must be a finite number > 0")
        for name in ("margin", "link_half_width", "payload_radius"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise InputError(f"task.avoidance.{name} = {value} m: must be a finite number >= 0")

    @classmethod
    def from_config(cls, config) -> "Avoidance | None":
        """From a RobotConfig's ``obstacles`` and ``task.avoidance``; None without obstacles."""
        if not config.obstacles:
            return None
        a = config.task.avoidance if config.task is not None else None
        obstacles = tuple(Obstacle(tuple(o.centre), o.radius) for o in config.obstacles)
        if a is None:
            return cls(obstacles)
        return cls(obstacles, a.method, a.eta, a.rho0, a.potential, a.margin, a.link_half_width, a.payload_radius,
                   a.base is BaseShape.FOOTPRINT)


def part_clearances(model, avoidance: Avoidance, q, p) -> tuple[ca.SX, list[str]]:
    """Every part element's clearance to every obstacle at q (model parameters p), and the part each belongs to.

    Returns an (n, 1) expression and n labels (``base``, ``joint_i``, ``link_i``, ``payload``).
    """
    lay = model.layout
    idx = {name: k for k, name in enumerate(model.point_labels)}
    pts = model.functions.points(q, p)
    base = model.params.base
    out, labels = [], []
    for obs in avoidance.obstacles:
        if not lay.fixed_base:
            P = pts[:, idx["axle_midpoint"]]
            if avoidance.base_footprint:
                out.append(clearance_rectangle(P[0], P[1], q[2], base.length, base.width, obs))
            else:
                out.append(clearance_point(P, obs))
            labels.append("base")
        for i in range(lay.n_links):
            out.append(clearance_point(pts[:, idx[f"joint_{i + 1}"]], obs))
            labels.append(f"joint_{i + 1}")
            first = idx[f"link_{i + 1}_s0"]
            chords = segment_clearances(pts[:, first : first + SAMPLES_PER_LINK], obs, avoidance.link_half_width)
            out.append(chords)
            labels += [f"link_{i + 1}"] * (SAMPLES_PER_LINK - 1)
        out.append(clearance_point(pts[:, idx["tip"]], obs, avoidance.payload_radius))
        labels.append("payload")
    return ca.vertcat(*out), labels


def clearance_function(model, avoidance: Avoidance) -> tuple[ca.Function, list[str]]:
    """(q, p) -> all part clearances (see :func:`part_clearances`), as one CasADi Function."""
    q = ca.SX.sym("q", model.layout.nq)
    p = ca.SX.sym("p", model.parameter_layout.n_p)
    c, labels = part_clearances(model, avoidance, q, p)
    return ca.Function("clearances", [q, p], [c], ["q", "p"], ["clearance"]), labels


def potential_sx(model, avoidance: Avoidance, q, p):
    """Σ U(ρ) over all part elements and obstacles (the obstacle term of the running cost)."""
    c, _ = part_clearances(model, avoidance, q, p)
    U = smooth_potential if avoidance.potential is PotentialKind.SMOOTH else khatib_potential
    # below ρ0/4 the potential continues as its quadratic Taylor polynomial: penetration stays penalised,
    # with curvature bounded enough for Newton's method (the clearance report catches any collision)
    return ca.sum1(U(c, avoidance.eta, avoidance.rho0, rho_min=RHO_MIN_FRACTION * avoidance.rho0))


def clearance_report(model, avoidance: Avoidance, t: np.ndarray, x: np.ndarray, payload=None) -> dict:
    """Smallest clearance of each part over the trajectory, when and from which obstacle.

    ``payload`` = [m_p, J_p] (the configured one when None) fixes the mode basis of the deflected links.
    Returns ``{"min_clearance_m", "part", "time_s", "collides", "parts": {part: {...}}}``.
    """
    fn, labels = clearance_function(model, avoidance)
    q = np.asarray(x, dtype=float)[: model.layout.nq]
    p = model.parameters(payload)
    C = np.array(fn.map(q.shape[1])(q, np.repeat(p[:, None], q.shape[1], axis=1)))  # (n, N)
    if not np.all(np.isfinite(C)):
        raise InputError("clearance: the trajectory's states give NaN positions (the states are not finite)")
    per_obstacle = len(labels) // len(avoidance.obstacles)
    parts = {}
    for name in dict.fromkeys(labels):
        rows = [k for k, lab in enumerate(labels) if lab == name]
        sub = C[rows]
        r, k = np.unravel_index(int(np.argmin(sub)), sub.shape)
        parts[name] = {"min_clearance_m": float(sub[r, k]), "time_s": float(t[k]),
                       "obstacle": int(rows[r] // per_obstacle)}
    worst = min(parts, key=lambda n: parts[n]["min_clearance_m"])
    m = parts[worst]["min_clearance_m"]
    return {"min_clearance_m": m, "part": worst, "time_s": parts[worst]["time_s"], "collides": bool(m < 0.0),
            "parts": parts}
