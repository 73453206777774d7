"""Presets and config files: TOML data, validated against the shipped preset of the same model.

A preset is a TOML file in ``flexmech/presets``. It names its ``model`` (``"rotating-beam"``,
``"fourbar"``, ...) and holds every field that model reads, with its default value. The preset of a
model is also its schema: a user config (``--config FILE``) may set any subset of those fields,
optionally starting from another preset (``preset = "NAME"``), and ``--set a.b=value`` overrides
single fields. Unknown fields and ill-typed values are reported together, each naming the field,
the rule, the value and a fix. Range rules (positive lengths, nodes >= 3, ...) are checked by the
model objects built from the config, which also report every problem at once.
"""

from __future__ import annotations

import copy
import difflib
import math
import tomllib
from collections.abc import Iterable, Mapping
from importlib import resources
from pathlib import Path
from typing import Any

from flexmech.errors import ConfigError, field_error

#: The preset whose fields define each model's schema.
SCHEMA_PRESETS = {
    "rotating-beam": "cho1995-rotating-beam",
    "fourbar": "cho1995-fourbar",
    "spinning-beam": "kane1987-spinup",
}

#: Fields that accept a second TOML type besides the preset's (leaf name -> extra types).
ALTERNATIVE_TYPES: dict[str, tuple[type, ...]] = {
    "nodes": (list,),           # a count, or the node abscissae [m]
    "strain_gauges": (list,),
}


def preset_names() -> list[str]:
    """Names of the shipped presets, sorted."""
    folder = resources.files("flexmech") / "presets"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def preset_text(name: str) -> str:
    """The TOML text of a shipped preset."""
    names = preset_names()
    if name not in names:
        close = difflib.get_close_matches(name, names, n=1)
        hint = f"did you mean {close[0]!r}?" if close else "see `flexmech preset list`"
        raise ConfigError(field_error("preset", f"must be one of {names}", name, hint))
    return (resources.files("flexmech") / "presets" / f"{name}.toml").read_text()


def load_preset(name: str) -> dict[str, Any]:
    return tomllib.loads(preset_text(name))


def _read_file(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    if not path.is_file():
        raise ConfigError(field_error("config", "must name an existing TOML file", str(path)))
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"`config` {path} is not valid TOML: {exc}") from None


def parse_override(text: str) -> tuple[str, Any]:
    """``"beam.nodes=9"`` -> ``("beam.nodes", 9)``; the value is read as TOML, else as a string."""
    if "=" not in text:
        raise ConfigError(field_error("--set", "must look like path.to.field=value", text))
    path, raw = (part.strip() for part in text.split("=", 1))
    if not path:
        raise ConfigError(field_error("--set", "needs a field path before '='", text))
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return path, value


def _flatten(data: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    flat = {}
    for key, value in data.items():
        path = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(_flatten(value, path + "."))
        else:
            flat[path] = value
    return flat


def _set_path(data: dict[str, Any], path: str, value: Any) -> None:
    keys = path.split(".")
    node = data
    for key in keys[:-1]:
        node = node.setdefault(key, {})
    node[keys[-1]] = value


def _type_name(value: Any) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "a list"}.get(type(value), type(value).__name__)


def _check_value(path: str, value: Any, default: Any, problems: list[str]) -> Any:
    """Type-check one value against the preset's default (exact types: a bool is no int)."""
    leaf = path.rsplit(".", 1)[-1]
    allowed = (type(default),) + ALTERNATIVE_TYPES.get(leaf, ())
    if type(default) is float and type(value) is int:
        value = float(value)
    if type(value) not in allowed:
        example = _toml_value(default)
        problems.append(field_error(path, f"must be {_type_name(default)}", value,
                                    f"e.g. --set {path}={example}"))
    elif isinstance(value, float) and not math.isfinite(value):
        problems.append(field_error(path, "must be finite", value))
    elif isinstance(value, list) and any(isinstance(v, float) and not math.isfinite(v)
                                         for v in value):
        problems.append(field_error(path, "must hold finite numbers", value))
    return value


def load_config(*, preset: str | None = None, config: str | Path | None = None,
                overrides: Iterable[str] = (), model: str | None = None) -> dict[str, Any]:
    """Resolve preset + config file + ``--set`` overrides into one validated nested dict.

    Parameters
    ----------
    preset : str, optional
        Shipped preset to start from.
    config : path, optional
        User TOML file; its ``preset`` key (or ``model`` key) chooses the base.
    overrides : iterable of str
        ``"path.to.field=value"`` strings, applied last.
    model : str, optional
        The model kind the caller needs; a config of another kind is an error.

    Raises
    ------
    ConfigError
        Listing every unknown field, ill-typed value and inconsistency found.
    """
    user = _read_file(config) if config is not None else {}
    base_name = preset or user.get("preset")
    if base_name is None:
        kind = user.get("model", model)
        if kind not in SCHEMA_PRESETS:
            raise ConfigError(field_error("model", f"must be one of {sorted(SCHEMA_PRESETS)}",
                                          kind, "or name a preset with --preset"))
        base_name = SCHEMA_PRESETS[kind]
    base = load_preset(base_name)
    kind = base["model"]
    if model is not None and kind != model:
        raise ConfigError(field_error("model", f"must be {model!r} for this command", kind,
                                      f"use a {model} preset, e.g. {SCHEMA_PRESETS.get(model)}"))
    schema = _flatten(load_preset(SCHEMA_PRESETS[kind]))
    merged = copy.deepcopy(base)
    problems: list[str] = []
    changes = [(p, v) for p, v in _flatten(user).items() if p != "preset"]
    changes += [parse_override(text) for text in overrides]
    for path, value in changes:
        if path == "model":
            if value != kind:
                problems.append(field_error("model", f"must match the preset's model {kind!r}",
                                            value))
            continue
        if path not in schema:
            close = difflib.get_close_matches(path, list(schema), n=1)
            hint = f"did you mean {close[0]!r}?" if close else \
                f"known fields: {', '.join(sorted(schema))}"
            problems.append(field_error(path, "is not a field of a " + kind + " config", value,
                                        hint))
            continue
        _set_path(merged, path, _check_value(path, value, schema[path], problems))
    if problems:
        raise ConfigError(problems)
    merged["preset"] = base_name
    return merged


def dumps(config: Mapping[str, Any]) -> str:
    """Serialize a (flat-valued) nested config dict back to TOML text."""
    lines: list[str] = []
    tables: list[tuple[str, Mapping[str, Any]]] = []
    for key, value in config.items():
        if isinstance(value, Mapping):
            tables.append((key, value))
        else:
            lines.append(f"{key} = {_toml_value(value)}")
    for name, table in tables:
        lines.append(f"\n[{name}]")
        for key, value in table.items():
            lines.append(f"{key} = {_toml_value(value)}")
    return "\n".join(lines) + "\n"


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return repr(value)
