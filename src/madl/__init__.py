"""madl — optimal motions and the maximum allowable dynamic load of mobile flexible manipulators.

The few names most users need::

    from madl import load_config, build_model, simulate
    model = build_model(load_config("paper-case1"))

and ``madl.sweep(config, {"task.tf": "1.5:3:7"}, out="results/tf")`` for a design
study (docs/sweeps.md).
"""

from madl.config.load import load_config, parse_config
from madl.config.schema import LinkModel, RobotConfig
from madl.errors import ConfigError, ConvergenceError, InputError, MadlError
from madl.model.model import Model, build_model
from madl.sim.prescribed import PrescribedMotion, simulate_prescribed
from madl.sim.simulate import Integrator, TorqueTable, simulate
from madl.sweeps.api import sweep

__version__ = "0.1.0"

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
    "sweep",
]
