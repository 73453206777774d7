"""Options shared by several commands."""

from __future__ import annotations

import argparse

from flexmech.io.config import load_config


def add_json(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print machine-readable JSON")
    parser.add_argument("--quiet", action="store_true",
                        help="no progress lines on the terminal (none are shown with --json or "
                             "when stderr is not a terminal)")


def progress(args: argparse.Namespace, text: str) -> None:
    """One progress line on stderr, for a person at a terminal: overwritten by the next, silent
    under ``--json`` or ``--quiet`` and when stderr is not a terminal."""
    import sys

    if getattr(args, "json", False) or getattr(args, "quiet", False) or not sys.stderr.isatty():
        return
    sys.stderr.write("\r\033[K" + text[:119])
    sys.stderr.flush()


#: A valid ``--set`` example for each preset's model (shown in ``--help``).
SET_EXAMPLES = {"cho1995-fourbar": "coupler.nodes=9",
                "cho1995-rotating-beam": "discretization.nodes=9",
                "cho1995-rotating-beam-experiment": "discretization.nodes=9",
                "kane1987-spinup": "discretization.nodes=9"}


def add_config_options(parser: argparse.ArgumentParser, default_preset: str) -> None:
    example = SET_EXAMPLES.get(default_preset, "discretization.nodes=9")
    group = parser.add_argument_group("configuration")
    group.add_argument("--preset", help=f"shipped preset to start from (default {default_preset}; "
                       "see `flexmech preset list`)")
    group.add_argument("--config", metavar="FILE", help="TOML config file (fields of the preset; "
                       "`preset = NAME` chooses the base)")
    group.add_argument("--set", dest="overrides", action="append", default=[],
                       metavar="PATH=VALUE", help=f"override one field, e.g. --set {example} "
                       "(repeatable; `flexmech preset show NAME` lists the fields)")


def config_from_args(args: argparse.Namespace, model: str, default_preset: str,
                     extra: list[str] | None = None) -> dict:
    """Resolve --preset/--config/--set (plus command-specific overrides ``extra``)."""
    preset = args.preset or (None if args.config else default_preset)
    return load_config(preset=preset, config=args.config,
                       overrides=list(args.overrides) + list(extra or []), model=model)


def table(rows: list[tuple[str, str]]) -> str:
    width = max(len(name) for name, _ in rows)
    return "\n".join(f"{name:<{width}}  {value}" for name, value in rows)


def fmt(values, digits: int = 4) -> str:
    return "[" + ", ".join(f"{v:.{digits}f}" for v in values) + "]"
