"""Shared pieces of the command line: consoles, typed options, parsing, messages and tables.

Every choice is an Enum, so ``--help`` lists the allowed values and a bad
value is a usage error (exit 2) before anything runs. Every command that
builds a model takes the same model options (``--link-model``, ``--modes``).
User text (paths, config values) is printed literally, never as Rich markup.
"""

from __future__ import annotations

import enum
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.console import Console
from rich.table import Table
from rich.text import Text

from madl.cli.guard import abandon_open
from madl.config.load import load_config
from madl.config.schema import AvoidMethod, LinkModel
from madl.errors import MadlError
from madl.io.folders import FIGURE_FORMATS

__all__ = ["out", "err", "say", "say_error", "fail", "out_path", "ForceOption", "LinkModelOption", "ModesOption", "FigureFormatOption",
           "JsonOption", "CompileOption", "AvoidChoice", "TouchSearch", "load_model", "with_modes", "figure_formats",
           "parse_link_models", "apply_avoid", "trajectory_table", "folder_config"]

# Not a terminal (a pipe, a file, a test runner): Rich would wrap tables at 80 columns and cut headers
# to "feasi…"; a wide fixed width keeps every column readable.
_WIDTH = None if sys.stdout.isatty() else 200
out = Console(width=_WIDTH, highlight=False)
err = Console(stderr=True, width=None if sys.stderr.isatty() else 200, highlight=False)


class AvoidChoice(enum.Enum):
    """``--avoid``: the config's obstacles by a potential, by hard constraints, or ignored."""

    POTENTIAL = "potential"
    CONSTRAINT = "constraint"
    NONE = "none"


class SeedChoice(enum.Enum):
    """``--seed``: where an indirect solve without a guess starts (madl.ocp.indirect.Seed, by value)."""

    DIRECT = "direct"
    STRAIGHT_LINE = "straight-line"
    FORESHORTENING = "foreshortening-homotopy"

    def seed(self):
        from madl.ocp.indirect import Seed

        return Seed(self.value)


SeedOption = Annotated[Optional[SeedChoice], typer.Option(
    "--seed", case_sensitive=False,
    help="indirect solves without a guess start from: direct (a coarse direct solve, the default), straight-line, "
         "or foreshortening-homotopy (linear links: the nonlinear links' optimum continued to them)")]


class FeasibleSearch(enum.Enum):
    """``--feasible-search`` of the feasible criterion."""

    NLP = "nlp"
    CONTINUATION = "continuation"


class TouchSearch(enum.Enum):
    """``--search`` of the touch criterion."""

    TWO_STAGE = "two-stage"
    BISECTION = "bisection"


LinkModelOption = Annotated[Optional[LinkModel], typer.Option(
    "--link-model", case_sensitive=False, help="override the config's link model")]
ModesOption = Annotated[Optional[int], typer.Option(
    "--modes", min=0, max=10, help="override the assumed modes per link (e.g. 1 for a quick study)")]
FigureFormatOption = Annotated[str, typer.Option(
    "--figure-format", help="figure file formats, comma-separated: png, svg, pdf (e.g. png,pdf for a paper)")]
JsonOption = Annotated[bool, typer.Option("--json", help="print one JSON object on stdout")]
ForceOption = Annotated[bool, typer.Option(
    "--force", help="write into a non-empty --out folder madl did not write (files of the names madl writes are "
    "replaced); a folder madl wrote before is reused without it (its old files are removed first)")]
CompileOption = Annotated[bool, typer.Option(
    "--compile/--no-compile", help="compile the CasADi functions with gcc (cached in $MADL_CACHE_DIR)")]


def say(text: str) -> None:
    """One line of plain text on stdout (printed literally)."""
    out.print(Text(str(text)))


def say_error(text: str) -> None:
    """``error: <text>`` on stderr, the text printed literally (it may hold paths or values with brackets)."""
    err.print(Text.assemble(("error: ", "bold red"), str(text)), soft_wrap=True)  # one line: the terminal wraps it


def fail(exc: MadlError) -> None:
    """Print a madl error (one line per problem) and exit 1; an ``--out`` folder it stopped is rolled back or marked."""
    lines = str(exc).splitlines() or [type(exc).__name__]
    abandon_open(f"stopped by an error: {lines[0]}")
    for line in lines:
        say_error(line)
    raise typer.Exit(code=1)


