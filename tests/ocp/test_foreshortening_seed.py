"""Seed.FORESHORTENING: the linear links' optimum reached from the nonlinear links' by the homotopy in λ.

The second method is the default seed: on paper case 1 with one mode per link both converge, and they
must give the same optimum. (Where the homotopy is needed, three modes per link, the default seed fails,
so it cannot be the check there: docs/case-studies.md.)
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from madl.errors import InputError
from madl.ocp.indirect import IndirectOptions, Seed
from madl.ocp.solve import solve
from tests.conftest import paper_dict


def _spec(link_model):
    from madl.config.load import parse_config
    from madl.model.model import build_model
    from madl.ocp.problem import build_spec

    return build_spec(build_model(parse_config(paper_dict(1)), link_model), impose_bounds=False)


def test_the_homotopy_reaches_the_default_seed_s_linear_optimum():
    from madl.config.schema import LinkModel

    spec = _spec(LinkModel.LINEAR)
    direct = solve(spec, IndirectOptions())
    homotopy = solve(spec, IndirectOptions(seed=Seed.FORESHORTENING))
    assert homotopy.success and homotopy.link_model is LinkModel.LINEAR
    steps = homotopy.solver_stats["foreshortening_steps"]
    assert steps[0] == "1 success" and steps[-1] == "0 success" and homotopy.solver_stats["foreshortening_reached"] == 0
    assert "foreshortening homotopy" in homotopy.message
    # two converged solutions of one BVP, each to the collocation tolerance 1e-4 on meshes of ~2600 nodes:
    # their Simpson costs agree far better than that (measured 1.1e-9); 1e-6 would still catch another extremal
    # (the smooth and vibrating ones differ by 1.4 %) or a solve of the nonlinear model (J differs by 1.7e-5)
    assert homotopy.cost == pytest.approx(direct.cost, rel=1e-6)
    # the largest torque ratio of the two (0.70717): 1e-5 is ten times what the costs' agreement allows
    np.testing.assert_allclose(homotopy.max_torque_ratio, direct.max_torque_ratio, rtol=1e-5, atol=0)


def test_the_foreshortening_seed_is_for_linear_links_only():
    from madl.config.schema import LinkModel

    with pytest.raises(InputError, match="seed = foreshortening-homotopy.*links are nonlinear"):
        solve(_spec(LinkModel.NONLINEAR), IndirectOptions(seed=Seed.FORESHORTENING))


def test_where_the_lambda_steps_stall_pseudo_arclength_reaches_the_default_seed_s_optimum(monkeypatch):
    """The steps in λ made to stall early (the smallest step raised to 0.3, so the first failed step ends them):
    the continuation from there by pseudo-arclength in λ must still reach λ = 0 and, through the linear links' own
    solve, the optimum of the second method, the default seed."""
    from madl.config.schema import LinkModel
    from madl.ocp.indirect import homotopy

    monkeypatch.setattr(homotopy, "MIN_STEP", 0.3)
    spec = _spec(LinkModel.LINEAR)
    direct = solve(spec, IndirectOptions())
    traj = solve(spec, IndirectOptions(seed=Seed.FORESHORTENING))
    assert traj.success
    steps = traj.solver_stats["foreshortening_steps"]
    assert any(s.startswith("pseudo-arclength from") for s in steps), steps
    # the natural steps did stall (else this test would not test the branch)
    assert any(s[0].isdigit() and not s.endswith("success") for s in steps), steps
    branch = traj.solver_stats["foreshortening_branch"]
    assert branch["kind"] == "reached" and branch["foreshortening"] == 0.0 and branch["points"] >= 2
    assert traj.solver_stats["foreshortening_reached"] == 0
    # the same tolerances as above: one BVP's solution on two meshes
    assert traj.cost == pytest.approx(direct.cost, rel=1e-6)
    np.testing.assert_allclose(traj.max_torque_ratio, direct.max_torque_ratio, rtol=1e-5, atol=0)


def test_the_branch_s_point_at_lambda_zero_is_the_linear_links_optimum():
    """The branch's own end point (before any linear solve) against the default seed's linear optimum: a point of
    the λ = 0 problem is a solution of the linear links' BVP, so its states agree with that optimum to the
    collocation tolerance, not just nearby (the nonlinear optimum, λ = 1, is further away than that)."""
    from madl.config.schema import LinkModel
    from madl.ocp.indirect import homotopy

    spec = _spec(LinkModel.LINEAR)
    twin = spec.model.rederived(link_model=LinkModel.NONLINEAR)
    nonlinear = solve(dataclasses.replace(spec, model=twin, _cache={}), IndirectOptions())
    linear = solve(spec, IndirectOptions())
    guess, reached, why, stats = homotopy._follow_to_zero(spec, IndirectOptions(), twin, nonlinear, 1.0)
    assert reached == 0.0 and why == "" and stats["kind"] == "reached", why

    def gap(traj):
        return max(np.max(np.abs(np.interp(linear.t, traj.t, traj.x[k]) - linear.x[k])) for k in range(linear.x.shape[0]))

    # measured: 2.6e-3 against 0.65 for the nonlinear optimum (states of mixed units, the two meshes' nodes
    # interpolated linearly, which is most of the 2.6e-3 in the fast flexural states)
    assert gap(guess) < 0.01 * gap(nonlinear), (gap(guess), gap(nonlinear))
