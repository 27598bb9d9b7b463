"""Meshes that resolve the flexural vibration.

The links are stiff (the paper's robot: flexural modes of the free-jointed arm
near 190–1050 rad/s), so a collocation mesh must be fine enough to follow the
highest of them or it aliases: the discrete problem then has a cheap optimum
that the real robot cannot follow. We linearise the model at rest at the start
and at the goal (the joints and wheels free, as they are under the optimiser),
take the highest natural frequency ω_max of K·w = ω²·M·w, and choose

    h <= c / ω_max,

c being radians of the fastest vibration per mesh interval: 0.5 for the
initial mesh of solve_bvp (which refines it on its own), 0.25 for the direct
Hermite–Simpson mesh. The fourth-order schemes' phase error grows as (ωh)^4
per radian of vibration; measured on a stiff link, the replayed terminal miss
at c = 0.5 is 7e-4 (above epsilon = 1e-4) and at c = 0.25 it is 3e-6
(docs/optimal-control.md). The replay of every solution checks it anyway.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from madl.model.model import Model

__all__ = ["highest_frequency", "rest_frequencies", "intervals_for"]

DEFAULT_PHASE_PER_INTERVAL = 0.5


def rest_frequencies(model: Model, q: np.ndarray, payload: np.ndarray) -> np.ndarray:
    """Natural frequencies [rad/s] of the model linearised at rest at ``q`` (ascending).

    The actuated coordinates are free (zero torque), so rigid-body modes give 0.
    """
    lay = model.layout
    if lay.n_flex == 0:
        return np.zeros(0)
    key = ("rest_stiffness",)
    if key not in model._maps:  # built once per model
        x = ca.SX.sym("x", lay.nx)
        p = ca.SX.sym("p", model.parameter_layout.n_p)
        # stiffness in the coordinates matching v: q[n_base:] (wheels, joints, flex)
        K = -ca.jacobian(model.functions.bias(x, p), x[lay.n_base : lay.nq])
        model._maps[key] = ca.Function("rest_stiffness", [x, p], [K])
    x_rest = np.concatenate([np.asarray(q, float), np.zeros(lay.nv)])
    Kn = np.array(model._maps[key](x_rest, model.parameters(payload)))
    M = model.mass_matrix(q, payload)
    Kn = 0.5 * (Kn + Kn.T)
    w2 = np.linalg.eigvals(np.linalg.solve(M, Kn)).real
    return np.sqrt(np.sort(np.clip(w2, 0.0, None)))


def highest_frequency(model: Model, states: list[np.ndarray], payload: np.ndarray) -> float:
    """Largest rest frequency [rad/s] over the given states' configurations (0 when rigid)."""
    lay = model.layout
    best = 0.0
    for x in states:
        w = rest_frequencies(model, np.asarray(x)[: lay.nq], payload)
        if w.size:
            best = max(best, float(w[-1]))
    return best


def intervals_for(
    tf: float, omega_max: float, *, phase_per_interval: float = DEFAULT_PHASE_PER_INTERVAL, minimum: int = 20
) -> int:
    """Number of uniform intervals on [0, tf] with ω_max·h <= ``phase_per_interval``."""
    if omega_max <= 0:
        return minimum
    return max(minimum, int(math.ceil(tf * omega_max / phase_per_interval)))
