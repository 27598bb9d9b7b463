"""``--vary PATH=VALUES``: which config entries a sweep changes, and the points they make.

PATH is a dotted path into the config file's keys, with list indices and a
wildcard: ``arm.links[*].EI``, ``task.tf``, ``actuators.stall_torque[2]``,
``base.wheel_radius``. ``[*]`` sets every entry of the list to the value.

VALUES is one of

* a comma list: ``100,200,400`` (numbers, or words such as ``true``);
* ``a:b:n``: n points from a to b, both ends included, evenly spaced;
* ``log:a:b:n``: n points from a to b, both ends included, evenly spaced in log(value) (a, b > 0).

Several ``--vary`` make a grid (every combination, the last varying fastest);
``zip=True`` pairs them instead (all must have the same number of values).
Every point is validated by the config schema before anything is solved
(:func:`expand_points`); a bad path or value raises
:class:`~madl.errors.ConfigError` with one line naming it.
"""

from __future__ import annotations

import builtins
import copy
import itertools
import math
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from madl.config.load import config_to_dict, parse_config
from madl.config.schema import RobotConfig
from madl.errors import ConfigError

__all__ = ["Vary", "SweepPoint", "parse_vary", "parse_values", "parse_path", "expand_points", "set_path"]

_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[(?:\*|\d+)\])*)")
_INDEX = re.compile(r"\[(\*|\d+)\]")
MAX_POINTS = 100_000  # a typo in n (1:2:1e9) must not build a billion configs


@dataclass(frozen=True)
class Vary:
    """One varied config entry: its path (as written) and its values, in order."""

    path: str
    values: tuple

    @property
    def label(self) -> str:
        return self.path


@dataclass(frozen=True)
class SweepPoint:
    """One point of the grid: its index, the value of each varied path, and the validated config."""

    index: int
    params: dict  # path -> value, in the order of the --vary options
    config: RobotConfig


def parse_path(path: str) -> list[str | int]:
    """``arm.links[*].EI`` -> ['arm', 'links', '*', 'EI'] (indices as ints); ConfigError when malformed."""
    tokens: list[str | int] = []
    parts = path.split(".")
    if not path or any(not p for p in parts):
        raise ConfigError(f"--vary {path!r}: not a dotted config path such as arm.links[*].EI")
    for part in parts:
        m = _TOKEN.fullmatch(part)
        if m is None:
            raise ConfigError(f"--vary {path!r}: {part!r} is not a key (letters, digits, _) with optional [i] or [*]")
        tokens.append(m.group(1))
        tokens += [("*" if i == "*" else int(i)) for i in _INDEX.findall(m.group(2))]
    return tokens


