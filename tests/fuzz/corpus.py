"""The fuzz corpus: mutations of the bundled configs, of CSV tables and of command-line options (hypothesis).

Configs: one to three mutations of a bundled example (a value replaced by a
wrong type, a flipped sign, NaN/inf, a huge or tiny magnitude, an over-long
string or list, Rich markup; a key deleted; an unknown key added), written as
TOML, YAML or JSON, sometimes with a YAML alias bomb, and sometimes re-encoded
(UTF-16, Latin-1, a byte-order mark, a NUL byte, truncated).

Tables: a torque table or a prescribed motion of the right columns, then
mutated headers, cells, rows and encodings.

Options: the cheap commands' options with odd values.
"""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path
from typing import Any

import yaml
from hypothesis import strategies as st

from madl.config.load import config_to_dict, list_examples, load_config

__all__ = ["EXAMPLES", "config_case", "table_case", "option_case", "toml_text", "example_dict"]

EXAMPLES = sorted(list_examples())

ODD_VALUES: list[Any] = [
    "0.1", "abc", "", "[/x]", "[bold]x[/]", "[/]", True, False, None, [], {}, [1, 2], [1.0, "a"], {"a": 1},
    0, -0.0, -1, 1, 2, 2.0, 11, 1e300, -1e300, 1e-300, 5e-324, float("nan"), float("inf"), float("-inf"),
    10**400, 2**63, "1:30", "0x10", "yes", "caf\u00e9 \u4e2d \U0001F600", "x" * 20_000, list(range(2000)),
    [float("nan")] * 3, [[[[1]]]], "rigid", "clamped_free", "smooth", "min_vibration",
]
ODD_KEYS = ["colour", "[/x]", "a[b", "a.b", "", " ", "\u00e9", "x" * 500, "links ", "EI", "modes"]


def example_dict(name: str) -> dict:
    return copy.deepcopy(config_to_dict(load_config(f"example:{name}")))


def _paths(node: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix] if prefix else []
    if isinstance(node, dict):
        for key, value in node.items():
            out += _paths(value, prefix + (key,))
    elif isinstance(node, list):
        for k, value in enumerate(node):
            out += _paths(value, prefix + (k,))
    return out


def _parent(data: Any, path: tuple):
    node = data
    for item in path[:-1]:
        node = node[item]
    return node


NUMERIC_VALUES: list[Any] = [0, -0.0, -1, 1, 2, 1e300, -1e300, 1e-300, 5e-324, float("nan"), float("inf"), 10**400,
                              1e6, -1e6, 1e-9]


def _mutate(data: dict, draw, numeric: bool = False) -> None:
    paths = _paths(data)
    if numeric:  # only the numbers change: the config stays well-typed more often, and its numerics are what is tried
        paths = [p for p in paths if isinstance(_parent(data, p)[p[-1]], (int, float))
                 and not isinstance(_parent(data, p)[p[-1]], bool)] or paths
    path = draw(st.sampled_from(paths))
    parent, key = _parent(data, path), path[-1]
    ops = ["replace", "negate", "scale"] if numeric else ["replace", "replace", "replace", "negate", "scale", "delete",
                                                          "add_key"]
    op = draw(st.sampled_from(ops))
    if op == "replace":
        parent[key] = copy.deepcopy(draw(st.sampled_from(NUMERIC_VALUES if numeric else ODD_VALUES)))
    elif op == "negate":
        value = parent[key]
        parent[key] = -value if isinstance(value, (int, float)) and not isinstance(value, bool) else -1.0
    elif op == "scale":
        value = parent[key]
        factor = draw(st.sampled_from([1e-300, 1e-12, 1e-6, 0.0, 1e6, 1e12, 1e300]))
        try:
            parent[key] = value * factor if isinstance(value, (int, float)) and not isinstance(value, bool) else factor
        except OverflowError:  # 10**400 (an earlier mutation) times a float
            parent[key] = value
    elif op == "delete":
        if isinstance(parent, dict):
            del parent[key]
        else:
            parent.pop(key)
    else:
        target = parent[key] if isinstance(parent[key], dict) else (parent if isinstance(parent, dict) else data)
        target[draw(st.sampled_from(ODD_KEYS))] = draw(st.sampled_from([1, "x", [1], {"y": 2}]))


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value('null' if v is None else v) for v in value) + "]"
    if isinstance(value, dict):
        items = [f"{json.dumps(str(k), ensure_ascii=False)} = {_toml_value(v)}" for k, v in value.items() if v is not None]
        return "{" + ", ".join(items) + "}"
    return json.dumps(str(value))


