"""The maximum allowable dynamic load (MADL): touch searches and the feasible NLP."""

from madl.payload.feasible import max_feasible_payload
from madl.payload.search import (
    Attempt,
    Criterion,
    PayloadResult,
    FLEXIBLE_MAX_JUMP_KG,
    SearchMethod,
    default_max_jump,
    search_bisection,
    search_two_stage,
    touch_evaluator,
)

__all__ = [
    "Attempt",
    "Criterion",
    "PayloadResult",
    "SearchMethod",
    "FLEXIBLE_MAX_JUMP_KG",
    "default_max_jump",
    "search_bisection",
    "search_two_stage",
    "touch_evaluator",
    "max_feasible_payload",
]
