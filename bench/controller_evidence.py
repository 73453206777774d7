"""Controllers on plants they were not designed on: the long runs behind the closing numbers.

Every run designs the NOC-LQG (or tunes the PID) on the preset's 5-node design model and
simulates another plant: the design model itself (the consistency check), the default
``[plant]`` truth model (17 nodes a link, chord shortening, 0.5 % modal damping), Exudyn's
ANCF four-bar, and the 5-node plant with mass per length and EI off by +-10 %. Each row gives
the speed error RMS and maximum after 1 s, the midspan curvature RMS, its vibration part
(:func:`flexmech.experiments.fourbar_loop.vibration_metrics`), the saturated fraction, or the
reason the run failed.

Run: ``python bench/controller_evidence.py [--cases pid60 noc10 errors10] [--json]``
(pid60: the PID over 60 s at three speeds on three plants; noc10: NOC-LQG and PID over 10 s on
the truth and Exudyn plants; errors10: both over 10 s on the four +-10 % plants). About
15-30 minutes on a 2-core machine; the Exudyn runs take most of it.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings

from flexmech.control.digital import SamplingWarning
from flexmech.errors import SimulationError
from flexmech.experiments.fourbar_config import run_from_config
from flexmech.experiments.fourbar_loop import vibration_metrics
from flexmech.io.config import load_config

DESIGN = ('simulation.plant="design"',)
TRUTH: tuple[str, ...] = ()
EXUDYN = ('simulation.plant="exudyn-ancf"',)
FIVE = ("plant.coupler.nodes=5", "plant.rocker.nodes=5", "plant.mechanism.chord_shortening=false")
ERRORS = {f"5 nodes, mass {m:+.0%}, EI {e:+.0%}": (*FIVE, f"plant.error.mass_per_length={m}",
                                                   f"plant.error.flexural_rigidity={e}")
          for m in (0.1, -0.1) for e in (0.1, -0.1)}
KEYS = ("rms_speed_error_rad_s", "max_abs_speed_error_after_settling_rad_s",
        "rms_curvature_coupler_mid", "rms_curvature_rocker_mid", "saturated_fraction",
        "wall_time_s")


def run(plant: str, overrides: tuple[str, ...], controller: str, speed: float,
        duration: float) -> dict:
    config = load_config(preset="cho1995-fourbar", overrides=[
        *overrides, f"drive.crank_speed={speed}", f"simulation.duration={duration}"])
    row = {"plant": plant, "controller": controller, "crank_speed_rad_s": speed,
           "duration_s": duration}
    start = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SamplingWarning)
            result = run_from_config(config, controller=controller)
    except SimulationError as error:
        return {**row, "stable": False, "reason": str(error),
                "elapsed_s": time.perf_counter() - start}
    metrics = result.metrics
    vibration = vibration_metrics(result, result.plant or result.design, settling_time=1.0)
    return {**row, "stable": True, **{k: metrics[k] for k in KEYS}, **vibration,
            "elapsed_s": time.perf_counter() - start}


def cases(name: str):
    if name == "pid60":
        for plant, overrides in (("design", DESIGN), ("truth", TRUTH), ("exudyn", EXUDYN)):
            for speed in (1.45, 2.4166, 3.38):
                yield plant, overrides, "pid", speed, 60.0
    elif name == "noc10":
        for plant, overrides in (("design", DESIGN), ("truth", TRUTH), ("exudyn", EXUDYN)):
            for controller in ("noc-lqg", "pid"):
                yield plant, overrides, controller, 2.4166, 10.0
    elif name == "errors10":
        for plant, overrides in ERRORS.items():
            for controller in ("noc-lqg", "pid"):
                yield plant, overrides, controller, 2.4166, 10.0
    else:
        raise SystemExit(f"unknown case {name!r}: pid60, noc10 or errors10")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", nargs="*", default=["noc10", "errors10", "pid60"])
    parser.add_argument("--json", action="store_true", help="print only the JSON rows")
    args = parser.parse_args(argv)
    rows = []
    for name in args.cases:
        for case in cases(name):
            row = run(*case)
            rows.append({"case": name, **row})
            if not args.json:
                if row["stable"]:
                    print(f"{name:8s} {row['plant']:26s} {row['controller']:7s} "
                          f"{row['crank_speed_rad_s']:6.4g} rad/s {row['duration_s']:4.0f} s: "
                          f"speed {row['rms_speed_error_rad_s']:.4f}/"
                          f"{row['max_abs_speed_error_after_settling_rad_s']:.3f} rad/s, midspan "
                          f"{row['rms_curvature_coupler_mid']:.5f}/"
                          f"{row['rms_curvature_rocker_mid']:.5f}, vibration "
                          f"{row['rms_vibration_coupler_mid']:.5f}/"
                          f"{row['rms_vibration_rocker_mid']:.5f} 1/m, saturated "
                          f"{100 * row['saturated_fraction']:.2f} %", flush=True)
                else:
                    print(f"{name:8s} {row['plant']:26s} {row['controller']:7s} FAILED: "
                          f"{row['reason']}", flush=True)
    print(json.dumps(rows, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
