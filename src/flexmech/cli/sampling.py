"""``flexmech sampling``: admissible and recommended sampling interval of a digital LQ design."""

from __future__ import annotations

import argparse

from flexmech.cli.common import add_config_options, add_json, config_from_args, fmt, table
from flexmech.errors import ConfigError, field_error

HELP = ("admissible range and recommended sampling interval T of the digital LQ design, with "
        "the bounds of Theorems 5.1, 6.1 and 6.2 (Sec. 6.4)")
DEFAULT_PRESET = "cho1995-rotating-beam"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sampling", help=HELP, description=HELP + ". Admissible: T < pi / w_max "
                       "(sampling faster than twice every open-loop resonance). Recommended: the "
                       "largest T up to which the Euler bound zeta_e stays >= TARGET * zeta.")
    p.add_argument("--q-position", type=float, help="weight p on the coordinates")
    p.add_argument("--q-velocity", type=float, help="weight v on the coordinate rates")
    p.add_argument("--r", type=float, help="input weight r > 0")
    p.add_argument("--target", type=float, default=0.9,
                   help="required ratio zeta_e / zeta in (0, 1) (default 0.9)")
    add_config_options(p, DEFAULT_PRESET)
    add_json(p)
    p.set_defaults(handler=run)


def run(args: argparse.Namespace):
    from flexmech.control.design import weights
    from flexmech.control.digital import sampling_guidance
    from flexmech.mechanisms.rotating_beam import from_config

    pairs = [("design.q_position", args.q_position), ("design.q_velocity", args.q_velocity),
             ("design.r", args.r)]
    extra = [f"{path}={value}" for path, value in pairs if value is not None]
    config = config_from_args(args, "rotating-beam", DEFAULT_PRESET, extra)
    if not 0 < args.target < 1:
        raise ConfigError(field_error("--target", "must lie strictly between 0 and 1",
                                      args.target, "e.g. --target 0.9"))
    from flexmech.cli.design import check_design_fields

    check_design_fields(config, estimator=False)
    w = config["design"]
    model = from_config(config)
    plant = model.state_space()
    Q = weights(plant.num_states // 2, w["q_position"], w["q_velocity"])
    from flexmech.cli.design import LQ_FIELDS, named_fields

    with named_fields(LQ_FIELDS):
        g = sampling_guidance(plant.A, plant.B, Q, w["r"], target=args.target)
    T = g.recommended_sample_time
    data = {"preset": config["preset"], "discretization": model.discretization,
            "weights": dict(w), "resonances_rad_s": g.resonances,
            "admissible_sample_time_s": {"min": 0.0, "max": g.max_sample_time,
                                         "max_inclusive": False},
            "recommended_sample_time_s": T, "recommended_sampling_rate_hz": 1.0 / T,
            "limited_by": g.limited_by, "target": g.target,
            "zeta_continuous": g.zeta_continuous, "zeta_euler": g.zeta_euler,
            "zeta_shift": g.zeta_shift, "zeta_e_over_zeta": g.zeta_euler / g.zeta_continuous}
    text = table([("model", f"{config['preset']}, {model.discretization}"),
                  ("resonances [rad/s]", fmt(g.resonances, 2)),
                  ("admissible T", f"0 < T < {g.max_sample_time:.4e} s (pi / w_max)"),
                  ("recommended T", f"{T:.4e} s ({1 / T:.4g} Hz), limited by {g.limited_by}"),
                  ("zeta (Thm 5.1)", f"{g.zeta_continuous:.4e}"),
                  ("zeta_e (Thm 6.2)", f"{g.zeta_euler:.4e} ({g.zeta_euler / g.zeta_continuous:.3f}"
                                       " zeta)"),
                  ("zeta_q (Thm 6.1)", f"{g.zeta_shift:.4e} (= T zeta_e)")])
    return data, text
