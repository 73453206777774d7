"""``flexmech preset``: list the shipped presets or print one."""

from __future__ import annotations

import argparse
import tomllib

from flexmech.cli.common import add_json
from flexmech.io.config import preset_names, preset_text

HELP = "list the shipped presets or show one (TOML)"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("preset", help=HELP, description=HELP)
    actions = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    listing = actions.add_parser("list", help="names and titles of the presets")
    add_json(listing)
    listing.set_defaults(handler=run_list)
    show = actions.add_parser("show", help="print a preset's TOML text")
    show.add_argument("name", help="preset name, e.g. cho1995-rotating-beam")
    add_json(show)
    show.set_defaults(handler=run_show)


def run_list(args: argparse.Namespace):
    rows = []
    for name in preset_names():
        data = tomllib.loads(preset_text(name))
        rows.append({"name": name, "model": data.get("model"), "title": data.get("title", "")})
    text = "\n".join(f"{r['name']:<36} {r['model']:<14} {r['title']}" for r in rows)
    return {"presets": rows}, text


def run_show(args: argparse.Namespace):
    text = preset_text(args.name)
    return tomllib.loads(text), text.rstrip()
