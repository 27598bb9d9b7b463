"""A smooth rest-to-rest reference motion of the configured task (no optimisation).

Used by ``madl simulate CONFIG --prescribed task`` to show what vibration and
torques a plain, non-optimised motion from start to goal needs.

* Base: a differential drive is differentially flat with the wheel-axle
  midpoint P as flat output. P follows the cubic Bézier curve from P_0 to P_f
  whose end tangents point along the start and goal headings (handles of a
  third of the chord), the heading is the curve's tangent direction, and
  F = P + d·e(phi). The path therefore obeys the no-slip constraints exactly.
  Where the curve would have a cusp (goal behind the start, or facing back) the
  base would have to reverse or turn on the spot: that is refused with an error.
  The final heading equals the goal heading modulo 2π (a loop may add a turn).
* Joints: straight lines from start to goal angles.
* Timing: both follow the quintic s(t) = 10τ³ − 15τ⁴ + 6τ⁵, τ = t/tf, which
  starts and ends with zero velocity and acceleration.
"""

from __future__ import annotations

import numpy as np

from madl.errors import ConfigError
from madl.model.model import Model
from madl.model.task import task_states
from madl.sim.prescribed import PrescribedMotion

__all__ = ["quintic", "task_reference_motion"]


def quintic(tau: np.ndarray) -> np.ndarray:
    """Rest-to-rest timing law s(τ) on [0, 1]."""
    tau = np.clip(tau, 0.0, 1.0)
    return tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)


def task_reference_motion(model: Model, n: int = 2001) -> PrescribedMotion:
    """The reference motion of the model's task, sampled at ``n`` times over [0, tf]."""
    start, goal, tf = task_states(model)
    lay = model.layout
    t = np.linspace(0.0, tf, n)
    s = quintic(t / tf)
    q0, q1 = start.q, goal.q
    joints = q0[lay.q_joints, None] + (q1[lay.q_joints] - q0[lay.q_joints])[:, None] * s[None, :]
    if lay.fixed_base:
        return PrescribedMotion(t=t, joints=joints)
    d = model.params.base.mount_offset
    phi0, phi1 = q0[2], q1[2]
    e0, e1 = np.array([np.cos(phi0), np.sin(phi0)]), np.array([np.cos(phi1), np.sin(phi1)])
    P0 = q0[0:2] - d * e0
    P1 = q1[0:2] - d * e1
    chord = float(np.linalg.norm(P1 - P0))
    if chord < 1e-9:
        raise ConfigError("task: start and goal base positions coincide; the reference motion needs a drive")
    handles = np.array([P0, P0 + chord / 3 * e0, P1 - chord / 3 * e1, P1])
    w = np.array([(1 - s) ** 3, 3 * s * (1 - s) ** 2, 3 * s**2 * (1 - s), s**3])
    P = handles.T @ w
    dw = np.array([-3 * (1 - s) ** 2, 3 * (1 - s) ** 2 - 6 * s * (1 - s), 6 * s * (1 - s) - 3 * s**2, 3 * s**2])
    tangent = handles.T @ dw
    speed = np.linalg.norm(tangent, axis=0)
    phi = np.unwrap(np.arctan2(tangent[1], tangent[0]))
    phi += np.round((phi0 - phi[0]) / (2 * np.pi)) * 2 * np.pi
    # a cusp (the tangent passing through zero) would need the base to stop and reverse
    # or turn on the spot: the heading would jump, so refuse it rather than return nonsense
    if speed.min() < 0.05 * chord or np.max(np.abs(np.diff(phi))) > 0.05:
        raise ConfigError(
            "task: the smooth reference path from the start to the goal pose would need the base to "
            "reverse or turn on the spot (the goal lies behind the start or faces back); "
            "give a --prescribed table instead"
        )
    mismatch = np.angle(np.exp(1j * (phi[-1] - phi1)))
    if abs(mismatch) > 1e-6:  # pragma: no cover - the Bezier end tangent is the goal heading
        raise ConfigError("task: the reference path does not end on the goal heading")
    F = P + d * np.vstack([np.cos(phi), np.sin(phi)])
    return PrescribedMotion(t=t, joints=joints, base_path=np.vstack([F, phi]))
