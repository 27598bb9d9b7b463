"""Vibration measures of a trajectory, and the paper's case study 2 (section 4.2).

Case study 2 asks for the minimum-vibration trajectory (R = 0.01·I, Wp = 0,
Wv = 1 on the flexural rates, bounds not imposed) and shows that it vibrates
less than the minimum-effort one. :func:`vibration_study` solves both costs for
each flexible link model and measures, for each solution:

* the peak and the RMS tip deflection of every link during the manoeuvre;
* the flexural energy E_f = ½·v_fᵀ M_ff(q) v_f + ½·q_fᵀ K q_f (the flexural
  block of the reduced mass matrix and the modal stiffness), its peak and its
  time average over [0, tf];
* the residual vibration after the manoeuvre: E_f of the *replayed* state at
  tf (the undamped links keep it), and the peak tip deflection of the free
  response (u = 0) from that state over ``after_s`` seconds.

Every number comes from the trajectory or from the forward simulation, never
from the solver's claim alone.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Callable

import numpy as np

from madl.config.schema import CostConfig, CostPreset, LinkModel, RobotConfig
from madl.errors import InputError
from madl.model.model import Model, build_model
from madl.ocp.indirect import IndirectOptions, solve_indirect
from madl.ocp.problem import CostWeights, OcpSpec, build_spec
from madl.ocp.result import Trajectory
from madl.plots.trajectory import tip_deflections

__all__ = ["VibrationMeasures", "VibrationRow", "flexural_energy", "vibration_measures", "vibration_study",
           "with_cost"]


@dataclass(frozen=True)
class VibrationMeasures:
    """How much one trajectory makes the links vibrate (SI units; one entry per link where a list)."""

    effort: float  # ½∫uᵀu dt, unweighted [N²·m²·s], comparable across costs
    peak_tip_deflection_m: list[float]
    rms_tip_deflection_m: list[float]
    peak_flexural_energy_J: float
    mean_flexural_energy_J: float
    residual_flexural_energy_J: float
    residual_tip_amplitude_m: list[float]
    after_s: float

    def summary(self) -> dict:
        return dataclasses.asdict(self)


def flexural_energy(model: Model, x: np.ndarray, payload: np.ndarray) -> np.ndarray:
    """E_f = ½·v_fᵀ M_ff v_f + ½·q_fᵀ K q_f at each column of x (nx, N) -> (N,) [J].

    M_ff is the flexural block of the reduced mass matrix BᵀMB at q, K the
    links' modal stiffness. The coupling of the flexural rates to the rigid
    rates is left out: E_f is the energy the links would keep if the rigid
    motion stopped.
    """
    lay = model.layout
    x = np.atleast_2d(np.asarray(x, dtype=float).T).T
    if lay.n_flex == 0:
        return np.zeros(x.shape[1])
    q, v = x[: lay.nq], x[lay.nq :]
    M = model.mass_matrix(q, payload)
    fv = lay.v_flex
    vf = v[fv]
    if x.shape[1] == 1:
        Mff = np.asarray(M).reshape(lay.nv, lay.nv)[fv, fv][:, :, None]
    else:  # CasADi map: columns of M stacked horizontally -> (nv, nv, N)
        Mff = M.reshape(lay.nv, x.shape[1], lay.nv).transpose(0, 2, 1)[fv, fv]
    kinetic = 0.5 * np.einsum("in,ijn,jn->n", vf, Mff, vf)
    strain = np.zeros(x.shape[1])
    for i, link in enumerate(model.params.links):
        if link.n_modes:
            qf = x[lay.q_link_flex(i)]
            strain += 0.5 * np.einsum("in,ij,jn->n", qf, np.asarray(model.basis(i, payload).stiffness), qf)
    return kinetic + strain


def vibration_measures(model: Model, traj: Trajectory, after_s: float = 0.5, compile: bool = True) -> VibrationMeasures:
    """Tip deflection, flexural energy and residual vibration of one trajectory (see the module docstring)."""
    from madl.sim.simulate import TorqueTable, simulate

    if not np.isfinite(after_s) or after_s <= 0:
        raise InputError(f"after_s = {after_s} s: must be > 0")
    if traj.replay is None or not np.all(np.isfinite(traj.replay.x_final)):
        raise InputError(f"trajectory ({traj.status.value}): needs a finished replay to measure the residual vibration")
    defl = tip_deflections(model, traj)
    tf = traj.tf
    rms = np.sqrt(np.trapezoid(defl**2, traj.t, axis=1) / tf)
    energy = flexural_energy(model, traj.x, traj.payload)
    x_end = np.asarray(traj.replay.x_final, dtype=float)
    residual = float(flexural_energy(model, x_end, traj.payload)[0])
    t_after = np.linspace(0.0, after_s, 401)
    free = simulate(model, x_end, TorqueTable(np.array([0.0, after_s]), np.zeros((model.layout.nu, 2))), after_s,
                    payload=traj.payload, t_eval=t_after, rtol=1e-8, atol=1e-10, compile=compile)
    if not free.success:
        raise InputError(f"free response after tf: the simulation failed ({free.message})")
    lay = model.layout
    amp = [float(np.max(np.abs(free.x[lay.q_link_flex(i)].sum(axis=0)))) if link.n_modes else 0.0
           for i, link in enumerate(model.params.links)]
    return VibrationMeasures(
        effort=0.5 * float(np.trapezoid(np.sum(traj.u**2, axis=0), traj.t)),
        peak_tip_deflection_m=[float(v) for v in np.max(np.abs(defl), axis=1)],
        rms_tip_deflection_m=[float(v) for v in rms],
        peak_flexural_energy_J=float(np.max(energy)),
        mean_flexural_energy_J=float(np.trapezoid(energy, traj.t) / tf),
        residual_flexural_energy_J=residual,
        residual_tip_amplitude_m=amp,
        after_s=float(after_s),
    )


def with_cost(spec: OcpSpec, preset: CostPreset) -> OcpSpec:
    """The same problem with the preset weights of eq. 3.1 (section 4.1 or 4.2)."""
    return dataclasses.replace(spec, weights=CostWeights.from_config(CostConfig(preset=preset), spec.layout), _cache={})


@dataclass(frozen=True)
class VibrationRow:
    """One link model under one cost."""

    link_model: str
    cost: str
    model: Model
    trajectory: Trajectory
    measures: VibrationMeasures | None

    def summary(self) -> dict:
        t = self.trajectory
        return {
            "link_model": self.link_model,
            "cost_preset": self.cost,
            "status": t.status.value,
            "success": t.success,
            "message": t.message,
            "cost": t.cost,
            "max_torque_ratio": t.max_torque_ratio,
            "binding_actuator": t.binding_actuator,
            "replay_h": None if t.replay is None else t.replay.h,
            "solve_time_s": t.solve_time_s,
            **({} if self.measures is None else self.measures.summary()),
        }


def vibration_study(
    config: RobotConfig,
    link_models: list[LinkModel],
    *,
    costs: tuple[CostPreset, ...] = (CostPreset.MIN_EFFORT, CostPreset.MIN_VIBRATION),
    after_s: float = 0.5,
    compile: bool = True,
    progress: Callable[[str], None] | None = None,
) -> list[VibrationRow]:
    """Case study 2: each link model under each cost, bounds not imposed, at the configured payload.

    Each solve uses the indirect method with its default seed (a coarse direct
    solve of the same cost). A failed solve is returned with its status and no
    measures; the caller decides what that means.
    """
    say = progress or (lambda text: None)
    rows = []
    for lm in link_models:
        model = build_model(config, lm)
        base = build_spec(model, impose_bounds=False)
        for preset in costs:
            say(f"{lm.value}, {preset.value}: solving")
            traj = solve_indirect(with_cost(base, preset), IndirectOptions(compile=compile), raise_on_failure=False)
            measures = None
            if traj.success:
                say(f"{lm.value}, {preset.value}: measuring the vibration")
                measures = vibration_measures(model, traj, after_s=after_s, compile=compile)
            rows.append(VibrationRow(lm.value, preset.value, model, traj, measures))
    return rows
