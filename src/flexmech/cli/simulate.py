"""``flexmech simulate``: open- or closed-loop run of the flexible four-bar (Ch. 4, Ch. 7).

``--drive prescribed``: the crank angle follows the spin-up profile (rate rising smoothly to
``--crank-speed`` over ``--spin-up-time``, then constant) and the model returns the driving
torque. ``--drive rigid-torque``: the torque that drives the *rigid* counterpart through that
motion (inverse dynamics, Sec. 7.5.1) is applied open loop to the flexible mechanism.

``--controller noc-lqg|pid``: the closed loop of Sec. 7.2 instead -- the NOC-LQG of Fig. 6.1 or
the Ziegler-Nichols PID of Sec. 7.5.2, sampled at ``simulation.sample_time`` with encoder and
midspan strain gauges, tracking the crank speed ``--crank-speed``. The summary reports the RMS
speed error and midspan curvatures after ``simulation.settling_time``; the sampling rate is
checked against the model's resonances before the run.

The closed loop runs the controller against a plant it was not designed on: ``--plant
flexmech`` (default) is the ``[plant]`` truth model (17 nodes a link, chord shortening, 0.5 %
modal damping; ``--set plant.coupler.nodes=9``, ``--set plant.error.flexural_rigidity=-0.1``,
...), ``--plant design`` the design model itself (a consistency check), ``--plant exudyn-ancf``
Exudyn's ANCF model of the same four-bar. A run that diverges or loses tracking (after the
settling time, the speed error beyond ``simulation.tracking_limit`` times the set speed, or the
torque saturated, at more than ``simulation.saturation_limit`` of the samples) exits 2 and
writes nothing. Every result folder holds ``config.toml``, the effective config.

The plant runs on the compiled (Numba) right-hand side by default (``--backend compiled``; the
first run in a fresh cache compiles the kernels, then cached); ``--backend plain`` integrates
the NumPy model with ``solve_ivp`` (``simulation.method`` / ``drive.method``), the readable
reference, 30-300 x slower. ``--drive rigid-torque`` runs on the plain backend. The closed
loop integrates the plant by ETDRK4 (``simulation.integrator``, 4 exponential steps a sample:
the stiff modes of the 17-node truth plant exactly; no error control, agreeing with DOPRI5 to
0.2 % on the headline metrics) or ``--integrator dopri5`` (adaptive, error controlled); the
open loop by DOPRI5 at ``drive.rtol/atol`` or ``--integrator etdrk4`` (``--substeps`` steps per
output step).
"""

from __future__ import annotations

import argparse

from flexmech._environment import kernels_cached
from flexmech.cli.common import (
    add_config_options,
    add_json,
    config_from_args,
    progress,
    table,
    with_progress,
)
from flexmech.errors import ConfigError, field_error
from flexmech.experiments import CONTROLLERS, DRIVES, PLANTS
from flexmech.io.config import dumps
from flexmech.io.provenance import provenance
from flexmech.simulation import BACKENDS
from flexmech.simulation.sampled_data import INTEGRATORS

# The model modules are imported by the handlers (open loop: run, closed loop:
# run_closed_loop), so that each path loads only what it needs (start-up, issue 6 B6).

