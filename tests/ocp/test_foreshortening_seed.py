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


def test_the_path_in_p_is_the_model_at_every_lambda():
    """The foreshortening scale λ enters p as a quadratic (G has products of the scaled kernels), so the branch's
    path through p(λ), p(λ/2) and p(0) must give the model's own p at every λ in between; the straight line
    between the ends does not (the check has power: it fails for the line)."""
    from madl.config.schema import LinkModel
    from madl.ocp.indirect.branch import path_point

    twin = _spec(LinkModel.LINEAR).model.rederived(link_model=LinkModel.NONLINEAR)
    pay = [1.5, 0.0]
    scale = 0.8
    ends = [twin.with_foreshortening(v).parameters(pay) for v in (scale, 0.5 * scale, 0.0)]
    line_gap = 0.0
    for lam in (0.7, 0.4, 0.1):
        mu = 1.0 - lam / scale
        exact = twin.with_foreshortening(lam).parameters(pay)
        np.testing.assert_allclose(path_point(ends[0], ends[2], mu, ends[1]), exact, rtol=1e-12,
                                   atol=1e-12 * np.max(np.abs(exact)))
        line_gap = max(line_gap, float(np.max(np.abs(path_point(ends[0], ends[2], mu) - exact))))
    assert line_gap > 1e-6 * np.max(np.abs(ends[0])), line_gap


def test_where_the_lambda_steps_stall_pseudo_arclength_reaches_the_default_seed_s_optimum(monkeypatch):
    """The steps in λ made to stall early (the smallest step raised to 0.3, so the first failed step ends them:
    measured, 0.5 -> 0 fails at one mode per link): the continuation from there by pseudo-arclength in λ must
    still reach λ = 0 and, through the linear links' own solve, the optimum of the second method, the default seed."""
    from madl.config.schema import LinkModel
    from madl.ocp.indirect import homotopy

    monkeypatch.setattr(homotopy, "MIN_STEP", 0.3)
    spec = _spec(LinkModel.LINEAR)
    direct = solve(spec, IndirectOptions())
    traj = solve(spec, IndirectOptions(seed=Seed.FORESHORTENING))
    assert traj.success
    steps = traj.solver_stats["foreshortening_steps"]
    # the natural steps did stall at 0.5 (else this test would not test the branch), and the branch went on from there
    assert steps[:4] == ["1 success", "0.75 success", "0.5 success", "0 not_converged"], steps
    branch = traj.solver_stats["foreshortening_branch"]
    assert branch["kind"] == "reached" and branch["from_foreshortening"] == 0.5 and branch["foreshortening"] == 0.0
    assert branch["points"] >= 2 and traj.solver_stats["foreshortening_reached"] == 0
    # the same tolerances as above: one BVP's solution on two meshes
    assert traj.cost == pytest.approx(direct.cost, rel=1e-6)
    np.testing.assert_allclose(traj.max_torque_ratio, direct.max_torque_ratio, rtol=1e-5, atol=0)


def test_the_branch_s_point_at_lambda_zero_is_the_linear_links_optimum():
    """The branch's own end point (before any linear solve), from the optimum at λ = 0.5, against the default seed's
    linear optimum: a point of the λ = 0 problem is a solution of the linear links' BVP, so its states agree with
    that optimum to about the collocation tolerance; the λ = 0.5 optimum it started from is much further away."""
    from scipy.interpolate import CubicSpline

    from madl.config.schema import LinkModel
    from madl.ocp.indirect import homotopy

    spec = _spec(LinkModel.LINEAR)
    twin = spec.model.rederived(link_model=LinkModel.NONLINEAR)
    nonlinear = solve(dataclasses.replace(spec, model=twin, _cache={}), IndirectOptions())
    half = solve(dataclasses.replace(spec, model=twin.with_foreshortening(0.5), _cache={}), IndirectOptions(),
                 guess=nonlinear)
    assert half.success
    linear = solve(spec, IndirectOptions())
    guess, branch = homotopy._follow_to_zero(spec, IndirectOptions(), twin, half, 0.5)
    assert branch.kind == "reached" and branch.foreshortening == 0.0 and branch.why == "", branch

    def gap(traj):  # the largest difference of each state, relative to that state's largest value
        x = CubicSpline(traj.t, traj.x, axis=1)(linear.t)
        return float(np.max(np.max(np.abs(x - linear.x), axis=1) / np.maximum(np.max(np.abs(linear.x), axis=1), 1e-9)))

    # measured: 2.7e-5 against 0.25 for the λ = 0.5 optimum (0.51 for the nonlinear one)
    assert gap(guess) < 1e-3 * gap(half), (gap(guess), gap(half))


def test_a_branch_that_stalls_says_where_and_the_linear_solve_starts_from_its_furthest_point(monkeypatch):
    """Two arclength steps only, from λ = 0.5: the branch stalls between 0.5 and 0, and the seed says so."""
    from madl.config.schema import LinkModel
    from madl.ocp.indirect import homotopy

    monkeypatch.setattr(homotopy, "MIN_STEP", 0.3)
    monkeypatch.setattr(homotopy, "ARCLENGTH_STEPS", 2)
    traj = solve(_spec(LinkModel.LINEAR), IndirectOptions(seed=Seed.FORESHORTENING), raise_on_failure=False)
    branch = traj.solver_stats["foreshortening_branch"]
    assert branch["kind"] == "stalled" and branch["steps"] == 2, branch
    assert 0.0 < branch["foreshortening"] < 0.5 and traj.solver_stats["foreshortening_reached"] == branch["foreshortening"]
    assert "the steps stalled at λ = 0.5" in traj.message and "stalls at λ =" in traj.message, traj.message
