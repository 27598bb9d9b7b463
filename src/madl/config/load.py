"""Reading, validating and writing configuration files.

A config is a TOML (or YAML) file, or the name of a bundled example
(``madl examples`` lists them). Validation errors become one line per problem:
``arm.links[1].EI = -5 N·m²: must be > 0``.
"""

from __future__ import annotations

import functools
import json
import os
import re
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from madl.config.schema import RobotConfig
from madl.errors import ConfigError
from madl.io.files import read_text_file, shorten

__all__ = ["load_config", "parse_config", "list_examples", "example_path", "config_to_dict", "config_as_solved",
           "format_validation_error"]

_EXAMPLES_PACKAGE = "madl.examples"


def list_examples() -> dict[str, str]:
    """Bundled example names mapped to their one-line descriptions."""
    out: dict[str, str] = {}
    for entry in sorted(resources.files(_EXAMPLES_PACKAGE).iterdir(), key=lambda p: p.name):
        if entry.name.endswith(".toml"):
            data = tomllib.loads(entry.read_text(encoding="utf-8"))
            out[entry.name[: -len(".toml")]] = str(data.get("description", "")).strip().splitlines()[0] if data.get("description") else ""
    return out


def example_path(name: str) -> Path:
    """Path of the bundled example ``name`` (raises ConfigError if unknown)."""
    entry = resources.files(_EXAMPLES_PACKAGE) / f"{name}.toml"
    if not name or "/" in name or not entry.is_file():
        known = ", ".join(list_examples())
        raise ConfigError(f"config {shorten(repr(name))}: no such file or bundled example (examples: {known})")
    return Path(str(entry))


CONFIG_MAX_BYTES = 1 << 20  # 1 MiB: the bundled configs are 2-4 KiB
MAX_VALUES = 100_000  # values in a config once YAML aliases are expanded (a config has a few hundred)
MAX_DEPTH = 32  # nesting of tables and lists (a config nests 5 deep)
MAX_PROBLEMS = 20  # lines printed for a bad config; the rest are counted
VALUE_CHARS = 60  # characters of a value echoed in a message
EXAMPLE_PREFIX = "example:"  # example:NAME is always the bundled example, whatever files are around


def _resolve(source: str | Path) -> Path:
    """The file a config argument names: a path, a bundled example name, or ``example:NAME``."""
    text = str(source)
    if text == "":
        raise ConfigError("config '': an empty name; give a config file or a bundled example (madl examples lists them)")
    if text.startswith(EXAMPLE_PREFIX):
        return example_path(text[len(EXAMPLE_PREFIX):])
    bare = text != "" and Path(text).suffix == "" and "/" not in text and os.sep not in text
    if bare and text in list_examples() and os.path.lexists(text) and not os.path.isfile(text):
        kind = "a folder" if os.path.isdir(text) else "not a regular file"
        raise ConfigError(
            f"config {text!r}: is {kind} here, and it hides the bundled example {text}: write "
            f"{EXAMPLE_PREFIX}{text} for the example, or the path of a config file inside it ({text}/NAME.toml)")
    if bare and not os.path.lexists(text):
        return example_path(text)
    return Path(text)