HELP = "open-loop simulation of the flexible four-bar (prescribed crank or rigid-body torque)"
DEFAULT_PRESET = "cho1995-fourbar"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("simulate", help=HELP, description=__doc__.split("\n\n", 1)[1])
    p.add_argument("--drive", choices=DRIVES, help="crank drive of the open loop (default "
                   "prescribed)")
    p.add_argument("--crank-speed", type=float, metavar="W", help="final crank speed [rad/s]")
    p.add_argument("--spin-up-time", type=float, metavar="TS", help="spin-up time [s] (> 0)")
    p.add_argument("--duration", type=float, metavar="D", help="simulated time [s] (> 0)")
    p.add_argument("--nodes", type=int, help="nodes of every flexible link (>= 3)")
    p.add_argument("--out", metavar="DIR", help="write fourbar.nc, fourbar.csv, summary.json")
    loop = p.add_argument_group("closed loop (Ch. 7)")
    loop.add_argument("--controller", choices=CONTROLLERS,
                      help="run the sampled-data closed loop with this controller instead of "
                           "the open-loop drive")
    loop.add_argument("--sample-time", type=float, metavar="T",
                      help="controller sampling interval [s] (default simulation.sample_time)")
    loop.add_argument("--reference", choices=("step", "spin-up"),
                      help="crank-speed reference (default simulation.reference = step)")
    loop.add_argument("--no-pid-filter", action="store_true",
                      help="drop the 4th-order Butterworth on the PID's measured rate "
                           "(controller.pid_filter, on by default)")
    loop.add_argument("--plant", choices=PLANTS,
                      help="the simulated plant (default simulation.plant = flexmech): flexmech = "
                           "the [plant] truth model (17 nodes a link, chord shortening, 0.5 %% "
                           "modal damping; --set plant.coupler.nodes=9 ...), design = the design "
                           "model itself (a consistency check), exudyn-ancf = Exudyn's ANCF model "
                           "of the same four-bar")
    loop.add_argument("--seed", type=int, help="sensor-noise seed")
    loop.add_argument("--predictor", choices=("rk4", "etdrk4"),
                      help="NOC-LQG nonlinear Kalman predictor's integrator over a sample "
                           "(default controller.predictor = rk4; etdrk4: one exponential step)")
    p.add_argument("--backend", choices=BACKENDS,
                   help="plant integrator (default compiled; plain for --drive rigid-torque): "
                        "plain = solve_ivp(simulation.method or "
                        "drive.method) on the NumPy model; compiled = compiled RHS and DOPRI5 "
                        "at simulation.rtol/atol (closed loop, same controller and noise) or "
                        "drive.rtol/atol (--drive prescribed), faster per run, but the first "
                        "run in a fresh numba cache compiles the kernels. Not for --drive "
                        "rigid-torque")
    p.add_argument("--integrator", choices=INTEGRATORS,
                   help="compiled backend's integrator: closed loop default simulation.integrator "
                        "= etdrk4 (exponential, --substeps fixed steps a sample, default 4), open "
                        "loop default dopri5 (adaptive at drive.rtol/atol)")
    p.add_argument("--substeps", type=int, metavar="N",
                   help="ETDRK4 steps per sample (default simulation.substeps = 4) or per output "
                        "step (open loop, default 1)")
    add_config_options(p, DEFAULT_PRESET)
    add_json(p)
    p.set_defaults(handler=with_progress(run))


def overrides_from(args: argparse.Namespace) -> list[str]:
    pairs = [("drive.crank_speed", args.crank_speed), ("drive.spin_up_time", args.spin_up_time),
             ("drive.duration", args.duration)]
    out = [f"{path}={value}" for path, value in pairs if value is not None]
    if args.nodes is not None:
        out += [f"{link}.nodes={args.nodes}" for link in ("crank", "coupler", "rocker")]
    return out


def loop_overrides_from(args: argparse.Namespace) -> list[str]:
    """Closed-loop overrides: --duration and --spin-up-time go to [simulation]; --nodes also
    moves the strain gauges to the new midspan node."""
    pairs = [("drive.crank_speed", args.crank_speed),
             ("simulation.spin_up_time", args.spin_up_time),
             ("simulation.duration", args.duration), ("simulation.sample_time", args.sample_time),
             ("simulation.seed", args.seed)]
    out = [f"{path}={value}" for path, value in pairs if value is not None]
    if args.reference:
        out.append(f'simulation.reference="{args.reference}"')
    if args.backend:
        out.append(f'simulation.backend="{args.backend}"')
        if args.backend == "plain" and not args.integrator:
            out.append('simulation.integrator="dopri5"')     # plain: solve_ivp(method)
    if args.plant:
        out.append(f'simulation.plant="{args.plant}"')
    if args.integrator:
        out.append(f'simulation.integrator="{args.integrator}"')
    if args.substeps is not None:
        out.append(f"simulation.substeps={args.substeps}")
    if args.predictor:
        out.append(f'controller.predictor="{args.predictor}"')
    if args.no_pid_filter:
        out.append("controller.pid_filter=false")
    if args.nodes is not None:
        out += [f"{link}.nodes={args.nodes}" for link in ("crank", "coupler", "rocker")]
        out.append(f"sensors.gauge_nodes=[{(args.nodes - 1) // 2}, {(args.nodes - 1) // 2}]")
    return out


