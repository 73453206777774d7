"""Sampled-data loop: ZOH exactness, sensors, failure messages, the rotating-beam LQG study."""

import numpy as np
import pytest
from scipy.linalg import expm

from flexmech.errors import SimulationError
from flexmech.simulation.sampled_data import simulate_sampled
from flexmech.simulation.sensors import encoder_resolution, linear_sensor


class StaticGain:
    def __init__(self, K):
        self.K = np.atleast_2d(K)

    def reset(self, x0):
        return None

    def step(self, t, y, state):
        return -self.K @ y, state, y


A = np.array([[0.0, 1.0], [-4.0, -0.4]])
B = np.array([[0.0], [1.0]])


def test_zoh_loop_equals_exact_discrete_recursion():
    # Reference: x_{k+1} = e^{AT} x_k + int_0^T e^{As} ds B u_k (Van Loan block exponential).
    T, K = 0.05, np.array([[1.5, 0.3]])
    sensors = [linear_sensor("x1", [1, 0]), linear_sensor("x2", [0, 1])]
    result = simulate_sampled(lambda t, x, u, p: A @ x + B @ u, np.array([1.0, 0.0]),
                              StaticGain(K), sensors, sample_time=T, duration=1.0,
                              rtol=1e-11, atol=1e-13)
    block = expm(np.block([[A, B], [np.zeros((1, 3))]]) * T)
    Aq, Bq = block[:2, :2], block[:2, 2:]
    x = np.array([1.0, 0.0])
    for k in range(20):
        np.testing.assert_allclose(result.states[k], x, atol=1e-9)
        x = Aq @ x + Bq @ (-K @ x)
    assert result.rhs_evaluations > 0 and result.realtime_factor > 0


def test_sensor_noise_is_seeded_and_quantized():
    res = encoder_resolution(1024)
    sensors = [linear_sensor("angle", [1, 0], resolution=res),
               linear_sensor("rate", [0, 1], noise_std=0.1, offset=0.5, gain_error=0.01)]
    run = lambda seed: simulate_sampled(lambda t, x, u, p: A @ x + B @ u, np.array([0.3, 0.0]),
                                        StaticGain([[0.0, 0.0]]), sensors, sample_time=0.01,
                                        duration=0.2, seed=seed)
    a, b, c = run(3), run(3), run(4)
    np.testing.assert_array_equal(a.measurements, b.measurements)
    assert not np.array_equal(a.measurements[:, 1], c.measurements[:, 1])
    np.testing.assert_allclose(a.measurements[:, 0] / res, np.round(a.measurements[:, 0] / res))
    # mean of (0 + 0.5 + noise) * 1.01 over the first samples ~ 0.505
    assert abs(np.mean(a.measurements[:, 1] - 1.01 * a.states[:-1, 1]) - 0.505) < 0.1


def test_divergence_and_saturation_are_named():
    unstable = np.array([[0.0, 1.0], [4.0, 0.0]])
    with pytest.raises(SimulationError, match=r"state \d diverged at t = \d+\.\d+ s"):
        simulate_sampled(lambda t, x, u, p: unstable @ x, np.array([1.0, 0.0]),
                         StaticGain([[0.0, 0.0]]), [linear_sensor("x", [1, 0]),
                                                    linear_sensor("v", [0, 1])],
                         sample_time=0.1, duration=20.0, state_limit=1e3)
    with pytest.raises(SimulationError, match="saturated at every one of the 10 samples"):
        simulate_sampled(lambda t, x, u, p: A @ x + B @ u, np.array([10.0, 0.0]),
                         StaticGain([[5.0, 0.0]]), [linear_sensor("x", [1, 0]),
                                                    linear_sensor("v", [0, 1])],
                         sample_time=0.01, duration=0.1, input_limit=0.1)


def test_rotating_beam_with_hub_angle_and_root_gauge():
    # Sec. 7.4.2 claim: one strain gauge + hub angle make the spline model observable and
    # controllable, and the LQG loop tracks the hub move while damping the tip vibration.
    from flexmech.studies.ch7_rotating_beam import MOVE_ANGLE, reduced_measurement_run

    summary = reduced_measurement_run().summary
    assert summary["observable"] and summary["controllable"]
    assert abs(summary["final_hub_error_rad"]) < 0.01 * MOVE_ANGLE
    assert summary["hub_tracking_rms_error_rad"] < 0.02 * MOVE_ANGLE
    assert summary["tip_decay_time_to_5_percent_s"] < 1.0