def toml_text(data: dict) -> str:
    """A TOML document of ``data``: one line per top-level key, tables inline (None values left out)."""
    return "".join(f"{json.dumps(str(k), ensure_ascii=False)} = {_toml_value(v)}\n" for k, v in data.items()
                   if v is not None)


def _bomb(depth: int, width: int) -> str:
    lines = ['l0: &l0 ["x", "x"]']
    for k in range(1, depth + 1):
        lines.append(f"l{k}: &l{k} [" + ", ".join([f"*l{k - 1}"] * width) + "]")
    return "\n".join(lines) + "\n"


def _encode(text: str, how: str) -> bytes:
    if how == "utf-16":
        return text.encode("utf-16")
    if how == "latin-1":
        return text.replace('name = "', 'name = "caf\u00e9 ', 1).replace("name: ", "name: caf\u00e9 ", 1).encode(
            "latin-1", errors="replace")
    if how == "bom":
        return b"\xef\xbb\xbf" + text.encode("utf-8")
    if how == "nul":
        return text.encode("utf-8") + b"\x00"
    if how == "truncated":
        raw = text.encode("utf-8")
        return raw[: len(raw) * 2 // 3]
    return text.encode("utf-8", errors="surrogatepass")


@st.composite
def config_case(draw, numeric: bool = False, examples: tuple[str, ...] = tuple(EXAMPLES)) -> tuple[str, bytes, dict]:
    """(file suffix, file bytes, the mapping before encoding) of a mutated bundled config.

    ``numeric``: only numbers are mutated (to NaN, inf, signs, huge and tiny magnitudes), in UTF-8.
    """
    data = example_dict(draw(st.sampled_from(examples)))
    for _ in range(draw(st.integers(1, 3))):
        if data:
            _mutate(data, draw, numeric)
    fmt = draw(st.sampled_from([".toml", ".toml", ".yaml", ".json"]))
    if fmt == ".toml":
        text = toml_text(data)
    elif fmt == ".json":
        text = json.dumps(data, ensure_ascii=False)  # NaN/Infinity tokens where the mutation put them
    else:
        text = yaml.safe_dump(data, allow_unicode=True, sort_keys=False)
        if not numeric and draw(st.integers(0, 9)) == 0:  # an alias bomb, its last level in a typed field
            depth = draw(st.integers(3, 12))
            text = _bomb(depth, 9) + text.replace("  tf: ", f"  tf: *l{depth}\n  _tf: ", 1)
    how = "utf-8" if numeric else draw(st.sampled_from(["utf-8"] * 12 + ["utf-16", "latin-1", "bom", "nul",
                                                                         "truncated"]))
    return fmt, _encode(text, how), data


TORQUE_COLUMNS = {"three-link-arm": ["tau_1", "tau_2", "tau_3"], "paper-case1": ["tau_r", "tau_l", "tau_1", "tau_2"]}
MOTION_COLUMNS = {"three-link-arm": ["theta_1", "theta_2", "theta_3"],
                  "paper-case1": ["theta_1", "theta_2", "theta_r", "theta_l"]}
ODD_CELLS = ["nan", "inf", "-inf", "1e300", "-1e300", "1e6", "-1e6", "1e-300", "abc", "", "1,5", "0x10", "1_0",
             "x" * 5000, "[/x]", "\u00e9", " 1 ", "+1", "1e400"]
ODD_HEADERS = ["tau_1 [N*m", "[/x]", "t [s] [s]", "tau_\u00e9", "", "t", "tau_9", "x" * 3000, "tau_1 [N·m]"]


@st.composite
def table_case(draw) -> tuple[str, str, bytes]:
    """(example, --torques or --prescribed, CSV bytes) of a mutated table for that example's rigid model."""
    name = draw(st.sampled_from(sorted(TORQUE_COLUMNS)))
    option = draw(st.sampled_from(["--torques", "--torques", "--prescribed"]))
    if option == "--torques":
        header = ["t [s]"] + [f"{c} [N*m]" for c in TORQUE_COLUMNS[name]]
    else:
        header = ["t [s]"] + [f"{c} [rad]" for c in MOTION_COLUMNS[name]]
    n = draw(st.integers(2, 8))
    tf = draw(st.sampled_from([0.2, 0.5, 1.0]))
    rows = [[repr(tf * k / (n - 1))] + ["0.5"] * (len(header) - 1) for k in range(n)]
    for _ in range(draw(st.integers(0, 3))):
        op = draw(st.sampled_from(["cell", "cell", "header", "drop_col", "add_col", "short_row", "long_row",
                                   "reverse_t", "one_row", "comment", "blank", "dup_col"]))
        if op == "cell":
            rows[draw(st.integers(0, len(rows) - 1))][draw(st.integers(0, len(header) - 1))] = draw(
                st.sampled_from(ODD_CELLS))
        elif op == "header":
            header[draw(st.integers(0, len(header) - 1))] = draw(st.sampled_from(ODD_HEADERS))
        elif op == "drop_col" and len(header) > 1:
            k = draw(st.integers(0, len(header) - 1))
            header.pop(k)
            for row in rows:
                row.pop(k) if k < len(row) else None
        elif op == "add_col":
            header.append("extra")
            for row in rows:
                row.append("1")
        elif op == "dup_col":
            header.append(header[-1])
            for row in rows:
                row.append("1")
        elif op == "short_row":
            rows[-1] = rows[-1][:-1]
        elif op == "long_row":
            rows[0] = rows[0] + ["1"]
        elif op == "reverse_t":
            rows.reverse()
        elif op == "one_row":
            rows = rows[:1]
        elif op == "comment":
            rows.insert(0, ["# a comment"])
        else:
            rows.insert(1, [])
    text = "\n".join(",".join(row) for row in [header, *rows]) + "\n"
    how = draw(st.sampled_from(["utf-8"] * 8 + ["utf-16", "latin-1", "bom", "nul", "truncated"]))
    if how == "latin-1":
        return name, option, text.replace("t [s]", "t\xe9 [s]", 1).encode("latin-1", errors="replace")
    return name, option, _encode(text, how)


OPTION_VALUES = {
    "--link-model": ["rigid", "RIGID", "linear", "nonlinear", "soft", ""],
    "--modes": ["-1", "0", "1", "11", "abc", "1.5", ""],
    "--payload": ["nan", "inf", "-1", "0", "1e300", "1e-300", "abc", "2"],
    "--intervals": ["0", "-1", "1", "2", "5", "abc", "1e9"],
    "--method": ["indirect", "direct", "DIRECT", "shooting"],
    "--avoid": ["none", "potential", "constraint", "bogus"],
    "--figure-format": ["png", "bmp", "", "png,svg", ",", "PNG"],
    "--t-final": ["0", "-1", "nan", "inf", "1e300", "0.05", "abc"],
    "--bogus": ["1"],
}


@st.composite
def option_case(draw, tmp: Path) -> tuple[list[str], set[int]]:
    """(arguments of a cheap command with odd option values, exit codes allowed)."""
    command = draw(st.sampled_from(["info", "modes", "solve", "simulate"]))
    config = draw(st.sampled_from(["three-link-arm", "paper-case1", "example:paper-case3", "nope", "example:nope"]))
    args = [command, config]
    names = {"info": ["--link-model", "--modes", "--bogus"], "modes": ["--link-model", "--modes", "--bogus"],
             "solve": ["--link-model", "--modes", "--payload", "--intervals", "--method", "--avoid", "--figure-format",
                       "--bogus"],
             "simulate": ["--link-model", "--modes", "--payload", "--t-final", "--figure-format", "--bogus"]}[command]
    for name in draw(st.lists(st.sampled_from(names), max_size=3, unique=True)):
        args += [name, draw(st.sampled_from(OPTION_VALUES[name]))]
    if command in ("solve", "simulate"):
        if "--link-model" not in args:  # keep the work cheap: rigid links, few modes
            args += ["--link-model", "rigid"]
        elif args[args.index("--link-model") + 1].lower() != "rigid":
            args[args.index("--link-model") + 1] = "rigid"
        if "--method" in args and "--intervals" not in args:
            args += ["--intervals", "20"]
        out = draw(st.sampled_from(["fresh", "fresh", "", "/dev/null", "file", "file/sub"]))
        target = {"fresh": str(tmp / "out"), "": "", "/dev/null": "/dev/null", "file": str(tmp / "afile"),
                  "file/sub": str(tmp / "afile" / "sub")}[out]
        if command == "simulate":
            args += ["--prescribed", "task", "--out", target]
        elif draw(st.booleans()):
            args += ["--out", target]
    if draw(st.booleans()):
        args.append("--json")
    return args, {0, 1, 2}