def out_path(text: str) -> Path:
    """``--out``: a path; an empty one is refused (it would mean the current folder)."""
    if not str(text).strip():
        raise typer.BadParameter("an empty path; give a folder, e.g. --out results/run1", param_hint="--out")
    return Path(text)


def with_modes(cfg, modes: Optional[int]):
    """``cfg`` with every link's assumed modes replaced by ``modes`` (unchanged when None)."""
    if modes is None:
        return cfg
    from madl.config.load import config_to_dict, parse_config

    data = config_to_dict(cfg)
    for link in data["arm"]["links"]:
        link["modes"] = modes
    return parse_config(data)


def load_model(config: str, link_model: Optional[LinkModel] = None, modes: Optional[int] = None):
    """The config (with --modes applied) and its model (with --link-model applied)."""
    from madl.model.model import build_model

    cfg = with_modes(load_config(config), modes)
    return cfg, build_model(cfg, link_model)


def parse_link_models(text: str, option: str = "--link-models") -> list[LinkModel]:
    """'rigid,nonlinear' -> [LinkModel.RIGID, LinkModel.NONLINEAR]; a usage error otherwise."""
    models = []
    for part in text.split(","):
        part = part.strip()
        try:
            models.append(LinkModel(part))
        except ValueError:
            raise typer.BadParameter(f"{part!r}: must be rigid, linear or nonlinear", param_hint=option) from None
    return models


def figure_formats(text: str) -> tuple[str, ...]:
    """'png,pdf' -> ('png', 'pdf'); a usage error otherwise."""
    formats = tuple(dict.fromkeys(part.strip().lower() for part in text.split(",") if part.strip()))
    bad = [f for f in formats if f not in FIGURE_FORMATS]
    if bad or not formats:
        raise typer.BadParameter(f"{text!r}: must be one or more of {', '.join(FIGURE_FORMATS)}, comma-separated",
                                 param_hint="--figure-format")
    return formats


def apply_avoid(spec, avoid: Optional[AvoidChoice]):
    """The spec with the --avoid choice applied (None: the config's own avoidance)."""
    import dataclasses

    if avoid is None:
        return spec
    if avoid is AvoidChoice.NONE:
        return spec.with_avoidance(None)
    if spec.avoidance is None:
        raise typer.BadParameter(f"{avoid.value!r}: the config has no [[obstacles]]", param_hint="--avoid")
    return spec.with_avoidance(dataclasses.replace(spec.avoidance, method=AvoidMethod(avoid.value)))


def trajectory_table(summary: dict, title: str) -> Table:
    def num(value, spec):
        return "—" if value is None else format(value, spec)

    table = Table("quantity", "value", title=title)
    rows = [
        ("status", summary["status"]),
        ("method", f"{summary['method']} ({summary['scheme']})"),
        ("link model", summary["link_model"]),
        ("payload", f"{summary['payload_kg']:g} kg"
         + ("" if summary.get("basis_payload_kg") is None else f" (modes built for {summary['basis_payload_kg']:g} kg)")),
        ("cost J", num(summary["cost"], ".6g")),
        ("terminal residual", num(summary["terminal_residual"], ".3g")),
        ("replay h (≤ ε)", "—" if summary["replay_h"] is None else f"{summary['replay_h']:.3g} (ε = {summary['epsilon']:g})"),
        ("max torque ratio", "—" if summary["max_torque_ratio"] is None else
         f"{summary['max_torque_ratio']:.4f} ({summary['binding_actuator']} at {summary['binding_time_s']:.3f} s)"),
        ("bounds imposed", str(summary["bounds_imposed"])),
        ("mesh", f"{summary['mesh_intervals']} intervals (ω_max = {num(summary['omega_max_rad_s'], '.4g')} rad/s)"),
        ("solve time", f"{summary['solve_time_s']:.3g} s"),
    ]
    for key, value in rows:
        table.add_row(key, Text(str(value)))
    return table


def folder_config(folder: Path, config: Optional[str], modes: Optional[int]):
    """The config given, else the one saved in the folder; with --modes applied."""
    from madl.errors import InputError
    from madl.io.trajectory import saved_config

    if config is not None:
        return with_modes(load_config(config), modes)
    cfg = saved_config(folder)
    if cfg is None:
        raise InputError(f"{folder}: this folder holds no config_as_solved (written by an older madl); pass --config")
    return with_modes(cfg, modes)
