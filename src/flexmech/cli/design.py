"""``flexmech design``: LQ state feedback for the rotating beam and its robustness bound."""

from __future__ import annotations

import argparse

import numpy as np

from flexmech.cli.common import add_config_options, add_json, config_from_args, fmt, table
from flexmech.control.design import lq_design
from flexmech.control.lq import kalman
from flexmech.mechanisms.rotating_beam import from_config

HELP = "LQ gain, Theorem 5.1 bound zeta and frequencies of a rotating-beam design (Ch. 5)"
DEFAULT_PRESET = "cho1995-rotating-beam"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("design", help=HELP, description=HELP + ". Weights Q = diag(p 1, v 1), "
                       "R = r (eq. 5.36); defaults from the preset (Sec. 5.6: 100, 0.1, 1).")
    p.add_argument("--discretization", choices=("spline", "modes"),
                   help="model discretization (default: the preset's)")
    p.add_argument("--nodes", type=int, help="spline supporting points (>= 3)")
    p.add_argument("--modes", type=int, help="normal modes kept (>= 1)")
    p.add_argument("--q-position", type=float, help="weight p on the coordinates")
    p.add_argument("--q-velocity", type=float, help="weight v on the coordinate rates")
    p.add_argument("--r", type=float, help="input weight r > 0")
    add_config_options(p, DEFAULT_PRESET)
    add_json(p)
    p.set_defaults(handler=run)


def overrides_from(args: argparse.Namespace) -> list[str]:
    pairs = [("discretization.method", args.discretization and f'"{args.discretization}"'),
             ("discretization.nodes", args.nodes), ("discretization.modes", args.modes),
             ("design.q_position", args.q_position), ("design.q_velocity", args.q_velocity),
             ("design.r", args.r)]
    return [f"{path}={value}" for path, value in pairs if value is not None]


def run(args: argparse.Namespace):
    config = config_from_args(args, "rotating-beam", DEFAULT_PRESET, overrides_from(args))
    model = from_config(config)
    weights = config["design"]
    design = lq_design(model.state_space(), q_position=weights["q_position"],
                       q_velocity=weights["q_velocity"], r=weights["r"])
    estimator = estimator_design(model.state_space(), config["estimator"])
    data = {"gain": design.gain, "zeta": design.zeta, "frequencies_rad_s": model.frequencies(),
            "state_names": list(model.state_names()), "discretization": model.discretization,
            "closed_loop_poles": {"real": design.lq.poles.real, "imag": design.lq.poles.imag},
            "weights": dict(weights), "preset": config["preset"],
            "kalman": {"measurements": list(config["estimator"]["measurements"]),
                       "gain": estimator.L, "poles": {"real": estimator.poles.real,
                                                      "imag": estimator.poles.imag}}}
    text = table([("model", f"{config['preset']}, {model.discretization}, "
                            f"{model.num_elastic} elastic coordinates"),
                  ("states", ", ".join(model.state_names())),
                  ("gain k", fmt(design.gain)),
                  ("zeta (Thm 5.1)", f"{design.zeta:.4e}"),
                  ("Kalman measurements", ", ".join(config["estimator"]["measurements"])),
                  ("slowest estimator pole", f"{estimator.poles.real.max():.3f} 1/s"),
                  ("frequencies [rad/s]", fmt(model.frequencies(), 2))])
    return data, text


def estimator_design(plant, estimator: dict):
    """Kalman filter of the LQG compensator (Fig. 5.1): torque process noise through B,
    independent measurement noises of equal intensity, measurements named in the config."""
    from flexmech.errors import ConfigError, field_error

    names = list(estimator["measurements"])
    unknown = [n for n in names if n not in plant.output_names]
    if unknown or not names:
        raise ConfigError(field_error("estimator.measurements",
                                      f"must name outputs among {list(plant.output_names)}",
                                      names, "add strain gauges with sensors.strain_gauges"))
    measured = plant.select_outputs(names)
    return kalman(plant.A, measured.C, [[estimator["process_noise"]]],
                  estimator["measurement_noise"] * np.eye(len(names)), G=plant.B)
