"""Prescribed-motion simulation: given the rigid coordinates, find the vibration and torques.

The reduced dynamics BᵀMB·dv/dt = h(x) + S·u are split into actuated rows
(wheels, joints: a) and flexible rows (f)::

    M_aa a_a + M_af a_f = h_a + u
    M_fa a_a + M_ff a_f = h_f              (no input reaches the modes)

With the actuated rates and accelerations prescribed, the second line is an
ODE for the flexible coordinates, and the first gives the torques needed.
The base pose (X_F, Y_F, phi) and the wheel angles are integrated from the
wheel rates through B(q) (eq. 2.12), so the base always obeys the no-slip
constraints.

Input tables (CSV, header names, SI units) give ``t`` and the joint angles
``theta_1..theta_N``, and on a mobile base either the wheel angles
``theta_r, theta_l`` or the base path ``X_F, Y_F, phi``. They are interpolated
by cubic splines (``not-a-knot``), whose first and second derivatives give the
rates and accelerations; a base path is turned into wheel rates with
eq. 2.7 and must itself obey the lateral no-slip constraint.
"""

from __future__ import annotations

import csv
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

from madl.errors import InputError
from madl.io.timeseries import column_names, read_table
from madl.model.model import Model
from madl.sim.simulate import GrowthBound, Integrator, SimulationStatus

__all__ = ["PrescribedMotion", "PrescribedResult", "simulate_prescribed"]


@dataclass(frozen=True)
class PrescribedMotion:
    """Time histories of the rigid coordinates, as a table.

    Attributes
    ----------
    t : (N,)
        Strictly increasing times [s], starting at 0.
    joints : (n_links, N)
        Joint angles [rad].
    wheels : (2, N) or None
        Wheel angles [rad] (mobile base; exclusive with ``base_path``).
    base_path : (3, N) or None
        X_F [m], Y_F [m], phi [rad] (mobile base; exclusive with ``wheels``).
    """

    t: np.ndarray
    joints: np.ndarray
    wheels: np.ndarray | None = None
    base_path: np.ndarray | None = None

    def __post_init__(self):
        t = np.asarray(self.t, dtype=float)
        if t.ndim != 1 or t.size < 4:
            raise InputError(f"prescribed motion: need at least 4 times, got {t.size}")
        if not np.all(np.isfinite(t)):
            raise InputError("prescribed motion: column t contains NaN or Inf")
        if np.any(np.diff(t) <= 0):
            raise InputError("prescribed motion: column t must be strictly increasing")
        if abs(t[0]) > 0:
            raise InputError(f"prescribed motion: t must start at 0 s, starts at {t[0]} s")
        for name in ("joints", "wheels", "base_path"):
            arr = getattr(self, name)
            if arr is None:
                continue
            arr = np.asarray(arr, dtype=float)
            if arr.ndim != 2 or arr.shape[1] != t.size:
                raise InputError(f"prescribed motion: {name} has shape {arr.shape}, needs {t.size} columns")
            if not np.all(np.isfinite(arr)):
                raise InputError(f"prescribed motion: {name} contains NaN or Inf")
        if self.wheels is not None and self.base_path is not None:
            raise InputError("prescribed motion: give wheel angles or a base path, not both")

    @classmethod
    def from_csv(cls, path: str | Path, model: Model) -> "PrescribedMotion":
        """Read a table with columns t, theta_1..theta_N and (theta_r, theta_l) or (X_F, Y_F, phi)."""
        col = read_table(path, "prescribed motion")
        header = list(col)
        lay = model.layout
        joints = [f"theta_{i + 1}" for i in range(lay.n_links)]
        allowed = {"t", *joints}
        if not lay.fixed_base:
            allowed |= {"theta_r", "theta_l", "X_F", "Y_F", "phi"}
        unknown = [h for h in header if h not in allowed]
        missing = [h for h in ["t", *joints] if h not in col]
        if unknown or missing:
            raise InputError(
                f"{path}: columns must be t, {', '.join(joints)}"
                + ("" if lay.fixed_base else " and theta_r, theta_l or X_F, Y_F, phi")
                + (f"; missing {column_names(missing)}" if missing else "")
                + (f"; unknown {column_names(unknown)}" if unknown else "")
            )
        wheels = base = None
        if not lay.fixed_base:
            has_w = {"theta_r", "theta_l"} <= col.keys()
            has_b = {"X_F", "Y_F", "phi"} <= col.keys()
            if has_w == has_b:
                raise InputError(f"{path}: give either theta_r, theta_l or X_F, Y_F, phi (exactly one set)")
            if has_w:
                wheels = np.vstack([col["theta_r"], col["theta_l"]])
            else:
                base = np.vstack([col["X_F"], col["Y_F"], col["phi"]])
        return cls(t=col["t"], joints=np.vstack([col[j] for j in joints]), wheels=wheels, base_path=base)

    def to_csv(self, path: str | Path) -> None:
        """Write the table in the format :meth:`from_csv` reads (units in the header)."""
        names = ["t [s]"]
        cols = [self.t]
        if self.base_path is not None:
            names += ["X_F [m]", "Y_F [m]", "phi [rad]"]
            cols += list(self.base_path)
        if self.wheels is not None:
            names += ["theta_r [rad]", "theta_l [rad]"]
            cols += list(self.wheels)
        names += [f"theta_{i + 1} [rad]" for i in range(self.joints.shape[0])]
        cols += list(self.joints)
        with Path(path).open("w", newline="", encoding="utf-8") as fh:
            writer = csv.writer(fh)
            writer.writerow(names)
            for row in np.array(cols).T:
                writer.writerow([f"{v:.12g}" for v in row])


