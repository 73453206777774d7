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


def _noc_lqg_setup(options=None):
    """3-node links (fast design), encoder + tachometer + two midspan gauges with noise, offset
    and gain error: every branch of the sensor model and the noise order are exercised."""
    import math
    import warnings

    from flexmech.control.digital import SamplingWarning
    from flexmech.control.noc_lqg import NocLqgOptions, design_noc_lqg
    from flexmech.experiments.fourbar_loop import curvature_row
    from flexmech.simulation.trajectories import CrankSpeedReference

    config = load_config(preset="cho1995-fourbar", overrides=["coupler.nodes=3", "rocker.nodes=3"])
    model = FourBarModel(from_config(config))
    n = 2 * model.num_dof
    quantum = 2 * math.pi / 4096
    sensors = [linear_sensor("crank_angle", np.eye(n)[0], resolution=quantum),
               linear_sensor("crank_rate", np.eye(n)[model.num_dof], noise_std=0.01),
               linear_sensor("coupler", curvature_row(model, "coupler", 1), noise_std=2e-4,
                             offset=1e-4, gain_error=0.01),
               linear_sensor("rocker", curvature_row(model, "rocker", 1), noise_std=2e-4)]
    C = np.array([s.row for s in sensors])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SamplingWarning)
        controller = design_noc_lqg(model, CrankSpeedReference(2.4166, "spin-up", 0.4), C,
                                    np.array([quantum / math.sqrt(12), 0.01, 2e-4, 2e-4]),
                                    sample_time=0.005,
                                    options=options or NocLqgOptions(schedule_points=12),
                                    input_limit=0.4)
    x0 = np.zeros(n)
    return model, sensors, controller, x0


@pytest.mark.parametrize("estimator, predictor", [("nonlinear", "rk4"), ("nonlinear", "etdrk4"),
                                                  ("linear", "rk4")])
