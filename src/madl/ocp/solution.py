"""One result type for both solvers: :class:`Trajectory`, its replay, save and load.

A trajectory is only reported after its torques have been replayed through the
forward simulation (CVODES through CasADi, exact Jacobian) from the start state: the final
miss h_replay = ½‖Φ(x_sim(tf))‖² must be <= ε, whatever the solver said.
"""

from __future__ import annotations

import enum
import json
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from madl.errors import InputError
from madl.io.timeseries import read_table, write_timeseries

REPLAY_RTOL, REPLAY_ATOL = 1e-8, 1e-9  # far below what epsilon = 1e-4 on h resolves

__all__ = ["SolveStatus", "Replay", "Trajectory", "replay", "finish", "save_trajectory", "load_trajectory",
           "saved_config", "provenance"]


class SolveStatus(enum.Enum):
    SUCCESS = "success"
    NOT_CONVERGED = "not_converged"  # the solver itself failed
    INFEASIBLE = "infeasible"  # the NLP reports the constraints cannot be met
    REPLAY_MISS = "replay_miss"  # converged, but the replayed torques miss the goal
    COLLISION = "collision"  # converged, but a part of the robot enters an obstacle
    BOUND_VIOLATED = "bound_violated"  # bounds imposed, yet the torques leave the envelope


@dataclass(frozen=True)
class Replay:
    """Forward simulation of a trajectory's torques.

    Attributes
    ----------
    h
        ½‖Φ(x_sim(tf))‖², the replayed terminal accuracy (eq. 3.7, unit weights).
    terminal_error : (n_conditions,)
        Φ(x_sim(tf)), named as ``Trajectory.terminal_names``.
    max_state_deviation
        max over the grid of |x_sim − x| (mixed units; a shape check).
    time_s
        Wall time of the replay.
    x_between : (nx, M) or None
        Replayed states at the extra times asked for (``t_between`` of :func:`replay`; not saved).
    """

    h: float
    terminal_error: np.ndarray
    max_state_deviation: float
    time_s: float
    x_final: np.ndarray
    x_between: np.ndarray | None = field(default=None, repr=False, compare=False)


@dataclass(frozen=True)
class Trajectory:
    """An optimal (or failed) trajectory. Time is on the last axis.

    Attributes
    ----------
    t : (N,)
        Times [s].
    x : (nx, N)
        States [q; v] (SI, radians).
    u : (nu, N)
        Torques [N·m].
    lam : (nx, N) or None
        Costates (indirect; the direct solver's multiplier estimate).
    lower, upper : (nu, N) or None
        Motor envelopes U± along the path (eq. 3.6) [N·m].
    torque_ratio : (nu, N) or None
        |u + K2·ω|/K1: 1 on a bound.
    cost, cost_terms
        J and its effort / position / rate parts (eq. 3.1).
    terminal_error : (n_conditions,)
        Φ at tf of the solution itself; ``h`` = ½‖Φ‖².
    collocation_residual
        Largest collocation residual the solver reported.
    omega_max, omega_max_path
        Highest rest frequency [rad/s] at start and goal (the mesh was sized
        from it) and along the solution (13 samples; the arm may pass through
        stiffer configurations).
    """

    method: str
    scheme: str
    link_model: str
    payload: np.ndarray
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    lam: np.ndarray | None
    lower: np.ndarray | None
    upper: np.ndarray | None
    torque_ratio: np.ndarray | None
    cost: float
    cost_terms: dict
    terminal_error: np.ndarray
    h: float
    collocation_residual: float
    max_torque_ratio: float | None
    binding_actuator: str | None
    binding_time_s: float | None
    bounds_imposed: bool
    status: SolveStatus
    message: str
    iterations: int
    solve_time_s: float
    mesh_intervals: int
    omega_max: float
    omega_max_path: float
    epsilon: float
    x_names: list
    u_names: list
    terminal_names: list
    x_units: list
    replay: Replay | None = None
    solver_stats: dict = field(default_factory=dict)
    clearance: dict | None = None  # madl.ocp.avoidance.clearance_report, with obstacles

    @property
    def success(self) -> bool:
        return self.status is SolveStatus.SUCCESS

    @property
    def tf(self) -> float:
        return float(self.t[-1])

    @property
    def payload_kg(self) -> float:
        return float(self.payload[0])

    def summary(self) -> dict:
        """JSON-ready numbers (what ``--json`` prints)."""
        rep = self.replay
        return {
            "status": self.status.value,
            "success": self.success,
            "message": self.message,
            "method": self.method,
            "scheme": self.scheme,
            "link_model": self.link_model,
            "payload_kg": self.payload_kg,
            "payload_inertia_kgm2": float(self.payload[1]),
            "tf_s": self.tf,
            "cost": self.cost,
            "cost_terms": {k: float(v) for k, v in self.cost_terms.items()},
            "terminal_residual": float(np.max(np.abs(self.terminal_error))) if self.terminal_error.size else 0.0,
            "h": self.h,
            "epsilon": self.epsilon,
            "replay_h": None if rep is None else rep.h,
            "min_clearance_m": None if self.clearance is None else self.clearance["min_clearance_m"],
            "clearance": self.clearance,
            "replay_terminal_residual": None if rep is None else float(np.max(np.abs(rep.terminal_error))),
            "collocation_residual": self.collocation_residual,
            "max_torque_ratio": self.max_torque_ratio,
            "binding_actuator": self.binding_actuator,
            "binding_time_s": self.binding_time_s,
            "bounds_imposed": self.bounds_imposed,
            "iterations": self.iterations,
            "solve_time_s": self.solve_time_s,
            "mesh_intervals": self.mesh_intervals,
            "mesh_points": int(self.t.size),
            "omega_max_rad_s": self.omega_max,
            "omega_max_path_rad_s": self.omega_max_path,
        }


