"""The invariants of bench/soak.py on short runs (src/flexmech/simulation/invariants.py).

Reference: the work-energy theorem. The preset's design model is undamped and the crank torque
is its only working force, so the kinetic + strain energy must change by the torque's work;
with the plant integrated by DOPRI5 at rtol 1e-10 the balance closes to the integration error
(measured ~1e-9 of the work: bound 1e-6). Loop closure: the ERLS kinematics close the loop
exactly, so the constraints are rounding (1e-15 m on 0.1-0.3 m links: bound 1e-13 m)."""

import numpy as np
import pytest

from flexmech.control.pid import CrankPID, PIDGains
from flexmech.io.config import load_config
from flexmech.mechanisms.fourbar.compiled import compile_model
from flexmech.mechanisms.fourbar.dynamics import FourBarModel
from flexmech.mechanisms.fourbar.geometry import from_config
from flexmech.simulation.compiled_loop import simulate_fourbar_sampled
from flexmech.simulation.invariants import energy_balance, loop_closure_residuals
from flexmech.simulation.sensors import linear_sensor


def _run(gains, x0_curvature=0.0, duration=0.5):
    model = FourBarModel(from_config(load_config(preset="cho1995-fourbar")))
    r = model.num_dof
    sensors = [linear_sensor("crank_angle", np.eye(2 * r)[0]),
               linear_sensor("crank_rate", np.eye(2 * r)[r])]
    pid = CrankPID(PIDGains(*gains), lambda t: (2.0 * t, 2.0, 0.0), 0.005, angle_channel=0,
                   rate_channel=1)
    x0 = np.zeros(2 * r)
    x0[1:r] = x0_curvature
    run = simulate_fourbar_sampled(compile_model(model), x0, pid, sensors, sample_time=0.005,
                                   duration=duration, rtol=1e-10, atol=1e-13)
    return model, run


def test_the_torque_work_is_the_change_of_kinetic_and_strain_energy():
    model, run = _run((0.3, 2.0, 0.0))
    balance = energy_balance(model, run.states, run.inputs[:, 0], every=5)
    assert balance.work[-1] > 0.01                     # the spin-up does real work [J]
    assert np.max(np.abs(balance.error)) <= 1e-6 * np.max(np.abs(balance.work))
    # The bookkeeping matters: the torque of the next sample instead misses by far more.
    shifted = energy_balance(model, run.states, np.append(run.inputs[1:, 0], 0.0), every=5)
    assert np.max(np.abs(shifted.error)) > 1e3 * np.max(np.abs(balance.error))
    assert np.max(loop_closure_residuals(model, run.states)) < 1e-13


def test_without_torque_the_energy_of_a_vibrating_mechanism_is_conserved():
    model, run = _run((0.0, 0.0, 0.0), x0_curvature=0.01, duration=0.2)
    balance = energy_balance(model, run.states, run.inputs[:, 0])
    energy = balance.kinetic + balance.strain
    assert np.all(balance.work == 0.0) and energy[0] > 0
    assert np.max(np.abs(energy - energy[0])) <= 1e-7 * energy[0]
    assert np.ptp(balance.kinetic) > 0.1 * energy[0]  # energy moves between T and V


def test_a_damped_model_is_refused():
    config = load_config(preset="cho1995-fourbar", overrides=["coupler.damping=0.01"])
    model = FourBarModel(from_config(config))
    with pytest.raises(ValueError, match="the model is damped"):
        energy_balance(model, np.zeros((2, 2 * model.num_dof)), np.zeros(1))
