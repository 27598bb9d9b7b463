"""Seed.FORESHORTENING: the linear links' optimum reached from the nonlinear links' by the homotopy in λ.

The second method is the default seed: on paper case 1 with one mode per link both converge, and they
must give the same optimum. (Where the homotopy is needed, three modes per link, the default seed fails,
so it cannot be the check there: docs/case-studies.md.)
"""

from __future__ import annotations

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
