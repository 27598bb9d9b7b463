"""``run_simulation``: what ``madl simulate`` computes, from files or the task, in one call."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from madl.errors import InputError
from madl.model.model import Model

__all__ = ["SimulationRun", "run_simulation"]


@dataclass(frozen=True)
class SimulationRun:
    """A forward or prescribed-motion simulation and what it was driven by.

    ``kind`` is ``"torques"`` or ``"prescribed"``; ``motion`` the prescribed
    motion (None for torques); ``tip_deflection`` (n_links, N) for a prescribed motion.
    """

    kind: str
    result: object  # SimulationResult or PrescribedResult
    motion: object | None = None
    tip_deflection: np.ndarray | None = None


def run_simulation(model: Model, *, torques: str | Path | None = None, prescribed: str | Path | None = None,
                   payload_mass: float | None = None, t_final: float | None = None) -> SimulationRun:
    """Simulate under a torque table (CSV) or a prescribed motion (CSV, or ``"task"`` for the config's task).

    The torque simulation starts from the task's start state (rest), or from
    zero without a task; the prescribed one from the task's start pose.
    """
    from madl.model.task import task_states
    from madl.sim.motion import task_reference_motion
    from madl.sim.prescribed import PrescribedMotion, simulate_prescribed
    from madl.sim.simulate import TorqueTable, simulate

    if (torques is None) == (prescribed is None):
        raise InputError("give exactly one of a torque table and a prescribed motion")
    p = model.payload_vector(payload_mass)
    lay = model.layout
    has_task = model.config is not None and model.config.task is not None
    if prescribed is not None:
        motion = task_reference_motion(model) if str(prescribed) == "task" else PrescribedMotion.from_csv(prescribed, model)
        start_pose = tuple(task_states(model)[0].q[:3]) if (not lay.fixed_base and has_task) else None
        res = simulate_prescribed(model, motion, payload=p, base_start=start_pose)
        return SimulationRun("prescribed", res, motion, res.tip_deflection)
    table = TorqueTable.from_csv(torques, lay.u_names)
    x0 = task_states(model)[0].x(lay.nv) if has_task else np.zeros(lay.nx)
    tf = float(table.t[-1]) if t_final is None else t_final
    return SimulationRun("torques", simulate(model, x0, table, tf, payload=p))
