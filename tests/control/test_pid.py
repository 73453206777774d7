"""The crank PID (Sec. 7.5.2): the thesis' Ziegler-Nichols and the SIMC default.

References: the ultimate cycle of a sampled integrator in closed form (characteristic
polynomials derived in flexmech/control/pid.py: tachometer ``z - 1 + K T / I``, finite
difference ``z^2 + (c - 1) z + c`` with ``c = K T / (2 I)``); an independent time-domain
simulation of the proportional loop with scipy.signal.lfilter for the filtered case; the ZN
table (Ziegler and Nichols 1942; Astrom and Hagglund 1995, Table 4.1); scipy.signal.lfilter for
the per-sample Butterworth recursion; the SIMC formulas (Skogestad 2003, integrating process) and the
margins of its continuous prototype, recomputed here on a frequency grid; python-control's
``margin`` on the ZOH discretization (``control.c2d``) of the rigid crank for the loop margins;
the closed-form fixed point of back-calculation under a blocked crank; the eigenvalues of the
sampled loop around the flexible design model's linearization (numpy.linalg.eigvals).
"""

import math

import numpy as np
import pytest
import scipy.signal

from flexmech.control.pid import (
    CrankPID,
    PIDGains,
    PIDOptions,
    UltimateCycle,
    butterworth,
    crank_pid,
    effective_delay,
    filter_delay,
    simc,
    tune_crank_pid,
    ultimate_cycle,
    ziegler_nichols,
)
from flexmech.errors import ConfigError, DesignError, SimulationError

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


ZN_UNFILTERED = PIDOptions(rule="ziegler-nichols", filter=False)


def test_tuning_and_errors():
    gains, ba = tune_crank_pid(INERTIA, T, ZN_UNFILTERED)
    assert ba is None and gains.Kp == pytest.approx(0.6 * 2 * INERTIA / T)
    with pytest.raises(ConfigError, match="pid_filter_cutoff_hz.*Nyquist"):
        butterworth(150.0, T)
    with pytest.raises(ConfigError, match="crank_rate"):
        tune_crank_pid(INERTIA, T, rate_source="radar")
    zn_filtered = PIDOptions(rule="ziegler-nichols", filter_order=4, filter_cutoff_hz=20.0)
    assert math.isfinite(tune_crank_pid(INERTIA, T, zn_filtered)[0].Kd)


def test_bad_options_are_reported_together():
    bad = PIDOptions(rule="lqr", inertia="max", closed_loop_time_ratio=-1.0, filter_order=0,
                     filter_cutoff_hz=math.nan, tracking_time_ratio=0.0)
    with pytest.raises(ConfigError) as info:
        tune_crank_pid(INERTIA, T, bad, rate_source="radar")
    text = str(info.value)
    for field in ("controller.pid_rule", "controller.pid_inertia",
                  "controller.pid_closed_loop_time_ratio", "controller.pid_filter_order",
                  "controller.pid_filter_cutoff_hz", "controller.pid_tracking_time_ratio",
                  "sensors.crank_rate"):
        assert f"`{field}`" in text
    assert "must be one of ('simc', 'ziegler-nichols') (got 'lqr')" in text
    with pytest.raises(DesignError, match="inertia_table.*crank_pid.*tracking_time"):
        CrankPID(PIDGains(1.0, 1.0, 0.0), None, T, scheduled=True, tracking_time=-1.0)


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
        gains, _ = tune_crank_pid(float(value), T, ZN_UNFILTERED)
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


def test_simc_rule_for_an_integrating_process():
    # Skogestad (2003), integrating process k' e^{-theta s} / s: Kc = 1 / (k' (tau_c + theta)),
    # tau_I = 4 (tau_c + theta); here k' = 1 / I.
    theta = 0.011
    for ratio in (1.0, 2.0):
        g = simc(INERTIA, theta, closed_loop_time_ratio=ratio)
        horizon = (1 + ratio) * theta
        assert (g.Kp, g.Kp / g.Ki, g.Kd) == pytest.approx((INERTIA / horizon, 4 * horizon, 0.0),
                                                         rel=1e-12)
    with pytest.raises(ConfigError, match="pid_closed_loop_time_ratio.*positive"):
        simc(INERTIA, theta, closed_loop_time_ratio=0.0)


