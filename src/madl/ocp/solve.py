"""One entry point for both solvers: ``solve(spec, options)`` dispatches on the options' type.

What the problem is (:class:`~madl.ocp.problem.OcpSpec`), how it is
transcribed (:class:`~madl.ocp.indirect.IndirectOptions` or
:class:`~madl.ocp.direct.DirectOptions`) and which NLP/BVP solver runs it
are separate choices, as in rockit; ``options_for(Method.DIRECT)`` gives the
default options of a method.
"""

from __future__ import annotations

from typing import Callable

from madl.ocp.direct import DirectOptions, solve_direct
from madl.ocp.indirect import IndirectOptions, solve_indirect
from madl.ocp.method import Method
from madl.ocp.problem import OcpSpec
from madl.ocp.result import Trajectory

__all__ = ["solve", "options_for", "method_of"]

Options = IndirectOptions | DirectOptions


def options_for(method: Method, **kwargs) -> Options:
    """Default options of ``method``, with ``kwargs`` replacing fields (e.g. ``intervals=``, ``compile=``)."""
    if not isinstance(method, Method):
        raise TypeError(f"method must be a madl.ocp.Method, got {method!r}")
    cls = IndirectOptions if method is Method.INDIRECT else DirectOptions
    return cls(**kwargs)


def method_of(options: Options) -> Method:
    """The method an options object selects."""
    if isinstance(options, IndirectOptions):
        return Method.INDIRECT
    if isinstance(options, DirectOptions):
        return Method.DIRECT
    raise TypeError(f"options must be IndirectOptions or DirectOptions, got {type(options).__name__}")


def solve(
    spec: OcpSpec,
    options: Options | None = None,
    *,
    guess: Trajectory | None = None,
    raise_on_failure: bool = True,
    progress: Callable[[str], None] | None = None,
) -> Trajectory:
    """Solve ``spec`` with the method its ``options`` select (default: the indirect method).

    A failed solve raises :class:`~madl.errors.ConvergenceError` carrying the
    judged Trajectory; pass ``raise_on_failure=False`` to get it returned (the
    payload searches and sweeps do).
    """
    options = options if options is not None else IndirectOptions()
    run = solve_indirect if method_of(options) is Method.INDIRECT else solve_direct
    return run(spec, options, guess=guess, raise_on_failure=raise_on_failure, progress=progress)
