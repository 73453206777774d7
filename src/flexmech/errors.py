"""Domain exceptions.

Every error that reaches a user names the field, the rule, the value received and a fix.
They subclass the built-ins so that ``except ValueError`` keeps working for library users;
the CLI turns every :class:`FlexmechError` into a one-line message and exit code 2.
"""

from __future__ import annotations

import math

import numpy as np


class FlexmechError(Exception):
    """Base class of every error flexmech raises on purpose."""


class ConfigError(FlexmechError, ValueError):
    """A configuration value or command-line option is invalid.

    ``problems`` holds one line per problem so that a config with five mistakes reports five.
    """

    def __init__(self, problems: str | list[str]):
        self.problems = [problems] if isinstance(problems, str) else list(problems)
        super().__init__("; ".join(self.problems))


class FlexmechWarning(UserWarning):
    """Base class of the warnings flexmech emits: an expected condition a result should note
    (the command line reports them as notes of the result, without a source line)."""


class ModelError(FlexmechError, ValueError):
    """A model cannot be built from the given parameters (e.g. a loop that cannot close)."""


class DesignError(FlexmechError, ValueError):
    """A controller or estimator cannot be designed (uncontrollable, undetectable, ...)."""


class SimulationError(FlexmechError, RuntimeError):
    """A simulation diverged or could not continue; the message names the time and quantity."""


class OutputError(FlexmechError, OSError):
    """Results cannot be written (no space left, a file size limit); nothing was written."""


def is_finite_number(value: object) -> bool:
    """A real finite scalar (Python or NumPy int/float), not a bool: the test behind every
    "must be a finite number" rule of a config field."""
    return (isinstance(value, (int, float, np.floating, np.integer))
            and not isinstance(value, bool) and math.isfinite(value))


#: Longest rendering of a received value in a message [characters]; longer ones are cut, with
#: the number of items of a sequence (a 400-pole list is not a message).
MAX_VALUE_TEXT = 160


def shown(value: object) -> str:
    """``repr(value)`` on one line, at most :data:`MAX_VALUE_TEXT` characters."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    text = repr(value)
    if len(text) <= MAX_VALUE_TEXT:
        return text
    size = f", {len(value)} items" if isinstance(value, (list, tuple, dict, set)) else ""
    return f"{text[:MAX_VALUE_TEXT]}... ({len(text)} characters{size})"


def field_error(field: str, rule: str, value: object, fix: str | None = None) -> str:
    """Format one problem line: ``field: rule (got value); fix``."""
    field = field.encode("unicode_escape").decode("ascii") if not field.isprintable() else field
    text = f"`{field}` {rule} (got {shown(value)})"
    if fix:
        text += f"; {fix}"
    return text


def prefixed(problems: list[str], prefix: str) -> list[str]:
    """Qualify problem lines from a nested object: "`length` ..." -> "`beam.length` ..."."""
    return [f"`{prefix}.{p[1:]}" if p.startswith("`") else f"{prefix}: {p}" for p in problems]