def test_simc_prototype_margins_quoted_in_the_docs():
    # The continuous loop e^{-s} (1 + 1/(8 s)) / (2 s) (theta = 1, tau_c = theta): gain margin
    # 2.96 and phase margin 46.9 deg (Skogestad 2003). Dense grid: 1e-3 is its resolution.
    w = np.geomspace(1e-2, 1e2, 400001)
    L = np.exp(-1j * w) * (1 + 1 / (8j * w)) / (2j * w)
    phase = np.unwrap(np.angle(L))
    wc = w[np.argmin(np.abs(np.abs(L) - 1))]
    w180 = w[np.argmin(np.abs(phase[w > 0.3] + np.pi)) + np.count_nonzero(w <= 0.3)]
    assert math.degrees(np.interp(wc, w, phase)) + 180 == pytest.approx(46.9, abs=0.05)
    assert 1 / np.abs(np.exp(-1j * w180) * (1 + 1 / (8j * w180)) / (2j * w180)) == \
        pytest.approx(2.96, abs=5e-3)


@pytest.mark.parametrize("order", [1, 2, 3, 4])
def test_filter_delay_is_the_zero_frequency_group_delay(order):
    ba = butterworth(43.0, T, order)
    _, samples = scipy.signal.group_delay(ba, w=[1e-6])
    # O(w^2) away from the value at 0: 1e-9 relative at w = 1e-6 rad/sample.
    assert filter_delay(ba, T) == pytest.approx(float(samples[0]) * T, rel=1e-9)
    assert filter_delay(None, T) == 0.0


def test_effective_delay_of_hold_and_difference():
    assert effective_delay(T, "finite-difference") == pytest.approx(T)     # T/2 + T/2
    assert effective_delay(T, "tachometer") == pytest.approx(T / 2)        # hold only


def _rigid_loop_margins_python_control(gains, inertia, ba):
    """Margins of the rate + angle loop from python-control, built from c2d of 1/(I s^2)."""
    import control

    P = control.c2d(control.tf([1.0], [inertia, 0.0, 0.0]), T, "zoh")   # torque -> angle
    z = control.tf([1.0, 0.0], [1.0], T)
    F = control.tf(ba[0], ba[1], T)
    K = gains.Kp * F * (z - 1) / (T * z) + gains.Ki                       # angle -> torque
    gm, pm, _, _ = control.margin(P * K)
    return gm, pm


@pytest.fixture(scope="module")
def preset_pid():
    from flexmech.io.config import load_config
    from flexmech.mechanisms.fourbar.geometry import from_config

    config = load_config(preset="cho1995-fourbar")
    fourbar = from_config(config)
    pid = crank_pid(fourbar, lambda t: (0.0, 0.0, 0.0), T, PIDOptions.from_config(config),
                    torque_limit=config["simulation"]["torque_limit"])
    return fourbar, pid


def test_preset_margins_at_min_and_max_inertia(preset_pid):
    _, pid = preset_pid
    table = pid.inertia_table
    assert table.max() / table.min() > 20                 # Table 7.1's four-bar: 24x
    for inertia in (table.min(), table.max()):
        ours = pid.margins(float(inertia))
        gm, pm = _rigid_loop_margins_python_control(pid.gains_for_inertia(float(inertia)),
                                                    float(inertia), pid.filter_ba)
        # Our grid (20001 log points, linear interpolation) against python-control's exact
        # crossing search: 1e-4 is the grid's resolution.
        assert ours.gain == pytest.approx(gm, rel=1e-4)
        assert ours.phase_deg == pytest.approx(pm, rel=1e-4)
        # The design's robustness: classical bounds of loop shaping, GM >= 2 (6 dB), PM >= 45.
        # (The preset gives 4.4 and 57 deg at both ends: the schedule keeps the shape.)
        assert gm >= 2.0 and pm >= 45.0
    assert pid.margins(float(table.min())).gain == pytest.approx(
        pid.margins(float(table.max())).gain, rel=1e-9)


