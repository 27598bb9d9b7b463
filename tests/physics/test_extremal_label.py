"""The extremal label (madl.ocp.extremal) on motions simulated from torques whose character is known.

A link driven by a torque far slower than its flexural frequency bends quasi-statically; the same torque
with a component at that frequency (resonant forcing) makes it vibrate. The forward simulation is
independent of the label's slow-manifold formula, so the label must find each.
"""

from __future__ import annotations

import numpy as np

from madl.ocp.extremal import ExtremalKind, flexural_energy
from madl.ocp.mesh import rest_frequencies
from madl.sim.simulate import Integrator, simulate
from tests.ocp.problems import link_spec


def _run(spec, torque, tf=1.0):
    t = np.linspace(0.0, tf, 4001)
    sim = simulate(spec.model, spec.x0, torque, tf, payload=spec.payload, method=Integrator.LSODA, t_eval=t)
    u = np.array([torque(tk) for tk in sim.t]).T
    return flexural_energy(spec.model, sim.t, sim.x, u, spec.payload)


def test_slow_torque_bends_quasi_statically_and_resonant_torque_vibrates():
    spec = link_spec(link_model="linear", modes=1, EI=800.0, tf=1.0)
    w = rest_frequencies(spec.model, spec.x0[: spec.layout.nq], spec.payload)
    w = float(w[w > 0].max())  # the free-joint flexural frequency, about 290 rad/s

    def slow(t):  # a smooth rest-to-rest torque, zero rate at both ends
        return np.array([5.0 * np.sin(2 * np.pi * t) * np.sin(np.pi * t) ** 2])

    def resonant(t):
        return slow(t) + np.array([2.0 * np.sin(w * t)])

    smooth = _run(spec, slow)
    assert smooth.kind is ExtremalKind.SMOOTH, smooth
    assert smooth.ratio < 1.0  # what vibrates is small against the quasi-static bend
    assert smooth.strain_j > 0
    # the quasi-static part carries the strain energy: strain ≈ quasi-static (within the small vibration)
    assert abs(smooth.strain_j - smooth.quasi_static_j) < 0.5 * smooth.quasi_static_j
    shaken = _run(spec, resonant)
    assert shaken.kind is ExtremalKind.VIBRATING, shaken
    assert shaken.ratio > 10 * max(smooth.ratio, 1.0)


def test_rigid_links_have_no_extremal_label():
    spec = link_spec(link_model="rigid", tf=1.0)
    t = np.linspace(0, 1, 11)
    e = flexural_energy(spec.model, t, np.zeros((spec.layout.nx, t.size)), np.zeros((1, t.size)), spec.payload)
    assert e.kind is ExtremalKind.RIGID and e.summary()["vibration_ratio"] is None
