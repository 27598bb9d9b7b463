"""Damping of the links' vibration, against the closed forms of linear vibration theory.

* Kelvin–Voigt damping (``kelvin_voigt`` β, bending moment EI·(κ + β·κ̇)) makes the damping matrix
  proportional to the stiffness, C = β·K. A linear system M ẍ + β K ẋ + K x = 0 has the undamped mode
  shapes, and each mode of frequency ω the damping ratio ζ = β·ω/2 (proportional damping): for the whole
  robot at rest, joints free and base on its wheels, whatever its modes.
* Modal damping (``damping_ratio`` ζ_k) is the ratio of the generating problem's modes: a link clamped at
  its joint carrying its tip load. With the joint held, those are the link's exact modes, so the held link
  vibrates at the basis's frequencies ω_k with the ratios ζ_k.
"""

from __future__ import annotations

import numpy as np
import pytest

from madl.config.load import parse_config
from madl.model.model import build_model
from tests.conftest import paper_dict, single_link_dict


def _oscillatory(A: np.ndarray) -> np.ndarray:
    ev = np.linalg.eigvals(A)
    ev = ev[ev.imag > 1.0]
    return ev[np.argsort(np.abs(ev))]


@pytest.mark.parametrize("link_model", ["linear", "nonlinear"])
def test_kelvin_voigt_damps_every_robot_mode_by_beta_omega_over_two(link_model):
    beta = 1.2e-4  # s: ζ = 1 % near 170 rad/s, 5.7 % near 950 rad/s
    d = paper_dict(2)
    undamped = build_model(parse_config({**d, "link_model": link_model}))
    for link in d["arm"]["links"]:
        link["kelvin_voigt"] = beta
    damped = build_model(parse_config({**d, "link_model": link_model}))
    x0 = np.zeros(damped.layout.nx)
    x0[damped.layout.q_joints] = [1.5, 2.0]  # case 1's start, at rest
    u0 = np.zeros(damped.layout.nu)
    lam = _oscillatory(damped.jac_f(x0, u0)[0])
    omega = np.sort(_oscillatory(undamped.jac_f(x0, u0)[0]).imag)
    assert lam.size == 4 and 150 < omega[0] < omega[-1] < 1100  # the four flexural modes of the robot
    # proportional damping: |λ| is the undamped frequency, and −Re λ = ζ ω with ζ = β ω / 2
    np.testing.assert_allclose(np.sort(np.abs(lam)), omega, rtol=1e-8)
    np.testing.assert_allclose(-lam.real / np.abs(lam), beta * np.abs(lam) / 2, rtol=1e-6)


def _held_joint_state_matrix(model):
    """[[0, I], [−M⁻¹K, −M⁻¹C]] of the flexible coordinates with the joint held, at rest.

    K and C by central differences of the bias term in q_f and v_f: at rest without gravity it is
    h_f = −K q_f − C v_f + (terms quadratic in the rates), so the differences are exact to round-off.
    """
    lay = model.layout
    x0 = np.zeros(lay.nx)
    n = lay.n_flex
    K, C = np.zeros((n, n)), np.zeros((n, n))
    h = 1e-6
    for k in range(n):
        for mat, index in ((K, lay.q_flex.start + k), (C, lay.nq + lay.v_flex.start + k)):
            dx = np.zeros(lay.nx)
            dx[index] = h
            mat[:, k] = -(model.bias(x0 + dx)[lay.v_flex] - model.bias(x0 - dx)[lay.v_flex]) / (2 * h)
    M = model.mass_matrix(x0[: lay.nq])[lay.v_flex, lay.v_flex]
    Minv = np.linalg.inv(M)
    return np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ C]])


@pytest.mark.parametrize("link_model", ["linear", "nonlinear"])
def test_modal_damping_ratio_is_that_of_the_held_links_modes(link_model):
    zeta = [0.02, 0.05]
    d = single_link_dict(2, basis="clamped_mass", payload=1.0, link_model=link_model)
    d["arm"]["links"][0]["damping_ratio"] = zeta
    model = build_model(parse_config(d))
    lam = _oscillatory(_held_joint_state_matrix(model))
    basis = model.basis(0)
    np.testing.assert_allclose(np.abs(lam), basis.frequencies, rtol=1e-6)
    np.testing.assert_allclose(-lam.real / np.abs(lam), zeta, rtol=1e-6)


def test_kelvin_voigt_must_be_a_finite_number_of_seconds():
    from madl.errors import ConfigError

    d = paper_dict(1)
    for bad in (-1e-4, float("inf"), "soft"):
        d["arm"]["links"][0]["kelvin_voigt"] = bad
        with pytest.raises(ConfigError, match=r"arm\.links\.0\.kelvin_voigt|arm\.links\[0\]\.kelvin_voigt"):
            parse_config(d)
