"""Optimal control: the problem (what), the indirect and direct solvers (how), the judged result."""

from madl.ocp.direct import DirectOptions, Scheme, solve_direct
from madl.ocp.indirect import IndirectOptions, Seed, solve_indirect
from madl.ocp.method import Method
from madl.ocp.problem import CostWeights, MotorBounds, OcpSpec, Terminal, build_spec, torque_ratio
from madl.ocp.result import Replay, SolveStatus, Trajectory
from madl.ocp.solve import method_of, options_for, solve
from madl.ocp.verdict import judge

__all__ = [
    "Method",
    "solve",
    "options_for",
    "method_of",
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
    "Replay",
    "SolveStatus",
    "Trajectory",
    "judge",
]
