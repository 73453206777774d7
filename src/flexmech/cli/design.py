"""``flexmech design``: LQ state feedback for the rotating beam and its robustness bound."""

from __future__ import annotations

import argparse
import contextlib

import numpy as np

from flexmech.cli.common import (
    add_config_options,
    add_json,
    config_from_args,
    fmt,
    table,
    with_progress,
)
from flexmech.errors import ConfigError, field_error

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
    p.add_argument("--operator", choices=("continuous", "shift", "euler"), default="continuous",
                   help="continuous design (Ch. 5) or a ZOH-sampled design with the discrete "
                   "equivalent of the same cost in shift or Euler (delta) form (Ch. 6)")
    p.add_argument("--sample-time", type=float, metavar="T",
                   help="sampling interval [s] for --operator shift|euler")
    add_config_options(p, DEFAULT_PRESET)
    add_json(p)
    p.set_defaults(handler=with_progress(run))


def overrides_from(args: argparse.Namespace) -> list[str]:
    pairs = [("discretization.method", args.discretization and f'"{args.discretization}"'),
             ("discretization.nodes", args.nodes), ("discretization.modes", args.modes),
             ("design.q_position", args.q_position), ("design.q_velocity", args.q_velocity),
             ("design.r", args.r)]
    return [f"{path}={value}" for path, value in pairs if value is not None]


def run(args: argparse.Namespace):
    from flexmech.control.design import lq_design
    from flexmech.mechanisms.rotating_beam import from_config

    config = config_from_args(args, "rotating-beam", DEFAULT_PRESET, overrides_from(args))
    method = config["discretization"]["method"]
    for flag, value, applies in (("--nodes", args.nodes, "spline"),
                                 ("--modes", args.modes, "modes")):
        if value is not None and method != applies:
            raise ConfigError(field_error(flag, f"applies to --discretization {applies}, not to "
                                          f"the {method!r} discretization of this run", value,
                                          f"drop {flag} or add --discretization {applies}"))
    check_design_fields(config)
    model = from_config(config)
    weights = config["design"]
    with named_fields(LQ_FIELDS):
        design = lq_design(model.state_space(), q_position=weights["q_position"],
                           q_velocity=weights["q_velocity"], r=weights["r"])
    with named_fields(KALMAN_FIELDS):
        estimator = estimator_design(model.state_space(), config["estimator"])
    data = {"gain": design.gain, "zeta": design.zeta, "frequencies_rad_s": model.frequencies(),
            "state_names": list(model.state_names()), "discretization": model.discretization,
            "closed_loop_poles": {"real": design.lq.poles.real, "imag": design.lq.poles.imag},
            "weights": dict(weights), "preset": config["preset"],
            "kalman": {"measurements": list(config["estimator"]["measurements"]),
                       "gain": estimator.L, "poles": {"real": estimator.poles.real,
                                                      "imag": estimator.poles.imag}}}
    data["operator"] = args.operator
    data["sample_time_s"] = None
    rows = [("model", f"{config['preset']}, {model.discretization}, "
                      f"{model.num_elastic} elastic coordinates"),
            ("states", ", ".join(model.state_names())),
            ("gain k", fmt(design.gain)),
            ("zeta (Thm 5.1)", f"{design.zeta:.4e}"),
            ("Kalman measurements", ", ".join(config["estimator"]["measurements"])),
            ("slowest estimator pole", f"{estimator.poles.real.max():.3f} 1/s"),
            ("frequencies [rad/s]", fmt(model.frequencies(), 2))]
    if args.operator != "continuous":
        rows = _digital(args, model.state_space(), weights, config["estimator"], design, data,
                        rows)
    elif args.sample_time is not None:
        raise ConfigError(field_error("--sample-time", "applies only to --operator shift|euler",
                                      args.sample_time, "add --operator euler or drop it"))
    return data, table(rows)


LQ_FIELDS = "`design.q_position`, `design.q_velocity`, `design.r`"
KALMAN_FIELDS = ("`estimator.process_noise`, `estimator.measurement_noise`, "
                 "`estimator.measurements`")


@contextlib.contextmanager
def named_fields(fields: str):
    """A design that fails on the user's numbers says which config fields they came from
    (the solver's own message speaks of ``Q``, ``R``, ``W`` and ``V``)."""
    from flexmech.errors import DesignError

    try:
        yield
    except DesignError as exc:
        raise DesignError(f"with {fields} as given: {exc}") from None


#: Range of the LQ weights and noise intensities relative to each other: beyond it the
#: Riccati equations' Hamiltonian spectra span more than float64 resolves.
MAX_WEIGHT_RATIO = 1e12


