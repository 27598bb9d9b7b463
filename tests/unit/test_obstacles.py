"""Obstacle geometry and repulsive potentials against independent oracles.

Oracles: brute-force sampling of segments (numpy), hand geometry in the body
frame of a rectangle, eq. (3.8) written out in numpy, central finite
differences, and the closed-form derivatives of the potentials derived on paper
(the module differentiates by AD, so these are independent).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from madl.errors import InputError
from madl.ocp.obstacles import (
    DEFAULT_DELTA,
    Obstacle,
    clearance_point,
    clearance_polyline,
    clearance_rectangle,
    khatib_potential,
    point_segment_distance,
    rectangle_corners,
    segment_clearances,
    smooth_potential,
)

ETA, RHO0 = 2.5, 0.4
RHO_MIN = 1e-3 * RHO0


def _distance_function(sym=ca.SX, **kw):
    p, a, b = sym.sym("p", 2), sym.sym("a", 2), sym.sym("b", 2)
    return ca.Function("d", [p, a, b], [point_segment_distance(p, a, b, **kw)])


def _brute_force(p, a, b, n=100_000):
    """Min distance from p to n evenly spaced samples of [a, b], and the sample spacing."""
    t = np.linspace(0.0, 1.0, n)[:, None]
    samples = a[None, :] + t * (b - a)[None, :]
    return np.min(np.hypot(*(samples - p[None, :]).T)), np.linalg.norm(b - a) / (n - 1)


def _potential_derivatives(potential, sym=ca.SX, **kw):
    """Function rho -> (U, dU/dρ, d²U/dρ²) by CasADi AD."""
    r = sym.sym("r")
    u = potential(r, ETA, RHO0, **kw)
    g = ca.gradient(u, r)
    return ca.Function("U", [r], [u, g, ca.hessian(u, r)[0]])


def _eval(f, rho):
    return [float(v) for v in f(rho)]


# --- point-segment distance ---------------------------------------------------

def test_point_segment_distance_matches_brute_force():
    rng = np.random.default_rng(20240611)
    f = _distance_function()
    for _ in range(40):
        a, b = rng.uniform(-2, 2, 2), rng.uniform(-2, 2, 2)
        e = b - a
        points = [rng.uniform(-3, 3, 2),
                  a - rng.uniform(0.1, 1.0) * e + rng.normal(0, 0.3, 2),  # beyond a
                  b + rng.uniform(0.1, 1.0) * e + rng.normal(0, 0.3, 2),  # beyond b
                  a + rng.uniform(0, 1) * e]  # on the segment
        for p in points:
            exact, spacing = _brute_force(p, a, b)
            got = float(f(p, a, b))
            # brute force overestimates by at most spacing/2; smoothing underestimates by at most δ
            assert exact - spacing / 2 - DEFAULT_DELTA - 1e-12 <= got <= exact + 1e-12


def test_point_segment_distance_on_segment_is_zero_with_finite_gradient():
    p, a, b = ca.SX.sym("p", 2), np.array([0.0, 0.0]), np.array([1.0, 1.0])
    d = point_segment_distance(p, a, b)
    f = ca.Function("f", [p], [d, ca.gradient(d, p)])
    value, grad = f([0.3, 0.3])
    np.testing.assert_allclose(float(value), 0.0, rtol=0, atol=1e-15)  # sqrt(δ²) − δ is exactly 0
    assert np.all(np.isfinite(np.array(grad)))


def test_degenerate_segment_is_the_point_distance():
    f = _distance_function(delta=0.0)
    a = np.array([1.0, -2.0])
    for p in ([4.0, 2.0], [1.0, -2.0 + 1e-3], [-5.0, 6.0]):
        # exact arithmetic up to rounding: |p − a|
        np.testing.assert_allclose(float(f(p, a, a)), np.linalg.norm(np.subtract(p, a)), rtol=1e-14, atol=1e-15)


def test_polyline_clearances_by_hand():
    points = np.array([[0.0, 2.0, 2.0], [0.0, 0.0, 2.0]])  # an L: along X, then up
    obs = Obstacle((1.0, 0.5), 0.2)
    got = np.array(segment_clearances(points, obs, 0.05)).ravel()
    # segment 1: centre 0.5 above it; segment 2: centre 1.0 left of it; minus R and h
    np.testing.assert_allclose(got, [0.5 - 0.25, 1.0 - 0.25], rtol=0, atol=2 * DEFAULT_DELTA)
    np.testing.assert_allclose(float(clearance_polyline(points, obs, 0.05)), 0.25, rtol=0, atol=2 * DEFAULT_DELTA)
    np.testing.assert_allclose(float(clearance_point([4.0, 4.5], Obstacle((1.0, 0.5), 1.0))), 4.0,
                               rtol=0, atol=2 * DEFAULT_DELTA)  # 3-4-5 triangle, minus R = 1


# --- rectangle ----------------------------------------------------------------

X, Y, PHI, LENGTH, WIDTH = 1.0, 2.0, 0.3, 0.8, 0.5


def _world(u, v, offset=0.0):
    """Body coordinates (u along the heading) -> world, for the test rectangle."""
    c, s = math.cos(PHI), math.sin(PHI)
    return (X + (offset + u) * c - v * s, Y + (offset + u) * s + v * c)


def test_rectangle_corners_by_hand():
    corners = np.array(rectangle_corners(0.0, 0.0, math.pi / 2, 2.0, 1.0, offset=0.5))
    # heading +Y, centre (0, 0.5): rear right (0.5, -0.5), front right (0.5, 1.5), ...
    np.testing.assert_allclose(corners, [[0.5, 0.5, -0.5, -0.5], [-0.5, 1.5, 1.5, -0.5]], rtol=0, atol=1e-15)


@pytest.mark.parametrize("u, v, expected", [
    (0.1, WIDTH / 2 + 0.3, 0.3),  # beside the left side
    (LENGTH / 2 + 0.25, 0.0, 0.25),  # ahead of the front
    (LENGTH / 2 + 0.3, WIDTH / 2 + 0.4, 0.5),  # off the front-left corner: 3-4-5 to the corner
    (-LENGTH / 2 - 0.3, -WIDTH / 2 - 0.4, 0.5),  # off the rear-right corner
    (0.1, 0.05, -min(LENGTH / 2 - 0.1, WIDTH / 2 - 0.05)),  # centre inside: minus the depth 0.2
])
@pytest.mark.parametrize("offset", [0.0, -0.15])
def test_clearance_rectangle_by_hand(u, v, expected, offset):
    radius = 0.1
    obs = Obstacle(_world(u, v, offset), radius)
    got = float(clearance_rectangle(X, Y, PHI, LENGTH, WIDTH, obs, offset=offset))
    # hand geometry is exact; the δ-smoothed norm may be short by δ; 1e-12 for the rotation
    np.testing.assert_allclose(got, expected - radius, rtol=0, atol=DEFAULT_DELTA + 1e-12)


def test_clearance_rectangle_is_continuous_across_the_boundary():
    for sign in (-1, 1):  # just inside, just outside the left side
        obs = Obstacle(_world(0.0, WIDTH / 2 + sign * 1e-4), 0.1)
        got = float(clearance_rectangle(X, Y, PHI, LENGTH, WIDTH, obs))
        np.testing.assert_allclose(got, sign * 1e-4 - 0.1, rtol=0, atol=DEFAULT_DELTA + 1e-12)


# --- potentials -----------------------------------------------------------------

def _khatib_numpy(rho):
    """Eq. (3.8) with the square of (3.11), written out."""
    return np.where(rho < RHO0, 0.5 * ETA * (1 / rho - 1 / RHO0) ** 2, 0.0)


def _fd_check(f, rho, h):
    """Central differences of CasADi's value against its gradient, and of its gradient against its Hessian."""
    _, g, hess = _eval(f, rho)
    (up, gp, _), (um, gm, _) = _eval(f, rho + h), _eval(f, rho - h)
    # error O(h²·U'''), relative tolerance 1e-6 with h = 1e-6·ρ0 is ample; atol for values near 0
    np.testing.assert_allclose((up - um) / (2 * h), g, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose((gp - gm) / (2 * h), hess, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("potential", [khatib_potential, smooth_potential])
@pytest.mark.parametrize("fraction", [0.01, 0.3, 0.5, 0.9, 0.999, 1.001, 1.5, 3.0])
def test_potential_gradients_match_finite_differences(potential, fraction):
    _fd_check(_potential_derivatives(potential), fraction * RHO0, h=1e-6 * RHO0)


def test_khatib_values_and_second_derivative_jump():
    f = _potential_derivatives(khatib_potential)
    rho = np.linspace(0.01, 2.0, 57) * RHO0
    got = np.array([_eval(f, r)[0] for r in rho])
    np.testing.assert_allclose(got, _khatib_numpy(rho), rtol=1e-13, atol=0)  # same formula, rounding only
    assert all(_eval(f, r) == [0.0, 0.0, 0.0] for r in (RHO0, 1.2 * RHO0, 10 * RHO0))
    d = 1e-7 * RHO0
    left, right = _eval(f, RHO0 - d)[2], _eval(f, RHO0 + d)[2]
    # d²U/dρ² → η/ρ0⁴ from the left (on paper: η/ρ⁴ + 2η(1/ρ − 1/ρ0)/ρ³), 0 from the right
    np.testing.assert_allclose(left, ETA / RHO0**4, rtol=1e-5, atol=0)
    assert right == 0.0


def test_smooth_potential_is_c2_at_rho0():
    f = _potential_derivatives(smooth_potential)
    d = 1e-7 * RHO0
    left, right = _eval(f, RHO0 - d), _eval(f, RHO0 + d)
    assert right == [0.0, 0.0, 0.0]
    # on paper, near ρ0: U ≈ ½η d³/ρ0⁵, U' ≈ −(3/2)η d²/ρ0⁵, U'' ≈ 3η d/ρ0⁵; compare against Khatib's jump η/ρ0⁴
    scale = ETA / RHO0**4
    assert abs(left[2]) < 1e-6 * scale and abs(left[1]) < 1e-12 * scale * RHO0
    np.testing.assert_allclose(left[2], 3 * ETA * d / RHO0**5, rtol=1e-5, atol=0)


def test_smooth_potential_formula_and_shape():
    f = _potential_derivatives(smooth_potential)
    rho = np.geomspace(RHO_MIN, 0.9999 * RHO0, 400)
    values = np.array([_eval(f, r)[0] for r in rho])
    w = 1 / rho - 1 / RHO0
    np.testing.assert_allclose(values, 0.5 * ETA * RHO0 * w**3, rtol=1e-12, atol=0)  # rounding only
    assert np.all(np.diff(values) < 0)  # strictly decreasing on (ρ_min, ρ0)
    # agrees with Khatib's at ρ0/2 (both ½η/ρ0²), below it on (ρ0/2, ρ0), above it below ρ0/2
    np.testing.assert_allclose(_eval(f, RHO0 / 2)[0], 0.5 * ETA / RHO0**2, rtol=1e-14, atol=0)
    np.testing.assert_array_less(values[rho > 0.51 * RHO0], _khatib_numpy(rho[rho > 0.51 * RHO0]))
    np.testing.assert_array_less(_khatib_numpy(rho[rho < 0.49 * RHO0]), values[rho < 0.49 * RHO0])


@pytest.mark.parametrize("potential, derivatives", [
    # closed forms derived on paper (w = 1/ρ − 1/ρ0), evaluated at ρ_min
    (khatib_potential, lambda r, w: (0.5 * ETA * w**2, -ETA * w / r**2, ETA * (1 / r**4 + 2 * w / r**3))),
    (smooth_potential, lambda r, w: (0.5 * ETA * RHO0 * w**3, -1.5 * ETA * RHO0 * w**2 / r**2,
                                     3 * ETA * RHO0 * (w / r**4 + w**2 / r**3))),
])
def test_potential_extension_below_rho_min(potential, derivatives):
    f = _potential_derivatives(potential)
    u0, u1, u2 = derivatives(RHO_MIN, 1 / RHO_MIN - 1 / RHO0)
    for e in (-1e-3 * RHO_MIN, -0.5 * RHO_MIN, -RHO_MIN, -RHO_MIN - 0.3 * RHO0, -3 * RHO0):  # down to ρ <= 0
        value, grad, hess = _eval(f, RHO_MIN + e)
        np.testing.assert_allclose([value, grad, hess], [u0 + u1 * e + 0.5 * u2 * e**2, u1 + u2 * e, u2],
                                   rtol=1e-10, atol=0)  # the quadratic Taylor polynomial at ρ_min
    rho = np.linspace(-2 * RHO0, RHO_MIN, 200)
    out = np.array([_eval(f, r) for r in rho])
    assert np.all(np.isfinite(out))
    assert np.all(np.diff(out[:, 0]) < 0) and np.all(out[:, 2] > 0)  # increases as ρ falls, convex
    # C² at ρ_min: both sides agree to O(distance)
    below, above = np.array(_eval(f, RHO_MIN * (1 - 1e-9))), np.array(_eval(f, RHO_MIN * (1 + 1e-9)))
    np.testing.assert_allclose(below, above, rtol=1e-6, atol=0)


# --- SX and MX ------------------------------------------------------------------

def _pipeline(sym):
    """Base pose and a 3-point arm polyline -> rectangle, polyline, potentials of both."""
    q = sym.sym("q", 3)
    pts = sym.sym("pts", 2, 3)
    obs = Obstacle((1.2, 0.4), 0.15)
    rect = clearance_rectangle(q[0], q[1], q[2], 0.6, 0.4, obs, offset=-0.1)
    line = segment_clearances(pts, obs, 0.02)
    out = ca.vertcat(rect, line, clearance_polyline(pts, obs, 0.02),
                     khatib_potential(line, ETA, RHO0), smooth_potential(rect, ETA, RHO0))
    return ca.Function("f", [q, pts], [out, ca.jacobian(out, ca.vertcat(q, ca.vec(pts)))])


def test_sx_and_mx_agree():
    rng = np.random.default_rng(7)
    f_sx, f_mx = _pipeline(ca.SX), _pipeline(ca.MX)
    for _ in range(5):
        q, pts = rng.uniform(-1, 1, 3) + [1.0, 0.4, 0.0], rng.uniform(0.5, 1.8, (2, 3))
        (v_sx, j_sx), (v_mx, j_mx) = f_sx(q, pts), f_mx(q, pts)
        # same expressions in two graph types: agree to rounding
        np.testing.assert_allclose(np.array(v_mx), np.array(v_sx), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(np.array(j_mx), np.array(j_sx), rtol=1e-10, atol=1e-10)
        assert np.all(np.isfinite(np.array(j_sx)))


def test_symbolic_eta_and_rho0():
    rho, eta, rho0 = ca.MX.sym("rho"), ca.MX.sym("eta"), ca.MX.sym("rho0")
    f = ca.Function("f", [rho, eta, rho0], [smooth_potential(rho, eta, rho0)])
    np.testing.assert_allclose(float(f(RHO0 / 2, ETA, RHO0)), 0.5 * ETA / RHO0**2, rtol=1e-14, atol=0)


# --- validation -----------------------------------------------------------------

@pytest.mark.parametrize("call, message", [
    (lambda: Obstacle((0.0, 0.0), -0.1), r"obstacle radius = -0\.1 m: must be > 0"),
    (lambda: Obstacle((0.0, 0.0), 0.0), r"obstacle radius = 0\.0 m: must be > 0"),
    (lambda: Obstacle((0.0, math.nan), 0.1), r"obstacle centre = \(0\.0, nan\) m: must be two finite numbers"),
    (lambda: Obstacle((0.0, 1.0, 2.0), 0.1), r"obstacle centre .* must be two finite numbers"),
    (lambda: khatib_potential(0.1, -1.0, RHO0), r"eta = -1\.0: must be > 0"),
    (lambda: smooth_potential(0.1, ETA, 0.0), r"rho0 = 0\.0 m: must be > 0"),
    (lambda: smooth_potential(0.1, ETA, math.inf), r"rho0 = inf m: must be finite"),
    (lambda: khatib_potential(0.1, ETA, RHO0, rho_min=RHO0), r"rho_min = 0\.4 m: must be < rho0 = 0\.4 m"),
    (lambda: point_segment_distance([0, 0, 0], [0, 0], [1, 0]), r"p has shape \(3, 1\): must be a 2-vector"),
    (lambda: point_segment_distance([0, 0], [0, 0], [1, 0], delta=-1e-6), r"delta = -1e-06 m: must be >= 0"),
    (lambda: clearance_point([0, 0], Obstacle((1, 1), 0.1), -0.01), r"half_width = -0\.01 m: must be >= 0"),
    (lambda: segment_clearances(np.zeros((2, 1)), Obstacle((1, 1), 0.1)), r"points has shape \(2, 1\)"),
    (lambda: rectangle_corners(0, 0, 0, 0.0, 1.0), r"length = 0\.0 m: must be > 0"),
])
def test_validation_messages(call, message):
    with pytest.raises(InputError, match=message):
        call()
