"""``flexmech spinup``: the spin-up of a cantilever on a hub (Kane, Ryan and Banerjee 1987)."""

from __future__ import annotations

import argparse

from flexmech.cli.common import (
    add_config_options,
    add_json,
    config_from_args,
    table,
    with_progress,
)
from flexmech.errors import SimulationError
from flexmech.mechanisms.spinning_beam import METHODS, from_config

HELP = "tip deflection of a hub-driven cantilever during spin-up (centrifugal stiffening)"
DEFAULT_PRESET = "kane1987-spinup"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("spinup", help=HELP, description=HELP + ". The beam is the four-bar "
                       "crank's link model (Cho 1995, Table 4.1) with the hub angle prescribed; "
                       "defaults from the preset (L = 10 m, EI = 1.4e4 N m^2, m = 1.2 kg/m, "
                       "Omega_s = 4 rad/s, T_s = 15 s).")
    p.add_argument("--omega-s", type=float, metavar="W", help="final spin rate [rad/s]")
    p.add_argument("--spin-up-time", type=float, metavar="TS", help="spin-up time T_s [s]")
    p.add_argument("--duration", type=float, metavar="D", help="simulated time [s]")
    p.add_argument("--nodes", type=int, metavar="N", help="spline supporting points (>= 3)")
    p.add_argument("--no-stiffening", action="store_true",
                   help="drop the axial-shortening terms (the linear model)")
    p.add_argument("--method", choices=METHODS, help="solve_ivp method (default DOP853)")
    add_config_options(p, DEFAULT_PRESET)
    add_json(p)
    p.set_defaults(handler=with_progress(run))


def overrides_from(args: argparse.Namespace) -> list[str]:
    pairs = [("manoeuvre.omega_s", args.omega_s), ("manoeuvre.spin_up_time", args.spin_up_time),
             ("manoeuvre.duration", args.duration), ("discretization.nodes", args.nodes),
             ("discretization.stiffening", "false" if args.no_stiffening else None),
             ("integrator.method", args.method and f'"{args.method}"')]
    return [f"{path}={value!r}" if isinstance(value, float) else f"{path}={value}"
            for path, value in pairs if value is not None]


def run(args: argparse.Namespace):
    config = config_from_args(args, "spinning-beam", DEFAULT_PRESET, overrides_from(args))
    case = from_config(config)
    result = case.run()
    if result.diverged or result.status < 0:
        # A run that left small-deflection theory (or whose integrator failed) is no result:
        # exit 2 with the time and the quantity, as every other command.
        raise SimulationError(f"the spin-up run failed: {result.message}")
    data = result.summary() | {
        "duration_s": case.duration,
        "first_bending_frequency_rad_s": case.model.first_bending_frequency,
        "preset": config["preset"],
    }
    model = "with stiffening" if result.stiffening else "linear (no stiffening)"
    text = table([
        ("model", f"{config['preset']}, {result.nodes} nodes, {model}"),
        ("manoeuvre", f"Omega_s = {result.final_speed:g} rad/s, T_s = {result.spin_up_time:g} s"),
        ("min tip deflection", f"{result.min_tip_deflection:.6f} m at t = "
                               f"{result.time_of_min:.3f} s"),
        ("final tip deflection", f"{result.final_tip_deflection:.6f} m at t = "
                                 f"{result.time[-1]:.3f} s"),
        ("status", result.message),
    ])
    return data, text
