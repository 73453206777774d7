"""``flexmech fourbar``: the four-bar mechanism's description and singular configurations."""

from __future__ import annotations

import argparse
import math

from flexmech.cli.common import (
    add_config_options,
    add_json,
    config_from_args,
    table,
    with_progress,
)
from flexmech.mechanisms.fourbar.geometry import from_config

HELP = "four-bar mechanism: description and singular configurations (Ch. 3, Sec. 7.5.1)"
DEFAULT_PRESET = "cho1995-fourbar"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("fourbar", help=HELP, description=HELP + ".")
    actions = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    s = actions.add_parser(
        "singularities", help="toggle crank angles (types A and B) and det J = 0 (eq. 7.2)",
        description="Crank angles of the rigid counterpart's toggle configurations, where crank "
        "and coupler are collinear (type A extended, type B folded), and of every configuration "
        "where det J of eq. (7.1) vanishes, on the preset's assembly branch.")
    add_config_options(s, DEFAULT_PRESET)
    add_json(s)
    s.set_defaults(handler=with_progress(run_singularities))
    d = actions.add_parser("describe", help="lengths, masses, coordinates and Grashof class")
    add_config_options(d, DEFAULT_PRESET)
    add_json(d)
    d.set_defaults(handler=with_progress(run_describe))


def run_singularities(args: argparse.Namespace):
    from flexmech.mechanisms.fourbar.rigid import singularities_summary

    config = config_from_args(args, "fourbar", DEFAULT_PRESET)
    fourbar = from_config(config)
    data = singularities_summary(fourbar)
    data["toggle_crank_angles_deg"] = [math.degrees(a) for a in data["toggle_crank_angles_rad"]]
    data["preset"] = config["preset"]
    rows = [("Grashof class", data["grashof_class"]), ("branch K", str(fourbar.branch))]
    for toggle in data["toggles"]:
        rows.append((f"toggle type {toggle['type']}",
                     f"theta2 = {toggle['crank_angle_rad']:.6f} rad "
                     f"({math.degrees(toggle['crank_angle_rad']):.2f} deg)"))
    zeros = data["det_j_zero_crank_angles_rad"]
    rows.append(("det J = 0 at", "none" if not zeros else
                 ", ".join(f"{z:.6f} rad" for z in zeros)))
    return data, table(rows)


def run_describe(args: argparse.Namespace):
    config = config_from_args(args, "fourbar", DEFAULT_PRESET)
    fourbar = from_config(config)
    links = {}
    for name, spec, beam in zip(("crank", "coupler", "rocker"), fourbar.links, fourbar.beams,
                                strict=True):
        links[name] = {"length_m": spec.length, "mass_kg": spec.mass,
                       "flexible": spec.flexible,
                       "num_elastic": 0 if beam is None else beam.num_coordinates,
                       "node_positions_m": [] if beam is None else beam.x.tolist(),
                       "frequencies_rad_s": [] if beam is None else beam.frequencies().tolist()}
    data = {"preset": config["preset"], "ground_length_m": fourbar.ground_length,
            "grashof_class": fourbar.grashof_class, "branch": fourbar.branch,
            "num_dof": fourbar.num_dof, "chord_shortening": fourbar.chord_shortening,
            "links": links}
    rows = [("ground a1 [m]", f"{fourbar.ground_length:g}"),
            ("Grashof class", fourbar.grashof_class), ("degrees of freedom", str(fourbar.num_dof))]
    for name, info in links.items():
        kind = f"flexible, {info['num_elastic']} curvatures" if info["flexible"] else "rigid"
        rows.append((name, f"{info['length_m']:g} m, {info['mass_kg']:.4f} kg, {kind}"))
    return data, table(rows)