def run(args: argparse.Namespace):
    from flexmech.io.results import output_folder

    # Checked and locked before anything is computed, held to the end (io.results notes).
    with output_folder(args.out) as out:
        return _run(args, out)


def _run(args: argparse.Namespace, out):
    if args.controller:
        if args.drive is not None:
            raise ConfigError(field_error("--drive", "applies to the open loop, not with "
                                          "--controller", args.drive,
                                          "drop it: the closed loop drives the crank by its "
                                          "controller"))
        return run_closed_loop(args, out)
    loop_only = [flag for flag, value in (("--sample-time", args.sample_time),
                                          ("--reference", args.reference),
                                          ("--seed", args.seed), ("--predictor", args.predictor),
                                          ("--no-pid-filter", args.no_pid_filter or None))
                 if value is not None]
    if loop_only:
        raise ConfigError(field_error(loop_only[0], "applies to the closed loop (--controller)",
                                      getattr(args, loop_only[0][2:].replace("-", "_")),
                                      "add --controller noc-lqg or pid"))
    if args.plant:
        raise ConfigError(field_error("--plant", "applies to the closed loop (--controller)",
                                      args.plant, "add --controller noc-lqg or pid"))
    args.drive = args.drive or "prescribed"
    # The compiled backend by default (the same numbers, 30-40 x faster); the rigid-body
    # torque is a Python function of time, which only the plain backend can call.
    backend = args.backend or ("plain" if args.drive == "rigid-torque" else "compiled")
    integrator = args.integrator or "dopri5"
    if integrator == "etdrk4" and backend != "compiled":
        raise ConfigError(field_error("--integrator", "etdrk4 runs on the compiled backend",
                                      integrator, "add --backend compiled"))
    if backend == "compiled" and args.drive == "rigid-torque":
        raise ConfigError(field_error("--backend", "compiled applies to --drive prescribed and "
                                      "the closed loop, not to --drive rigid-torque",
                                      args.backend, "drop --backend, or use --drive prescribed"))
    from flexmech.experiments.fourbar_results import open_loop_set, open_loop_summary, run_open_loop
    from flexmech.simulation.responses import response_columns

    config = config_from_args(args, "fourbar", DEFAULT_PRESET, overrides_from(args))
    progress(args, f"open loop, {args.drive} drive: integrating {config['drive']['duration']:g} s "
             f"({backend}" + ("; compiling the kernels, first run: about 20 s)"
                              if backend == "compiled" and not kernels_cached() else ")"))
    run_ = run_open_loop(config, drive=args.drive, backend=backend, integrator=integrator,
                         substeps=1 if args.substeps is None else args.substeps,
                         substeps_name="--substeps")
    summary = open_loop_summary(run_, config)
    summary["provenance"] = provenance(config, args.argv)
    if args.out:
        result_set = open_loop_set(run_.model, run_.response, drive=args.drive,
                                   preset=config["preset"], record=summary["provenance"])
        columns, units = response_columns(run_.model, run_.response)
        summary["files"] = _write_set(out, result_set, columns, units, summary)
    rows = [("drive", f"{args.drive} (backend {run_.backend})"),
            ("duration [s]", f"{config['drive']['duration']:g}"),
            ("max |crank torque| [N m]", f"{summary['max_abs_crank_torque_Nm']:.4g}")]
    for link, value in summary["max_abs_midspan_curvature_per_m"].items():
        rows.append((f"max |{link} midspan curvature| [1/m]", f"{value:.4g}"))
    rows.append(("max loop residual [m]", f"{summary['max_loop_residual_m']:.2e}"))
    if args.out:
        rows.append(("written", ", ".join(summary["files"])))
    return summary, table(rows)


