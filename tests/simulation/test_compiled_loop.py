"""The compiled sampled-data loop agrees with the plain reference loop (issue 6).

Reference: :func:`flexmech.simulation.sampled_data.simulate_sampled` on the plain NumPy plant
(:meth:`FourBarModel.torque_dynamics`) with SciPy's DOP853 at rtol 1e-11, under the same
PID controller and the same noiseless sensors. Tolerance: both integrate the same equations,
the compiled loop at rtol 1e-10; a deviation of that order grows through the closed loop
over 0.5 s (100 samples) to well below 1e-6 of the state's scale.
"""

from __future__ import annotations

import numpy as np
import pytest

from flexmech.control.pid import CrankPID, PIDGains
from flexmech.errors import SimulationError
from flexmech.io.config import load_config
from flexmech.mechanisms.fourbar.compiled import compile_model
from flexmech.mechanisms.fourbar.dynamics import FourBarModel
from flexmech.mechanisms.fourbar.geometry import from_config
from flexmech.simulation.compiled_loop import simulate_fourbar_sampled
from flexmech.simulation.sampled_data import simulate_sampled
from flexmech.simulation.sensors import linear_sensor


def _setup():
    model = FourBarModel(from_config(load_config(preset="cho1995-fourbar")))
    r = model.num_dof
    angle = np.zeros(2 * r)
    angle[0] = 1.0
    rate = np.zeros(2 * r)
    rate[r] = 1.0
    sensors = [linear_sensor("crank_angle", angle), linear_sensor("crank_rate", rate)]
    reference = lambda t: (2.0 * t, 2.0, 0.0)
    pid = CrankPID(PIDGains(0.3, 2.0, 0.0), reference, 0.005, angle_channel=0, rate_channel=1)
    return model, sensors, pid


def test_compiled_loop_matches_reference_loop():
    model, sensors, pid = _setup()
    x0 = np.zeros(2 * model.num_dof)
    plant = lambda t, x, u, p: model.torque_dynamics(t, x, float(u[0]))
    plain = simulate_sampled(plant, x0, pid, sensors, sample_time=0.005,
                             duration=0.5, input_limit=2.0, method="DOP853", rtol=1e-11,
                             atol=1e-13)
    fast = simulate_fourbar_sampled(compile_model(model), x0, pid, sensors, sample_time=0.005,
                                    duration=0.5, input_limit=2.0, rtol=1e-10, atol=1e-13)
    scale = np.max(np.abs(plain.states), axis=0)
    assert np.all(np.abs(fast.states - plain.states) <= 1e-6 * scale + 1e-12)
    np.testing.assert_allclose(fast.inputs, plain.inputs, rtol=1e-6, atol=1e-9)
    assert fast.rhs_evaluations > 0 and fast.sensor_names == plain.sensor_names


def test_failure_names_the_interval():
    model, sensors, pid = _setup()
    x0 = np.zeros(2 * model.num_dof)
    x0[model.num_dof + 1] = 1e200   # an absurd curvature rate: the integration cannot go on
    with pytest.raises(SimulationError, match=r"integrator failed in \[0\.0000, 0\.0050\] s"):
        simulate_fourbar_sampled(compile_model(model), x0, pid, sensors, sample_time=0.005,
                                 duration=0.1)
