"""Reading, validating and writing configuration files.

A config is a TOML (or YAML) file, or the name of a bundled example
(``madl examples`` lists them). Validation errors become one line per problem:
``arm.links[1].EI = -5 N·m²: must be > 0``.
"""

from __future__ import annotations

import json
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from madl.config.schema import RobotConfig
from madl.errors import ConfigError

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
    if not entry.is_file():
        known = ", ".join(list_examples())
        raise ConfigError(f"config {name!r}: no such file or bundled example (examples: {known})")
    return Path(str(entry))


def _read_mapping(path: Path) -> dict[str, Any]:
    suffix = path.suffix.lower()
    text = path.read_text(encoding="utf-8")
    try:
        if suffix == ".toml":
            return tomllib.loads(text)
        if suffix in (".yaml", ".yml"):
            import yaml

            data = yaml.safe_load(text)
            if not isinstance(data, dict):
                raise ConfigError(f"{path}: the top level must be a mapping of keys, got {type(data).__name__}")
            return data
        if suffix == ".json":
            return json.loads(text)
    except ConfigError:
        raise
    except Exception as exc:  # parser errors of three libraries: report them as one line
        raise ConfigError(f"{path}: not valid {suffix[1:].upper()}: {exc}".splitlines()[0]) from exc
    raise ConfigError(f"{path}: unknown config format {suffix!r}: must be .toml, .yaml, .yml or .json")


def load_config(source: str | Path) -> RobotConfig:
    """Load and validate a configuration.

    Parameters
    ----------
    source
        A path to a ``.toml``/``.yaml``/``.json`` file, or a bundled example name.

    Returns
    -------
    RobotConfig

    Raises
    ------
    ConfigError
        File missing or unparsable, or any value invalid (one line per problem).
    """
    path = Path(source)
    if not path.exists():
        if path.suffix == "" and "/" not in str(source):
            path = example_path(str(source))
        else:
            raise ConfigError(f"config {str(source)!r}: no such file")
    return parse_config(_read_mapping(path))


def parse_config(data: dict[str, Any]) -> RobotConfig:
    """Validate a mapping (as read from a file) into a :class:`RobotConfig`."""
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


def _path_string(loc: tuple) -> str:
    parts: list[str] = []
    for item in loc:
        if isinstance(item, int):
            parts.append(f"[{item}]")
        else:
            parts.append(("." if parts else "") + str(item))
    return "".join(parts)


def _lookup(data: Any, loc: tuple) -> tuple[bool, Any]:
    node = data
    for item in loc:
        try:
            node = node[item]
        except (KeyError, IndexError, TypeError):
            return False, None
    return True, node


def _field_unit(loc: tuple) -> str:
    """Walk the schema along ``loc`` to find the unit of the last field."""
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


def format_validation_error(exc: ValidationError, data: Any) -> list[str]:
    """One line per problem: ``path = value unit: what is allowed``."""
    lines: list[str] = []
    for err in exc.errors(include_url=False):
        loc = tuple(item for item in err["loc"] if not (isinstance(item, str) and item.startswith("function-")))
        # pydantic adds union-branch tags such as 'float' or 'list[...]' to the location
        loc = tuple(item for item in loc if not (isinstance(item, str) and ("[" in item or item in ("float", "int", "str", "bool"))))
        path = _path_string(loc) or "config"
        kind = err["type"]
        ctx = err.get("ctx", {})
        if kind == "missing":
            unit = _field_unit(loc)
            lines.append(f"{path}: required{f' ({unit})' if unit else ''}")
            continue
        if kind == "extra_forbidden":
            parent = _inner_model_at(loc[:-1])
            allowed = ", ".join(parent.model_fields) if parent is not None else ""
            lines.append(f"{path}: unknown key{f'; allowed here: {allowed}' if allowed else ''}")
            continue
        found, value = _lookup(data, loc)
        unit = _field_unit(loc)
        if kind in _CTX_MESSAGES:
            what = _CTX_MESSAGES[kind].format(**{k: (f"{v:g}" if isinstance(v, float) else v) for k, v in ctx.items()})
        elif kind == "value_error":
            what = str(ctx.get("error", err["msg"]))
        elif kind == "enum":
            what = f"must be one of {ctx.get('expected', '')}"
        else:
            what = err["msg"][0].lower() + err["msg"][1:]
        if found and not isinstance(value, dict):
            shown = json.dumps(value) if isinstance(value, str) else str(value)
            lines.append(f"{path} = {shown}{f' {unit}' if unit else ''}: {what}")
        else:
            lines.append(f"{path}: {what}")
    # pydantic reports the same union failure once per branch; keep the first of each
    unique: list[str] = []
    for line in lines:
        if line not in unique:
            unique.append(line)
    return unique


def _inner_model_at(loc: tuple) -> type[BaseModel] | None:
    model: type[BaseModel] | None = RobotConfig
    for item in loc:
        if isinstance(item, int) or model is None:
            continue
        info = model.model_fields.get(str(item))
        if info is None:
            return None
        model = _inner_model(info.annotation)
    return model
