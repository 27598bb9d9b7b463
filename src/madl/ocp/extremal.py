"""Which extremal a flexible-link trajectory is: smooth (quasi-static bending) or vibrating.

Minimum effort with flexible links has more than one extremal (docs/optimal-control.md): a smooth one,
whose links bend quasi-statically under the motion's loads, and a vibrating one, whose links oscillate at
a natural frequency and let that vibration do part of the torques' work.

The quasi-static deflection is the slow manifold of the equations of motion M_r·a = h + S·u split into
rigid (r: wheels and joints) and flexural (f) rows (a singular perturbation in the links' stiffness, to
first order): with the flexural accelerations neglected, the rigid rows give the rigid accelerations the
torques cause, a_r = M_rr⁻¹(h_r + S_r·u), and the flexural rows the deflection that carries them,

    K·δ_qs = h_f − M_fr·a_r        (h, M at the undeflected state δ = δ̇ = 0).

What is left, δ − δ_qs, is vibration. The label compares their strain energies,

    ρ = ⟨½(δ − δ_qs)ᵀK(δ − δ_qs)⟩ / ⟨½δ_qsᵀKδ_qs⟩        (⟨·⟩: the time mean over the solution),

vibrating when ρ > ``VIBRATING_RATIO`` = 10: an order of magnitude more strain energy in vibration than
the motion's loads bend the links with. Measured (nonlinear paper case 1 at 0.5 kg, minimum effort, the
default seed's extremal, docs/optimal-control.md: "smooth", peak tip deflection about 1 cm): ρ = 1.1 with
one mode per link and 3.6 with two; the extremal with about 7 cm tip deflection there carries some 50
times the strain energy. The numbers are always reported beside the label.

K = ∂²V/∂δ² at δ = 0, by automatic differentiation of the model's potential energy. A comparison is made on at most ``SAMPLES`` evenly spaced points.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

__all__ = ["ExtremalKind", "FlexuralEnergy", "flexural_energy", "VIBRATING_RATIO"]

VIBRATING_RATIO = 10.0  # ρ above this: vibrating (see the module docstring)
SAMPLES = 400


class ExtremalKind(enum.Enum):
    RIGID = "rigid"  # no flexural coordinates
    SMOOTH = "smooth"
    VIBRATING = "vibrating"


@dataclass(frozen=True)
class FlexuralEnergy:
    """Time means of a trajectory's flexural strain energy, its quasi-static and its vibrating part [J]."""

    strain_j: float
    quasi_static_j: float
    vibration_j: float
    kind: ExtremalKind

    @property
    def ratio(self) -> float:
        """ρ = vibration / quasi-static strain energy (NaN when rigid or unloaded)."""
        if self.kind is ExtremalKind.RIGID or not self.quasi_static_j > 0:
            return float("nan")
        return self.vibration_j / self.quasi_static_j

    def summary(self) -> dict:
        rho = self.ratio
        return {"extremal": self.kind.value, "flex_strain_mean_j": self.strain_j,
                "flex_quasi_static_mean_j": self.quasi_static_j, "flex_vibration_mean_j": self.vibration_j,
                "vibration_ratio": rho if np.isfinite(rho) else None}


def _stiffness(model, x: np.ndarray, payload) -> np.ndarray:
    """K = ∂²V/∂δ² at δ = 0 and the configuration of ``x``, by AD of the model's potential energy."""
    import casadi as ca

    lay = model.layout
    key = ("strain_hessian",)
    if key not in model._maps:  # built once per model, in the model's own cache
        xs = ca.SX.sym("x", lay.nx)
        ps = ca.SX.sym("p", model.parameter_layout.n_p)
        delta = xs[lay.q_flex]
        V = model.functions.energy(xs, ps)[1]
        model._maps[key] = ca.Function("strain_hessian", [xs, ps], [ca.hessian(V, delta)[0]])
    undeflected = np.array(x, dtype=float)
    undeflected[lay.q_flex] = 0.0
    return np.array(model._maps[key](undeflected, model.parameters(payload)))


def flexural_energy(model, t: np.ndarray, x: np.ndarray, u: np.ndarray, payload: np.ndarray) -> FlexuralEnergy:
    """The strain energies of states ``x`` (nx, N) under torques ``u`` (nu, N) at times ``t``, and the label."""
    lay = model.layout
    if lay.n_flex == 0:
        return FlexuralEnergy(0.0, 0.0, 0.0, ExtremalKind.RIGID)
    idx = np.unique(np.linspace(0, np.size(t) - 1, min(SAMPLES, np.size(t))).astype(int))
    t = np.asarray(t, dtype=float)[idx]
    x, u = np.asarray(x, dtype=float)[:, idx], np.asarray(u, dtype=float)[:, idx]
    K = _stiffness(model, x[:, 0], payload)
    undeflected = x.copy()
    undeflected[lay.q_flex] = 0.0
    undeflected[lay.nq + lay.v_flex.start : lay.nq + lay.v_flex.stop] = 0.0
    h = np.asarray(model.bias(undeflected, payload)).reshape(lay.nv, -1)
    S = model.input_matrix()
    rf, rr = lay.v_flex, slice(0, lay.nu)
    delta_qs = np.empty((lay.n_flex, t.size))
    for k in range(t.size):
        M = np.asarray(model.mass_matrix(undeflected[: lay.nq, k], payload))
        a_r = np.linalg.solve(M[rr, rr], h[rr, k] + S[rr] @ u[:, k])
        delta_qs[:, k] = np.linalg.solve(K, h[rf, k] - M[rf, rr] @ a_r)
    delta = x[lay.q_flex]
    duration = float(t[-1] - t[0])

    def mean_strain(d):
        return float(np.trapezoid(0.5 * np.einsum("in,ij,jn->n", d, K, d), t)) / duration

    strain, quasi, vib = mean_strain(delta), mean_strain(delta_qs), mean_strain(delta - delta_qs)
    kind = ExtremalKind.VIBRATING if vib > VIBRATING_RATIO * quasi else ExtremalKind.SMOOTH
    return FlexuralEnergy(strain, quasi, vib, kind)
