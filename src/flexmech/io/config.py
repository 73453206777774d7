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

#: The sections of each model that its ``[plant]`` table mirrors field for field: the simulated
#: plant of a closed-loop run is the design model with the overrides of ``[plant.<section>]``
#: (``plant.coupler.nodes = 17``, ``plant.mechanism.chord_shortening = true``) and the relative
#: parameter errors of ``[plant.error]`` (see :func:`plant_config`).
PLANT_SECTIONS = {"fourbar": ("mechanism", "crank", "coupler", "rocker")}

#: Fields that accept a second TOML type besides the preset's (leaf name -> extra types).
ALTERNATIVE_TYPES: dict[str, tuple[type, ...]] = {
    "nodes": (list,),           # a count, or the node abscissae [m]
    "strain_gauges": (list,),
}


#: Element types of list fields whose preset default is empty or of another kind.
LIST_ELEMENTS: dict[str, tuple[type, ...]] = {
    "nodes": (float, int),            # node abscissae [m]
    "strain_gauges": (float, int),    # gauge abscissae [m]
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


#: Largest config file read [bytes]: a config is a few kB of TOML; anything near this is not one.
MAX_CONFIG_BYTES = 1_000_000


def _read_file(path: str | Path) -> dict[str, Any]:
    """A user config file's TOML, every way it can fail (missing, unreadable, binary, not UTF-8,
    too large, too deeply nested, not TOML) reported as a :class:`ConfigError` on ``config``."""
    if not str(path).strip():
        raise ConfigError(field_error("--config", "must name a TOML file", str(path)))
    path = Path(path)
    if not path.is_file():
        raise ConfigError(field_error("config", "must name an existing TOML file", str(path)))
    try:
        with path.open("rb") as stream:
            raw = stream.read(MAX_CONFIG_BYTES + 1)
    except OSError as exc:
        raise ConfigError(field_error("config", f"must be readable ({exc.strerror})", str(path),
                                      "check the file's permissions")) from None
    if len(raw) > MAX_CONFIG_BYTES:
        raise ConfigError(field_error("config", f"must be a TOML file of at most "
                                      f"{MAX_CONFIG_BYTES} bytes", str(path)))
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(field_error("config", f"must be UTF-8 text (byte {exc.start} is not)",
                                      str(path), "save it as UTF-8 TOML")) from None
    if "\x00" in text:
        raise ConfigError(field_error("config", "must be TOML text, not a binary file",
                                      str(path)))
    return _parse_toml(text, f"`config` {path}")


def _parse_toml(text: str, what: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{what} is not valid TOML: {exc}") from None
    except RecursionError:  # tomllib recurses once per level of nested arrays / inline tables
        raise ConfigError(f"{what} nests arrays or tables too deeply to be a flexmech config "
                          "(fields are at most three levels deep)") from None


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
    except RecursionError:
        raise ConfigError(f"`--set {path}` nests arrays or tables too deeply to be a value of "
                          "a flexmech config") from None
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
    """Type-check one value against the preset's default (exact types: a bool is no int), and
    every element of a list against the default's elements."""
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
    elif isinstance(value, list):
        value = _check_list(path, value, default, problems)
    return value


def _check_list(path: str, value: list, default: Any, problems: list[str]) -> list:
    """Every element of a list field has the type of the default's elements (numbers: finite,
    integers read as floats where the default holds floats)."""
    leaf = path.rsplit(".", 1)[-1]
    kinds = {type(v) for v in default} if isinstance(default, list) else set()
    if leaf in LIST_ELEMENTS or not kinds:
        kinds = set(LIST_ELEMENTS.get(leaf, (float, int)))
    if float in kinds:
        kinds.add(int)
    name = ("numbers" if float in kinds else "integers" if int in kinds else
            "strings" if str in kinds else "booleans")
    if any(type(v) not in kinds for v in value):
        problems.append(field_error(path, f"must be a list of {name}", value))
    elif float in kinds and not all(math.isfinite(v) for v in value):
        problems.append(field_error(path, "must hold finite numbers", value))
    elif float in kinds and isinstance(default, list) and default:
        value = [float(v) for v in value]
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
    if base_name is not None and not isinstance(base_name, str):
        raise ConfigError(field_error("preset", "must be a string naming a shipped preset",
                                      base_name, "see `flexmech preset list`"))
    if base_name is None:
        kind = user.get("model", model)
        if not isinstance(kind, str) or kind not in SCHEMA_PRESETS:
            raise ConfigError(field_error("model", f"must be one of {sorted(SCHEMA_PRESETS)}",
                                          kind, "or name a preset with --preset"))
        base_name = SCHEMA_PRESETS[kind]
    base = load_preset(base_name)
    kind = base["model"]
    if model is not None and kind != model:
        raise ConfigError(field_error("model", f"must be {model!r} for this command", kind,
                                      f"use a {model} preset, e.g. {SCHEMA_PRESETS.get(model)}"))
    merged = copy.deepcopy(base)
    changes = [(p, v) for p, v in _flatten(user).items() if p != "preset"]
    changes += [parse_override(text) for text in overrides]
    _apply_changes(merged, changes, kind)
    merged["preset"] = base_name
    return merged


def with_overrides(config: Mapping[str, Any], overrides: Iterable[str]) -> dict[str, Any]:
    """A copy of a resolved config with ``--set``-style overrides applied, checked as
    :func:`load_config` checks them."""
    merged = copy.deepcopy(dict(config))
    _apply_changes(merged, [parse_override(text) for text in overrides], merged["model"])
    return merged


def with_values(config: Mapping[str, Any], values: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of a resolved config with fields set from Python values, checked as
    :func:`load_config` checks ``--set`` overrides (``{"coupler.nodes": 9}``; NumPy scalars
    and tuples are taken as the Python numbers and lists they hold).

    Raises
    ------
    ConfigError
        Listing every unknown field (with the closest known one) and ill-typed value.
    """
    merged = copy.deepcopy(dict(config))
    changes = [(str(path), _plain(value)) for path, value in values.items()]
    _apply_changes(merged, changes, merged["model"])
    return merged


def _plain(value: Any) -> Any:
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    item = getattr(value, "item", None)          # a NumPy scalar
    return item() if callable(item) and getattr(value, "ndim", None) == 0 else value


def _apply_changes(merged: dict[str, Any], changes: list[tuple[str, Any]], kind: str) -> None:
    schema = model_schema(kind)
    problems: list[str] = []
    for path, value in changes:
        if path == "model":
            if not isinstance(value, str) or value != kind:
                problems.append(field_error("model", f"must match the preset's model {kind!r}",
                                            value))
            continue
        if path not in schema:
            close = difflib.get_close_matches(path, list(schema), n=1)
            hint = f"did you mean {close[0]!r}?" if close else \
                f"known fields: {', '.join(sorted(schema))}"
            # The value is not shown: a misplaced secret would end up in logs.
            problems.append(f"`{path}` is not a field of a {kind} config; {hint}")
            continue
        _set_path(merged, path, _check_value(path, value, schema[path], problems))
    if problems:
        raise ConfigError(problems)


def model_schema(kind: str) -> dict[str, Any]:
    """Every field of a ``kind`` config (dotted path -> default), ``plant.*`` mirrors included."""
    preset = load_preset(SCHEMA_PRESETS[kind])
    schema = _flatten(preset)
    for section in PLANT_SECTIONS.get(kind, ()):
        for name, default in preset[section].items():
            schema.setdefault(f"plant.{section}.{name}", default)
    return schema


def plant_config(config: Mapping[str, Any]) -> dict[str, Any]:
    """The config of the simulated plant: ``config`` with its ``[plant]`` overrides applied.

    Each ``plant.<section>.<field>`` replaces ``<section>.<field>``; then each relative error of
    ``[plant.error]`` scales the matching field of every link: ``mass_per_length = 0.1`` is a
    plant 10 % heavier than the design model, ``flexural_rigidity = -0.1`` 10 % softer,
    ``joint_mass`` scales the proximal and distal joint masses. The result has no ``plant``
    table; build the plant model from it as from any config.
    """
    plant = config.get("plant", {})
    out = copy.deepcopy({key: value for key, value in config.items() if key != "plant"})
    sections = PLANT_SECTIONS.get(config.get("model"), ())
    for section in sections:
        out[section].update(copy.deepcopy(plant.get(section, {})))
    errors = plant.get("error", {})
    bad = [field_error(f"plant.error.{name}", "must be > -1 (a relative error: -0.1 is 10 % less)",
                       value) for name, value in errors.items()
           if name != "gauge_position" and not value > -1.0]
    if bad:
        raise ConfigError(bad)
    links = [section for section in sections if section != "mechanism"]
    for name, fields in (("mass_per_length", ("mass_per_length",)),
                         ("flexural_rigidity", ("flexural_rigidity",)),
                         ("joint_mass", ("proximal_mass", "distal_mass"))):
        scale = 1.0 + errors.get(name, 0.0)
        for link in links:
            for field in fields:
                out[link][field] = out[link][field] * scale
    return out


def dumps(config: Mapping[str, Any]) -> str:
    """Serialize a nested config dict back to TOML text (tomli-w)."""
    import tomli_w

    return tomli_w.dumps(config)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return repr(value)
