"""The maximum allowable dynamic load (MADL): touch searches and the feasible NLP."""

from madl.payload.feasible import WARM_START_IPOPT, max_feasible_payload
from madl.payload.result import (RATIO_TOLERANCE, Attempt, Criterion, PayloadResult, PayloadStatus, SearchMethod,
                                 SeedRoute)
from madl.payload.search import (FLEXIBLE_MAX_JUMP_KG, Evaluator, default_max_jump, search_bisection,
                                 search_two_stage, touch_evaluator)

__all__ = [
    "Attempt",
    "Criterion",
    "PayloadResult",
    "PayloadStatus",
    "SearchMethod",
    "SeedRoute",
    "RATIO_TOLERANCE",
    "Evaluator",
    "FLEXIBLE_MAX_JUMP_KG",
    "default_max_jump",
    "search_bisection",
    "search_two_stage",
    "touch_evaluator",
    "max_feasible_payload",
    "WARM_START_IPOPT",
]