@dataclass(frozen=True)
class PrescribedResult:
    """Vibration and torques of a prescribed motion; time on the last axis.

    Attributes
    ----------
    t : (N,)
    x : (nx, N)
        Full state (rigid part as prescribed, flexible part integrated).
    u : (nu, N)
        Torques needed [N·m].
    tip_deflection : (n_links, N)
        Transverse deflection v_i(L_i) of each link's tip [m].
    tip_deviation : (N,)
        Distance of the end effector from where the rigid arm would put it [m].
    lateral_slip : float
        Largest |lateral velocity of the axle| in the given base path [m/s] (0 for wheel input).
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    tip_deflection: np.ndarray
    tip_deviation: np.ndarray
    lateral_slip: float
    status: SimulationStatus
    message: str
    wall_time_s: float
    payload: np.ndarray
    x_names: list[str] = field(default_factory=list)
    u_names: list[str] = field(default_factory=list)

    @property
    def success(self) -> bool:
        return self.status is SimulationStatus.SUCCESS


def _check_motion_fits(motion: PrescribedMotion, model: Model) -> None:
    lay = model.layout
    if np.shape(motion.joints)[0] != lay.n_links:
        raise InputError(f"prescribed motion: joints has {np.shape(motion.joints)[0]} rows, the arm has {lay.n_links} joints")
    if lay.fixed_base:
        if motion.wheels is not None or motion.base_path is not None:
            raise InputError("prescribed motion: a fixed base takes neither wheel angles nor a base path")
        return
    if motion.wheels is None and motion.base_path is None:
        raise InputError("prescribed motion: a mobile base needs wheel angles (theta_r, theta_l) or a base path (X_F, Y_F, phi)")
    if motion.wheels is not None and np.shape(motion.wheels)[0] != 2:
        raise InputError(f"prescribed motion: wheels has {np.shape(motion.wheels)[0]} rows, must be 2 (theta_r, theta_l)")
    if motion.base_path is not None and np.shape(motion.base_path)[0] != 3:
        raise InputError(f"prescribed motion: base_path has {np.shape(motion.base_path)[0]} rows, must be 3 (X_F, Y_F, phi)")


def _splines(motion: PrescribedMotion, model: Model):
    """Cubic splines of the actuated rates' sources; returns callables for q_a, v_a, a_a."""
    lay = model.layout
    t = motion.t
    joint_sp = CubicSpline(t, motion.joints, axis=1)
    if lay.fixed_base:
        def actuated(tt):
            return joint_sp(tt), joint_sp(tt, 1), joint_sp(tt, 2)
        return actuated, 0.0
    r, b, d = model.params.base.wheel_radius, model.params.base.half_track, model.params.base.mount_offset
    if motion.wheels is not None:
        wheel_sp = CubicSpline(t, motion.wheels, axis=1)

        def actuated(tt):
            return (
                np.concatenate([wheel_sp(tt), joint_sp(tt)]),
                np.concatenate([wheel_sp(tt, 1), joint_sp(tt, 1)]),
                np.concatenate([wheel_sp(tt, 2), joint_sp(tt, 2)]),
            )
        return actuated, 0.0
    base_sp = CubicSpline(t, motion.base_path, axis=1)
    tf = np.linspace(t[0], t[-1], 20 * t.size)
    (_, _, phi), (Xd, Yd, phid) = base_sp(tf), base_sp(tf, 1)
    slip = float(np.max(np.abs(-Xd * np.sin(phi) + Yd * np.cos(phi) - d * phid)))
    speed = float(np.max(np.hypot(Xd, Yd) + abs(d * phid).max()))
    if slip > 1e-6 + 1e-3 * speed:
        k = int(np.argmax(np.abs(-Xd * np.sin(phi) + Yd * np.cos(phi) - d * phid)))
        raise InputError(
            f"prescribed base path slips sideways: lateral axle velocity {slip:.3g} m/s at t = {tf[k]:.4g} s "
            "(the no-slip constraint of eq. 2.7 needs Yd·cos(phi) − Xd·sin(phi) = d·dphi)"
        )

    def wheel_rates(tt, order):
        (_, _, ph), (xd, yd, phd) = base_sp(tt), base_sp(tt, 1)
        c, s = np.cos(ph), np.sin(ph)
        if order == 1:
            fwd = xd * c + yd * s
            return np.array([(fwd + b * phd) / r, (fwd - b * phd) / r])
        xdd, ydd, phdd = base_sp(tt, 2)
        fwd_d = xdd * c + ydd * s + (-xd * s + yd * c) * phd
        return np.array([(fwd_d + b * phdd) / r, (fwd_d - b * phdd) / r])

    def actuated(tt):
        # wheel angles are integrated by the ODE; their slot here is unused
        return (
            np.concatenate([np.zeros(2), joint_sp(tt)]),
            np.concatenate([wheel_rates(tt, 1), joint_sp(tt, 1)]),
            np.concatenate([wheel_rates(tt, 2), joint_sp(tt, 2)]),
        )
    return actuated, slip


