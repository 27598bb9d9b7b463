"""Assumed modes of an Euler–Bernoulli link clamped at its joint.

Symbols (per link)
------------------
L        link length [m]
rho      mass per unit length [kg/m]
EI       flexural rigidity [N·m²]
beta     wavenumber [1/m], lambda = beta·L (dimensionless eigenvalue)
mu       tip-mass ratio  M_t / (rho·L)
j        tip-inertia ratio J_t / (rho·L³)
omega    natural frequency [rad/s], omega = lambda² · sqrt(EI / (rho·L⁴))

The mode shapes solve EI·phi'''' = rho·omega²·phi with phi(0) = phi'(0) = 0 and,
at the tip (x = L), the conditions of a point mass M_t with rotary inertia J_t:

    EI·phi''(L)  =  J_t·omega²·phi'(L)      (moment)
    EI·phi'''(L) = -M_t·omega²·phi(L)       (shear)

With phi = C1·(cosh z − cos z) + C2·(sinh z − sin z), z = beta·x, the 2×2
determinant divided by 2·cosh(lambda) gives the frequency function

    g(lambda) = 1/cosh + cos + mu·lambda·(cos·tanh − sin)
                − j·lambda³·(tanh·cos + sin) + j·mu·lambda⁴·(1/cosh − cos)

(all trigonometric and hyperbolic functions of lambda). mu = j = 0 is the
clamped–free equation 1 + cosh·cos = 0; the roots are found by scanning g for
sign changes and refining with Brent's method — no tables.

Normalisation: every mode has phi(L) = 1, so a flexible coordinate is the tip
deflection (in metres) that its mode contributes. Shapes are evaluated in the
overflow-free form cosh z − s·sinh z = ((1 − s)·e^z + (1 + s)·e^-z)/2 with
1 − s computed without cancellation.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy.optimize import brentq

from madl.config.schema import ModeBasisKind
from madl.errors import ConfigError

__all__ = [
    "ModeBasisKind",
    "ModeBasis",
    "frequency_function",
    "eigenvalues",
    "build_mode_basis",
    "gauss_legendre",
]

_N_QUAD = 96  # Gauss–Legendre points on [0, L]; exact to round-off for modes <= 10


def frequency_function(lam: np.ndarray | float, mu: float = 0.0, j: float = 0.0) -> np.ndarray:
    """Clamped–tip-mass frequency function g(lambda), scaled to stay O(lambda⁴).

    Parameters
    ----------
    lam
        Dimensionless eigenvalue(s) lambda = beta·L, any shape.
    mu, j
        Tip-mass ratio M_t/(rho·L) and tip-inertia ratio J_t/(rho·L³).

    Returns
    -------
    numpy.ndarray
        g(lambda), same shape as ``lam``; its positive roots are the eigenvalues.
    """
    lam = np.asarray(lam, dtype=float)
    c, s = np.cos(lam), np.sin(lam)
    sech, th = 1.0 / np.cosh(lam), np.tanh(lam)
    return (
        sech
        + c
        + mu * lam * (c * th - s)
        - j * lam**3 * (th * c + s)
        + j * mu * lam**4 * (sech - c)
    )


def eigenvalues(n: int, mu: float = 0.0, j: float = 0.0) -> np.ndarray:
    """The first ``n`` positive roots lambda_k of :func:`frequency_function`.

    Parameters
    ----------
    n
        Number of eigenvalues wanted (>= 0).
    mu, j
        Tip-mass and tip-inertia ratios (>= 0).

    Returns
    -------
    numpy.ndarray, shape (n,)
        Ascending eigenvalues beta_k·L.
    """
    if n < 0 or mu < 0 or j < 0:
        raise ValueError(f"eigenvalues: need n >= 0, mu >= 0, j >= 0 (got {n}, {mu}, {j})")
    roots: list[float] = []
    step = 0.01
    lo = 1e-6
    g_lo = frequency_function(lo, mu, j)
    while len(roots) < n:
        hi = lo + step
        g_hi = frequency_function(hi, mu, j)
        if g_lo == 0.0:
            roots.append(lo)
        elif g_lo * g_hi < 0.0:
            roots.append(brentq(frequency_function, lo, hi, args=(mu, j), xtol=1e-15, rtol=1e-15))
        lo, g_lo = hi, g_hi
        if lo > 200.0:  # pragma: no cover - would need > 60 modes
            raise RuntimeError("eigenvalue scan passed lambda = 200 without finding enough roots")
    return np.array(roots[:n])


@functools.lru_cache(maxsize=8)
def _leggauss(n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.polynomial.legendre.leggauss(n)  # an eigenvalue problem: computed once per n


def gauss_legendre(a: float, b: float, n: int = _N_QUAD) -> tuple[np.ndarray, np.ndarray]:
    """Gauss–Legendre nodes and weights on [a, b]."""
    t, w = _leggauss(n)
    half = 0.5 * (b - a)
    return a + half * (t + 1.0), half * w


@dataclass(frozen=True)
class ModeBasis:
    """Assumed-mode shapes of one link and the spatial integrals the energies need.

    Attributes
    ----------
    kind
        Tip condition the shapes were generated with.
    length, rho, EI
        Link length [m], mass per length [kg/m], flexural rigidity [N·m²].
    tip_mass, tip_inertia
        M_t [kg] and J_t [kg·m²] the shapes were generated with (0 for clamped_free).
    lambdas : (n,)
        Eigenvalues beta_k·L.
    one_minus_sigma, sigma : (n,)
        Shape coefficients: phi ∝ cosh z − cos z − sigma·(sinh z − sin z).
    scale : (n,)
        Factors that make phi_k(L) = 1.
    """

    kind: ModeBasisKind
    length: float
    rho: float
    EI: float
    tip_mass: float
    tip_inertia: float
    lambdas: np.ndarray
    sigma: np.ndarray
    one_minus_sigma: np.ndarray
    scale: np.ndarray
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def n(self) -> int:
        """Number of modes."""
        return int(self.lambdas.size)

    @property
    def betas(self) -> np.ndarray:
        """Wavenumbers beta_k [1/m], shape (n,)."""
        return self.lambdas / self.length

    @property
    def frequencies(self) -> np.ndarray:
        """Natural frequencies of the generating problem [rad/s], shape (n,)."""
        return self.lambdas**2 * np.sqrt(self.EI / (self.rho * self.length**4))

    def shape(self, x: np.ndarray | float, deriv: int = 0) -> np.ndarray:
        """Mode shapes or their x-derivatives.

        Parameters
        ----------
        x
            Positions along the link [m], shape (m,) (scalars are promoted).
        deriv
            0 to 3: phi, phi', phi'', phi'''.

        Returns
        -------
        numpy.ndarray, shape (n, m)
            Row k is d^deriv phi_k / dx^deriv at ``x`` (units m^(1-deriv)).
        """
        x = np.atleast_1d(np.asarray(x, dtype=float))
        if self.n == 0:
            return np.zeros((0, x.size))
        beta = self.betas[:, None]
        z = beta * x[None, :]
        oms = self.one_minus_sigma[:, None]
        sig = self.sigma[:, None]
        ep, em = np.exp(z), np.exp(-z)
        # hyperbolic parts cosh z − sigma·sinh z and sinh z − sigma·cosh z, with
        # (1 − sigma) ~ e^-lambda multiplying e^z so that nothing cancels
        hc = 0.5 * (oms * ep + (2.0 - oms) * em)
        hs = 0.5 * (oms * ep - (2.0 - oms) * em)
        c, s = np.cos(z), np.sin(z)
        if deriv == 0:
            val = hc - c + sig * s
        elif deriv == 1:
            val = beta * (hs + s + sig * c)
        elif deriv == 2:
            val = beta**2 * (hc + c - sig * s)
        elif deriv == 3:
            val = beta**3 * (hs - s - sig * c)
        else:
            raise ValueError(f"deriv = {deriv}: must be 0, 1, 2 or 3")
        return self.scale[:, None] * val

    @cached_property
    def _quad(self) -> tuple[np.ndarray, np.ndarray]:
        return gauss_legendre(0.0, self.length)

    def foreshortening_integrals(self, x: np.ndarray | float) -> np.ndarray:
        """S_jk(x) = ∫_0^x phi_j'·phi_k' dξ, the foreshortening kernel of eq. (2.2).

        Returns
        -------
        numpy.ndarray, shape (n, n, m)
            Dimensionless (phi is normalised to a unit tip value in metres,
            so S has units 1/m · m² / m = 1/m; u_fs = −½ Σ δ_j δ_k S_jk).
        """
        x = np.atleast_1d(np.asarray(x, dtype=float))
        t, w = _leggauss(_N_QUAD)
        half = 0.5 * np.clip(x, 0.0, None)  # one Gauss–Legendre rule on [0, x_m] per point, all at once
        nodes = (half[:, None] * (t[None, :] + 1.0)).ravel()
        d1 = self.shape(nodes, 1).reshape(self.n, x.size, t.size)  # (n, m, quad)
        wts = half[:, None] * w[None, :]  # (m, quad)
        return np.einsum("jmq,kmq,mq->jkm", d1, d1, wts)

    @cached_property
    def stiffness(self) -> np.ndarray:
        """K_jk = ∫ EI·phi_j''·phi_k'' dx [N/m], shape (n, n)."""
        xs, ws = self._quad
        d2 = self.shape(xs, 2)
        return self.EI * (d2 * ws) @ d2.T

    @cached_property
    def generating_mass(self) -> np.ndarray:
        """Mass matrix of the generating problem [kg], shape (n, n).

        ∫ rho·phi_j·phi_k dx + M_t·phi_j(L)·phi_k(L) + J_t·phi_j'(L)·phi_k'(L);
        diagonal for exact eigenfunctions.
        """
        xs, ws = self._quad
        d0 = self.shape(xs, 0)
        tip0 = self.shape(self.length, 0)
        tip1 = self.shape(self.length, 1)
        return self.rho * (d0 * ws) @ d0.T + self.tip_mass * tip0 @ tip0.T + self.tip_inertia * tip1 @ tip1.T


def _shape_coefficients(lam: float, mu: float, j: float) -> tuple[float, float]:
    """sigma and 1 − sigma (without cancellation) for eigenvalue ``lam``."""
    ch, sh, c, s = np.cosh(lam), np.sinh(lam), np.cos(lam), np.sin(lam)
    em = np.exp(-lam)
    J, Mu = j * lam**3, mu * lam
    a11 = (ch + c) - J * (sh + s)
    a12 = (sh + s) - J * (ch - c)
    a21 = (sh - s) + Mu * (ch - c)
    a22 = (ch + c) + Mu * (sh - s)
    if abs(a12) >= abs(a22):
        sigma = a11 / a12
        oms = (-em * (1.0 + J) + (s - c) + J * (s + c)) / a12
    else:
        sigma = a21 / a22
        oms = (em * (1.0 - Mu) + (c + s) + Mu * (c - s)) / a22
    return float(sigma), float(oms)


def build_mode_basis(
    n: int,
    length: float,
    mass: float,
    EI: float,
    kind: ModeBasisKind = ModeBasisKind.CLAMPED_FREE,
    tip_mass: float = 0.0,
    tip_inertia: float = 0.0,
    field_path: str = "arm.links[?]",
) -> ModeBasis:
    """Assumed modes of a uniform link clamped at its joint.

    Parameters
    ----------
    n
        Number of modes (0 gives an empty basis: a rigid link).
    length, mass, EI
        Link length [m], total mass [kg], flexural rigidity [N·m²].
    kind
        ``CLAMPED_FREE`` ignores the tip mass; ``CLAMPED_MASS`` uses
        ``tip_mass`` [kg] and ``tip_inertia`` [kg·m²] at x = L.
    field_path
        Where the link lives in the config, for error messages.

    Returns
    -------
    ModeBasis
    """
    rho = mass / length
    if kind is ModeBasisKind.CLAMPED_FREE:
        tip_mass, tip_inertia = 0.0, 0.0
    with np.errstate(all="ignore"):
        scale = np.float64(rho) * np.float64(length) ** 3  # rho·L³ [kg·m²], the inertia the tip inertia is measured in
    if not (math.isfinite(rho) and rho > 0 and np.isfinite(scale) and scale > 0):
        raise ConfigError(
            f"{field_path}: length = {length:g} m with mass = {mass:g} kg is beyond floating point (mass per length "
            f"{rho:g} kg/m, rho·L³ = {float(scale):g} kg·m²): give the length in m and the mass in kg")
    mu = tip_mass / (rho * length)
    j = tip_inertia / float(scale)
    lams = eigenvalues(n, mu, j)
    sig = np.zeros(n)
    oms = np.zeros(n)
    for k, lam in enumerate(lams):
        sig[k], oms[k] = _shape_coefficients(float(lam), mu, j)
    raw = ModeBasis(kind, length, rho, EI, tip_mass, tip_inertia, lams, sig, oms, np.ones(n))
    xs = np.linspace(0.0, length, 201)
    peak = np.max(np.abs(raw.shape(xs)), axis=1) if n else np.zeros(0)
    tip = raw.shape(length)[:, 0] if n else np.zeros(0)
    for k in range(n):
        if abs(tip[k]) < 1e-3 * peak[k]:
            raise ConfigError(
                f"{field_path}: mode {k + 1} of the {kind.value} basis has a node at the tip "
                f"(tip mass ratio {mu:.3g}); use fewer modes or the clamped_free basis"
            )
    scale = 1.0 / tip if n else np.ones(0)
    return ModeBasis(kind, length, rho, EI, tip_mass, tip_inertia, lams, sig, oms, scale)
