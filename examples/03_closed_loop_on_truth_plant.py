"""NOC-LQG (Fig. 6.1) against PID on a plant the controllers were not designed on.

Both are designed (NOC-LQG) or tuned (PID) on the preset's 5-node design model and run at
200 Hz on the 17-node truth plant of the preset's [plant] table (chord shortening, 0.5 %
modal damping). A short run: 1.5 s, RMS values after 0.5 s. The first run in a fresh cache
compiles the loop's kernels (13-35 CPU-seconds by the machine, once).
"""

import warnings

import numpy as np

import flexmech as fm
from flexmech.control.digital import SamplingWarning

system = fm.FourBarSystem.from_preset("cho1995-fourbar",
                                      overrides={"simulation.settling_time": 0.5})
for controller in ("noc-lqg", "pid"):
    # The preset's 200 Hz (the experiment's rate) is below twice the design model's 143 Hz
    # third modes: flexmech warns before the run; the result records it too.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", SamplingWarning)
        run = fm.simulate(system, controller=controller, plant="flexmech", duration=1.5)
    for warning in {str(w.message) for w in caught}:
        print("note:", warning)
    after = run["time"] >= 0.5
    speed_error = (run["theta2_dot"] - run["theta2_dot_ref"]).where(after, drop=True)
    midspan = run["coupler_curvature"].sel(coupler_node=0.7169 / 2, method="nearest")
    rms = lambda signal: float(np.sqrt((signal**2).mean()))
    print(f"{controller:8s} RMS speed error {rms(speed_error):.4f} rad/s, "
          f"coupler midspan {rms(midspan.where(after, drop=True)):.5f} 1/m, "
          f"max |torque| {float(abs(run['torque']).max()):.3f} N m")
    assert rms(speed_error) < 0.5           # both hold the set speed of 2.4166 rad/s
print("the plant:", run.attrs["plant"][:80], "...")
