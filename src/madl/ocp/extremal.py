"""Which extremal a flexible-link trajectory is: smooth (quasi-static bending) or vibrating.

Minimum effort with flexible links has more than one extremal (docs/optimal-control.md): a smooth one,
whose links bend quasi-statically under the motion's inertia loads, and a vibrating one, whose links
oscillate at a natural frequency and let that vibration do part of the torques' work.

The two differ in where the flexural strain energy sits in frequency. A quasi-static deflection follows
the motion's loads, whose bandwidth is a few times 2π/tf (3.3 rad/s for the paper's tf = 1.9 s); a
vibration sits at the links' frequencies (250–1050 rad/s there). So the strain-energy spectrum of the
deflection δ(t), split at ω_c = half the lowest flexural rest frequency at the start,

    ρ = Σ_{ω > ω_c} |F[Lᵀδ](ω)|² / Σ_ω |F[Lᵀδ](ω)|²      (K = L·Lᵀ, so Σ_ω |F[Lᵀδ]|² ∝ ∫ δᵀKδ dt by Parseval)

is the share of the strain energy that vibrates. ``VIBRATING_FRACTION`` = 0.5: vibrating when most of
it does. δ is resampled on a uniform grid of at least 8 points per period of the highest frequency; a
rest-to-rest motion starts and ends undeflected, so the transform sees no jump at the ends. K = ∂²V/∂δ²
at δ = 0 (central differences of the model's potential energy; exact for the quadratic strain energy of
the linear model). The numbers are always reported beside the label; where the motion is not much slower
than the links (ω_c below 5·2π/tf) the split is not a clean one and the label says ``unclear``.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

__all__ = ["ExtremalKind", "FlexuralEnergy", "flexural_energy", "VIBRATING_FRACTION"]

VIBRATING_FRACTION = 0.5  # ρ above this: vibrating (see the module docstring)


class ExtremalKind(enum.Enum):
    RIGID = "rigid"  # no flexural coordinates
    SMOOTH = "smooth"
    VIBRATING = "vibrating"
    UNCLEAR = "unclear"  # the links are not much faster than the motion: no clean split


@dataclass(frozen=True)
class FlexuralEnergy:
    """A trajectory's mean flexural strain energy [J], the share of it above ω_c, and the label."""

    strain_j: float
    fraction: float
    split_rad_s: float
    kind: ExtremalKind

    def summary(self) -> dict:
        rho = self.fraction
        return {"extremal": self.kind.value, "flex_strain_mean_j": self.strain_j,
                "vibration_fraction": rho if np.isfinite(rho) else None,
                "vibration_split_rad_s": self.split_rad_s if np.isfinite(self.split_rad_s) else None}


def _stiffness(model, x: np.ndarray, payload) -> np.ndarray:
    """K = ∂²V/∂δ² at δ = 0 and the configuration of ``x`` (central differences)."""
    lay = model.layout
    nf, q0 = lay.n_flex, lay.q_flex.start
    base = np.array(x, dtype=float)
    base[lay.q_flex] = 0.0
    h = 1e-4
    K = np.zeros((nf, nf))

    def V(*shifts):
        y = base.copy()
        for i, d in shifts:
            y[q0 + i] += d
        return float(model.energy(y, payload)[1])

    v0 = V()
    for i in range(nf):
        K[i, i] = (V((i, h)) - 2 * v0 + V((i, -h))) / h**2
        for j in range(i):
            K[i, j] = K[j, i] = (V((i, h), (j, h)) - V((i, h), (j, -h)) - V((i, -h), (j, h))
                                 + V((i, -h), (j, -h))) / (4 * h**2)
    return K


def flexural_energy(model, t: np.ndarray, x: np.ndarray, payload: np.ndarray) -> FlexuralEnergy:
    """The flexural strain energy of states ``x`` (nx, N) at times ``t``, its vibrating share, the label."""
    from madl.ocp.mesh import rest_frequencies

    lay = model.layout
    if lay.n_flex == 0:
        return FlexuralEnergy(0.0, float("nan"), float("nan"), ExtremalKind.RIGID)
    t, x = np.asarray(t, dtype=float), np.asarray(x, dtype=float)
    K = _stiffness(model, x[:, 0], payload)
    w = rest_frequencies(model, x[: lay.nq, 0], payload)
    w = w[w > 0]
    split = 0.5 * float(w.min())
    duration = float(t[-1] - t[0])
    n = int(min(2**18, max(256, 8 * float(w.max()) * duration / (2 * np.pi))))
    tu = np.linspace(t[0], t[-1], n)
    delta = np.vstack([np.interp(tu, t, row) for row in x[lay.q_flex]])
    L = np.linalg.cholesky(K) if np.all(np.linalg.eigvalsh(K) > 0) else np.diag(np.sqrt(np.abs(np.diag(K))))
    spectrum = np.sum(np.abs(np.fft.rfft(L.T @ delta, axis=1)) ** 2, axis=0)
    spectrum[1 : (n + 1) // 2] *= 2  # the one-sided spectrum: each bin but 0 (and n/2) stands for two
    omega = 2 * np.pi * np.fft.rfftfreq(n, duration / (n - 1))
    total = float(spectrum.sum())
    strain = float(np.trapezoid(0.5 * np.einsum("in,ij,jn->n", delta, K, delta), tu)) / duration
    rho = float(spectrum[omega > split].sum() / total) if total > 0 else float("nan")
    if not np.isfinite(rho):
        kind = ExtremalKind.SMOOTH
    elif split < 5 * 2 * np.pi / duration:
        kind = ExtremalKind.UNCLEAR
    else:
        kind = ExtremalKind.VIBRATING if rho > VIBRATING_FRACTION else ExtremalKind.SMOOTH
    return FlexuralEnergy(strain, rho, split, kind)
