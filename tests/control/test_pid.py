"""Ziegler-Nichols PID on the crank (Sec. 7.5.2).

References: the ultimate cycle of a sampled integrator in closed form (characteristic
polynomials derived in flexmech/control/pid.py: tachometer ``z - 1 + K T / I``, finite
difference ``z^2 + (c - 1) z + c`` with ``c = K T / (2 I)``); an independent time-domain
simulation of the proportional loop with scipy.signal.lfilter for the filtered case; the ZN
table (Ziegler and Nichols 1942; Astrom and Hagglund 1995, Table 4.1); scipy.signal.lfilter for
the per-sample Butterworth recursion.
"""

import math

import numpy as np
import pytest
import scipy.signal

from flexmech.control.pid import (
    CrankPID,
    PIDGains,
    UltimateCycle,
    butterworth,
    tune_crank_pid,
    ultimate_cycle,
    ziegler_nichols,
)
from flexmech.errors import ConfigError, SimulationError

INERTIA, T = 0.0072456, 0.005   # Table 7.1 crank's minimum rigid inertia [kg m^2], 200 Hz


@pytest.mark.parametrize("source, period_in_samples", [("tachometer", 2), ("finite-difference", 4)])
def test_ultimate_cycle_closed_forms(source, period_in_samples):
    # Tachometer: root z = 1 - K T / I reaches -1 at K = 2 I / T (period 2 T). Finite difference:
    # the complex pair of z^2 + (c - 1) z + c has |z|^2 = c = 1 at K = 2 I / T, z = +-j (4 T).
    cycle = ultimate_cycle(INERTIA, T, source)
    assert cycle.gain == pytest.approx(2 * INERTIA / T, rel=1e-9)   # root-finding tolerance
    assert cycle.period == pytest.approx(period_in_samples * T, rel=1e-9)


def _p_loop_amplitude_ratio(gain, inertia, T, b, a, steps=400):
    """Late/early amplitude of the sampled rigid speed loop under P control, simulated with a
    finite-difference rate and scipy's lfilter recursion (independent of the frequency response)."""
    angle, rate, prev = 0.0, 0.01, 0.0
    zi = scipy.signal.lfilter_zi(b, a) * 0.0
    history = []
    for _ in range(steps):
        measured = (angle - prev) / T
        filtered, zi = scipy.signal.lfilter(b, a, [measured], zi=zi)
        u = -gain * filtered[0]
        prev = angle
        angle += rate * T + 0.5 * u / inertia * T * T      # exact ZOH for I w' = u
        rate += u / inertia * T
        history.append(rate)
    history = np.abs(np.array(history))
    return history[-100:].max() / history[100:200].max()


def test_ultimate_gain_with_butterworth_separates_decay_from_growth():
    b, a = butterworth(20.0, T)
    cycle = ultimate_cycle(INERTIA, T, "finite-difference", (b, a))
    # The filter's phase lag lowers the ultimate gain well below the unfiltered 2 I / T.
    assert cycle.gain < 0.5 * 2 * INERTIA / T
    assert _p_loop_amplitude_ratio(0.95 * cycle.gain, INERTIA, T, b, a) < 0.9
    assert _p_loop_amplitude_ratio(1.05 * cycle.gain, INERTIA, T, b, a) > 1.1


def test_ziegler_nichols_table():
    gains = ziegler_nichols(UltimateCycle(gain=2.0, period=0.1))
    assert (gains.Kp, gains.Ki, gains.Kd) == pytest.approx((1.2, 1.2 / 0.05, 1.2 * 0.0125))


def test_per_sample_butterworth_matches_lfilter():
    gains = PIDGains(Kp=0.0, Ki=0.0, Kd=0.0)
    ba = butterworth(15.0, T)
    pid = CrankPID(gains, lambda t: (0.0, 0.0, 0.0), T, rate_channel=1, filter_ba=ba)
    rates = np.random.default_rng(3).standard_normal(80)
    state = pid.reset(np.zeros(2))
    filtered = []
    for k, w in enumerate(rates):
        _, state, estimate = pid.step(k * T, np.array([0.0, w]), state)
        filtered.append(estimate[2])
    assert np.max(np.abs(np.array(filtered) - scipy.signal.lfilter(*ba, rates))) < 1e-12


