"""The block-banded Newton engine against solve_bvp and closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from madl import build_model
from madl.config.load import parse_config
from madl.ocp.banded import solve_banded_bvp
from madl.ocp.indirect import Engine, IndirectOptions, solve_indirect
from madl.ocp.problem import build_spec
from tests.ocp.problems import link_spec, two_link_free_goal_dict


def test_linear_bvp_with_a_known_solution():
    """y'' = −ω²y, y(0) = 0, y(1) = 1: y = sin(ωt)/sin(ω); fourth order in h."""
    w = 3.0

    def fun(y):
        return np.vstack([y[1], -(w**2) * y[0]])

    def jac(y):
        J = np.zeros((2, 2, y.shape[1]))
        J[0, 1] = 1.0
        J[1, 0] = -(w**2)
        return J

    errors = []
    for m in (21, 41):
        t = np.linspace(0, 1, m)
        sol = solve_banded_bvp(fun, jac, lambda ya: (ya[:1], np.array([[1.0, 0.0]])),
                               lambda yb, p: (yb[:1] - 1.0, np.array([[1.0, 0.0]]), np.zeros((1, 0))),
                               t, np.zeros((2, m)), tol=1e-12)
        assert sol.success, sol.message
        errors.append(np.max(np.abs(sol.y[0] - np.sin(w * t) / np.sin(w))))
    assert 12 < errors[0] / errors[1] < 20  # 2^4 = 16: fourth order


@pytest.mark.parametrize("spec_fn", [
    lambda: link_spec(theta=1.0, tf=1.0),
    lambda: link_spec(link_model="nonlinear", modes=1, theta=1.0, tf=0.6, payload=0.5),
    lambda: build_spec(build_model(parse_config(two_link_free_goal_dict())), impose_bounds=False),
])
def test_banded_engine_agrees_with_solve_bvp(spec_fn):
    spec = spec_fn()
    a = solve_indirect(spec, IndirectOptions(compile=False, engine=Engine.SOLVE_BVP, tol=1e-6))
    b = solve_indirect(spec, IndirectOptions(compile=False, engine=Engine.BANDED, tol=1e-6))
    assert a.success and b.success, (a.message, b.message)
    assert "banded" in b.scheme
    np.testing.assert_allclose(b.cost, a.cost, rtol=1e-6)
    assert b.replay.h <= spec.epsilon