def _read_mapping(path: Path) -> dict[str, Any]:
    suffix = path.suffix.lower()
    text = read_text_file(path, "config", CONFIG_MAX_BYTES, ConfigError)
    if suffix not in (".toml", ".yaml", ".yml", ".json"):
        hint = ""
        if str(path) in list_examples():
            hint = f" (a file named like the bundled example; write {EXAMPLE_PREFIX}{path} for the example)"
        raise ConfigError(f"config {shorten(repr(str(path)))}: unknown config format {shorten(repr(suffix))}: must be "
                          f".toml, .yaml, .yml or .json{hint}")
    kind = suffix[1:].upper().replace("YML", "YAML")
    try:
        if suffix == ".toml":
            data = tomllib.loads(text)
        elif suffix == ".json":
            data = json.loads(text, object_pairs_hook=_json_object)
        else:
            data = yaml_load(text)
    except ConfigError as exc:
        raise ConfigError(f"{shorten(str(path))}: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{shorten(str(path))}: nested too deeply (more than {MAX_DEPTH} levels are refused)") from None
    except (tomllib.TOMLDecodeError, json.JSONDecodeError, _yaml_errors(), ValueError, TypeError) as exc:
        # ValueError, TypeError: a YAML constructor given a bad explicit tag (!!int "0x10", !!float "abc")
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ConfigError(f"{shorten(str(path))}: not valid {kind}: {shorten(first, 200)}") from exc
    if not isinstance(data, dict):
        raise ConfigError(f"{shorten(str(path))}: the top level must be a mapping of keys, got {_type_name(data)}")
    _check_size(data, str(path))
    return data


def _type_name(value: Any) -> str:
    return {dict: "a table", list: "a list", str: "a string", bool: "true/false", int: "a number",
            float: "a number", type(None): "nothing (null)"}.get(type(value), type(value).__name__)


def _json_object(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise ConfigError(f"duplicate key {shorten(json.dumps(key))} in one object (a value may be given once)")
        out[key] = value
    return out


def _check_size(data: Any, where: str) -> None:
    """Refuse documents that expand past MAX_VALUES values or nest past MAX_DEPTH (YAML aliases, recursion)."""
    count = 0
    stack = [(data, 0)]
    while stack:
        node, depth = stack.pop()
        count += 1
        if count > MAX_VALUES:
            raise ConfigError(f"{shorten(where)}: more than {MAX_VALUES} values, counting each use of a YAML "
                              "alias (a config has a few hundred)")
        if depth > MAX_DEPTH:
            raise ConfigError(f"{shorten(where)}: nested more than {MAX_DEPTH} levels deep (or a YAML alias refers "
                              "to itself); a config nests 5 deep")
        if isinstance(node, dict):
            for key in node:
                if not isinstance(key, str):
                    raise ConfigError(f"{shorten(where)}: the key {shorten(repr(key))} is {_type_name(key)}; keys "
                                      "must be text (quote it)")
            stack.extend((v, depth + 1) for v in node.values())
        elif isinstance(node, list):
            stack.extend((v, depth + 1) for v in node)


def _yaml_errors() -> type[Exception]:
    import yaml

    return yaml.YAMLError


def yaml_load(text: str) -> Any:
    """YAML read by the YAML 1.2 core schema, decimal numbers only, every key once.

    PyYAML implements YAML 1.1, where ``1:30`` is 90, ``0x10`` is 16, ``017``
    is 15, ``yes``/``off`` are booleans and ``2024-01-01`` a date. Here those
    are strings (so a number field given one is refused), ``true``/``false``
    are the only booleans, ``null``/``~`` the only nulls, ``<<`` is a plain key
    and a key given twice in one mapping is an error.
    """
    import yaml

    return yaml.load(text, Loader=_yaml12_loader())  # noqa: S506 - a SafeLoader subclass


@functools.cache
def _yaml12_loader():
    import re

    import yaml

    class Yaml12Loader(yaml.SafeLoader):
        def construct_mapping(self, node, deep=False):
            seen = set()
            for key_node, _ in node.value:
                key = self.construct_object(key_node, deep=True)
                try:
                    duplicate = key in seen
                except TypeError:  # an unhashable key (a list): the constructor refuses it below
                    continue
                if duplicate:
                    mark = key_node.start_mark
                    raise ConfigError(f"duplicate key {shorten(repr(key))} (line {mark.line + 1}); a value may be "
                                      "given once")
                seen.add(key)
            return super().construct_mapping(node, deep=deep)

    Yaml12Loader.yaml_implicit_resolvers = {}
    resolvers = [
        ("tag:yaml.org,2002:bool", r"^(?:true|True|TRUE|false|False|FALSE)$", "tTfF"),
        ("tag:yaml.org,2002:int", r"^[-+]?[0-9]+$", "-+0123456789"),
        ("tag:yaml.org,2002:float",
         r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$",
         "-+0123456789."),
        ("tag:yaml.org,2002:null", r"^(?:~|null|Null|NULL|)$", ["~", "n", "N", ""]),
    ]
    for tag, pattern, first in resolvers:
        Yaml12Loader.add_implicit_resolver(tag, re.compile(pattern), list(first))

    def construct_int(loader, node):  # decimal only; SafeLoader's would also read 0x, 0o, 0b and 1:30
        return int(loader.construct_scalar(node).replace("+", ""))

    def construct_float(loader, node):
        value = loader.construct_scalar(node)
        lower = value.lower()
        if lower.endswith(".inf"):
            return float("-inf") if lower.startswith("-") else float("inf")
        if lower == ".nan":
            return float("nan")
        return float(value)

    Yaml12Loader.add_constructor("tag:yaml.org,2002:int", construct_int)
    Yaml12Loader.add_constructor("tag:yaml.org,2002:float", construct_float)
    return Yaml12Loader


def load_config(source: str | Path) -> RobotConfig:
    """Load and validate a configuration.

    Parameters
    ----------
    source
        A path to a ``.toml``/``.yaml``/``.json`` file, a bundled example
        name, or ``example:NAME`` (the bundled example even when a file or
        folder of that name is in the current folder).

    Returns
    -------
    RobotConfig

    Raises
    ------
    ConfigError
        File missing, not a regular UTF-8 file of at most 1 MiB, unparsable,
        or any value invalid (one line per problem).
    """
    return parse_config(_read_mapping(_resolve(source)))


def parse_config(data: dict[str, Any]) -> RobotConfig:
    """Validate a mapping (as read from a file) into a :class:`RobotConfig`."""
    if not isinstance(data, dict):
        raise ConfigError(f"config: must be a mapping of keys, got {_type_name(data)}")
    _check_size(data, "config")
    try:
        return RobotConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, data)) from None