def test_compiled_noc_lqg_loop_matches_the_python_controller(estimator, predictor):
    """The whole loop compiled against the same compiled plant driven by the plain Python
    controller (:class:`NocLqgController`) in the reference loop, same seed: the same noise
    samples, quantization and saturation, and the same integrator, so they differ only by the
    controllers' round-off (~1e-13) carried through the loop over 0.5 s: 1e-8 of each state's peak."""
    from flexmech.control.compiled_noc_lqg import compile_controller
    from flexmech.control.noc_lqg import NocLqgOptions
    from flexmech.simulation.compiled_loop import simulate_noc_lqg_compiled

    options = NocLqgOptions(schedule_points=12, estimator=estimator, predictor=predictor)
    model, sensors, controller, x0 = _noc_lqg_setup(options)
    plant = compile_model(model)
    common = dict(sample_time=0.005, duration=0.5, input_limit=0.4, rtol=1e-8, atol=1e-11, seed=3)
    plain = simulate_fourbar_sampled(plant, x0, controller, sensors, **common)
    fast = simulate_noc_lqg_compiled(plant, x0, compile_controller(controller, plant), sensors,
                                     **common)
    np.testing.assert_array_equal(fast.measurements[0], plain.measurements[0])
    scale = np.max(np.abs(plain.states), axis=0)
    assert np.all(np.abs(fast.states - plain.states) <= 1e-8 * scale + 1e-13)
    assert np.all(np.abs(fast.estimates - plain.estimates) <= 1e-8 * scale + 1e-13)
    np.testing.assert_allclose(fast.measurements, plain.measurements, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(fast.inputs, plain.inputs, rtol=1e-8, atol=1e-12)
    # The 0.4 N m limit clips the spin-up torque: the predictor sees the clipped torque in both.
    assert fast.saturated_fraction == plain.saturated_fraction > 0


def test_the_compiled_controller_runs_on_its_own_model_not_the_simulated_plant():
    """A plant heavier than the controller's design model (coupler joint mass 0.0613 ->
    0.1 kg): the plain controller evaluates its NOC filter and predictor on its own model, and
    so must the compiled one. Reference and tolerance as in the test above."""
    from flexmech.control.compiled_noc_lqg import compile_controller
    from flexmech.simulation.compiled_loop import simulate_noc_lqg_compiled

    model, sensors, controller, x0 = _noc_lqg_setup()
    heavier = load_config(preset="cho1995-fourbar", overrides=[
        "coupler.nodes=3", "rocker.nodes=3", "coupler.distal_mass=0.1"])
    plant = compile_model(FourBarModel(from_config(heavier)))
    common = dict(sample_time=0.005, duration=0.3, input_limit=0.4, rtol=1e-8, atol=1e-11, seed=3)
    plain = simulate_fourbar_sampled(plant, x0, controller, sensors, **common)
    fast = simulate_noc_lqg_compiled(plant, x0, compile_controller(controller), sensors, **common)
    scale = np.max(np.abs(plain.states), axis=0)
    assert np.all(np.abs(fast.states - plain.states) <= 1e-8 * scale + 1e-13)
    np.testing.assert_allclose(fast.inputs, plain.inputs, rtol=1e-8, atol=1e-12)


def test_compiled_noc_lqg_loop_refuses_and_reports():
    from flexmech.control.compiled_noc_lqg import compile_controller
    from flexmech.errors import ConfigError
    from flexmech.simulation.compiled_loop import simulate_noc_lqg_compiled
    from flexmech.simulation.sensors import Sensor

    model, sensors, controller, x0 = _noc_lqg_setup()
    plant = compile_model(model)
    fast = compile_controller(controller, plant)
    with pytest.raises(ConfigError, match="must be linear"):
        simulate_noc_lqg_compiled(plant, x0, fast, [Sensor("odd", lambda x: x[0] ** 2)],
                                  sample_time=0.005, duration=0.1)
    # Compiled code does not check bounds: mismatched shapes must be refused up front.
    with pytest.raises(ConfigError, match="channels the controller's Kalman filter reads"):
        simulate_noc_lqg_compiled(plant, x0, fast, sensors[:2], sample_time=0.005, duration=0.1)
    with pytest.raises(ConfigError, match="x0"):
        simulate_noc_lqg_compiled(plant, x0[:-1], fast, sensors, sample_time=0.005, duration=0.1)
    with pytest.raises(ConfigError, match="controller's sample time"):
        simulate_noc_lqg_compiled(plant, x0, fast, sensors, sample_time=0.002, duration=0.1)
    with pytest.raises(SimulationError, match=r"diverged at t = 0\.\d+ s") as caught:
        simulate_noc_lqg_compiled(plant, x0, fast, sensors, sample_time=0.005, duration=0.3,
                                  elastic_limit=1e-5)
    assert np.max(np.abs(caught.value.state[1:model.num_dof])) > 1e-5


@pytest.mark.parametrize("integrator", ["dopri5", "etdrk4"])
def test_the_compiled_loop_in_chunks_is_bit_identical_to_one_call(integrator):
    """The loop is driven in chunks of samples (so that Ctrl-C is seen); the state carried
    between chunks (plant and estimate, DOPRI5 step, counters) is the whole state, so chunks of
    1 and 7 samples and the adaptive chunks give exactly, to the last bit, the one-call run."""
    from flexmech.control.compiled_noc_lqg import compile_controller
    from flexmech.simulation.compiled_loop import simulate_noc_lqg_compiled

    model, sensors, controller, x0 = _noc_lqg_setup()
    plant = compile_model(model)
    fast = compile_controller(controller, plant)
    common = dict(sample_time=0.005, duration=0.3, input_limit=0.4, rtol=1e-8, atol=1e-11,
                  seed=3, integrator=integrator, substeps=2)
    whole = simulate_noc_lqg_compiled(plant, x0, fast, sensors, chunk_samples=60, **common)
    for chunk in (1, 7, None):
        parts = simulate_noc_lqg_compiled(plant, x0, fast, sensors, chunk_samples=chunk, **common)
        for name in ("time", "states", "measurements", "inputs", "estimates"):
            np.testing.assert_array_equal(getattr(parts, name), getattr(whole, name))
        assert parts.rhs_evaluations == whole.rhs_evaluations
        assert parts.saturated_fraction == whole.saturated_fraction
