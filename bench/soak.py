"""Soak: a long closed-loop run and what it must keep over the whole run.

NOC-LQG on the preset four-bar (Table 7.1, 200 Hz, encoder + midspan gauges), the crank
driven to the set speed 2.4166 rad/s and held there for ``--revolutions`` crank turns (1000:
2600 s of simulated time). The plant is the design model (``simulation.plant = "design"``):
it is undamped, so the work-energy balance is a sharp invariant (the torque's work equals the
change of kinetic + strain energy, no dissipation to integrate between samples;
:mod:`flexmech.simulation.invariants`, tested on short runs in
``tests/simulation/test_invariants.py``). The damped truth plant would need the dissipated
energy, which the samples do not determine.

Reported: the loop-closure residual (max over every sample; the ERLS kinematics close the loop
by construction, so it must stay at rounding level), the energy balance ``(E - E_0) - W`` (max
over every 100th sample, and relative to the largest of the work and the energy), tracking
(speed error RMS after the settling time), the peak resident memory of the process
(``resource.getrusage``), the size of the result files (``flexmech simulate --out``'s set,
written by the same code), and the wall times.

Run: ``python bench/soak.py [--revolutions 1000] [--json]``; 1000 revolutions take 20-40 min
on a 2-core machine. ``bench/last_soak.txt`` is the latest output.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import sys
import tempfile
import time
import warnings

import numpy as np

from flexmech.control.digital import SamplingWarning
from flexmech.experiments.fourbar_config import run_from_config
from flexmech.io.config import load_config
from flexmech.io.provenance import provenance
from flexmech.io.results import output_folder
from flexmech.simulation.invariants import energy_balance, loop_closure_residuals


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--revolutions", type=float, default=1000.0)
    parser.add_argument("--json", action="store_true", help="only the JSON document")
    args = parser.parse_args(argv)
    speed = 2.4166
    duration = round(args.revolutions * 2 * math.pi / speed / 0.005) * 0.005
    config = load_config(preset="cho1995-fourbar", overrides=[
        'simulation.plant="design"', f"drive.crank_speed={speed}",
        f"simulation.duration={duration}"])
    started = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SamplingWarning)   # the thesis' 200 Hz, noted in docs
        result = run_from_config(config, controller="noc-lqg")
    simulated = time.perf_counter() - started
    model = result.design
    begin = time.perf_counter()
    residual = loop_closure_residuals(model, result.states)
    balance = energy_balance(model, result.states, result.torque, every=100)
    checks = time.perf_counter() - begin
    energy = balance.kinetic + balance.strain
    scale = max(np.max(np.abs(balance.work)), np.max(energy))
    begin = time.perf_counter()
    with tempfile.TemporaryDirectory() as folder:
        from flexmech.cli.simulate import SUMMARY_KEYS, _write_loop

        metrics = result.metrics
        summary = {key: metrics.get(key) for key in SUMMARY_KEYS}
        summary.update({k: v for k, v in metrics.items() if k not in summary})
        summary.update(preset=config["preset"], reference=config["simulation"]["reference"],
                       provenance=provenance(config, ["bench/soak.py"]))
        with output_folder(os.path.join(folder, "out")) as out:
            names = _write_loop(out, result, summary)
        sizes = {name: os.path.getsize(os.path.join(folder, "out", name)) for name in names}
    written = time.perf_counter() - begin
    turns = (result.states[-1, 0] - result.states[0, 0]) / (2 * math.pi)
    report = {
        "machine": {"python": platform.python_version(), "cpus": os.cpu_count(),
                    "load_average": os.getloadavg()},
        "run": {"controller": "noc-lqg", "plant": "design (undamped)",
                "crank_speed_rad_s": speed, "simulated_s": float(result.time[-1]),
                "samples": int(result.time.size), "crank_revolutions": float(turns),
                "rms_speed_error_rad_s": metrics["rms_speed_error_rad_s"],
                "saturated_fraction": metrics["saturated_fraction"]},
        "loop_closure_residual_max_m": float(np.max(residual)),
        "energy": {"work_J": float(balance.work[-1]), "kinetic_end_J": float(balance.kinetic[-1]),
                   "strain_end_J": float(balance.strain[-1]),
                   "balance_error_max_J": float(np.max(np.abs(balance.error))),
                   "balance_error_end_J": float(balance.error[-1]),
                   "balance_error_max_relative": float(np.max(np.abs(balance.error)) / scale),
                   "evaluated_rows": int(balance.index.size)},
        "peak_rss_MiB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "output_bytes": sizes, "output_total_MiB": sum(sizes.values()) / 2**20,
        "wall_s": {"simulate": simulated, "loop_wall": metrics["wall_time_s"],
                   "invariants": checks, "write": written},
        "realtime_factor": metrics["realtime_factor"],
    }
    if not args.json:
        print(f"{turns:.1f} crank revolutions, {result.time[-1]:.0f} s simulated in "
              f"{simulated:.0f} s (loop {metrics['wall_time_s']:.0f} s, realtime factor "
              f"{metrics['realtime_factor']:.2f})")
        print(f"loop-closure residual, max over {result.time.size} samples: "
              f"{report['loop_closure_residual_max_m']:.2e} m")
        print(f"energy: work {balance.work[-1]:.6g} J; balance error max "
              f"{report['energy']['balance_error_max_J']:.3e} J "
              f"({report['energy']['balance_error_max_relative']:.2e} of the work/energy)")
        print(f"peak RSS {report['peak_rss_MiB']:.0f} MiB; output "
              f"{report['output_total_MiB']:.1f} MiB written in {written:.1f} s")
    print(json.dumps(report, indent=2))
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