def config_to_dict(config: RobotConfig) -> dict[str, Any]:
    """A JSON-ready mapping that :func:`parse_config` turns back into ``config``."""
    return config.model_dump(mode="json", exclude_none=True)


def config_as_solved(config: RobotConfig, payload_mass: float, payload_inertia: float | None = None) -> dict[str, Any]:
    """``config`` as a mapping with the payload replaced by the one solved for.

    A result folder stores this, so that re-solving its config reproduces its
    trajectory (the clamped-mass basis, unless frozen by ``arm.basis_payload``,
    follows the payload too).
    """
    data = config_to_dict(config)
    payload = dict(data.get("payload", {}))
    payload["mass"] = float(payload_mass)
    if payload_inertia is not None:
        payload["inertia"] = float(payload_inertia)
    data["payload"] = payload
    return data


_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def _path_string(loc: tuple) -> str:
    parts: list[str] = []
    for item in loc:
        if isinstance(item, int):
            parts.append(f"[{item}]")
        else:
            key = str(item) if _KEY.match(str(item)) else shorten(json.dumps(str(item)), 40)
            parts.append(("." if parts else "") + key)
    return "".join(parts)


def _real_loc(loc: tuple, data: Any, missing: bool) -> tuple[tuple, bool, Any]:
    """``loc`` without pydantic's union-branch and validator tags, walking the data; (loc, found, value).

    An item of the location is kept when it is a key (or index) present in
    the data at that point; the last one also when the error is a missing key.
    Everything else ('float', 'list[float]', 'function-after[...]') is a tag
    pydantic added, whatever characters the user's own keys hold.
    """
    node, out, found = data, [], True
    for k, item in enumerate(loc):
        if isinstance(node, dict) and isinstance(item, str) and item in node:
            out.append(item)
            node = node[item]
        elif isinstance(node, list) and isinstance(item, int) and not isinstance(item, bool) and 0 <= item < len(node):
            out.append(item)
            node = node[item]
        elif k == len(loc) - 1 and missing and isinstance(item, str):
            out.append(item)
            found = False
    return tuple(out), found, node


