"""``flexmech beam``: natural frequencies of a discretized beam against the closed form."""

from __future__ import annotations

import argparse

import numpy as np

from flexmech.beams import BeamProperties, CubicSplineBeam, NormalModeBeam, eigenvalues
from flexmech.cli.common import add_json, fmt, table, with_progress
from flexmech.errors import ConfigError, field_error
from flexmech.io.config import load_preset

HELP = "natural frequencies of a spline or normal-mode beam (Ch. 2)"


def register(sub: argparse._SubParsersAction) -> None:
    defaults = load_preset("cho1995-rotating-beam")["beam"]
    p = sub.add_parser("beam", help=HELP, description=HELP + ". Defaults: the Table 5.1 beam.")
    p.add_argument("--bc", choices=("clamped-free", "pinned-pinned"), default="clamped-free",
                   help="boundary conditions (default clamped-free)")
    p.add_argument("--method", choices=("spline", "modes"), default="spline",
                   help="discretization (default spline)")
    p.add_argument("--nodes", type=int, help="spline supporting points, 3 to 1000 "
                   "(default 5; --method spline)")
    p.add_argument("--modes", type=int, help="normal modes kept, 1 to 500 (default 4; "
                   "--method modes)")
    p.add_argument("--length", type=float, default=defaults["length"], help="L [m]")
    p.add_argument("--mass-per-length", type=float, default=defaults["mass_per_length"],
                   help="m [kg/m]")
    p.add_argument("--flexural-rigidity", type=float, default=defaults["flexural_rigidity"],
                   help="EI [N m^2]")
    add_json(p)
    p.set_defaults(handler=with_progress(run))


#: The library's field names -> this command's options.
OPTIONS = {"length": "--length", "mass_per_length": "--mass-per-length",
           "flexural_rigidity": "--flexural-rigidity", "nodes": "--nodes", "modes": "--modes"}


def run(args: argparse.Namespace):
    for flag, value, method in (("--nodes", args.nodes, "spline"),
                                ("--modes", args.modes, "modes")):
        if value is not None and args.method != method:
            raise ConfigError(field_error(flag, f"applies to --method {method}, not with "
                                          f"--method {args.method}", value, f"drop {flag}"))
    try:
        props = BeamProperties(args.length, args.mass_per_length, args.flexural_rigidity)
        if args.method == "spline":
            beam = CubicSplineBeam(props, args.bc, 5 if args.nodes is None else args.nodes)
        else:
            beam = NormalModeBeam(props, args.bc, 4 if args.modes is None else args.modes)
    except ConfigError as exc:
        raise ConfigError([_as_option(p) for p in exc.problems]) from None
    w = beam.frequencies()
    exact = eigenvalues(args.bc, w.size) ** 2 * props.frequency_scale
    data = {"frequencies_rad_s": w, "analytic_frequencies_rad_s": exact,
            "relative_error": (w - exact) / exact, "boundary": args.bc, "method": args.method,
            "num_coordinates": beam.num_coordinates}
    if args.method == "spline":
        data["node_positions_m"] = beam.x
    shown = slice(0, TEXT_FREQUENCIES)
    more = f" ... ({w.size} in all; --json lists every one)" if w.size > TEXT_FREQUENCIES else ""
    text = table([("beam", f"{args.bc}, {args.method}, {beam.num_coordinates} coordinates"),
                  ("frequencies [rad/s]", fmt(w[shown], 3) + more),
                  ("Euler-Bernoulli [rad/s]", fmt(exact[shown], 3) + more),
                  ("relative error", "[" + ", ".join(f"{e:.2e}" for e in np.asarray(
                      data["relative_error"])[shown]) + "]" + more)])
    return data, text


#: Frequencies the text output lists (the JSON holds them all).
TEXT_FREQUENCIES = 10


def _as_option(problem: str) -> str:
    """"`nodes` must ..." -> "`--nodes` must ...": this command's option names."""
    for name, flag in OPTIONS.items():
        if problem.startswith(f"`{name}`"):
            return f"`{flag}`" + problem[len(name) + 2:]
    return problem
