"""One MADL study per link model, side by side (``madl compare``, ``madl run``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from madl.config.schema import LinkModel, RobotConfig
from madl.errors import InputError
from madl.model.model import Model, build_model
from madl.ocp.indirect import IndirectOptions
from madl.ocp.problem import build_spec
from madl.payload import (PayloadResult, SearchMethod, default_max_jump, feasible_by_continuation, max_feasible_payload,
                          search_bisection, touch_evaluator)
from madl.plots.trajectory import tip_deflections

__all__ = ["ModelRow", "compare_link_models"]


@dataclass(frozen=True)
class ModelRow:
    """The MADL study of one link model."""

    link_model: str
    model: Model
    touch: PayloadResult
    feasible: PayloadResult | None

    def summary(self) -> dict:
        traj = self.touch.trajectory
        defl = None
        if traj is not None and self.model.layout.n_flex:
            defl = float(np.max(np.abs(tip_deflections(self.model, traj))))
        return {
            "link_model": self.link_model,
            "touch_kg": self.touch.payload_max_kg,
            "touch_binding_actuator": self.touch.summary()["binding_actuator"],
            "touch_binding_time_s": self.touch.summary()["binding_time_s"],
            "touch_status": self.touch.status.value,
            "touch_extremal": (self.touch.summary()["extremal"] or {}).get("extremal"),
            "touch_branch_ends": self.touch.summary()["branch_ends"],
            "touch_message": self.touch.message,
            "touch_solves": self.touch.solves,
            "touch_time_s": self.touch.time_s,
            "cost_at_touch": None if traj is None else traj.cost,
            "peak_torque_ratio": None if traj is None else traj.max_torque_ratio,
            "peak_tip_deflection_m": defl,
            "feasible_kg": None if self.feasible is None else self.feasible.payload_max_kg,
            "feasible_search": None if self.feasible is None else self.feasible.search.value,
            "feasible_status": None if self.feasible is None else self.feasible.status.value,
            "feasible_message": None if self.feasible is None else self.feasible.message,
            "feasible_solves": None if self.feasible is None else self.feasible.solves,
            "feasible_time_s": None if self.feasible is None else self.feasible.time_s,
            "success": self.touch.success and (self.feasible is None or self.feasible.success),
        }


def compare_link_models(
    config: RobotConfig,
    link_models: list[LinkModel],
    *,
    feasible: bool | list[LinkModel] = False,
    e: float = 0.1,
    m_min: float = 0.5,
    step: float = 1.0,
    compile: bool = True,
    feasible_search: SearchMethod = SearchMethod.NLP,
    progress: Callable[[str], None] | None = None,
) -> list[ModelRow]:
    """Touch MADL (bisection, indirect solves) for each link model, and the feasible MADL where asked.

    Each model's first solve starts from the default coarse direct solve; the
    flexible models continue the payload in steps of at most
    :data:`~madl.payload.search.FLEXIBLE_MAX_JUMP_KG`. The feasible MADL is the NLP's
    (:func:`~madl.payload.max_feasible_payload`, ``SearchMethod.NLP``) or the continuation's of bounded
    indirect solves from ``m_min`` in steps from ``step`` to ``e``
    (:func:`~madl.payload.feasible_by_continuation`, ``SearchMethod.CONTINUATION``; minutes where the NLP takes
    more than 25 on flexible links, but it may end on another local maximum: docs/theory.md).
    """
    if feasible_search not in (SearchMethod.NLP, SearchMethod.CONTINUATION):
        raise InputError(f"feasible_search = {feasible_search!r}: must be SearchMethod.NLP or SearchMethod.CONTINUATION")
    say = progress or (lambda text: None)
    rows = []
    for lm in link_models:
        model = build_model(config, lm)
        spec = build_spec(model, impose_bounds=False)
        evaluate = touch_evaluator(spec, IndirectOptions(compile=compile))

        def report(attempt, n, lm=lm):
            say(f"{lm.value}: touch, {n} solves, last {attempt.payload_kg:.4g} kg at ratio {attempt.max_torque_ratio:.3f}")

        touch = search_bisection(evaluate, m_min=m_min, step=step, e=e, max_jump=default_max_jump(model), progress=report)
        feas = None
        wanted = feasible is True or (isinstance(feasible, list) and lm in feasible)
        if wanted and feasible_search is SearchMethod.CONTINUATION:
            def report_feasible(text, lm=lm):
                say(f"{lm.value}: {text}")

            feas = feasible_by_continuation(spec, IndirectOptions(compile=compile), m_min=m_min, step=step, e=e,
                                            progress=report_feasible)
        elif wanted:
            say(f"{lm.value}: feasible NLP")
            from madl.ocp.direct import DirectOptions

            # seeded from the unbounded optimum at m_min, as `madl payload --criterion feasible` is. The NLP is
            # not convex: on rigid case 1 this seed gives 24.30 kg, the touch trajectory 21.27 kg (both feasible)
            first = touch.attempts[0] if touch.attempts and touch.attempts[0].converged else None
            feas = max_feasible_payload(spec, DirectOptions(compile=compile),
                                        guess=None if first is None else first.trajectory)
        rows.append(ModelRow(lm.value, model, touch, feas))
    return rows
