"""``flexmech beam``: natural frequencies of a discretized beam against the closed form."""

from __future__ import annotations

import argparse

import numpy as np

from flexmech.beams import BeamProperties, CubicSplineBeam, NormalModeBeam, eigenvalues
from flexmech.cli.common import add_json, fmt, table, with_progress
from flexmech.io.config import load_preset

HELP = "natural frequencies of a spline or normal-mode beam (Ch. 2)"


def register(sub: argparse._SubParsersAction) -> None:
    defaults = load_preset("cho1995-rotating-beam")["beam"]
    p = sub.add_parser("beam", help=HELP, description=HELP + ". Defaults: the Table 5.1 beam.")
    p.add_argument("--bc", choices=("clamped-free", "pinned-pinned"), default="clamped-free",
                   help="boundary conditions (default clamped-free)")
    p.add_argument("--method", choices=("spline", "modes"), default="spline",
                   help="discretization (default spline)")
    p.add_argument("--nodes", type=int, default=5, help="spline supporting points, >= 3 "
                   "(default 5)")
    p.add_argument("--modes", type=int, default=4, help="normal modes kept (default 4)")
    p.add_argument("--length", type=float, default=defaults["length"], help="L [m]")
    p.add_argument("--mass-per-length", type=float, default=defaults["mass_per_length"],
                   help="m [kg/m]")
    p.add_argument("--flexural-rigidity", type=float, default=defaults["flexural_rigidity"],
                   help="EI [N m^2]")
    add_json(p)
    p.set_defaults(handler=with_progress(run))


def run(args: argparse.Namespace):
    props = BeamProperties(args.length, args.mass_per_length, args.flexural_rigidity)
    if args.method == "spline":
        beam = CubicSplineBeam(props, args.bc, args.nodes)
    else:
        beam = NormalModeBeam(props, args.bc, args.modes)
    w = beam.frequencies()
    exact = eigenvalues(args.bc, w.size) ** 2 * props.frequency_scale
    data = {"frequencies_rad_s": w, "analytic_frequencies_rad_s": exact,
            "relative_error": (w - exact) / exact, "boundary": args.bc, "method": args.method,
            "num_coordinates": beam.num_coordinates}
    if args.method == "spline":
        data["node_positions_m"] = beam.x
    text = table([("beam", f"{args.bc}, {args.method}, {beam.num_coordinates} coordinates"),
                  ("frequencies [rad/s]", fmt(w, 3)),
                  ("Euler-Bernoulli [rad/s]", fmt(exact, 3)),
                  ("relative error", "[" + ", ".join(f"{e:.2e}" for e in np.asarray(
                      data["relative_error"])) + "]")])
    return data, text
