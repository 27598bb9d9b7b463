"""The maximum allowable dynamic load (MADL): touch searches, the feasible NLP and the feasible continuation."""

from madl.payload.feasible import WARM_START_IPOPT, feasible_by_continuation, max_feasible_payload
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
    "feasible_by_continuation",
    "WARM_START_IPOPT",
]
