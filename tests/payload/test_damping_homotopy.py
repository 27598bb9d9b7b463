"""The damping homotopy: undamped optima reached from damped ones at a fixed payload, and the touch search on it.

The second method is the problem's own solve: on paper case 1 with one mode per link the undamped optimum
converges from the default seed and by warm starts in the payload, so the homotopy must land on it.
(Where the homotopy is needed, two modes per link undamped, the problem's own branch cannot be followed past
0.53 kg: docs/optimal-control.md, *Speed*.)
"""

from __future__ import annotations

import numpy as np
import pytest

from madl.config.load import parse_config
from madl.config.schema import LinkModel
from madl.errors import InputError
from madl.model.model import build_model
from madl.ocp.indirect import IndirectOptions
from madl.ocp.problem import build_spec
from madl.ocp.solve import solve
from madl.payload.damping import damped_touch_evaluator, damping_twin, descend_damping
from madl.payload.result import SeedRoute
from madl.payload.search import touch_evaluator
from tests.conftest import paper_dict

BETA = 1.2e-4  # s, the damping of docs/case-studies.md, *Damping*


def _spec(kelvin_voigt: float = 0.0, payload: float = 0.5):
    data = paper_dict(1)
    for link in data["arm"]["links"]:
        link["kelvin_voigt"] = kelvin_voigt
    return build_spec(build_model(parse_config(data)), payload_mass=payload, impose_bounds=False)


def test_added_damping_is_the_configured_kelvin_voigt_damping():
    """The undamped robot derived with its damping terms and β added in p has the f of the robot configured with β
    (derived on its own); with nothing added, the f of the undamped one."""
    undamped, damped = _spec(0.0), _spec(BETA)
    twin = damping_twin(undamped.model)
    assert twin is not undamped.model and damping_twin(damped.model) is damped.model
    lay = twin.layout
    rng = np.random.default_rng(11)
    for m in (0.5, 4.0):
        pay = undamped.model.payload_vector(m)
        added = twin.with_added_damping(BETA)
        assert added.derivation_key == twin.derivation_key  # the same functions
        for _ in range(3):
            x = np.r_[rng.uniform(-1, 1, lay.nq), rng.standard_normal(lay.nv)]
            x[lay.q_flex] *= 0.05
            u = rng.uniform(-20, 20, lay.nu)
            f_damped = np.asarray(damped.model.functions.f(x, u, damped.model.parameters(pay))).ravel()
            f_added = np.asarray(added.functions.f(x, u, added.parameters(pay))).ravel()
            f_own = np.asarray(undamped.model.functions.f(x, u, undamped.model.parameters(pay))).ravel()
            f_zero = np.asarray(twin.functions.f(x, u, twin.parameters(pay))).ravel()
            scale = np.max(np.abs(f_damped))
            # two derivations of the same equations: equal to rounding
            np.testing.assert_allclose(f_added, f_damped, rtol=0, atol=1e-11 * scale)
            np.testing.assert_allclose(f_zero, f_own, rtol=0, atol=1e-11 * scale)
            assert np.max(np.abs(f_damped - f_own)) > 1e-6 * scale  # the damping matters at these states
    with pytest.raises(InputError, match="added damping = -1e-05 s: must be a Kelvin–Voigt β >= 0 s"):
        twin.with_added_damping(-1e-5)
    with pytest.raises(InputError, match="derived without damping terms for its undamped links"):
        undamped.model.with_added_damping(BETA)
    rigid = build_model(parse_config(paper_dict(1)), link_model=LinkModel.RIGID)
    with pytest.raises(InputError, match="the links have no flexural modes"):
        rigid.with_added_damping(BETA)


def test_the_descent_lands_on_the_undamped_optimum():
    undamped = _spec(0.0)
    own = solve(undamped, IndirectOptions())
    damped = solve(_spec(BETA), IndirectOptions())
    assert damped.cost != pytest.approx(own.cost, rel=1e-4)  # the damping matters: the check can fail
    traj, solves, steps = descend_damping(undamped, IndirectOptions(), damped, BETA)
    assert traj.success and solves == len(steps) >= 2 and steps[-1] == "0 s success"
    # two converged solutions of one BVP, each to the collocation tolerance (1e-4) on ~2600 nodes: their costs
    # agree far better than the damping's effect on J (4e-4 here)
    assert traj.cost == pytest.approx(own.cost, rel=1e-6)
    np.testing.assert_allclose(traj.max_torque_ratio, own.max_torque_ratio, rtol=1e-5, atol=0)
    assert traj.h <= undamped.epsilon  # replayed on the undamped model


def test_the_damped_route_evaluates_the_same_touch_attempts():
    undamped = _spec(0.0)
    plain = touch_evaluator(undamped.with_bounds(False), IndirectOptions())
    routed = damped_touch_evaluator(undamped, IndirectOptions(), added_kelvin_voigt=BETA)
    a0, b0 = plain(0.5, None), routed(0.5, None)
    a1, b1 = plain(1.0, a0), routed(1.0, b0)
    for a, b in ((a0, b0), (a1, b1)):
        assert a.converged and b.converged and b.route is SeedRoute.DAMPING
        assert b.cost == pytest.approx(a.cost, rel=1e-6)  # as above
        assert b.max_torque_ratio == pytest.approx(a.max_torque_ratio, rel=1e-5)
        assert "damping homotopy" in b.trajectory.message
    assert b1.n_solves > 1 and b1.continued_from_kg == 0.5
    # and the descent started from a damped optimum: its first step (a quarter of β) is not the last
    assert "0 s success" in b0.trajectory.message and "3e-05 s success" in b0.trajectory.message


def test_damping_homotopy_errors():
    from madl.ocp.direct import DirectOptions

    spec = _spec(0.0)
    with pytest.raises(InputError, match="added Kelvin–Voigt β = 0 s: must be > 0 s"):
        damped_touch_evaluator(spec, IndirectOptions(), added_kelvin_voigt=0)
    with pytest.raises(InputError, match="added Kelvin–Voigt β = True s: must be > 0 s"):
        damped_touch_evaluator(spec, IndirectOptions(), added_kelvin_voigt=True)
    with pytest.raises(InputError, match="IndirectOptions.seed = 'homotopy': must be a Seed"):
        IndirectOptions(seed="homotopy")
    with pytest.raises(InputError, match="use method = indirect"):
        damped_touch_evaluator(spec, DirectOptions())


@pytest.mark.slow
def test_the_damping_homotopy_s_touch_madl_is_the_problem_s_own():
    """Case 1, one mode per link, undamped: 6.591 kg (joint 2) by the plain search (docs/case-studies.md); the
    search through the damped branch must find the same payload, bound by the same motor."""
    from madl.payload.result import Criterion
    from madl.payload.study import find_madl

    spec = _spec(0.0)
    own = find_madl(spec, Criterion.TOUCH)
    routed = find_madl(spec, Criterion.TOUCH, damping_homotopy=BETA)
    assert own.result.status.value == routed.result.status.value == "bound"
    # both bisections stop within e = 0.1 kg of the same boundary; the attempts near it agree to the solves'
    # accuracy, so the reported payloads differ by less than e
    assert abs(routed.result.payload_max_kg - own.result.payload_max_kg) < 0.1
    assert routed.result.trajectory.binding_actuator == own.result.trajectory.binding_actuator == "tau_2"
