"""Evidence run (not a test): the preset's NOC-LQG or today's PID on the Exudyn four-bar.

Usage::

    PYTHONPATH=src python tests/plants/evidence_noc_lqg.py DURATION [noc-lqg|pid] [ELEMENTS]
        [TIME_STEP] [SPECTRAL_RADIUS] [config overrides ...]

e.g. ``... 10 noc-lqg 16 5e-4 0.9 coupler.damping=0.0216 rocker.damping=0.0216``. Prints one
JSON line (RMS speed error and midspan curvatures after 1 s (runs under 2 s: over the
second half), wall time, or the error that
stopped the run) and saves the histories to ``/tmp/exu/run_*.npz``.
"""

import json
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from fourbar_setup import setup  # noqa: E402

from flexmech.errors import SimulationError  # noqa: E402
from flexmech.mechanisms.fourbar.geometry import from_config  # noqa: E402
from flexmech.plants.exudyn_ancf import AncfOptions, ExudynFourBar  # noqa: E402
from flexmech.simulation.plant_loop import run_with_plant  # noqa: E402


def rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.asarray(values) ** 2)))


def main(argv: list[str]) -> None:
    duration = float(argv[0])
    controller = argv[1] if len(argv) > 1 else "noc-lqg"
    elements = int(argv[2]) if len(argv) > 2 else 16
    step = float(argv[3]) if len(argv) > 3 else 5e-4
    rho = float(argv[4]) if len(argv) > 4 else 0.9
    overrides = tuple(argv[5:])
    config, model, reference, digital, sensors, record = setup(overrides, controller=controller)
    plant = ExudynFourBar(from_config(config), initial_angle=config["drive"]["initial_angle"],
                          options=AncfOptions(elements=elements, time_step=step,
                                              spectral_radius=rho))
    sim = config["simulation"]
    if controller == "noc-lqg":      # compile (or load) the compiled step outside the timing
        digital.step(0.0, np.zeros(len(sensors)))
    case = dict(controller=controller, duration=duration, elements=elements, time_step=step,
                spectral_radius=rho, overrides=overrides)
    try:
        res = run_with_plant(plant, digital, sensors, reference,
                             sample_time=sim["sample_time"], duration=duration,
                             torque_limit=sim["torque_limit"], seed=sim["seed"],
                             record_abscissae=record)
    except SimulationError as error:
        print(json.dumps({**case, "error": str(error)}))
        return
    after = res.time >= min(1.0, 0.5 * duration)       # after 1 s (short runs: 2nd half)
    case.update(wall_time_s=res.wall_time_s, wall_per_simulated_s=res.wall_time_s / duration,
                rms_speed_error=rms(res.speed_error[after]),
                rms_coupler_mid=rms(res.midspan_curvature["coupler"][after]),
                rms_rocker_mid=rms(res.midspan_curvature["rocker"][after]),
                max_abs_speed_error_after=float(np.max(np.abs(res.speed_error[after]))),
                saturated_fraction=res.saturated_fraction)
    print(json.dumps(case))
    os.makedirs("/tmp/exu", exist_ok=True)
    np.savez(f"/tmp/exu/run_{controller}_{duration}_{elements}_{step}_{rho}_{len(overrides)}.npz",
             time=res.time, rate=res.rate, angle=res.angle, torque=res.torque,
             cm=res.midspan_curvature["coupler"], rm=res.midspan_curvature["rocker"])


if __name__ == "__main__":
    main(sys.argv[1:])
