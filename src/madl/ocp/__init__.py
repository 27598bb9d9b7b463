"""Optimal control: the problem (what), the indirect and direct solvers (how), the result."""

from madl.ocp.direct import DirectOptions, Scheme, solve_direct
from madl.ocp.indirect import IndirectOptions, Seed, solve_indirect
from madl.ocp.problem import CostWeights, MotorBounds, OcpSpec, Terminal, build_spec, torque_ratio
from madl.ocp.solution import SolveStatus, Trajectory, load_trajectory, save_trajectory

__all__ = [
    "DirectOptions",
    "Scheme",
    "solve_direct",
    "IndirectOptions",
    "Seed",
    "solve_indirect",
    "CostWeights",
    "MotorBounds",
    "OcpSpec",
    "Terminal",
    "build_spec",
    "torque_ratio",
    "SolveStatus",
    "Trajectory",
    "load_trajectory",
    "save_trajectory",
]
