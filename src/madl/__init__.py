"""madl — optimal motions and the maximum allowable dynamic load of mobile flexible manipulators.

The few names most users need::

    from madl import load_config, build_model, build_spec, solve, find_madl
    model = build_model(load_config("paper-case1"))
    traj = solve(build_spec(model, impose_bounds=False))          # the indirect method by default
    study = find_madl(build_spec(model))                           # the touch MADL
"""

from madl.config.load import load_config, parse_config
from madl.config.schema import LinkModel, RobotConfig
from madl.errors import ConfigError, ConvergenceError, InputError, MadlError
from madl.model.model import Model, build_model
from madl.sim.prescribed import PrescribedMotion, simulate_prescribed
from madl.sim.simulate import Integrator, TorqueTable, simulate

__version__ = "0.1.0"

# optimal control and payloads, imported on first use (they pull in the solvers)
_LAZY = {
    "build_spec": "madl.ocp.problem",
    "OcpSpec": "madl.ocp.problem",
    "solve": "madl.ocp.solve",
    "Method": "madl.ocp.method",
    "IndirectOptions": "madl.ocp.indirect",
    "DirectOptions": "madl.ocp.direct",
    "Trajectory": "madl.ocp.result",
    "SolveStatus": "madl.ocp.result",
    "find_madl": "madl.payload.study",
    "Criterion": "madl.payload.result",
    "PayloadStatus": "madl.payload.result",
    "search_bisection": "madl.payload.search",
    "search_two_stage": "madl.payload.search",
    "touch_evaluator": "madl.payload.search",
    "max_feasible_payload": "madl.payload.feasible",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'madl' has no attribute {name!r}")

__all__ = [
    "__version__",
    "load_config",
    "parse_config",
    "LinkModel",
    "RobotConfig",
    "MadlError",
    "ConfigError",
    "InputError",
    "ConvergenceError",
    "Model",
    "build_model",
    "simulate",
    "simulate_prescribed",
    "PrescribedMotion",
    "TorqueTable",
    "Integrator",
    *_LAZY,
]
