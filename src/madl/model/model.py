"""The model object: parameters, layout, CasADi Functions and NumPy callables.

>>> from madl import load_config, build_model
>>> model = build_model(load_config("paper-case1"))   # doctest: +SKIP
>>> model.layout.nx, model.layout.nu                  # doctest: +SKIP
(19, 4)

Every NumPy callable takes a single point (1-D arrays) or many points as
columns (2-D arrays, points on the last axis) and evaluates them in one call.
A ``payload`` argument is [m_p, J_p] [kg, kg·m²] (the configured one when
omitted); the CasADi Functions take the full parameter vector
``model.parameters(payload)`` instead (:mod:`madl.model.parameters`), which
holds the payload and the clamped-mass basis built for it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from madl.config.schema import LinkModel, RobotConfig
from madl.errors import InputError
from madl.model.dynamics import Lagrangian, ModelFunctions, derive_model, point_labels
from madl.model.layout import StateLayout
from madl.model.modes import ModeBasis
from madl.model.parameters import ParameterLayout, parameter_vector
from madl.model.params import RobotParams, build_params, check_payload

__all__ = ["Model", "build_model"]


def _as_columns(name: str, value, rows: int) -> tuple[np.ndarray, bool]:
    arr = np.asarray(value, dtype=float)
    single = arr.ndim == 1
    if single:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[0] != rows:
        raise InputError(f"{name} has shape {np.shape(value)}: must be ({rows},) or ({rows}, N)")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} contains NaN or Inf")
    return arr, single


@dataclass(frozen=True)
class Model:
    """A built model of one robot with one link model.

    Attributes
    ----------
    params
        Numeric parameters (SI).
    layout
        Sizes, names and slices of q, v, x, u.
    parameter_layout
        Slices of the parameter vector p of the Functions.
    functions
        CasADi Functions (for solvers); the methods below are their NumPy face.
    lagrangian
        The symbolic derivation the Functions come from (for solvers that build their own).
    build_time_s
        Wall time of the symbolic derivation.
    foreshortening
        Scale λ of the nonlinear links' foreshortening kernels S_jk in p: 1, the physical model, unless the
        model was made by :meth:`with_foreshortening` (a homotopy to the linear links, which λ = 0 gives).
    added_kelvin_voigt
        Kelvin–Voigt bending damping β [s] added to every link's own in p: 0 unless the model was made by
        :meth:`with_added_damping` (a homotopy from damped links to these).
    """

    params: RobotParams
    layout: StateLayout
    parameter_layout: ParameterLayout
    functions: ModelFunctions
    lagrangian: Lagrangian = field(repr=False, compare=False)
    build_time_s: float = 0.0
    config: RobotConfig | None = None
    foreshortening: float = 1.0
    added_kelvin_voigt: float = 0.0
    _maps: dict = field(default_factory=dict, repr=False, compare=False)

    # ---------------------------------------------------------------- payload
    @property
    def link_model(self) -> LinkModel:
        return self.params.link_model

    @property
    def derivation_key(self) -> int:
        """Identity of the symbolic derivation, shared by this model's :meth:`with_foreshortening` and
        :meth:`with_added_damping` variants: the key of everything built from it (TPBVP and boundary functions),
        which take the rest through p."""
        return id(self.lagrangian)

    @property
    def has_damping_terms(self) -> bool:
        """Whether the equations carry −C·δ̇ for every flexible link (so that C in p acts on each)."""
        return len(self.lagrangian.damping) == sum(1 for n in self.params.n_modes if n)

    def rederived(self, *, link_model: LinkModel | None = None, damping_terms: bool = False) -> "Model":
        """The same robot (modes, basis, every number) derived again with another link model and/or the damping
        terms of every flexible link (:func:`build_model`); built once per model and kept in its cache."""
        chosen = self.link_model if link_model is None else link_model
        key = ("rederived", chosen, bool(damping_terms))
        if key not in self._maps:
            self._maps[key] = build_model(replace(self.params, link_model=chosen), damping_terms=damping_terms)
        return self._maps[key]

    @property
    def default_payload(self) -> np.ndarray:
        """[m_p, J_p] of the configuration [kg, kg·m²]."""
        return np.array([self.params.payload_mass, self.params.payload_inertia])

    def payload_vector(self, payload_mass: float | None = None, payload_inertia: float | None = None) -> np.ndarray:
        """[m_p, J_p] for the given payload (configured values where ``None``), checked once here."""
        m = self.params.payload_mass if payload_mass is None else payload_mass
        j = self.params.payload_inertia if payload_inertia is None else payload_inertia
        return np.array(check_payload(m, j, "payload"))

    def parameters(self, payload=None) -> np.ndarray:
        """The Functions' parameter vector p (n_p,) for ``payload`` = [m_p, J_p] (the configured one when None)."""
        pay = self.default_payload if payload is None else np.asarray(payload, dtype=float).ravel()
        if pay.shape != (2,):
            raise InputError(f"payload = {np.asarray(payload).tolist()}: must be [m_p (kg), J_p (kg·m²)]")
        m, j = check_payload(pay[0], pay[1])
        key = ("parameters", m, j, self.foreshortening, self.added_kelvin_voigt)
        if key not in self._maps:
            if len([k for k in self._maps if k[0] == "parameters"]) > 512:
                for k in [k for k in self._maps if k[0] == "parameters"]:
                    del self._maps[k]
            bases = self.params.bases(m, j)
            self._maps[key] = parameter_vector(self.parameter_layout, self.link_model, self.params.links, bases, m, j,
                                               self.foreshortening, self.added_kelvin_voigt)
        return self._maps[key].copy()

    def with_foreshortening(self, scale: float) -> "Model":
        """This nonlinear model with its links' foreshortening scaled by ``scale`` in [0, 1].

        The same derivation and compiled functions (the scale is in p, :func:`parameter_vector`): at 0 its f
        is the linear model's, at 1 this model's. A homotopy between the two link models
        (:class:`madl.ocp.indirect.Seed` ``FORESHORTENING``), not a model of a real arm in between.
        """
        if self.link_model is not LinkModel.NONLINEAR:
            raise InputError(f"foreshortening = {scale!r}: only the nonlinear links have foreshortening; this model's "
                             f"links are {self.link_model.value}")
        if not (isinstance(scale, (int, float)) and not isinstance(scale, bool) and np.isfinite(scale) and 0.0 <= scale <= 1.0):
            raise InputError(f"foreshortening = {scale!r}: must be a number in [0, 1] (1: the nonlinear model, "
                             f"0: its links without foreshortening)")
        return replace(self, foreshortening=float(scale))  # shares _maps: p's cache key holds the scale

    def with_added_damping(self, kelvin_voigt: float) -> "Model":
        """This model with ``kelvin_voigt`` [s] added to every flexible link's Kelvin–Voigt bending damping β.

        The same derivation and compiled functions (C = … + β·K is in p), which must carry the damping terms
        of every flexible link (damped links, or ``build_model(..., damping_terms=True)``). A homotopy: the
        damped optimum is continued to this model's as the added β goes to 0 (:mod:`madl.payload.damping`).
        """
        if not any(self.params.n_modes):
            raise InputError(f"added damping = {kelvin_voigt!r} s: the links have no flexural modes "
                             f"({self.link_model.value} links)")
        if not (isinstance(kelvin_voigt, (int, float)) and not isinstance(kelvin_voigt, bool) and np.isfinite(kelvin_voigt) and kelvin_voigt >= 0.0):
            raise InputError(f"added damping = {kelvin_voigt!r} s: must be a Kelvin–Voigt β >= 0 s")
        if not self.has_damping_terms:
            raise InputError(f"added damping = {kelvin_voigt!r} s: this model was derived without damping terms for "
                             f"its undamped links; build it with build_model(..., damping_terms=True)")
        return replace(self, added_kelvin_voigt=float(kelvin_voigt))

    def basis(self, link: int, payload=None) -> ModeBasis:
        """The assumed-mode basis of link ``link`` (0-based) when ``payload`` is carried (configured: None)."""
        pay = self.default_payload if payload is None else np.asarray(payload, dtype=float).ravel()
        return self.params.bases(pay[0], pay[1])[link]

    def basis_payload_kg(self, payload_mass: float | None = None) -> float | None:
        """The payload [kg] the clamped-mass modes are built for when ``payload_mass`` is solved
        (None: no flexible modes, or a clamped-free basis that does not depend on it)."""
        return self.params.basis_payload_kg(self.params.payload_mass if payload_mass is None else payload_mass)

    # ---------------------------------------------------------------- helpers
    def _eval(self, fn: ca.Function, args: list[tuple[str, object, int]], payload, with_p: bool = True) -> list[np.ndarray]:
        cols = []
        single = True
        n = 1
        for name, value, rows in args:
            arr, one = _as_columns(name, value, rows)
            cols.append(arr)
            if not one:
                single = False
                n = max(n, arr.shape[1])
        for k, arr in enumerate(cols):
            if arr.shape[1] == 1 and n > 1:
                cols[k] = np.repeat(arr, n, axis=1)
            elif arr.shape[1] != n:
                raise InputError(f"{args[k][0]} has {arr.shape[1]} columns, others have {n}")
        if with_p:
            cols.append(np.repeat(self.parameters(payload)[:, None], n, axis=1))
        if n == 1:
            outs = fn(*cols)
        else:
            key = (fn.name(), n)
            if key not in self._maps:
                self._maps[key] = fn.map(n)
            outs = self._maps[key](*cols)
        outs = outs if isinstance(outs, (list, tuple)) else [outs]
        result = []
        for out in outs:
            arr = np.array(out)
            if single and arr.ndim == 2 and arr.shape[1] == 1:
                arr = arr[:, 0]
            result.append(arr)
        return result

    # ---------------------------------------------------------- NumPy face
    def f(self, x, u, payload=None) -> np.ndarray:
        """State derivative dx/dt (eq. 2.16).

        Parameters
        ----------
        x : (nx,) or (nx, N)
        u : (nu,) or (nu, N)
            Wheel and joint torques [N·m].
        payload : (2,), optional
            [m_p, J_p]; the configured payload when omitted.

        Returns
        -------
        (nx,) or (nx, N)
        """
        lay = self.layout
        return self._eval(self.functions.f, [("x", x, lay.nx), ("u", u, lay.nu)], payload)[0]

    def jac_f(self, x, u, payload=None) -> tuple[np.ndarray, np.ndarray]:
        """∂f/∂x (nx, nx) and ∂f/∂u (nx, nu) at one point."""
        lay = self.layout
        dfdx, dfdu = self._eval(self.functions.jac_f, [("x", x, lay.nx), ("u", u, lay.nu)], payload)
        return dfdx, dfdu

    def mass_matrix(self, q, payload=None) -> np.ndarray:
        """Reduced mass matrix BᵀMB (nv, nv) at one configuration."""
        return self._eval(self.functions.mass_matrix, [("q", q, self.layout.nq)], payload)[0]

    def full_mass_matrix(self, q, payload=None) -> np.ndarray:
        """Unreduced mass matrix M (nq, nq) at one configuration."""
        return self._eval(self.functions.full_mass_matrix, [("q", q, self.layout.nq)], payload)[0]

    def bias(self, x, payload=None) -> np.ndarray:
        """h(x) in BᵀMB·dv/dt = h + S·u, shape (nv,) or (nv, N)."""
        return self._eval(self.functions.bias, [("x", x, self.layout.nx)], payload)[0]

    def input_matrix(self) -> np.ndarray:
        """S (nv, nu): how the torques enter the reduced equations (constant)."""
        return np.array(self.functions.input_matrix()["S"])

    def energy(self, x, payload=None) -> tuple[np.ndarray, np.ndarray]:
        """Kinetic and potential (strain + gravity) energy [J]."""
        T, V = self._eval(self.functions.energy, [("x", x, self.layout.nx)], payload)
        return np.squeeze(T), np.squeeze(V)

    def constraint_matrix(self, q) -> np.ndarray:
        """A(q) of eq. 2.9, shape (3, nq) (0 rows on a fixed base)."""
        return np.array(self.functions.A(np.asarray(q, dtype=float)))

    def null_space(self, q) -> np.ndarray:
        """B(q) of eq. 2.11, shape (nq, nv)."""
        return np.array(self.functions.B(np.asarray(q, dtype=float)))

    def constraint_residual(self, q, qdot) -> np.ndarray:
        """A(q)·qdot [m/s], shape (3,) or (3, N): zero when the wheels roll without slip."""
        if "constraint_rate" not in self._maps:
            qs_, qd_ = ca.SX.sym("q", self.layout.nq), ca.SX.sym("qd", self.layout.nq)
            self._maps["constraint_rate"] = ca.Function(
                "constraint_rate", [qs_, qd_], [ca.mtimes(self.functions.A(qs_), qd_)]
            )
        lay = self.layout
        return self._eval(self._maps["constraint_rate"], [("q", q, lay.nq), ("qdot", qdot, lay.nq)], None,
                          with_p=False)[0]

    def body_points(self, q, payload=None) -> np.ndarray:
        """World positions of the labelled body points [m], shape (2, n_points) or (2, n_points, N)."""
        qs, single = _as_columns("q", q, self.layout.nq)
        p = self.parameters(payload)
        if single:
            return np.array(self.functions.points(qs[:, 0], p))
        return np.stack([np.array(self.functions.points(qs[:, k], p)) for k in range(qs.shape[1])], axis=2)

    def link_points(self, q, link: int, x, payload=None) -> np.ndarray:
        """World positions [m] of points at distances ``x`` [m] along (deflected) link ``link``.

        Parameters
        ----------
        q : (nq,)
        link
            0-based link index.
        x : (m,)
            Distances from the link's joint, 0 <= x <= L.

        Returns
        -------
        (2, m); with foreshortening in the nonlinear model.
        """
        from madl.model.kinematics import shape_functions

        qs, _ = _as_columns("q", q, self.layout.nq)
        if not 0 <= link < self.layout.n_links:
            raise InputError(f"link = {link}: must be 0..{self.layout.n_links - 1}")
        params = self.params.links[link]
        x = np.atleast_1d(np.asarray(x, dtype=float))
        if np.any(x < 0) or np.any(x > params.length) or not np.all(np.isfinite(x)):
            raise InputError(f"x: must lie in [0, {params.length}] m along link {link}")
        coeffs = self.functions.link_coefficients(qs[:, 0], self.parameters(payload))
        coeffs = coeffs if isinstance(coeffs, (list, tuple)) else [coeffs]  # CasADi returns one output bare
        Pm = np.array(coeffs[link])
        return Pm @ shape_functions(self.basis(link, payload), x, self.link_model is LinkModel.NONLINEAR)

    @property
    def point_labels(self) -> list[str]:
        """Names of the columns of :meth:`body_points`."""
        return point_labels(self.layout)

    def tip(self, q, payload=None) -> np.ndarray:
        """End-effector position [m], shape (2,) or (2, N)."""
        return self._eval(self.functions.tip, [("q", q, self.layout.nq)], payload)[0]


def build_model(config: RobotConfig | RobotParams, link_model: LinkModel | None = None, *,
                damping_terms: bool = False) -> Model:
    """Derive the model of a robot.

    Parameters
    ----------
    config
        A validated :class:`RobotConfig` (or already-built :class:`RobotParams`).
    link_model
        Overrides the config's link model.
    damping_terms
        Derive the damping forces −C·δ̇ of every flexible link, undamped ones too (C = 0 in p), so that
        :meth:`Model.with_added_damping` can damp them. Off by default: undamped links' equations then carry
        no damping terms at all.

    Returns
    -------
    Model
    """
    start = time.perf_counter()
    if isinstance(config, RobotParams):
        params, cfg = config, None
    else:
        params, cfg = build_params(config, link_model), config
    layout = StateLayout(fixed_base=params.base.fixed, n_links=params.n_links, n_modes=params.n_modes)
    p_layout = ParameterLayout(n_modes=params.n_modes, nonlinear=params.link_model is LinkModel.NONLINEAR)
    functions, lagrangian = derive_model(params, layout, p_layout, damping_terms)
    return Model(params=params, layout=layout, parameter_layout=p_layout, functions=functions, lagrangian=lagrangian,
                 build_time_s=time.perf_counter() - start, config=cfg)