def test_zn_of_the_thesis_has_a_smaller_margin_than_the_default(preset_pid):
    _, pid = preset_pid
    gains, ba = tune_crank_pid(INERTIA, T, PIDOptions(rule="ziegler-nichols", filter_order=4,
                                                      filter_cutoff_hz=60.0))
    zn = CrankPID(gains, None, T, filter_ba=ba).margins(INERTIA)
    assert zn.gain < pid.margins(INERTIA).gain / 2


def test_back_calculation_fixed_point_on_a_blocked_crank():
    # The encoder stays at 0 while the reference turns at w_r: e_w = w_r, e_theta = w_r t. With
    # Tt the integral obeys z_k = z_k-1 + Ki w_r T - (T / Tt)(v_k-1 - L), so v_k converges
    # geometrically (ratio 1 - T / Tt) to L + Tt Ki w_r; without anti-windup v grows by
    # Ki w_r T a sample.
    w_r, limit = 2.0, 0.5
    gains = PIDGains(Kp=0.3, Ki=4.0, Kd=0.0)
    Tt = 0.04
    reference = lambda t: (w_r * t, w_r, 0.0)  # noqa: E731
    for tracking in (Tt, None):
        pid = CrankPID(gains, reference, T, torque_limit=limit, tracking_time=tracking)
        state = pid.reset(np.zeros(1))
        v = []
        for k in range(400):
            u, state, _ = pid.step(k * T, np.array([0.0]), state)
            v.append(u[0])
        v = np.array(v)
        if tracking is None:
            assert np.diff(v[1:]) == pytest.approx(gains.Ki * w_r * T, rel=1e-9)
        else:
            fixed = limit + Tt * gains.Ki * w_r
            k = np.arange(1, 400)
            # v_k - v* = (v_1 - v*) (1 - T/Tt)^(k-1): closed form to round-off.
            expected = fixed + (v[1] - fixed) * (1 - T / Tt) ** (k - 1)
            assert v[1:] == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_no_saturation_means_the_positional_law():
    gains = PIDGains(Kp=0.3, Ki=4.0, Kd=0.01)
    reference = lambda t: (1.0 + 2.0 * t, 2.0, 0.0)  # noqa: E731
    rng = np.random.default_rng(1)
    angles = 1.0 + 2.0 * T * np.arange(50) + 0.01 * rng.standard_normal(50)
    pid = CrankPID(gains, reference, T, initial_angle=1.0, torque_limit=1e3, tracking_time=0.01)
    state = pid.reset(np.zeros(1))
    previous, previous_error = 1.0, None
    for k, angle in enumerate(angles):
        u, state, _ = pid.step(k * T, np.array([angle]), state)
        e_w = 2.0 - (angle - previous) / T
        d = 0.0 if previous_error is None else (e_w - previous_error) / T
        e_theta = 1.0 + 2.0 * k * T - angle
        assert u[0] == pytest.approx(gains.Kp * e_w + gains.Ki * e_theta + gains.Kd * d,
                                     rel=1e-9, abs=1e-12)
        previous, previous_error = angle, e_w


