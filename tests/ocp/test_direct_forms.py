"""The direct transcription's two forms of the equations of motion solve the same discrete problem.

Implicit (accelerations as NLP variables, M_r(q)·a = h + S·u as constraints) and explicit (ẋ = f(x, u)
with the mass-matrix inverse) differ only in IPOPT's path; from the same start, on a problem with one
optimum, they must agree to IPOPT's tolerance, and both agree with the indirect solution.
"""

from __future__ import annotations

import numpy as np
import pytest

from madl.ocp.direct import DirectOptions, Dynamics, solve_direct
from madl.ocp.indirect import IndirectOptions, solve_indirect
from tests.ocp.problems import link_spec, paper_spec


@pytest.mark.parametrize("spec_fn", [
    lambda: link_spec(link_model="nonlinear", modes=2, theta=1.0, tf=0.6, payload=0.5),
    lambda: link_spec(link_model="linear", modes=1, theta=1.0, tf=1.0, stall=5.0, slope=1.0, bounds=True),
    pytest.param(lambda: paper_spec("nonlinear", modes=1, payload=2.0), marks=pytest.mark.slow),
], ids=["one-link-2-modes", "one-link-bounded", "paper-case1-1-mode"])
def test_implicit_and_explicit_dynamics_reach_the_same_optimum(spec_fn):
    spec = spec_fn()
    start = solve_indirect(spec.with_bounds(False))  # the same start for both forms
    implicit = solve_direct(spec, DirectOptions(dynamics=Dynamics.IMPLICIT), guess=start)
    explicit = solve_direct(spec, DirectOptions(dynamics=Dynamics.EXPLICIT), guess=start)
    assert "implicit" in implicit.scheme and "explicit" in explicit.scheme
    # the same discrete problem, solved by IPOPT to tol 1e-8: the costs agree far below the mesh error
    np.testing.assert_allclose(implicit.cost, explicit.cost, rtol=1e-7, atol=0)
    # the cost is flat along the fastest mode: IPOPT's 1e-8 on the KKT conditions fixes u there only to
    # ~1e-4 of its peak (measured: 1.2e-4 on the two-mode link, at 6 of 5385 values)
    np.testing.assert_allclose(implicit.u, explicit.u, rtol=0, atol=5e-4 * np.max(np.abs(explicit.u)))
    indirect = solve_indirect(spec, IndirectOptions())
    # a different scheme on a different mesh: agreement to the mesh error (ω·h <= 0.25 on both)
    np.testing.assert_allclose(indirect.cost, implicit.cost, rtol=1e-5, atol=0)


def test_auto_takes_the_explicit_form_for_rigid_links_and_the_implicit_one_for_flexible_links():
    rigid = solve_direct(link_spec(theta=1.0, tf=1.0), DirectOptions(compile=False))
    flexible = solve_direct(link_spec(link_model="linear", modes=1, theta=1.0, tf=1.0), DirectOptions(compile=False))
    assert "explicit" in rigid.scheme and "implicit" in flexible.scheme
