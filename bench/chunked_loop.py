"""The cost of driving the compiled NOC-LQG loop in chunks (interruptible) against one call.

The same run (NOC-LQG on the preset, design plant, ``--duration`` s) with the loop in chunks of
~``CHUNK_WALL_TIME`` (the default) and with the chunks allowed to grow without bound (1, 8, 64,
... samples: a handful of calls, as good as one), interleaved, ``--repeats`` times each; the
loop's own wall time (``metrics["wall_time_s"]``, compilation excluded by a warm-up run).
The results must be identical (checked here on the torque and states).

Run: ``python bench/chunked_loop.py [--duration 60] [--repeats 5]``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import warnings

import numpy as np

from flexmech.control.digital import SamplingWarning
from flexmech.experiments.fourbar_config import run_from_config
from flexmech.io.config import load_config
from flexmech.simulation import compiled_loop


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    config = load_config(preset="cho1995-fourbar", overrides=[
        'simulation.plant="design"', f"simulation.duration={args.duration}"])
    default = compiled_loop.CHUNK_WALL_TIME

    def run(chunk_wall_time):
        compiled_loop.CHUNK_WALL_TIME = chunk_wall_time
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", SamplingWarning)
                return run_from_config(config, controller="noc-lqg")
        finally:
            compiled_loop.CHUNK_WALL_TIME = default

    run(default)                                  # compiles (or loads) the kernels
    times = {"chunked": [], "one_call": []}
    reference = None
    for _ in range(args.repeats):
        for name, wall in (("chunked", default), ("one_call", 1e9)):
            result = run(wall)
            times[name].append(result.metrics["wall_time_s"])
            if reference is None:
                reference = result
            assert np.array_equal(result.torque, reference.torque)
            assert np.array_equal(result.states, reference.states)
    medians = {name: statistics.median(values) for name, values in times.items()}
    report = {"duration_s": args.duration, "chunk_wall_time_s": default,
              "load_average": os.getloadavg(), "loop_wall_s": times, "median_s": medians,
              "overhead": medians["chunked"] / medians["one_call"] - 1.0,
              "identical_results": True}
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