def check_design_fields(config: dict, estimator: bool = True) -> None:
    """The rotating beam's LQ weights (eq. 5.36) and Kalman noise intensities, checked by their
    config names before any Riccati equation is solved (the solver's own failure would only
    say that ``Q`` or ``V`` is unsuitable)."""
    from flexmech.errors import is_finite_number

    design, problems = config["design"], []
    rules = [("design.q_position", design["q_position"], "must be a positive finite number "
              "(it is the only weight on the hub angle, a marginally stable mode: with 0 the LQ "
              "Riccati equation has no stabilizing solution)"),
             ("design.r", design["r"], "must be a positive finite number")]
    if estimator:
        noise = config["estimator"]
        rules += [("estimator.process_noise", noise["process_noise"], "must be a positive finite "
                   "number (the torque noise is what makes the filter track the hub)"),
                  ("estimator.measurement_noise", noise["measurement_noise"],
                   "must be a positive finite number (V must be positive definite)")]
    for name, value, rule in rules:
        if not (is_finite_number(value) and value > 0):
            problems.append(field_error(name, rule, value))
    velocity = design["q_velocity"]
    if not (is_finite_number(velocity) and velocity >= 0):
        problems.append(field_error("design.q_velocity", "must be a non-negative finite number",
                                    velocity))
    if not problems:
        pairs = [("design.q_position", design["q_position"], design["r"]),
                 ("design.q_velocity", velocity or design["r"], design["r"])]
        if estimator:
            pairs.append(("estimator.process_noise", config["estimator"]["process_noise"],
                          config["estimator"]["measurement_noise"]))
        for name, value, other in pairs:
            if not 1 / MAX_WEIGHT_RATIO <= value / other <= MAX_WEIGHT_RATIO:
                against = "design.r" if name.startswith("design") else "estimator.measurement_noise"
                problems.append(field_error(name, f"must lie within a factor {MAX_WEIGHT_RATIO:g} "
                                            f"of `{against}` = {other:g}", value))
    if problems:
        raise ConfigError(problems)


def _digital(args, plant, weights, estimator, continuous, data, rows):
    """Replace gain/zeta/poles/kalman in ``data`` by the sampled design (Secs. 6.3-6.4)."""
    import warnings

    from flexmech.control.design import weights as q_matrix
    from flexmech.control.digital import SamplingWarning, digital_kalman, digital_lqr
    from flexmech.control.robustness import euler_zeta, shift_zeta
    from flexmech.errors import ConfigError, field_error

    T = args.sample_time
    if T is None or not np.isfinite(T) or T <= 0:
        raise ConfigError(field_error("--sample-time", f"must be a positive number of seconds "
                                      f"for --operator {args.operator}", T, "e.g. 1e-4"))
    Q = q_matrix(plant.num_states // 2, weights["q_position"], weights["q_velocity"])
    names = list(estimator["measurements"])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", SamplingWarning)
        with named_fields(LQ_FIELDS + ", `--sample-time`"):
            design = digital_lqr(plant.A, plant.B, Q, weights["r"], T, operator=args.operator)
        with named_fields(KALMAN_FIELDS + ", `--sample-time`"):
            filt = digital_kalman(plant.A, plant.select_outputs(names).C,
                              [[estimator["process_noise"]]],
                                  estimator["measurement_noise"] * np.eye(len(names)), T,
                                  G=plant.B, operator=args.operator)
    bound = shift_zeta if args.operator == "shift" else euler_zeta
    zeta = bound(design)
    plane = "z" if args.operator == "shift" else "epsilon"
    messages = sorted({str(w.message) for w in caught if issubclass(w.category,
                                                                   SamplingWarning)})
    data.update({"operator": args.operator, "sample_time_s": T, "gain": design.gain,
                 "zeta": zeta, "zeta_tight": bound(design, form="tight"),
                 "zeta_continuous": continuous.zeta, "pole_plane": plane,
                 "closed_loop_poles": {"real": design.poles.real, "imag": design.poles.imag},
                 "warnings": messages})
    data["kalman"] = {"measurements": names, "gain": filt.H, "poles": {
        "real": filt.poles.real, "imag": filt.poles.imag}}
    radius = np.abs(1 + T * filt.poles) if args.operator == "euler" else np.abs(filt.poles)
    label = "zeta_q (Thm 6.1)" if args.operator == "shift" else "zeta_e (Thm 6.2)"
    out = [r for r in rows if r[0] not in ("gain k", "slowest estimator pole")]
    out[2:2] = [("operator", f"{args.operator}, T = {T:g} s"), ("gain k", fmt(design.gain)),
                (label, f"{zeta:.4e}")]
    out.append(("largest estimator |z|", f"{radius.max():.6f}"))
    out += [("warning", m) for m in messages]
    return out


def estimator_design(plant, estimator: dict):
    """Kalman filter of the LQG compensator (Fig. 5.1): torque process noise through B,
    independent measurement noises of equal intensity, measurements named in the config."""
    from flexmech.control.lq import kalman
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
