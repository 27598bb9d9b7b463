"""Obstacle geometry and repulsive potentials, on CasADi symbols (SX, MX) and numbers.

A circular obstacle (centre c, radius R) is kept clear of the robot's parts:
points (joints, the tip), segments (rigid links, chords of a flexible link's
polyline) and the base footprint, a rectangle. Every function returns a CasADi
expression, so it can go into a cost or a constraint; numbers in give ``ca.DM``.

    s  = clip(((p − a)·(b − a)) / (|b − a|² + ε), 0, 1)           projection
    d  = sqrt(|p − a − s·(b − a)|² + δ²) − δ                      point–segment
    clearance_point   = |p − c|_δ − R − h                          eq. (3.9)
    clearance_segment = d(c; a, b) − R − h                         eq. (3.10)
    U_K = ½·η·(1/ρ − 1/ρ0)²         for ρ < ρ0, else 0             eq. (3.8), (3.11)
    U_S = ½·η·ρ0·(1/ρ − 1/ρ0)³      for ρ < ρ0, else 0             (C² variant)

Below ρ_min both potentials continue with their second-order Taylor polynomial
at ρ_min, so they stay finite (and convex, increasing as ρ falls) at ρ <= 0.

Deviations from the paper: eq. (3.10) is the distance to the *infinite* line
through the link (and its determinant's second row should read Y_j − Y_i); we
use the distance to the segment, which does not report obstacles beyond the
link's ends. Eq. (3.8) as printed lacks the square that Khatib (1986) and the
cost (3.11) have; we use the squared form.

Symbols
-------
p, a, b   points [m] (2-vectors)        c, R   obstacle centre and radius [m]
s         projection parameter [-]      h      half-width of the part [m]
ε         1e-18 m² (degenerate guard)   δ      norm smoothing [m], default 1e-6
ρ         clearance [m]                 ρ0     distance of influence [m]
η         weight (> 0): U has units η/m²  ρ_min  start of the Taylor extension [m]
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from madl.errors import InputError

__all__ = [
    "Obstacle", "point_segment_distance", "clearance_point", "clearance_segment", "segment_clearances",
    "clearance_polyline", "rectangle_corners", "clearance_rectangle", "khatib_potential", "smooth_potential",
]

DEFAULT_DELTA = 1e-6  # m: |·|_δ is within δ of the norm; its curvature is at most 1/δ
SEGMENT_EPS = 1e-18  # m²: a segment shorter than 1 nm acts as a point
RHO_MIN_FRACTION = 1e-3  # default ρ_min = 1e-3·ρ0


@dataclass(frozen=True)
class Obstacle:
    """A circular obstacle: ``centre`` (X, Y) [m] and ``radius`` [m] > 0."""

    centre: tuple[float, float]
    radius: float

    def __post_init__(self):
        c = np.asarray(self.centre, dtype=float)
        if c.shape != (2,) or not np.all(np.isfinite(c)):
            raise InputError(f"obstacle centre = {self.centre} m: must be two finite numbers (X, Y)")
        object.__setattr__(self, "centre", (float(c[0]), float(c[1])))
        _check_number("obstacle radius", self.radius, "m")
        object.__setattr__(self, "radius", float(self.radius))


def _check_number(name: str, value, unit: str = "", *, allow_zero: bool = False) -> None:
    """Raise InputError unless a plain number is finite and > 0 (>= 0); symbols pass."""
    if isinstance(value, (ca.SX, ca.MX)):
        return
    v = np.asarray(value, dtype=float)
    shown = f"{value} {unit}".rstrip()
    if not np.all(np.isfinite(v)):
        raise InputError(f"{name} = {shown}: must be finite")
    if np.any(v < 0) or (not allow_zero and np.any(v == 0)):
        raise InputError(f"{name} = {shown}: must be {'>=' if allow_zero else '>'} 0")


def _vec2(name: str, v):
    """A 2-vector as a (2, 1) CasADi column (numbers become DM)."""
    if isinstance(v, (list, tuple)) and any(isinstance(e, (ca.SX, ca.MX)) for e in v):
        v = ca.vertcat(*v)
    if not isinstance(v, (ca.SX, ca.MX, ca.DM)):
        arr = np.asarray(v, dtype=float)
        if arr.ndim > 2:
            raise InputError(f"{name} has shape {arr.shape}: must be a 2-vector")
        v = ca.DM(arr)
    if v.shape not in ((2, 1), (1, 2)):
        raise InputError(f"{name} has shape {v.shape}: must be a 2-vector")
    return ca.reshape(v, 2, 1)


def _norm_delta(v, delta):
    """sqrt(|v|² + δ²) − δ: within δ of |v|, smooth at v = 0 (gradient 0 there)."""
    return ca.sqrt(ca.sumsqr(v) + delta**2) - delta


def point_segment_distance(p, a, b, *, delta: float = DEFAULT_DELTA):
    """Distance [m] from point ``p`` to the segment [``a``, ``b``] (all 2-vectors).

    The projection parameter s is clamped to [0, 1], so beyond an end the
    distance is to that end; a degenerate segment (a = b) gives |p − a|. The
    norm is smoothed by ``delta`` (see the module docstring): the result is in
    [d − δ, d] and has a defined gradient at d = 0; ``delta = 0`` gives the
    exact distance, whose gradient is undefined on the segment.
    """
    _check_number("delta", delta, "m", allow_zero=True)
    p, a, b = _vec2("p", p), _vec2("a", a), _vec2("b", b)
    e = b - a
    s = ca.fmin(ca.fmax(ca.dot(p - a, e) / (ca.sumsqr(e) + SEGMENT_EPS), 0.0), 1.0)
    return _norm_delta(p - a - s * e, delta)


def clearance_point(p, obstacle: Obstacle, half_width=0.0, *, delta: float = DEFAULT_DELTA):
    """|p − c| − R − h [m]: gap between a disc of radius ``half_width`` at ``p`` and the obstacle."""
    _check_number("half_width", half_width, "m", allow_zero=True)
    _check_number("delta", delta, "m", allow_zero=True)
    return _norm_delta(_vec2("p", p) - ca.DM(obstacle.centre), delta) - obstacle.radius - half_width


def clearance_segment(a, b, obstacle: Obstacle, half_width=0.0, *, delta: float = DEFAULT_DELTA):
    """d(c; a, b) − R − h [m]: gap between a link of half-thickness ``half_width`` and the obstacle."""
    _check_number("half_width", half_width, "m", allow_zero=True)
    return point_segment_distance(obstacle.centre, a, b, delta=delta) - obstacle.radius - half_width


def segment_clearances(points, obstacle: Obstacle, half_width=0.0, *, delta: float = DEFAULT_DELTA):
    """Clearances (K − 1, 1) [m] of the segments of a polyline ``points`` (2, K), K >= 2.

    Use this vector in constraints (one smooth constraint per segment).
    """
    if not isinstance(points, (ca.SX, ca.MX, ca.DM)):
        points = ca.DM(np.asarray(points, dtype=float))
    if points.shape[0] != 2 or points.shape[1] < 2:
        raise InputError(f"points has shape {points.shape}: must be (2, K) with K >= 2")
    return ca.vertcat(*[
        clearance_segment(points[:, k], points[:, k + 1], obstacle, half_width, delta=delta)
        for k in range(points.shape[1] - 1)
    ])


def clearance_polyline(points, obstacle: Obstacle, half_width=0.0, *, delta: float = DEFAULT_DELTA):
    """Smallest segment clearance [m] of a polyline (exact ``ca.mmin``: for reporting and costs).

    The exact min switches segment non-smoothly; constraints should use
    :func:`segment_clearances` instead.
    """
    return ca.mmin(segment_clearances(points, obstacle, half_width, delta=delta))


def rectangle_corners(x, y, phi, length, width, offset=0.0):
    """Corners (2, 4) [m] of a ``length`` × ``width`` rectangle aligned with heading ``phi`` [rad].

    Its centre is (x, y) + offset·(cos φ, sin φ); the columns go counter-clockwise
    from the rear right corner: body coordinates (−L/2, −W/2), (L/2, −W/2),
    (L/2, W/2), (−L/2, W/2). For the base (centred on P, docs/conventions.md)
    from the mounting point F, pass (X_F, Y_F) and ``offset = −d``.
    """
    _check_number("length", length, "m")
    _check_number("width", width, "m")
    e1 = ca.vertcat(ca.cos(phi), ca.sin(phi))
    e2 = ca.vertcat(-ca.sin(phi), ca.cos(phi))
    centre = ca.vertcat(x, y) + offset * e1
    return ca.horzcat(*[centre + (su * length / 2) * e1 + (sv * width / 2) * e2
                        for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1))])


def clearance_rectangle(x, y, phi, length, width, obstacle: Obstacle, *, offset=0.0, delta: float = DEFAULT_DELTA):
    """Signed gap [m] between the rectangle of :func:`rectangle_corners` and the obstacle.

    With (u, v) the obstacle centre in the body frame (u along the heading),
    m = min(L/2 − u, L/2 + u, W/2 − v, W/2 + v) is its smallest signed distance
    to the four edge lines (> 0 inside). The signed distance of the centre is

        σ = min over the 4 edges of d(c; edge)   if m <= 0 (outside)
        σ = −m                                   if m > 0  (inside)

    and the clearance is σ − R: negative on any overlap, continuous across the
    boundary (both branches are 0 there), −m − R when the centre is inside.
    """
    corners = rectangle_corners(x, y, phi, length, width, offset)
    c = ca.DM(obstacle.centre)
    edges = ca.vertcat(*[point_segment_distance(c, corners[:, k], corners[:, (k + 1) % 4], delta=delta)
                         for k in range(4)])
    rel = c - (ca.vertcat(x, y) + offset * ca.vertcat(ca.cos(phi), ca.sin(phi)))
    u = ca.cos(phi) * rel[0] + ca.sin(phi) * rel[1]
    v = -ca.sin(phi) * rel[0] + ca.cos(phi) * rel[1]
    m = ca.mmin(ca.vertcat(length / 2 - u, length / 2 + u, width / 2 - v, width / 2 + v))
    return ca.if_else(m > 0, -m, ca.mmin(edges)) - obstacle.radius


def _khatib_core(r, eta, rho0):
    return 0.5 * eta * (1 / r - 1 / rho0) ** 2


def _smooth_core(r, eta, rho0):
    return 0.5 * eta * rho0 * (1 / r - 1 / rho0) ** 3


def _taylor_function(name, core):
    """(ρ, η, ρ0) -> (U, dU/dρ, d²U/dρ²) of ``core`` by AD, callable on SX, MX and numbers."""
    r, eta, rho0 = ca.SX.sym("r"), ca.SX.sym("eta"), ca.SX.sym("rho0")
    u = core(r, eta, rho0)
    g = ca.gradient(u, r)
    return ca.Function(name, [r, eta, rho0], [u, g, ca.gradient(g, r)])


_TAYLOR = {"khatib": _taylor_function("khatib_taylor", _khatib_core),
           "smooth": _taylor_function("smooth_taylor", _smooth_core)}


def _potential(kind, rho, eta, rho0, rho_min):
    _check_number("eta", eta)
    _check_number("rho0", rho0, "m")
    rho_min = RHO_MIN_FRACTION * rho0 if rho_min is None else rho_min
    _check_number("rho_min", rho_min, "m")
    if not isinstance(rho_min, (ca.SX, ca.MX)) and not isinstance(rho0, (ca.SX, ca.MX)):
        if not float(rho_min) < float(rho0):
            raise InputError(f"rho_min = {rho_min} m: must be < rho0 = {rho0} m")
    if not isinstance(rho, (ca.SX, ca.MX, ca.DM)):
        rho = ca.DM(np.asarray(rho, dtype=float))
    core = _khatib_core if kind == "khatib" else _smooth_core
    inner = core(ca.fmin(ca.fmax(rho, rho_min), rho0), eta, rho0)  # clamped: finite everywhere
    u0, u1, u2 = _TAYLOR[kind](rho_min, eta, rho0)
    e = rho - rho_min
    return ca.if_else(rho < rho_min, u0 + u1 * e + 0.5 * u2 * e**2, ca.if_else(rho < rho0, inner, 0.0))


def khatib_potential(rho, eta, rho0, *, rho_min=None):
    """Khatib's (1986) repulsive potential of clearance ``rho`` [m], eq. (3.8) with (3.11)'s square.

    U = ½·η·(1/ρ − 1/ρ0)² for ρ < ρ0 and 0 beyond: C¹ but not C² at ρ0, where
    d²U/dρ² jumps from η/ρ0⁴ to 0. Below ``rho_min`` (default 1e-3·ρ0) U is its
    second-order Taylor polynomial at ρ_min (derivatives by AD): C², finite and
    increasing as ρ decreases, also at ρ <= 0. Works elementwise on ``rho``;
    ``eta``, ``rho0`` and ``rho_min`` are scalars, checked (> 0, ρ_min < ρ0) when numbers.
    """
    return _potential("khatib", rho, eta, rho0, rho_min)


def smooth_potential(rho, eta, rho0, *, rho_min=None):
    """A C² repulsive potential of clearance ``rho`` [m]: U = ½·η·ρ0·(1/ρ − 1/ρ0)³ for ρ < ρ0, 0 beyond.

    With w = 1/ρ − 1/ρ0, U = ½η ρ0 w³ = U_Khatib·(ρ0/ρ − 1): value, dU/dρ =
    −(3/2)η ρ0 w²/ρ² and d²U/dρ² = 3η ρ0 (w/ρ⁴ + w²/ρ³) all vanish at ρ0 (the
    third derivative jumps, by −3η/ρ0⁵). dU/dρ < 0 on (0, ρ0) and U ~ ½ηρ0/ρ³
    → ∞ as ρ → 0+. The factor ρ0 keeps Khatib's units and makes the two agree
    at ρ0/2 (both ½η/ρ0²; slopes −6η/ρ0³ here vs −4η/ρ0³): U_S is smaller than
    Khatib's on (ρ0/2, ρ0), where it fades in gently, and larger below ρ0/2.
    Below ``rho_min`` it continues as in :func:`khatib_potential`.
    """
    return _potential("smooth", rho, eta, rho0, rho_min)