def test_pid_law_on_speed_with_encoder_integral():
    gains = PIDGains(Kp=2.0, Ki=3.0, Kd=0.5)
    reference = lambda t: (1.0 + 2.0 * t, 2.0, 0.0)  # noqa: E731
    pid = CrankPID(gains, reference, T, rate_channel=1)
    state = pid.reset(np.zeros(2))
    u0, state, _ = pid.step(0.0, np.array([0.9, 1.5]), state)
    assert u0[0] == pytest.approx(2.0 * 0.5 + 3.0 * 0.1)              # no derivative yet
    u1, state, _ = pid.step(T, np.array([0.9 + 1.5 * T, 1.7]), state)
    e_w, e_theta = 2.0 - 1.7, 1.0 + 2.0 * T - (0.9 + 1.5 * T)
    assert u1[0] == pytest.approx(2.0 * e_w + 3.0 * e_theta + 0.5 * (e_w - 0.5) / T)


def test_finite_difference_rate_from_the_encoder():
    pid = CrankPID(PIDGains(1.0, 0.0, 0.0), lambda t: (0.0, 0.0, 0.0), T, initial_angle=0.2)
    state = pid.reset(np.zeros(1))
    _, state, est = pid.step(0.0, np.array([0.21]), state)
    assert est[1] == pytest.approx(0.01 / T)


def test_tuning_and_errors():
    gains, ba = tune_crank_pid(INERTIA, T)
    assert ba is None and gains.Kp == pytest.approx(0.6 * 2 * INERTIA / T)
    with pytest.raises(ConfigError, match="pid_filter_cutoff_hz.*Nyquist"):
        butterworth(150.0, T)
    with pytest.raises(ConfigError, match="crank_rate"):
        tune_crank_pid(INERTIA, T, rate_source="radar")
    assert math.isfinite(tune_crank_pid(INERTIA, T, filter_cutoff_hz=20.0)[0].Kd)


def test_zn_on_the_smallest_inertia_holds_the_rigid_crank_and_the_mean_does_not():
    # The rigid four-bar of Table 7.1 (its inertia varies 25-fold over a turn), sampled at
    # 200 Hz with a 4096-count encoder and a finite-difference rate. Tuned on the smallest
    # inertia the loop keeps the ultimate-cycle margin everywhere; tuned on the mean it exceeds
    # the ultimate gain 2 I_min / T where the inertia is smallest (0.6 * 2 I_mean / T > 2 I_min / T).
    from flexmech.io.config import load_config
    from flexmech.mechanisms.fourbar.geometry import from_config
    from flexmech.mechanisms.fourbar.rigid import RigidFourBar
    from flexmech.simulation.sampled_data import simulate_sampled
    from flexmech.simulation.sensors import encoder_resolution, linear_sensor
    from flexmech.simulation.trajectories import CrankSpeedReference

    rigid = RigidFourBar.from_fourbar(from_config(load_config(preset="cho1995-fourbar")))
    inertia = np.array([rigid.inertia_terms(a)[0] for a in np.linspace(0, 2 * np.pi, 721)])
    assert inertia.max() / inertia.min() > 20
    assert 0.6 * 2 * inertia.mean() / T > 2 * inertia.min() / T
    sensors = [linear_sensor("crank_angle", [1.0, 0.0], resolution=encoder_resolution(4096))]
    reference = CrankSpeedReference(2.4166)
    errors = {}
    for name, value in (("min", inertia.min()), ("mean", inertia.mean())):
        gains, _ = tune_crank_pid(float(value), T)
        pid = CrankPID(gains, reference, T)
        try:
            run = simulate_sampled(lambda t, x, u, p: rigid.dynamics(t, x, float(u[0])),
                                   np.zeros(2), pid, sensors, sample_time=T,
                                   duration=2.0, method="RK45", rtol=1e-6, atol=1e-9,
                                   state_limit=1e4)
            after = run.time[:-1] >= 0.8
            errors[name] = float(np.sqrt(np.mean((run.states[:-1, 1][after] - 2.4166) ** 2)))
        except SimulationError:      # divergence is the expected outcome for "mean"
            errors[name] = math.inf
    # The finite difference of a 4096-count encoder at 200 Hz has a rate quantum of
    # 2 pi / 4096 / T = 0.31 rad/s, which the high-gain ZN loop feeds back: 20 % RMS of the set
    # speed is a stability bound here, not a performance target (measured: 11 %).
    assert errors["min"] < 0.2 * 2.4166
    assert errors["mean"] > 10 * errors["min"]
