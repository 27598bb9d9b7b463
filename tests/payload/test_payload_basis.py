"""The payload lives in one place (issue 12): the clamped-mass modes follow the payload being solved, so a
search's trajectory at m is the trajectory of a config that says m, and a result folder reproduces itself."""

from __future__ import annotations

import json

import numpy as np

from madl.config.load import parse_config
from madl.io.trajectory import save_trajectory
from madl.model.model import build_model
from madl.ocp.indirect import IndirectOptions
from madl.ocp.problem import build_spec
from madl.ocp.solve import solve
from madl.payload.search import search_bisection, touch_evaluator
from tests.ocp.problems import link_dict

OPTIONS = IndirectOptions(compile=False)


def _config(payload: float, **extra):
    d = link_dict(link_model="linear", modes=1, EI=200.0, theta=1.0, tf=1.0, stall=20.0, slope=1.0, payload=payload)
    d["arm"]["mode_basis"] = "clamped_mass"
    d["arm"].update(extra)
    return parse_config(d)


def test_the_search_trajectory_at_m_is_the_solve_of_a_config_that_says_m(tmp_path):
    config = _config(0.0)
    spec = build_spec(build_model(config), impose_bounds=True)
    res = search_bisection(touch_evaluator(spec, OPTIONS), m_min=0.5, step=0.5, e=0.05, max_jump=0.5)
    m = res.payload_max_kg
    assert res.success and m > 0.5
    traj = res.trajectory
    assert traj.basis_payload_kg == m  # the modes were built for the payload solved
    # the same payload written in a config: the same model, the same optimum
    fresh_spec = build_spec(build_model(_config(m)), impose_bounds=False)
    assert fresh_spec.basis_payload_kg == m
    fresh = solve(fresh_spec, OPTIONS)
    assert abs(fresh.cost - traj.cost) <= 1e-6 * traj.cost
    np.testing.assert_allclose(fresh.x[:, -1], traj.x[:, -1], atol=1e-6)
    # the folder stores the config as solved: its payload is m, and re-solving it reproduces the cost
    save_trajectory(traj, tmp_path / "t", config=config)
    stored = json.loads((tmp_path / "t" / "summary.json").read_text())
    assert stored["config_as_solved"]["payload"]["mass"] == m
    again = solve(build_spec(build_model(parse_config(stored["config_as_solved"])), impose_bounds=False), OPTIONS)
    assert abs(again.cost - traj.cost) <= 1e-6 * traj.cost


def test_a_frozen_basis_is_another_model_and_says_so():
    follow = build_spec(build_model(_config(0.0)), payload_mass=2.0, impose_bounds=False)
    frozen = build_spec(build_model(_config(0.0, basis_payload=0.5)), payload_mass=2.0, impose_bounds=False)
    assert follow.basis_payload_kg == 2.0 and frozen.basis_payload_kg == 0.5
    x = np.zeros(follow.layout.nx)
    x[follow.layout.nq + 0] = 1.0
    u = np.array([3.0])
    f_follow = follow.model.f(x, u, follow.payload)
    f_frozen = frozen.model.f(x, u, frozen.payload)
    assert np.max(np.abs(f_follow - f_frozen)) > 1e-3 * np.max(np.abs(f_follow))  # a different model


def test_a_payload_search_builds_and_compiles_nothing_for_payloads_it_has_not_solved():
    """Issue 13, item 4: what depends on the payload (its mass, the clamped-mass basis that follows it) is a
    parameter of the compiled functions. A first search loads or compiles what it needs; a second one, at payloads
    the first never solved, adds no compiled function (none compiled, none loaded from the disk cache either) and
    solves on the same TPBVP functions."""
    import pytest

    from madl import codegen
    from madl.ocp.indirect.tpbvp import tpbvp_functions

    if codegen.compiler_available() is None:
        pytest.skip("no C compiler: nothing is compiled or loaded to count")
    spec = build_spec(build_model(_config(0.0)), impose_bounds=True)
    options = IndirectOptions()  # compiled, as a user's search is
    first = search_bisection(touch_evaluator(spec, options), m_min=0.5, step=0.5, e=0.05, max_jump=0.5)
    assert first.success, first.message
    bounded = tpbvp_functions(spec, bounded=True, compile=True)  # (built here if the first search had no need)
    loaded, compiled = len(codegen._loaded), codegen.compile_stats.compiled
    assert loaded > 0  # the searches run on compiled functions, which are what is counted
    second = search_bisection(touch_evaluator(spec, options), m_min=0.37, step=0.61, e=0.03, max_jump=0.61)
    assert second.success, second.message
    unseen = {a.payload_kg for a in second.attempts} - {a.payload_kg for a in first.attempts}
    assert len(unseen) >= 3
    assert len(codegen._loaded) == loaded and codegen.compile_stats.compiled == compiled
    assert tpbvp_functions(spec.with_payload(min(unseen)), bounded=True, compile=True) is bounded
    assert tpbvp_functions(spec.with_payload(max(unseen)), bounded=True, compile=True) is bounded