def simulate_prescribed(
    model: Model,
    motion: PrescribedMotion,
    *,
    payload: np.ndarray | None = None,
    base_start: tuple[float, float, float] | None = None,
    method: Integrator = Integrator.LSODA,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    n_out: int = 401,
) -> PrescribedResult:
    """Integrate the flexible coordinates under a prescribed rigid motion (rest deflection at t = 0).

    Parameters
    ----------
    model
        The robot model.
    motion
        Rigid-coordinate histories.
    payload : (2,), optional
        [m_p, J_p]; the configured payload when omitted.
    base_start
        (X_F, Y_F, phi) at t = 0 when the motion gives wheel angles; ignored
        (taken from the path) for a base path; (0, 0, 0) when omitted.
    method, rtol, atol, n_out
        Integrator, tolerances and number of output times.
    """
    lay = model.layout
    p = model.default_payload if payload is None else np.asarray(payload, dtype=float).ravel()
    if p.shape != (2,):
        raise InputError(f"payload = {p.tolist()}: must be [m_p (kg), J_p (kg·m²)]")
    p = model.payload_vector(p[0], p[1])
    theta = model.parameters(p)  # the Functions' parameters: the payload and its mode basis
    _check_motion_fits(motion, model)
    actuated, slip = _splines(motion, model)
    nb = lay.n_base + lay.n_wheels  # integrated base pose and wheel angles
    nf = lay.n_flex
    z0 = np.zeros(nb + 2 * nf)
    if not lay.fixed_base:
        if motion.base_path is not None:
            z0[0:3] = motion.base_path[:, 0]
        elif base_start is not None:
            z0[0:3] = base_start
        if motion.wheels is not None:
            z0[3:5] = motion.wheels[:, 0]
    fa, ff = lay.v_actuated, lay.v_flex
    M_fn, h_fn, B_fn = model.functions.mass_matrix, model.functions.bias, model.functions.B

    def assemble(t, z):
        qa, va, aa = actuated(t)
        q = np.zeros(lay.nq)
        v = np.zeros(lay.nv)
        q[:nb] = z[:nb]
        q[lay.q_joints] = qa[lay.n_wheels :]
        q[lay.q_flex] = z[nb : nb + nf]
        v[fa] = va
        v[ff] = z[nb + nf :]
        return q, v, aa

    def accelerations(t, z):
        q, v, aa = assemble(t, z)
        x = np.concatenate([q, v])
        M = np.array(M_fn(q, theta))
        h = np.array(h_fn(x, theta)).ravel()
        af = np.linalg.solve(M[ff, ff], h[ff] - M[ff, fa] @ aa) if nf else np.zeros(0)
        return q, v, aa, af, M, h

    def rhs(t, z):
        q, v, aa, af, _, _ = accelerations(t, z)
        dz = np.empty_like(z)
        if nb:
            dz[:nb] = (np.array(B_fn(q)) @ v)[:nb]
        dz[nb : nb + nf] = v[ff]
        dz[nb + nf :] = af
        return dz

    growth = GrowthBound.of(model, p, rates=False)  # the rates are the user's; the deflections must stay bounded
    x_probe = np.zeros(lay.nx)

    def blown_up(t, z):  # a terminal event: > 0 while every tip deflection is smaller than its link
        x_probe[lay.q_flex] = z[nb : nb + nf]
        return 1.0 - growth.ratio(x_probe)

    blown_up.terminal = True
    start = time.perf_counter()
    t_out = np.linspace(motion.t[0], motion.t[-1], n_out)
    sol = solve_ivp(rhs, (motion.t[0], motion.t[-1]), z0, method=method.value, t_eval=t_out, rtol=rtol, atol=atol,
                    events=blown_up if nf else None)
    diverged = sol.status == 1
    ok = sol.status == 0 and np.all(np.isfinite(sol.y))
    t_out, y_out = sol.t, sol.y
    if diverged:  # the state where it passed the bound is the last output
        t_out, y_out = np.append(t_out, sol.t_events[0][0]), np.hstack([y_out, sol.y_events[0][0][:, None]])
    X = np.zeros((lay.nx, t_out.size))
    U = np.zeros((lay.nu, t_out.size))
    for k, t in enumerate(t_out):
        q, v, aa, af, M, h = accelerations(t, y_out[:, k])
        X[:, k] = np.concatenate([q, v])
        U[:, k] = M[fa, fa] @ aa + M[fa, ff] @ af - h[fa]
    defl = np.zeros((lay.n_links, t_out.size))
    for i, link in enumerate(model.params.links):
        if link.n_modes:
            defl[i] = X[lay.q_link_flex(i)].T @ model.basis(i, p).shape(link.length)[:, 0]
    rigid_q = X[: lay.nq].copy()
    rigid_q[lay.q_flex] = 0.0
    dev = np.linalg.norm(model.tip(X[: lay.nq], p) - model.tip(rigid_q, p), axis=0) if t_out.size else np.zeros(0)
    if diverged:
        x_probe[lay.q_flex] = sol.y_events[0][0][nb : nb + nf]
        status, message = SimulationStatus.DIVERGED, growth.describe(x_probe, float(sol.t_events[0][0]))
    elif ok:
        status, message = SimulationStatus.SUCCESS, str(sol.message)
    else:
        status, message = SimulationStatus.FAILED, f"integration failed: {sol.message}"
    return PrescribedResult(
        t=t_out, x=X, u=U, tip_deflection=defl, tip_deviation=np.atleast_1d(dev), lateral_slip=slip,
        status=status, message=message,
        wall_time_s=time.perf_counter() - start, payload=p, x_names=lay.x_names, u_names=lay.u_names,
    )
