"""``flexmech sampling``: admissible and recommended sampling interval of a digital LQ design."""

from __future__ import annotations

import argparse

from flexmech.cli.common import (
    add_config_options,
    add_json,
    config_from_args,
    progress,
    table,
    with_progress,
)
from flexmech.errors import ConfigError, field_error

HELP = ("admissible range and recommended sampling interval T of the digital LQ design, with "
        "the bounds of Theorems 5.1, 6.1 and 6.2 (Sec. 6.4), and what a slower T gives")
DEFAULT_PRESET = "cho1995-rotating-beam"
#: [s] The default slower T evaluated: the 200 Hz of the thesis' experiments (Sec. 7.3).
THESIS_SAMPLE_TIME = 0.005
DESCRIPTION = """Admissible range and recommended sampling interval T of the digital LQ design,
with the bounds of Theorems 5.1, 6.1 and 6.2 (Sec. 6.4), and what a slower T gives.

Admissible: T < pi / w_max, i.e. sampling faster than twice every open-loop resonance
(Sec. 6.4.3); a resonance f above the Nyquist frequency 1/(2T) folds onto |f - k/T| (k the
integer nearest f T) and the sampled controller cannot damp it.

Recommended: the largest T up to which the Euler bound zeta_e of Theorem 6.2 stays >= TARGET *
zeta (Theorem 5.1). It falls as T grows against the fastest modelled dynamics, so the highest
resonances force it; the table of coarser discretizations shows by how much (each row: the
highest resonance and the recommended T of the model with that many nodes or modes).

At a slower T (--sample-time, default 0.005 s = the thesis' 200 Hz) the command lists the
modes that fold above the Nyquist frequency (number, Hz, alias), the Euler bound zeta_e / zeta
there, and the finest discretization that keeps every modelled resonance below the Nyquist
frequency (the most nodes, or modes, whose highest resonance is < pi / T). That is the rule to
act on: either sample faster than 2 f_max, or model no more nodes than that count
(docs/sampling.md)."""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sampling", help=HELP, description=DESCRIPTION,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--q-position", type=float, help="weight p on the coordinates")
    p.add_argument("--q-velocity", type=float, help="weight v on the coordinate rates")
    p.add_argument("--r", type=float, help="input weight r > 0")
    p.add_argument("--target", type=float, default=0.9,
                   help="required ratio zeta_e / zeta in (0, 1) (default 0.9)")
    p.add_argument("--sample-time", type=float, default=THESIS_SAMPLE_TIME, metavar="T",
                   help="a slower sampling interval [s] to evaluate: the modes that fold, the "
                        "Euler bound and the node count that keeps every mode below Nyquist "
                        f"(default {THESIS_SAMPLE_TIME:g} s, the thesis' 200 Hz)")
    add_config_options(p, DEFAULT_PRESET)
    add_json(p)
    p.set_defaults(handler=with_progress(run))


