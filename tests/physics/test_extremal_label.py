"""The extremal label (madl.ocp.extremal) on deflections whose spectrum is known by construction."""

from __future__ import annotations

import numpy as np

from madl.ocp.extremal import ExtremalKind, _stiffness, flexural_energy
from madl.ocp.mesh import rest_frequencies
from tests.ocp.problems import link_spec


def _states(spec, t, delta, tf=1.0):
    lay = spec.layout
    x = np.zeros((lay.nx, t.size))
    x[0] = (t / tf) ** 2 * (3 - 2 * t / tf)  # the joint: a smooth rest-to-rest motion
    x[lay.q_flex.start] = delta
    return x


def test_a_quasi_static_bend_is_smooth_and_a_vibration_is_vibrating():
    spec = link_spec(link_model="linear", modes=1, EI=800.0, tf=1.0)
    model, payload = spec.model, spec.payload
    t = np.linspace(0.0, 1.0, 4001)
    w = rest_frequencies(model, np.zeros(spec.layout.nq), payload)
    w = float(w[w > 0].min())
    a = 1e-3
    bend = a * np.sin(np.pi * t) ** 2  # bandwidth 2π rad/s, far below the link's ω
    smooth = flexural_energy(model, t, _states(spec, t, bend), payload)
    assert smooth.kind is ExtremalKind.SMOOTH and smooth.fraction < 1e-3
    # the time mean of the strain energy: ½K·a²·⟨sin⁴⟩ = ½K·a²·3/8
    K = _stiffness(model, _states(spec, t[:1], bend[:1])[:, 0], payload)[0, 0]
    assert abs(smooth.strain_j - 0.5 * K * a**2 * 3 / 8) < 1e-3 * smooth.strain_j
    # the same bend plus a vibration at the link's frequency of twice its amplitude: the vibration's share
    # of ⟨δ²⟩ is ⟨4a²sin²(ωt)sin²(πt)⟩ / (that + ⟨a²sin⁴(πt)⟩) = a² / (a² + 3a²/8) = 8/11
    vibration = 2 * a * np.sin(w * t) * np.sin(np.pi * t)
    mixed = flexural_energy(model, t, _states(spec, t, bend + vibration), payload)
    assert mixed.kind is ExtremalKind.VIBRATING
    assert abs(mixed.fraction - 8 / 11) < 0.01
    assert mixed.split_rad_s == 0.5 * w


def test_rigid_links_have_no_extremal_label():
    spec = link_spec(link_model="rigid", tf=1.0)
    t = np.linspace(0, 1, 11)
    e = flexural_energy(spec.model, t, np.zeros((spec.layout.nx, t.size)), spec.payload)
    assert e.kind is ExtremalKind.RIGID and e.summary()["vibration_fraction"] is None
