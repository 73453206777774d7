"""Study fig7.11 (Sec. 7.5.1) on a short run."""

from __future__ import annotations

import numpy as np
import pytest

from flexmech.io.config import load_config
from flexmech.studies import ch7_open_loop


def test_fig7_11_short_run():
    config = load_config(preset="cho1995-fourbar", overrides=[
        "drive.duration=0.9", "drive.spin_up_time=0.5", "drive.crank_speed=2.4166",
        "coupler.nodes=3", "rocker.nodes=3"])
    data = ch7_open_loop.compute(config)
    s = data.tables["series"]
    # The rigid torque reproduces the desired motion of a rigid linkage; the flexible one
    # follows it closely at this slow speed (the thesis: "behaves like a rigid-body system").
    assert np.max(np.abs(s["crank_rate"] - s["desired_crank_rate"])) < 0.05 * 2.4166
    assert data.summary["max_loop_residual_m"] < 1e-14
    # Type A at theta2 = 0.6827 rad is reached within 0.9 s; crossing time interpolated on
    # the desired angle.
    (t_a,) = data.summary["toggle_times_desired_s"]["A"]
    angle = np.interp(t_a, s["time"], s["desired_crank_angle"])
    assert angle == pytest.approx(data.summary["toggle_crank_angles_rad"]["A"], abs=1e-3)
    fig = ch7_open_loop.plot(data)
    assert fig.axes[0].get_ylabel() == "crank speed [rad/s]"
    assert fig.axes[1].get_ylabel() == "rigid-body torque [N m]"
