"""madl — optimal motions and the maximum allowable dynamic load of mobile flexible manipulators.

The few names most users need::

    from madl import load_config, build_model, build_spec, solve, find_madl
    model = build_model(load_config("paper-case1"))
    traj = solve(build_spec(model, impose_bounds=False))          # the indirect method by default
    study = find_madl(build_spec(model))                           # the touch MADL

and ``madl.sweep(config, {"task.tf": "1.5:3:7"}, out="results/tf")`` for a design
study (docs/sweeps.md).

They are imported on first use, so that ``import madl.cli.guard`` (the command
line's entry point, which installs the Ctrl-C handler) loads nothing heavy.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

_NAMES = {
    "load_config": "madl.config.load",
    "parse_config": "madl.config.load",
    "LinkModel": "madl.config.schema",
    "RobotConfig": "madl.config.schema",
    "MadlError": "madl.errors",
    "ConfigError": "madl.errors",
    "InputError": "madl.errors",
    "ConvergenceError": "madl.errors",
    "Model": "madl.model.model",
    "build_model": "madl.model.model",
    "simulate": "madl.sim.simulate",
    "simulate_prescribed": "madl.sim.prescribed",
    "PrescribedMotion": "madl.sim.prescribed",
    "TorqueTable": "madl.sim.simulate",
    "Integrator": "madl.sim.simulate",
    # optimal control and payloads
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
    "sweep": "madl.sweeps.api",
}

__all__ = ["__version__", *_NAMES]


def __getattr__(name: str):
    module = _NAMES.get(name)
    if module is None:
        raise AttributeError(f"module 'madl' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_NAMES))