def replay(
    spec, t: np.ndarray, u: np.ndarray, x: np.ndarray | None = None, t_eval: np.ndarray | None = None,
    compile: bool = True, t_between: np.ndarray | None = None,
) -> Replay:
    """Simulate the torques (linear interpolation of ``u`` on ``t``) from spec.x0 with CVODES.

    ``x`` (on ``t_eval``, default ``t``) is the solver's state, for the deviation measure.
    ``t_between``: further times whose replayed states are returned as ``x_between``
    (the same integration, e.g. for the clearance between the solver's points).
    """
    from madl.sim.simulate import Integrator, TorqueTable, simulate

    start = time.perf_counter()
    t_eval = t if t_eval is None else t_eval
    extra = np.zeros(0) if t_between is None else np.asarray(t_between, dtype=float)
    t_all = np.concatenate([t_eval, extra])
    order = np.argsort(t_all, kind="stable")
    # CVODES runs in C (no Python call per step): 11x faster than LSODA on paper case 1, same tolerances
    sim = simulate(spec.model, spec.x0, TorqueTable(t, u), float(t[-1]), payload=spec.payload, t_eval=t_all[order],
                   method=Integrator.CVODES, rtol=REPLAY_RTOL, atol=REPLAY_ATOL, compile=compile)
    if not sim.success:
        err = np.full(spec.terminal.n_conditions, np.inf)
        return Replay(h=float("inf"), terminal_error=err, max_state_deviation=float("inf"),
                      time_s=time.perf_counter() - start, x_final=np.full(spec.layout.nx, np.nan))
    xs = np.empty_like(sim.x)
    xs[:, order] = sim.x  # back to the order asked for: t_eval first, then t_between
    x_eval, x_between = xs[:, : t_eval.size], xs[:, t_eval.size :]
    e = spec.terminal_error(x_eval[:, -1])
    dev = float(np.max(np.abs(x_eval - x))) if x is not None else float("nan")
    return Replay(h=0.5 * float(e @ e), terminal_error=e, max_state_deviation=dev, time_s=time.perf_counter() - start,
                  x_final=x_eval[:, -1], x_between=None if t_between is None else x_between)


def _binding(spec, t, x, u):
    if spec.bounds is None:
        return None, None, None, None, None, None
    from madl.ocp.problem import torque_ratio

    L = spec.layout
    omega = x[L.nq + L.v_actuated.start : L.nq + L.v_actuated.stop]
    ratio = torque_ratio(u, omega, spec.bounds)
    i, k = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    return spec.bounds.lower(omega), spec.bounds.upper(omega), ratio, float(ratio[i, k]), L.u_names[i], float(t[k])


