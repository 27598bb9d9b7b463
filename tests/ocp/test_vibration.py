"""Case study 2's measures and its claim: minimum vibration vibrates less than minimum effort.

Oracles:
* the flexural energy against the model's own kinetic + strain energy (the
  Lagrangian's T and V, evaluated from the kinematics, not from the mass
  matrix) in states whose rigid rates are zero;
* optimality: each trajectory minimises its own cost, so evaluating both costs
  on both trajectories must give J_vib(vib) <= J_vib(effort) and
  J_eff(effort) <= J_eff(vib);
* the free response after a rest-to-rest manoeuvre: the residual energy is
  what the replay leaves, and zero deflection at rest stays zero.
"""

from __future__ import annotations

import numpy as np
import pytest

from madl.config.schema import CostPreset
from madl.ocp.indirect import solve_indirect
from madl.studies.vibration import flexural_energy, vibration_measures, with_cost
from tests.ocp.problems import link_spec


def _states(spec, n=5, seed=3):
    L = spec.layout
    rng = np.random.default_rng(seed)
    x = np.zeros((L.nx, n))
    x[L.q_joints] = rng.uniform(-1, 1, (L.q_joints.stop - L.q_joints.start, n))
    x[L.q_flex] = rng.uniform(-0.02, 0.02, (L.n_flex, n))
    x[L.nq + L.v_flex.start : L.nq + L.v_flex.stop] = rng.uniform(-2, 2, (L.n_flex, n))
    return x


@pytest.mark.parametrize("link_model", ["linear", "nonlinear"])
def test_flexural_energy_is_the_lagrangian_energy_when_the_rigid_rates_are_zero(link_model):
    spec = link_spec(link_model=link_model, modes=2, payload=0.5)
    model = spec.model
    x = _states(spec)
    T, V = model.energy(x, spec.payload)
    E = flexural_energy(model, x, spec.payload)
    assert np.allclose(E, T + V, rtol=1e-10, atol=1e-12)
    # one column, the same number
    assert flexural_energy(model, x[:, 0], spec.payload)[0] == pytest.approx(E[0], rel=1e-12)
    # rigid links have none
    rigid = link_spec(link_model="rigid", modes=0)
    assert np.all(flexural_energy(rigid.model, np.zeros((rigid.layout.nx, 3)), rigid.payload) == 0)


def _quadrature_cost(traj, weights, layout) -> float:
    """½∫ uᵀRu + vᵀWv v dt by the trapezoid rule on the trajectory's grid (eq. 3.1, Wp = 0 here)."""
    v = traj.x[layout.nq :]
    integrand = np.einsum("in,i,in->n", traj.u, weights.R, traj.u) + np.einsum("in,i,in->n", v, weights.Wv, v)
    return 0.5 * float(np.trapezoid(integrand, traj.t))


@pytest.fixture(scope="module")
def both_costs():
    base = link_spec(link_model="nonlinear", modes=1, EI=200.0, theta=1.2, tf=0.8, payload=0.5)
    out = {}
    for preset in (CostPreset.MIN_EFFORT, CostPreset.MIN_VIBRATION):
        spec = with_cost(base, preset)
        traj = solve_indirect(spec, raise_on_failure=True)
        out[preset] = (spec, traj)
    return out


def test_each_trajectory_is_cheapest_for_its_own_cost_and_min_vibration_vibrates_less(both_costs):
    (s_e, t_e), (s_v, t_v) = both_costs[CostPreset.MIN_EFFORT], both_costs[CostPreset.MIN_VIBRATION]
    L = s_e.layout
    J = {(a, b): _quadrature_cost(t, s.weights, L) for a, (s, _) in both_costs.items() for b, (_, t) in both_costs.items()}
    E, V = CostPreset.MIN_EFFORT, CostPreset.MIN_VIBRATION
    # the quadrature reproduces the solver's own cost
    assert J[E, E] == pytest.approx(t_e.cost, rel=1e-3)
    assert J[V, V] == pytest.approx(t_v.cost, rel=1e-3)
    assert J[E, E] < J[E, V]  # effort is cheapest on the min-effort trajectory
    assert J[V, V] < J[V, E]  # and the vibration cost on the min-vibration one
    m_e = vibration_measures(s_e.model, t_e)
    m_v = vibration_measures(s_v.model, t_v)
    assert m_v.mean_flexural_energy_J < 0.5 * m_e.mean_flexural_energy_J
    assert m_v.rms_tip_deflection_m[0] < m_e.rms_tip_deflection_m[0]


def test_residual_vibration_is_what_the_replay_leaves(both_costs):
    spec, traj = both_costs[CostPreset.MIN_EFFORT]
    m = vibration_measures(spec.model, traj, after_s=0.3)
    # rest-to-rest within epsilon: the replayed end state carries (almost) no flexural energy,
    # and the free response from it stays far below the manoeuvre's deflection
    assert m.residual_flexural_energy_J == pytest.approx(float(flexural_energy(spec.model, traj.replay.x_final, traj.payload)[0]))
    assert m.residual_flexural_energy_J < 1e-3 * m.peak_flexural_energy_J
    assert m.residual_tip_amplitude_m[0] < 0.05 * m.peak_tip_deflection_m[0]
    assert m.after_s == 0.3


def test_bad_after_window_is_refused(both_costs):
    from madl.errors import InputError

    spec, traj = both_costs[CostPreset.MIN_EFFORT]
    with pytest.raises(InputError, match=r"after_s = -1.0 s: must be > 0"):
        vibration_measures(spec.model, traj, after_s=-1.0)