def _shown(value: Any, limit: int = VALUE_CHARS) -> str:
    """A value as the user wrote it (true, null, "text", [1, 2]), cut to about ``limit`` characters."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, int):
        if value.bit_length() > 160:  # str() of a huge integer is slow (and refused past 4300 digits)
            return f"an integer of about {int(value.bit_length() * 0.30103) + 1} digits"
        return str(value)
    if isinstance(value, float):
        return str(value)
    if isinstance(value, str):
        if len(value) <= limit:
            return json.dumps(value, ensure_ascii=False)
        return json.dumps(value[:limit], ensure_ascii=False)[:-1] + f'…" ({len(value)} characters)'
    if isinstance(value, list):
        items = []
        for item in value[:5]:
            items.append(_shown(item, 20))
        more = f", … ({len(value)} entries)" if len(value) > 5 else ""
        return shorten("[" + ", ".join(items) + more + "]", 2 * limit)
    if isinstance(value, dict):
        return f"a table of {len(value)} keys"
    return shorten(repr(value), limit)


def _type_hint(value: Any, expected: str | None = None) -> str:
    if isinstance(value, bool):
        return " (true/false here)"
    if isinstance(value, str):
        if expected == "true or false":
            return " (a string here: write true or false without quotes)"
        return f" (a string here: write the {expected} without quotes)" if expected else " (a string here)"
    if isinstance(value, list):
        return " (a list here)"
    if isinstance(value, dict):
        return " (a table here)"
    if value is None:
        return " (null here)"
    return ""


def _field_unit(loc: tuple) -> str:
    """Walk the schema along ``loc`` to find the unit of the last field."""
    return _unit_at(tuple(str(item) for item in loc if not isinstance(item, int)))


@functools.lru_cache(maxsize=1024)
def _unit_at(loc: tuple[str, ...]) -> str:
    model: type[BaseModel] | None = RobotConfig
    unit = ""
    for item in loc:
        if isinstance(item, int) or model is None:
            continue
        info = model.model_fields.get(str(item))
        if info is None:
            return ""
        extra = info.json_schema_extra if isinstance(info.json_schema_extra, dict) else {}
        unit = str(extra.get("unit", ""))
        model = _inner_model(info.annotation)
    return unit


def _inner_model(annotation: Any) -> type[BaseModel] | None:
    from typing import get_args

    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in get_args(annotation):
        found = _inner_model(arg)
        if found is not None:
            return found
    return None


_CTX_MESSAGES = {
    "greater_than": "must be > {gt}",
    "greater_than_equal": "must be >= {ge}",
    "less_than": "must be < {lt}",
    "less_than_equal": "must be <= {le}",
    "too_short": "must have at least {min_length} entries",
    "too_long": "must have at most {max_length} entries",
}


_TYPE_ERRORS = {"float_type": "a number", "int_type": "a whole number", "int_from_float": "a whole number",
                "bool_type": "true or false", "string_type": "text in quotes", "list_type": "a list",
                "model_type": "a table of keys", "dict_type": "a table of keys",
                "model_attributes_type": "a table of keys"}


def _what(err: dict, value: Any) -> str:
    kind, ctx = err["type"], err.get("ctx", {})
    if kind in _CTX_MESSAGES:
        return _CTX_MESSAGES[kind].format(**{k: (f"{v:g}" if isinstance(v, float) else v) for k, v in ctx.items()})
    if kind == "value_error":
        return str(ctx.get("error", err["msg"]))
    if kind == "enum":
        return f"must be one of {ctx.get('expected', '')}"
    if kind == "finite_number":
        return "must be a finite number"
    msg = err["msg"]
    return msg[:1].lower() + msg[1:]


def _type_what(kinds: list[str], value: Any) -> str:
    """'must be a number or a list' and a hint about what was given instead."""
    wanted = list(dict.fromkeys(_TYPE_ERRORS[k] for k in kinds))
    text = "must be " + " or ".join(wanted)
    if "a whole number" in wanted and isinstance(value, float) and value.is_integer():
        return f"{text} (write {int(value)}, without a decimal point)"
    if "a number" in wanted and isinstance(value, int) and not isinstance(value, bool):
        return f"{text} (this integer is too large for a floating-point number)"
    expected = ("true or false" if wanted == ["true or false"] else
                "number" if {"a number", "a whole number"} & set(wanted) else None)
    return text + _type_hint(value, expected)


def format_validation_error(exc: ValidationError, data: Any) -> list[str]:
    """One line per problem, ``path = value unit: what is allowed``; the first MAX_PROBLEMS and a count.

    Linear in the number of errors; every echoed value is cut to about
    VALUE_CHARS characters, every message line to a few hundred. The type
    errors pydantic reports once per branch of a union (``R`` is a number or a
    list) become one line; a list given where a number or a list is allowed
    is reported by its bad entries only.
    """
    types: dict[tuple, list[str]] = {}  # real loc -> the type errors there, in order
    entries: list[tuple[tuple, str, dict]] = []
    for err in exc.errors(include_url=False):
        kind = err["type"]
        loc, found, value = _real_loc(tuple(err["loc"]), data, kind == "missing")
        if kind in _TYPE_ERRORS and found:
            if loc not in types:
                types[loc] = []
                entries.append((loc, "type", {"value": value}))
            types[loc].append(kind)
            continue
        entries.append((loc, kind, {"err": err, "found": found, "value": value}))
    deeper = {loc[:k] for loc, _, _ in entries for k in range(len(loc))}
    lines: dict[str, None] = {}
    for loc, kind, info in entries:
        path = _path_string(loc) or "config"
        unit = _field_unit(loc)
        if kind == "type":
            value = info["value"]
            if isinstance(value, list) and loc in deeper and "list_type" not in types[loc]:
                continue  # a list where a number or a list may stand: its entries' own errors say what is wrong
            line = f"{path} = {_shown(value)}{f' {unit}' if unit else ''}: {_type_what(types[loc], value)}"
        elif kind == "missing":
            line = f"{path}: required{f' ({unit})' if unit else ''}"
        elif kind == "extra_forbidden":
            parent = _inner_model_at(loc[:-1])
            allowed = ", ".join(parent.model_fields) if parent is not None else ""
            line = f"{path}: unknown key{f'; allowed here: {allowed}' if allowed else ''}"
        else:
            what = shorten(_what(info["err"], info["value"]), 300)
            value = info["value"]
            if info["found"] and loc and not isinstance(value, dict):
                line = f"{path} = {_shown(value)}{f' {unit}' if unit else ''}: {what}"
            else:
                line = f"{path}: {what}"
        lines.setdefault(line, None)  # pydantic may report one problem once per union branch
    out = list(lines)
    if len(out) > MAX_PROBLEMS:
        out = out[:MAX_PROBLEMS] + [f"… and {len(out) - MAX_PROBLEMS} more problems (fix these first)"]
    return out


def _inner_model_at(loc: tuple) -> type[BaseModel] | None:
    return _model_at(tuple(str(item) for item in loc if not isinstance(item, int)))


@functools.lru_cache(maxsize=1024)
def _model_at(loc: tuple[str, ...]) -> type[BaseModel] | None:
    model: type[BaseModel] | None = RobotConfig
    for item in loc:
        if isinstance(item, int) or model is None:
            continue
        info = model.model_fields.get(str(item))
        if info is None:
            return None
        model = _inner_model(info.annotation)
    return model