def _number(text: str, where: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ConfigError(f"--vary {where}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise ConfigError(f"--vary {where}: {text!r} must be finite")
    return value


def _scalar(text: str) -> Any:
    t = text.strip()
    low = t.lower()
    if low in ("true", "false"):
        return low == "true"
    try:
        return int(t)
    except ValueError:
        pass
    try:
        value = float(t)
    except ValueError:
        return t
    return value


def parse_values(text: str, where: str = "") -> tuple:
    """``100,200`` / ``1.5:3:7`` / ``log:50:5000:8`` -> a tuple of values (see the module docstring)."""
    where = where or repr(text)
    t = text.strip()
    if not t:
        raise ConfigError(f"--vary {where}: no values (give a,b,c or a:b:n or log:a:b:n)")
    log = t.lower().startswith("log:")
    if log or ":" in t:
        parts = t.split(":")[1:] if log else t.split(":")
        if len(parts) != 3:
            raise ConfigError(f"--vary {where}: a range is a:b:n or log:a:b:n (n points, both ends included)")
        a, b = _number(parts[0], where), _number(parts[1], where)
        try:
            n = int(parts[2])
        except ValueError:
            raise ConfigError(f"--vary {where}: n = {parts[2]!r} must be a whole number of points") from None
        if n < 1 or n > MAX_POINTS:
            raise ConfigError(f"--vary {where}: n = {n} points: must be in 1..{MAX_POINTS}")
        if n == 1 and a != b:
            raise ConfigError(f"--vary {where}: one point cannot include both ends {a:g} and {b:g}")
        if log:
            if a <= 0 or b <= 0:
                raise ConfigError(f"--vary {where}: a log range needs a, b > 0")
            values = np.geomspace(a, b, n)
        else:
            values = np.linspace(a, b, n)
        # 12 significant digits: 1.2:4:8 gives 3.2, not linspace's 3.1999999999999997 (the ends stay exact)
        return tuple(float(f"{v:.12g}") for v in values)
    items = [s.strip() for s in t.split(",")]
    if any(not s for s in items):
        raise ConfigError(f"--vary {where}: an empty value in the comma list")
    return tuple(_scalar(s) for s in items)


def parse_vary(text: str) -> Vary:
    """``PATH=VALUES`` -> :class:`Vary` (the path's syntax checked here, its existence in :func:`expand_points`)."""
    if "=" not in text:
        raise ConfigError(f"--vary {text!r}: must be PATH=VALUES, e.g. arm.links[*].EI=100,200 or task.tf=1.5:3:7")
    path, values = text.split("=", 1)
    path = path.strip()
    parse_path(path)
    return Vary(path, parse_values(values, f"{path}={values}"))


def _describe(tokens) -> str:
    out = ""
    for t in tokens:
        out += f"[{t}]" if isinstance(t, int) or t == "*" else (("." if out else "") + t)
    return out


def set_path(data: dict, path: str, value: Any) -> list[str]:
    """Set ``path`` to ``value`` in the config mapping ``data`` (in place); the concrete paths set.

    A key missing at the end of the path is added (the schema then accepts or
    names it); anything missing before it, an index out of range, or a
    wildcard on something not a list raises ConfigError naming the path.
    """
    tokens = parse_path(path)
    done: list[str] = []

    def walk(node, i: int, where: list) -> None:
        tok = tokens[i]
        last = i == len(tokens) - 1
        if tok == "*" or isinstance(tok, int):
            if not isinstance(node, list):
                raise ConfigError(f"--vary {path}: {_describe(where) or 'config'} is not a list")
            idx = range(len(node)) if tok == "*" else [tok]
            for k in idx:
                if k >= len(node):
                    raise ConfigError(f"--vary {path}: {_describe(where)} has {len(node)} entries (index {k})")
                if last:
                    node[k] = value
                    done.append(_describe(where + [k]))
                else:
                    walk(node[k], i + 1, where + [k])
            return
        if not isinstance(node, dict):
            raise ConfigError(f"--vary {path}: {_describe(where) or 'config'} is not a table of keys")
        if last:
            node[tok] = value
            done.append(_describe(where + [tok]))
            return
        if tok not in node:
            keys = ", ".join(sorted(node)) or "none"
            raise ConfigError(f"--vary {path}: {_describe(where + [tok])} is not in the config (keys here: {keys})")
        walk(node[tok], i + 1, where + [tok])

    walk(data, 0, [])
    return done


def expand_points(config: RobotConfig, varies: list[Vary], zip: bool = False) -> list[SweepPoint]:
    """Every point of the sweep, each config validated by the schema (ConfigError, one line, on the first bad one)."""
    if not varies:
        raise ConfigError("--vary: give at least one PATH=VALUES")
    paths = [v.path for v in varies]
    if len(set(paths)) != len(paths):
        raise ConfigError(f"--vary: a path is given twice ({', '.join(p for p in paths if paths.count(p) > 1)})")
    if zip:
        lengths = {v.path: len(v.values) for v in varies}
        if len(set(lengths.values())) != 1:
            raise ConfigError("--zip: every --vary needs the same number of values ("
                              + ", ".join(f"{p}: {n}" for p, n in lengths.items()) + ")")
        combos = list(builtins.zip(*[v.values for v in varies]))
    else:
        n = math.prod(len(v.values) for v in varies)
        if n > MAX_POINTS:
            raise ConfigError(f"--vary: the grid has {n} points (more than {MAX_POINTS})")
        combos = list(itertools.product(*[v.values for v in varies]))
    base = config_to_dict(config)
    points = []
    for index, combo in enumerate(combos):
        data = copy.deepcopy(base)
        for vary, value in builtins.zip(varies, combo):
            set_path(data, vary.path, value)
        try:
            cfg = parse_config(data)
        except ConfigError as exc:
            shown = ", ".join(f"{v.path}={value}" for v, value in builtins.zip(varies, combo))
            lines = str(exc).splitlines()
            raise ConfigError(f"--vary point {index} ({shown}): " + "; ".join(lines)) from None
        points.append(SweepPoint(index, {v.path: value for v, value in builtins.zip(varies, combo)}, cfg))
    return points
