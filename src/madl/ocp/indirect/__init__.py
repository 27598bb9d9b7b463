"""The indirect method (the seed paper's): Pontryagin's principle as a collocated two-point boundary-value problem."""

from madl.ocp.indirect.solver import NODE_GROWTH, Engine, IndirectOptions, Seed, solve_indirect
from madl.ocp.indirect.tpbvp import TpbvpFunctions, tpbvp_functions

__all__ = ["Engine", "Seed", "IndirectOptions", "solve_indirect", "TpbvpFunctions", "tpbvp_functions", "NODE_GROWTH"]
