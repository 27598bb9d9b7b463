"""The parameter vector p of the model's CasADi Functions: the payload and every basis number.

Everything that depends on the payload is an input of the compiled functions,
so a payload search or sweep never rebuilds or recompiles them:

    p = [m_p, J_p, block(link 1), ..., block(link N)]

and each link's block holds, for its shape functions g = [1, x, φ_k, S_jk]
(n_a of them, :func:`madl.model.kinematics.shape_functions`) and n modes:

=========  ================  ===================================================
name       shape             meaning
=========  ================  ===================================================
G          (n_a, n_a)        ∫ ρ g gᵀ dx, the Gram matrix of the kinetic energy
m1         (n_a,)            ∫ ρ g dx (gravity)
g_tip      (n_a,)            g(L), the tip's shape functions
slope      (n,)              φ_k'(L), the tip slope of each mode
K          (n, n)            ∫ EI φ_j'' φ_k'' dx, the stiffness
C          (n, n)            diag(2 ζ_k ω_k m_k) + β K, the damping (modal ratios and Kelvin–Voigt)
samples    (n_a, S)          g at the S = 11 drawing/clearance points along the link
=========  ================  ===================================================

Matrices are stored column-major. :class:`ParameterLayout` names the slices;
:func:`link_blocks` views a vector (NumPy or CasADi SX) as these blocks, and
:func:`parameter_vector` fills one from the bases of a payload.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from madl.config.schema import LinkModel
from madl.model.modes import ModeBasis, gauss_legendre

__all__ = ["ParameterLayout", "LinkBlock", "link_blocks", "parameter_vector", "SAMPLES_PER_LINK", "n_shape_functions"]

SAMPLES_PER_LINK = 11  # points along each link in the body-point function

def n_shape_functions(n_modes: int, nonlinear: bool) -> int:
    """n_a: [1, x], the n modes and, with foreshortening, the n(n+1)/2 kernels S_jk (j <= k)."""
    return 2 + n_modes + (n_modes * (n_modes + 1) // 2 if nonlinear and n_modes else 0)


@dataclass(frozen=True)
class ParameterLayout:
    """Sizes and slices of the parameter vector p."""

    n_modes: tuple[int, ...]
    nonlinear: bool

    def shapes(self, i: int) -> dict[str, tuple[int, int]]:
        n = self.n_modes[i]
        na = n_shape_functions(n, self.nonlinear)
        return {"G": (na, na), "m1": (na, 1), "g_tip": (na, 1), "slope": (n, 1), "K": (n, n), "C": (n, n),
                "samples": (na, SAMPLES_PER_LINK)}

    def link_slice(self, i: int) -> slice:
        start = 2 + sum(self._block_size(k) for k in range(i))
        return slice(start, start + self._block_size(i))

    def _block_size(self, i: int) -> int:
        return sum(r * c for r, c in self.shapes(i).values())

    @property
    def n_p(self) -> int:
        return 2 + sum(self._block_size(i) for i in range(len(self.n_modes)))

    @property
    def payload(self) -> slice:
        """[m_p, J_p] within p."""
        return slice(0, 2)


@dataclass(frozen=True)
class LinkBlock:
    """One link's basis numbers, as NumPy arrays or CasADi SX (see the module docstring)."""

    G: object
    m1: object
    g_tip: object
    slope: object
    K: object
    C: object
    samples: object


def link_blocks(layout: ParameterLayout, p) -> list[LinkBlock]:
    """View ``p`` (NumPy (n_p,) or SX (n_p, 1)) as one :class:`LinkBlock` per link."""
    symbolic = isinstance(p, (ca.SX, ca.MX))
    out = []
    for i in range(len(layout.n_modes)):
        sl = layout.link_slice(i)
        k = sl.start
        parts = {}
        for name, (r, c) in layout.shapes(i).items():
            chunk = p[k : k + r * c]
            parts[name] = ca.reshape(chunk, r, c) if symbolic else np.asarray(chunk, float).reshape((r, c), order="F")
            k += r * c
        out.append(LinkBlock(**parts))
    return out


def _shape_values(basis: ModeBasis, x: np.ndarray, nonlinear: bool, foreshortening: float = 1.0) -> np.ndarray:
    from madl.model.kinematics import shape_functions

    g = shape_functions(basis, x, nonlinear)
    if nonlinear and foreshortening != 1.0:
        g[2 + basis.n:] *= foreshortening  # the kernels S_jk follow [1, x, φ_1..φ_n]
    return g


def parameter_vector(layout: ParameterLayout, link_model: LinkModel, links, bases: tuple[ModeBasis, ...],
                     payload_mass: float, payload_inertia: float, foreshortening: float = 1.0,
                     added_kelvin_voigt: float = 0.0) -> np.ndarray:
    """p for this payload, from each link's basis (``links``: the LinkParams; ``bases`` from RobotParams.bases).

    ``foreshortening`` scales the nonlinear links' kernels S_jk wherever they enter (G, m1, g_tip, samples):
    1 is the nonlinear model, 0 its links without foreshortening, whose f is the linear model's
    (tests/physics/test_foreshortening_limit.py). ``added_kelvin_voigt`` [s] adds to every link's Kelvin–Voigt β.
    Both are homotopies of :class:`madl.model.model.Model` (``with_foreshortening``, ``with_added_damping``).
    """
    nonlinear = link_model is LinkModel.NONLINEAR
    parts = [np.array([payload_mass, payload_inertia], dtype=float)]
    for i, (link, basis) in enumerate(zip(links, bases)):
        xs, ws = gauss_legendre(0.0, link.length)
        g = _shape_values(basis, xs, nonlinear, foreshortening)
        G = link.rho * (g * ws) @ g.T
        m1 = link.rho * g @ ws
        g_tip = _shape_values(basis, np.array([link.length]), nonlinear, foreshortening)[:, 0]
        n = basis.n
        slope = basis.shape(link.length, 1)[:, 0] if n else np.zeros(0)
        K = basis.stiffness if n else np.zeros((0, 0))
        zeta = np.asarray(link.damping_ratio, dtype=float)
        # modal ratios on the generating problem's modes, and Kelvin–Voigt damping of the bending moment,
        # EI·(κ + β·κ̇): its Rayleigh function ½ β ∫ EI (v̇'')² dx = ½ β δ̇ᵀ K δ̇ makes C proportional to K
        C = (np.diag(2.0 * zeta * basis.frequencies * np.diag(basis.generating_mass))
             + (link.kelvin_voigt + added_kelvin_voigt) * K
             if n else np.zeros((0, 0)))
        samples = _shape_values(basis, np.linspace(0.0, link.length, SAMPLES_PER_LINK), nonlinear, foreshortening)
        values = {"G": G, "m1": m1, "g_tip": g_tip, "slope": slope, "K": K, "C": C, "samples": samples}
        for name, (r, c) in layout.shapes(i).items():
            arr = np.asarray(values[name], dtype=float).reshape((r, c), order="F") if r * c else np.zeros((r, c))
            parts.append(arr.ravel(order="F"))
    p = np.concatenate(parts)
    if p.size != layout.n_p:  # pragma: no cover - layout and filler disagree
        raise AssertionError(f"parameter vector has {p.size} entries, layout {layout.n_p}")
    return p

