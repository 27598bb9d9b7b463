"""The paper's case study 3 (section 4.3): the MADL with and without the obstacle.

For each link model, the touch MADL (bisection) of the minimum-effort task is
found twice, with the obstacle's potential in the cost and without it, all
else equal. A sweep over the potential's η and ρ0 (which the paper does not
give) and over the two readings of the base (its centre point, eq. 3.9, or
its footprint) shows how much the result depends on them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Callable

from madl.config.schema import LinkModel, RobotConfig
from madl.errors import ConfigError
from madl.model.model import Model, build_model
from madl.ocp.method import Method
from madl.ocp.solve import options_for
from madl.ocp.problem import build_spec
from madl.payload import PayloadResult, default_max_jump, search_bisection, touch_evaluator

__all__ = ["ObstacleRow", "SweepRow", "obstacle_study", "potential_sweep"]


@dataclass(frozen=True)
class ObstacleRow:
    link_model: str
    model: Model
    without: PayloadResult
    with_obstacle: PayloadResult

    def summary(self) -> dict:
        w = self.with_obstacle
        clear = None if w.trajectory is None else w.trajectory.clearance
        return {
            "link_model": self.link_model,
            "madl_without_kg": self.without.payload_max_kg,
            "madl_with_kg": w.payload_max_kg,
            "binding_without": self.without.summary()["binding_actuator"],
            "binding_with": w.summary()["binding_actuator"],
            "min_clearance_m": None if clear is None else clear["min_clearance_m"],
            "closest_part": None if clear is None else clear["part"],
            "message_without": self.without.message,
            "message_with": w.message,
            "solves": self.without.solves + w.solves,
            "time_s": self.without.time_s + w.time_s,
            "success": self.without.success and w.success,
        }


def _touch(spec, method: Method, compile, e, progress, label):
    options = options_for(method, compile=compile)
    return search_bisection(touch_evaluator(spec, options), e=e, max_jump=default_max_jump(spec.model),
                            progress=(lambda a, n: progress(f"{label}: {n} solves, last {a.payload_kg:.4g} kg "
                                                            f"at ratio {a.max_torque_ratio:.3f}")))


def obstacle_study(config: RobotConfig, link_models: list[LinkModel], *, e: float = 0.1, compile: bool = True,
                   progress: Callable[[str], None] | None = None) -> list[ObstacleRow]:
    """Touch MADL (indirect solves) with and without the config's obstacles, per link model."""
    if not config.obstacles:
        raise ConfigError("obstacles: this study needs at least one [[obstacles]] entry")
    say = progress or (lambda text: None)
    rows = []
    for lm in link_models:
        model = build_model(config, lm)
        spec = build_spec(model, impose_bounds=False)
        without = _touch(spec.with_avoidance(None), Method.INDIRECT, compile, e, say, f"{lm.value}, no obstacle")
        with_obs = _touch(spec, Method.INDIRECT, compile, e, say, f"{lm.value}, with the obstacle")
        rows.append(ObstacleRow(lm.value, model, without, with_obs))
    return rows


@dataclass(frozen=True)
class SweepRow:
    base: str
    eta: float
    rho0: float
    madl_kg: float | None
    binding: str | None
    min_clearance_m: float | None
    message: str


def potential_sweep(config: RobotConfig, *, etas=(1e-3, 1e-2, 1e-1, 1.0), rho0s=(0.1, 0.2),
                    bases=("centre", "footprint"), e: float = 0.1, compile: bool = True,
                    progress: Callable[[str], None] | None = None) -> list[SweepRow]:
    """Rigid-link touch MADL (direct solves, fast) for each base reading, η and ρ0."""
    if not config.obstacles:
        raise ConfigError("obstacles: the sweep needs at least one [[obstacles]] entry")
    say = progress or (lambda text: None)
    spec = build_spec(build_model(config, LinkModel.RIGID), impose_bounds=False)
    rows = []
    for base in bases:
        for eta in etas:
            for rho0 in rho0s:
                av = dataclasses.replace(spec.avoidance, eta=eta, rho0=rho0, base_footprint=(base == "footprint"))
                res = _touch(spec.with_avoidance(av), Method.DIRECT, compile, e, say, f"sweep {base}, eta {eta:g}, rho0 {rho0:g}")
                clear = None if res.trajectory is None else res.trajectory.clearance
                rows.append(SweepRow(base, eta, rho0, res.payload_max_kg, res.summary()["binding_actuator"],
                                     None if clear is None else clear["min_clearance_m"], res.message))
    return rows