def _write_set(out, result_set, columns: dict, units: dict, summary: dict) -> list[str]:
    """``fourbar.nc`` (the :class:`~flexmech.experiments.fourbar_results.ResultSet`),
    ``fourbar.csv``, ``config.toml`` (the effective config) and ``summary.json`` into the
    :class:`~flexmech.io.results.OutputFolder` ``out``, all or nothing
    (:mod:`flexmech.io.results`)."""
    from flexmech.io.results import write_csv, write_json, write_netcdf, write_text

    names = ["fourbar.nc", "fourbar.csv", "config.toml", "summary.json"]
    with out.result_set(names) as staged:
        write_netcdf(staged / names[0], result_set.variables, result_set.coords, result_set.attrs)
        write_csv(staged / names[1], columns, units)
        write_text(staged / names[2], dumps(summary["provenance"]["config"]))
        write_json(staged / names[3], {**summary, "files": names})
    return names


# ---------------------------------------------------------------------------- closed loop
SUMMARY_KEYS = ("rms_speed_error_rad_s", "rms_curvature_coupler_mid", "rms_curvature_rocker_mid",
                "max_abs_torque_Nm", "realtime_factor", "settling_time_s")


def run_closed_loop(args: argparse.Namespace, out=None):
    import warnings

    from flexmech.control.digital import SamplingWarning
    from flexmech.experiments.fourbar_config import run_from_config

    config = config_from_args(args, "fourbar", DEFAULT_PRESET, loop_overrides_from(args))
    progress(args, f"closed loop, {args.controller}")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", SamplingWarning)
        result = run_from_config(config, controller=args.controller)
    flagged = sorted({str(w.message) for w in caught if issubclass(w.category, SamplingWarning)})
    metrics = result.metrics
    summary = {key: metrics.get(key) for key in SUMMARY_KEYS}
    summary.update({k: v for k, v in metrics.items() if k not in summary})
    summary.update(preset=config["preset"], reference=config["simulation"]["reference"],
                   sampling_check=result.sampling.message, sampling_warnings=flagged,
                   provenance=provenance(config, args.argv))
    if args.out:
        summary["files"] = _write_loop(out, result, summary)
    rows = [("controller", f"{args.controller} (plant backend {metrics['backend']}, "
                            f"{metrics['integrator']})"),
            ("crank speed [rad/s]", f"{metrics['crank_speed_rad_s']:g} "
                                    f"({config['simulation']['reference']})"),
            ("sampling", f"{1 / metrics['sample_time_s']:g} Hz; {result.sampling.message}"),
            ("duration [s]", f"{metrics['duration_s']:g} (RMS after "
                             f"{metrics['settling_time_s']:g} s)"),
            ("RMS speed error [rad/s]", f"{metrics['rms_speed_error_rad_s']:.4g}"),
            ("RMS coupler midspan curvature [1/m]",
             f"{metrics['rms_curvature_coupler_mid']:.4g}"),
            ("RMS rocker midspan curvature [1/m]", f"{metrics['rms_curvature_rocker_mid']:.4g}"),
            ("max |torque| [N m]", f"{metrics['max_abs_torque_Nm']:.4g} (saturated "
                                   f"{100 * metrics['saturated_fraction']:.1f} % of samples)"),
            ("realtime factor", f"{metrics['realtime_factor']:.3g}")]
    if args.out:
        rows.append(("written", ", ".join(summary["files"])))
    return summary, table(rows)


def _write_loop(out, result, summary: dict) -> list[str]:
    """The closed loop's result files (:func:`_write_set`)."""
    from flexmech.experiments.fourbar_results import closed_loop_set

    result_set = closed_loop_set(result, preset=summary["preset"], record=summary["provenance"])
    columns, units = result.columns()
    return _write_set(out, result_set, columns, units, summary)