def run(args: argparse.Namespace):
    import math

    from flexmech.control.design import weights
    from flexmech.control.digital import sample_time_consequence, sampling_guidance
    from flexmech.mechanisms.rotating_beam import from_config

    pairs = [("design.q_position", args.q_position), ("design.q_velocity", args.q_velocity),
             ("design.r", args.r)]
    extra = [f"{path}={value}" for path, value in pairs if value is not None]
    config = config_from_args(args, "rotating-beam", DEFAULT_PRESET, extra)
    if not 0 < args.target < 1:
        raise ConfigError(field_error("--target", "must lie strictly between 0 and 1",
                                      args.target, "e.g. --target 0.9"))
    if not (math.isfinite(args.sample_time) and args.sample_time > 0):
        raise ConfigError(field_error("--sample-time", "must be a positive number of seconds",
                                      args.sample_time, "e.g. --sample-time 0.005 (200 Hz)"))
    from flexmech.cli.design import check_design_fields

    check_design_fields(config, estimator=False)
    w = config["design"]
    model = from_config(config)
    from flexmech.cli.design import LQ_FIELDS, named_fields

    def guidance(candidate):
        plant = candidate.state_space()
        Q = weights(plant.num_states // 2, w["q_position"], w["q_velocity"])
        with named_fields(LQ_FIELDS):
            return plant, Q, sampling_guidance(plant.A, plant.B, Q, w["r"], target=args.target)

    progress(args, f"scanning T: the model with {_size(model)} {_size_name(model)}", now=False)
    plant, Q, g = guidance(model)
    T = g.recommended_sample_time
    hz = g.resonances / (2 * math.pi)
    at = sample_time_consequence(plant.A, plant.B, Q, w["r"], args.sample_time)
    progress(args, "scanning T: the coarser models", now=False)
    coarser = [_row(count, candidate, guidance(candidate)[2])
               for count, candidate in _coarser(model)]
    finest = _finest_below(model, math.pi / args.sample_time)
    advice = None if finest is None else {
        "parameter": _size_name(model), "count": finest[0], "highest_resonance_hz":
        finest[1] / (2 * math.pi), "nyquist_hz": at.nyquist_hz}
    data = {"preset": config["preset"], "discretization": model.discretization,
            "weights": dict(w), "resonances_rad_s": g.resonances,
            "modes": [{"mode": i, "rad_s": float(v), "hz": float(f)}
                      for i, (v, f) in enumerate(zip(g.resonances, hz, strict=True), 1)],
            "admissible_sample_time_s": {"min": 0.0, "max": g.max_sample_time,
                                         "max_inclusive": False},
            "recommended_sample_time_s": T, "recommended_sampling_rate_hz": 1.0 / T,
            "limited_by": g.limited_by, "target": g.target,
            "highest_resonance_times_recommended_T": float(g.resonances[-1] * T)
            if g.resonances.size else None,
            "zeta_continuous": g.zeta_continuous, "zeta_euler": g.zeta_euler,
            "zeta_shift": g.zeta_shift, "zeta_e_over_zeta": g.zeta_euler / g.zeta_continuous,
            "coarser_discretizations": coarser,
            "at_sample_time": {"sample_time_s": at.sample_time, "nyquist_hz": at.nyquist_hz,
                               "admissible": at.admissible,
                               "folded_modes": [{"mode": m.mode, "hz": m.frequency_hz,
                                                 "alias_hz": m.alias_hz} for m in at.folded],
                               "zeta_e_over_zeta": at.zeta_e_over_zeta,
                               "finest_discretization_below_nyquist": advice}}
    rows = [("model", f"{config['preset']}, {model.discretization} "
                      f"({_size_name(model)} = {_size(model)})"),
            ("resonances", "; ".join(f"mode {i} {f:.1f} Hz" for i, f in enumerate(hz, 1))),
            ("admissible T", f"0 < T < {g.max_sample_time:.4e} s (pi / w_max: faster than "
                             f"{2 * hz[-1]:.4g} Hz)" if hz.size else "any T"),
            ("recommended T", f"{T:.4e} s ({1 / T:.4g} Hz), limited by {g.limited_by}"),
            ("forced by", _forced_by(g, hz)),
            ("zeta (Thm 5.1)", f"{g.zeta_continuous:.4e}"),
            ("zeta_e (Thm 6.2)", f"{g.zeta_euler:.4e} ({g.zeta_euler / g.zeta_continuous:.3f}"
                                 " zeta)"),
            ("zeta_q (Thm 6.1)", f"{g.zeta_shift:.4e} (= T zeta_e)")]
    for row in coarser:
        rows.append((f"  with {row['count']} {row['parameter']}",
                     f"highest mode {row['highest_resonance_hz']:.1f} Hz: admissible T < "
                     f"{row['admissible_max_s']:.3e} s, recommended T {row['recommended_s']:.3e}"
                     f" s ({1 / row['recommended_s']:.4g} Hz)"))
    label = f"at T = {at.sample_time:g} s ({1 / at.sample_time:g} Hz)"
    folded = "; ".join(f"mode {m.mode} {m.frequency_hz:.1f} Hz (seen at {m.alias_hz:.1f} Hz)"
                       for m in at.folded)
    rows.append((label, f"Nyquist {at.nyquist_hz:g} Hz; " + (
        f"above it: {folded}" if folded else "every modelled mode is below it")))
    bound = ("no Euler LQ design" if at.zeta_e_over_zeta is None
             else f"zeta_e = {at.zeta_e_over_zeta:.3g} zeta")
    rows.append(("  Euler bound there", bound))
    if advice is None:
        rows.append(("  to keep every mode below it", "no discretization of this model does: "
                     "sample faster"))
    else:
        finest_text = (f"at most {advice['count']} {advice['parameter']} (highest mode "
                       f"{advice['highest_resonance_hz']:.1f} Hz < {at.nyquist_hz:g} Hz)")
        if not at.admissible:
            finest_text += f", or sample faster than {2 * hz[-1]:.4g} Hz"
        rows.append(("  to keep every mode below it", finest_text))
    return data, table(rows)


def _size_name(model) -> str:
    return "nodes" if model.discretization == "spline" else "modes"


def _size(model) -> int:
    return model.nodes if model.discretization == "spline" else model.modes


def _with_size(model, count: int):
    from dataclasses import replace

    return replace(model, **{_size_name(model): count})


def _coarser(model):
    """``(count, model)`` for every coarser discretization of ``model`` (from 3 nodes or 1
    mode up to one less than ``model``'s)."""
    if model.discretization == "spline" and not isinstance(model.nodes, int):
        return []                            # explicit abscissae: no coarser family
    start = 3 if model.discretization == "spline" else 1
    return [(count, _with_size(model, count)) for count in range(start, _size(model))]


def _row(count: int, model, guidance) -> dict:
    return {"parameter": _size_name(model), "count": count,
            "highest_resonance_hz": float(guidance.resonances[-1] / (2 * 3.141592653589793)),
            "admissible_max_s": guidance.max_sample_time,
            "recommended_s": guidance.recommended_sample_time, "limited_by": guidance.limited_by}


#: The finest discretization searched for the advice (nodes or modes).
LARGEST_COUNT = 40


def _finest_below(model, bound: float) -> tuple[int, float] | None:
    """``(count, w_max)``: the most nodes (or modes) of ``model``'s discretization whose
    highest resonance w_max (of ``state_space().A``, as the command's) is below ``bound``
    [rad/s], counting up from the coarsest until one is not; None if even that is not."""
    from flexmech.control.digital import resonances

    if model.discretization == "spline" and not isinstance(model.nodes, int):
        return None
    best = None
    for count in range(3 if model.discretization == "spline" else 1, LARGEST_COUNT + 1):
        w = resonances(_with_size(model, count).state_space().A)
        if w.size and not w[-1] < bound:
            break
        best = (count, float(w[-1]) if w.size else 0.0)
    return best


def _forced_by(g, hz) -> str:
    if not hz.size:
        return "no resonance"
    if g.limited_by == "nyquist":
        return f"mode {hz.size} at {hz[-1]:.1f} Hz (the Nyquist limit)"
    return (f"the highest modes: at the recommended T, w_max T = "
            f"{g.resonances[-1] * g.recommended_sample_time:.3g} for mode {hz.size} "
            f"({hz[-1]:.1f} Hz); coarser models below")