def _clearance(spec, t, x, rep: "Replay | None") -> dict:
    """Each part's smallest clearance on the solver's grid and, between its points, on the replayed motion."""
    from madl.ocp.avoidance import clearance_report

    on_grid = clearance_report(spec.model, spec.avoidance, t, x)
    if rep is None or rep.x_between is None or not np.all(np.isfinite(rep.x_between)):
        why = "not checked (no replay)" if rep is None else "not checked: the replay failed"
        return {**on_grid, "between_points": why, "min_clearance_on_grid_m": on_grid["min_clearance_m"]}
    t_mid = 0.5 * (t[:-1] + t[1:])
    between = clearance_report(spec.model, spec.avoidance, t_mid, rep.x_between)
    worst = between if between["min_clearance_m"] < on_grid["min_clearance_m"] else on_grid
    parts = {name: min(on_grid["parts"][name], between["parts"][name], key=lambda r: r["min_clearance_m"])
             for name in on_grid["parts"]}
    return {**worst, "parts": parts, "between_points": "checked on the replayed motion at interval midpoints",
            "min_clearance_on_grid_m": on_grid["min_clearance_m"], "min_clearance_between_m": between["min_clearance_m"]}


def finish(
    spec,
    *,
    method: str,
    scheme: str,
    t: np.ndarray,
    x: np.ndarray,
    u: np.ndarray,
    lam: np.ndarray | None,
    cost: float,
    collocation_residual: float,
    converged: bool,
    status_if_failed: SolveStatus,
    message: str,
    iterations: int,
    solve_time_s: float,
    mesh_intervals: int,
    omega_max: float,
    solver_stats: dict | None = None,
    do_replay: bool = True,
    replay_torques: tuple[np.ndarray, np.ndarray] | None = None,
    compile: bool = True,
) -> Trajectory:
    """Assemble a Trajectory, replay it and decide its status.

    ``replay_torques`` = (t, u) is a denser sampling of the solver's own control
    representation (linearly interpolated by the replay); default (t, u).
    """
    for name, arr in (("x", x), ("u", u)):
        if not np.all(np.isfinite(arr)):
            converged, status_if_failed = False, SolveStatus.NOT_CONVERGED
            message = f"{message}; the solution contains NaN/Inf in {name}"
            x, u = np.nan_to_num(x), np.nan_to_num(u)
    from madl.ocp.mesh import highest_frequency

    samples = np.linspace(0, t.size - 1, 13).astype(int)
    omega_path = highest_frequency(spec.model, [x[:, k] for k in samples], spec.payload) if converged else float("nan")
    terms_t = spec.running_cost(x, u)
    terms = {k: float(np.trapezoid(v, t)) for k, v in terms_t.items()}
    e = spec.terminal_error(x[:, -1])
    lower, upper, ratio, rmax, actuator, t_bind = _binding(spec, t, x, u)
    rep = None
    if do_replay and converged:
        tr, ur = replay_torques if replay_torques is not None else (t, u)
        t_between = 0.5 * (t[:-1] + t[1:]) if spec.avoidance is not None else None  # the clearance between points
        rep = replay(spec, tr, ur, x, t_eval=t, compile=compile, t_between=t_between)
    clearance = None
    if spec.avoidance is not None and converged:
        clearance = _clearance(spec, t, x, rep)
    status = SolveStatus.SUCCESS
    if not converged:
        status = status_if_failed
    elif rep is not None and not rep.h <= spec.epsilon:
        status = SolveStatus.REPLAY_MISS
        worst = int(np.argmax(np.abs(rep.terminal_error)))
        message = (
            f"{message}; but the replayed torques miss the goal: h = {rep.h:.3g} > epsilon = {spec.epsilon:g} "
            f"(worst {spec.terminal_names()[worst]} off by {rep.terminal_error[worst]:.3g})"
        )
        if clearance is not None and clearance["collides"]:
            message += f"; it also enters obstacles[{clearance['parts'][clearance['part']]['obstacle']}]"
    elif clearance is not None and clearance["collides"]:
        status = SolveStatus.COLLISION
        c = clearance
        message = (f"{message}; but the robot's {c['part']} enters obstacles[{c['parts'][c['part']]['obstacle']}] "
                   f"(clearance {c['min_clearance_m']:.3g} m at t = {c['time_s']:.3f} s)")
    elif spec.impose_bounds and rmax is not None and rmax > 1.0 + 1e-3:
        status = SolveStatus.BOUND_VIOLATED
        message = f"{message}; but {actuator} uses {rmax:.4f} of its envelope at t = {t_bind:.3f} s"
    return Trajectory(
        method=method,
        scheme=scheme,
        link_model=spec.model.link_model.value,
        payload=np.asarray(spec.payload, float).copy(),
        t=t,
        x=x,
        u=u,
        lam=lam,
        lower=lower,
        upper=upper,
        torque_ratio=ratio,
        cost=float(cost),
        cost_terms=terms,
        terminal_error=e,
        h=0.5 * float(e @ e),
        collocation_residual=float(collocation_residual),
        max_torque_ratio=rmax,
        binding_actuator=actuator,
        binding_time_s=t_bind,
        bounds_imposed=spec.impose_bounds,
        status=status,
        message=message,
        iterations=int(iterations),
        solve_time_s=float(solve_time_s),
        mesh_intervals=int(mesh_intervals),
        omega_max=float(omega_max),
        omega_max_path=float(omega_path),
        epsilon=spec.epsilon,
        x_names=list(spec.layout.x_names),
        x_units=list(spec.layout.q_units()) + list(spec.layout.v_units()),
        u_names=list(spec.layout.u_names),
        terminal_names=spec.terminal_names(),
        replay=rep,
        solver_stats={**(solver_stats or {}), "avoidance": None if spec.avoidance is None else repr(spec.avoidance)},
        clearance=clearance,
    )