def test_schedule_and_feedforward_follow_the_rigid_model(preset_pid):
    from flexmech.mechanisms.fourbar.rigid import RigidFourBar

    fourbar, pid = preset_pid
    rigid = RigidFourBar.from_fourbar(fourbar)
    angles = np.random.default_rng(2).uniform(0, 2 * np.pi, 40)
    exact = np.array([rigid.inertia_terms(float(a)) for a in angles])
    table = np.array([pid.rigid_terms(float(a)) for a in angles])
    # Linear interpolation at h = 0.5 deg: error <= h^2 / 8 max |f''|, with |f''| bounded by the
    # table's own second differences (x 2 for safety).
    h = 2 * np.pi / pid.inertia_table.size
    bounds = []
    for column, values in enumerate((pid.inertia_table, pid.half_slope_table)):
        curvature = np.max(np.abs(np.roll(values, -1) - 2 * values + np.roll(values, 1))) / h**2
        bounds.append(h**2 / 8 * curvature * 2)
        assert np.max(np.abs(table[:, column] - exact[:, column])) <= bounds[-1]
    gain_scale = np.array([pid.gain_scale(float(a)) for a in angles])
    assert gain_scale == pytest.approx(table[:, 0] / pid.gains.inertia, rel=1e-12)
    # With zero errors the torque is the rigid inverse dynamics at the measured angle.
    reference = lambda t: (0.3, 2.0, 5.0)  # noqa: E731
    ff = CrankPID(pid.gains, reference, T, initial_angle=0.3 - 2.0 * T,
                  inertia_table=pid.inertia_table, half_slope_table=pid.half_slope_table,
                  scheduled=True, feedforward=True)
    u, _, _ = ff.step(0.0, np.array([0.3]), ff.reset(np.zeros(1)))
    inertia, half_slope = ff.rigid_terms(0.3)
    assert u[0] == pytest.approx(inertia * 5.0 + half_slope * 4.0, rel=1e-12)
    assert abs(inertia * 5.0 + half_slope * 4.0 - rigid.inverse_dynamics(0.3, 2.0, 5.0)) <= \
        5.0 * bounds[0] + 4.0 * bounds[1]                      # the interpolation bounds above


def _frozen_loop_spectral_radius(model, pid, angle):
    """Largest |eigenvalue| of the sampled loop (ZOH plant, encoder difference, rate filter,
    PID at this angle's gains) around the flexible model's linearization at ``angle``."""
    import scipy.linalg

    from flexmech.control.noc_lqg import linear_model

    A, B = linear_model(model, float(angle))
    n = A.shape[0]
    M = scipy.linalg.expm(np.block([[A, B[:, None]], [np.zeros((1, n + 1))]]) * T)
    Ad, Bd = M[:n, :n], M[:n, n]
    Af, Bf, Cf, Df = scipy.signal.tf2ss(*pid.filter_ba)
    nf = Af.shape[0]
    N = n + 1 + nf                                  # plant, previous angle, filter
    rate = np.zeros(N)
    rate[0], rate[n] = 1 / T, -1 / T
    filtered = Df[0, 0] * rate
    filtered[n + 1:] += Cf[0]
    g = pid.gains_for_inertia(pid.rigid_terms(float(angle))[0])
    u = -g.Kp * filtered
    u[0] -= g.Ki
    Acl = np.zeros((N, N))
    Acl[:n, :n] = Ad
    Acl[:n] += np.outer(Bd, u)
    Acl[n, 0] = 1.0
    Acl[n + 1:, n + 1:] = Af
    Acl[n + 1:] += np.outer(Bf[:, 0], rate)
    return float(np.max(np.abs(np.linalg.eigvals(Acl))))


def test_frozen_loop_on_the_flexible_design_model(preset_pid):
    """The preset's filter keeps the sampled loop around the 5-node design model stable at every
    frozen crank angle; a first-order 20 Hz filter (same SIMC rule) destabilizes the undamped
    55-63 Hz second bending modes."""
    from flexmech.mechanisms.fourbar.dynamics import FourBarModel

    fourbar, pid = preset_pid
    model = FourBarModel(fourbar)
    first_order = crank_pid(fourbar, lambda t: (0.0, 0.0, 0.0), T,
                            PIDOptions(filter_order=1, filter_cutoff_hz=20.0))
    angles = np.arange(24) * 2 * np.pi / 24
    radius = [_frozen_loop_spectral_radius(model, pid, a) for a in angles]
    # Stable: the undamped modes the loop barely couples stay within 1e-7 of the circle, so
    # 1 + 1e-7 would hide nothing; the assertion is strict with a round-off allowance.
    assert max(radius) < 1 + 1e-10
    worst = max(_frozen_loop_spectral_radius(model, first_order, a) for a in angles)
    assert worst > 1 + 1e-3                      # growth ~0.75 /s at 200 Hz (module notes)
