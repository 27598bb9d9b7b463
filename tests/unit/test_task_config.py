"""Task cost, accuracy and free-goal fields: presets, overrides, clear errors."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from madl import build_model
from madl.config.load import parse_config
from madl.errors import ConfigError
from madl.ocp.problem import CostWeights, build_spec
from tests.conftest import paper_dict


def _cfg(**task_changes):
    d = copy.deepcopy(paper_dict(1))
    d["task"].update(task_changes)
    return d


def test_presets_follow_the_paper():
    model = build_model(parse_config(_cfg()))
    L = model.layout
    w = build_spec(model).weights
    np.testing.assert_array_equal(w.R, np.ones(L.nu))  # eq. 4.1: R = diag(1), Wp = Wv = 0
    assert not w.Wp.any() and not w.Wv.any()
    vib = CostWeights.from_config(parse_config(_cfg(cost={"preset": "min_vibration"})).task.cost, L)
    np.testing.assert_array_equal(vib.R, np.full(L.nu, 0.01))  # section 4.2
    np.testing.assert_array_equal(vib.Wv[L.v_flex], 1.0)
    np.testing.assert_array_equal(vib.Wv[L.v_actuated], 0.0)


def test_weights_override_with_a_number_or_a_list():
    model = build_model(parse_config(_cfg(cost={"preset": "min_effort", "R": 2.0, "Wv": [0.0] * 4 + [3.0] * 2})))
    w = build_spec(model).weights
    np.testing.assert_array_equal(w.R, 2.0)
    np.testing.assert_array_equal(w.Wv, [0, 0, 0, 0, 3, 3])


def test_wrong_weight_length_names_the_field():
    model = build_model(parse_config(_cfg(cost={"Wp": [1.0, 2.0]})))
    with pytest.raises(ConfigError, match=r"task.cost.Wp has 2 values: must be 9"):
        build_spec(model)


@pytest.mark.parametrize("bad,match", [
    ({"cost": {"R": 0.0}}, "must be > 0"),
    ({"cost": {"Wv": -1.0}}, r"task.cost.Wv = -1.0: must be >= 0"),
    ({"cost": {"preset": "fastest"}}, "min_effort"),
    ({"epsilon": 0.0}, r"task.epsilon = 0.0: must be > 0"),
])
def test_bad_task_values_are_rejected(bad, match):
    with pytest.raises(ConfigError, match=match):
        parse_config(_cfg(**bad))


def test_free_needs_an_end_effector_and_only_on_the_goal():
    d = _cfg()
    d["task"]["goal"]["free"] = True
    with pytest.raises(ConfigError, match="free = true needs end_effector"):
        parse_config(d)
    d = _cfg()
    d["task"]["start"] = {"end_effector": [0.5, -0.08], "base": {"x": 0.75, "y": -0.5, "phi_deg": 0}, "free": True}
    with pytest.raises(ConfigError, match="only the goal can be left free"):
        parse_config(d)


def test_free_goal_fixes_the_tip_the_flexure_and_the_rates_only():
    d = _cfg()
    d["task"]["goal"] = {"end_effector": [3.31, -0.25], "free": True}
    model = build_model(parse_config(d))
    spec = build_spec(model)
    L = model.layout
    assert spec.terminal.tip_goal.tolist() == [3.31, -0.25]
    assert not spec.terminal.fixed[: L.n_base + L.n_wheels + L.n_links].any()
    assert spec.terminal.fixed[L.q_flex].all() and spec.terminal.fixed[L.nq :].all()
    # the guessed final state reaches the tip target (rigid IK from a shifted base)
    np.testing.assert_allclose(model.tip(spec.terminal.x_goal[: L.nq]), [3.31, -0.25], atol=1e-9)


@pytest.mark.parametrize("cls,kw,match", [
    ("DirectOptions", {"intervals": 0}, r"DirectOptions.intervals = 0: must be >= 1"),
    ("DirectOptions", {"tol": -1.0}, r"DirectOptions.tol = -1.0: must be > 0"),
    ("DirectOptions", {"ipopt": (("mu_init",),)}, r"DirectOptions.ipopt = .*: must be \(name, value\) pairs"),
    ("IndirectOptions", {"tol": float("nan")}, r"IndirectOptions.tol = nan"),
    ("IndirectOptions", {"saturation_widths": (0.1, 0.0)}, r"saturation_widths"),
])
def test_solver_options_reject_nonsense(cls, kw, match):
    import madl.ocp
    from madl.errors import InputError

    with pytest.raises(InputError, match=match):
        getattr(madl.ocp, cls)(**kw)