# ------------------------------------------------------------------ save / load


def _columns(traj: Trajectory, x_units: list[str]) -> list[tuple[str, str, np.ndarray]]:
    cols = [("t", "s", traj.t)]
    cols += [(n, unit, traj.x[k]) for k, (n, unit) in enumerate(zip(traj.x_names, x_units))]
    cols += [(f"u_{n}", "N·m", traj.u[k]) for k, n in enumerate(traj.u_names)]
    if traj.lam is not None:
        cols += [(f"lam_{n}", "", traj.lam[k]) for k, n in enumerate(traj.x_names)]
    if traj.lower is not None:
        cols += [(f"lower_{n}", "N·m", traj.lower[k]) for k, n in enumerate(traj.u_names)]
        cols += [(f"upper_{n}", "N·m", traj.upper[k]) for k, n in enumerate(traj.u_names)]
        cols += [(f"ratio_{n}", "", traj.torque_ratio[k]) for k, n in enumerate(traj.u_names)]
    return cols


def provenance() -> dict:
    """Where a result comes from: versions, the madl source's git commit (when it is a checkout), machine, time."""
    import datetime
    import platform
    import subprocess

    import casadi
    import scipy

    import madl

    commit = None
    try:
        src = Path(madl.__file__).resolve().parent
        run = subprocess.run(["git", "-C", str(src), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5)
        if run.returncode == 0:
            commit = run.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = None
    return {
        "madl_version": madl.__version__,
        "git_commit": commit,
        "python": platform.python_version(),
        "casadi": casadi.__version__,
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "machine": f"{platform.node()} ({platform.machine()}, {platform.system()} {platform.release()})",
        "written_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }


def save_trajectory(traj: Trajectory, folder: str | Path, extra: dict | None = None, config=None) -> Path:
    """Write ``summary.json`` and ``trajectory.csv`` into ``folder``.

    CSV columns: t [s]; the states by name (SI, rad); ``u_<actuator>`` [N·m];
    ``lam_<state>`` costates; ``lower_/upper_<actuator>`` envelopes [N·m];
    ``ratio_<actuator>`` torque ratios. ``summary.json`` also holds the
    provenance (:func:`provenance`) and, when ``config`` (a RobotConfig) is
    given, the full config as solved, so that the folder can be shown,
    animated or re-run on its own.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    write_timeseries(folder / "trajectory.csv", _columns(traj, traj.x_units))
    record = {
        "summary": traj.summary(),
        "payload": traj.payload.tolist(),
        "terminal_error": traj.terminal_error.tolist(),
        "terminal_names": traj.terminal_names,
        "x_names": traj.x_names,
        "x_units": traj.x_units,
        "u_names": traj.u_names,
        "solver_stats": _jsonable(traj.solver_stats),
        "replay": None
        if traj.replay is None
        else {
            "h": traj.replay.h,
            "terminal_error": traj.replay.terminal_error.tolist(),
            "max_state_deviation": traj.replay.max_state_deviation,
            "time_s": traj.replay.time_s,
            "x_final": traj.replay.x_final.tolist(),
        },
    }
    record["provenance"] = provenance()
    if config is not None:
        from madl.config.load import config_to_dict

        record["config_as_solved"] = config_to_dict(config)
    if extra:
        record.update(_jsonable(extra))
    (folder / "summary.json").write_text(json.dumps(record, indent=2, allow_nan=True) + "\n")
    return folder


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    if isinstance(obj, (str, int, float, bool)) or obj is None:
        return obj
    return str(obj)


def saved_config(folder: str | Path):
    """The RobotConfig a trajectory folder was solved with (``config_as_solved``), or None if it has none."""
    from madl.config.load import parse_config

    path = Path(folder) / "summary.json"
    if not path.exists():
        raise InputError(f"{path}: not found (a trajectory folder has summary.json and trajectory.csv)")
    record = json.loads(path.read_text())
    data = record.get("config_as_solved")
    return None if data is None else parse_config(data)


def load_trajectory(folder: str | Path) -> Trajectory:
    """Read a folder written by :func:`save_trajectory` back into a Trajectory."""
    folder = Path(folder)
    path = folder / "summary.json"
    if not path.exists():
        raise InputError(f"{path}: not found (a trajectory folder has summary.json and trajectory.csv)")
    record = json.loads(path.read_text())
    s = record["summary"]
    data = read_table(folder / "trajectory.csv", "trajectory")
    xn, un = record["x_names"], record["u_names"]

    def block(prefix, ns):
        keys = [f"{prefix}{n}" for n in ns]
        if not all(k in data for k in keys):
            return None
        return np.vstack([data[k] for k in keys])

    rep = record.get("replay")
    return Trajectory(
        method=s["method"],
        scheme=s["scheme"],
        link_model=s["link_model"],
        payload=np.asarray(record["payload"], float),
        t=data["t"],
        x=block("", xn),
        u=block("u_", un),
        lam=block("lam_", xn),
        lower=block("lower_", un),
        upper=block("upper_", un),
        torque_ratio=block("ratio_", un),
        cost=s["cost"],
        cost_terms=s["cost_terms"],
        terminal_error=np.asarray(record["terminal_error"], float),
        h=s["h"],
        collocation_residual=s["collocation_residual"],
        max_torque_ratio=s["max_torque_ratio"],
        binding_actuator=s["binding_actuator"],
        binding_time_s=s["binding_time_s"],
        bounds_imposed=s["bounds_imposed"],
        status=SolveStatus(s["status"]),
        message=s["message"],
        iterations=s["iterations"],
        solve_time_s=s["solve_time_s"],
        mesh_intervals=s["mesh_intervals"],
        omega_max=s["omega_max_rad_s"],
        omega_max_path=s.get("omega_max_path_rad_s", float("nan")),
        epsilon=s["epsilon"],
        x_names=xn,
        u_names=un,
        terminal_names=record["terminal_names"],
        x_units=record.get("x_units", [""] * len(xn)),
        replay=None
        if rep is None
        else Replay(
            h=rep["h"],
            terminal_error=np.asarray(rep["terminal_error"], float),
            max_state_deviation=rep["max_state_deviation"],
            time_s=rep["time_s"],
            x_final=np.asarray(rep["x_final"], float),
        ),
        solver_stats=record.get("solver_stats", {}),
        clearance=s.get("clearance"),
    )
