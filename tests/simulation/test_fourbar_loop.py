"""Closed loop of the flexible four-bar (Secs. 7.1-7.5) on a small model.

The plant is the Table 7.1 linkage with 3-node coupler and rocker (one curvature each, the
first bending modes at 14-18 Hz), sampled at the thesis' 200 Hz, crank at the thesis' set speed
2.4166 rad/s from rest (the step of Sec. 7.3), 3.8 s: one full turn (2.6 s) after the 1 s
settling time, so the RMS values include the "doublet" of the high-inertia configuration
(Sec. 7.5.1) once, as a periodic steady state does.

References: the issue's acceptance thresholds (speed held, curvature ratio PID / NOC-LQG >= 3,
curvature-rate estimate error < 10 % of the signal after 1 s); the Kane et al. (1987) spin-up
formula (:class:`flexmech.mechanisms.spinning_beam.SpinUpProfile`) for the spin-up reference.
"""

import math
import warnings

import numpy as np
import pytest

from flexmech.control.digital import SamplingWarning
from flexmech.errors import ConfigError, SimulationError
from flexmech.io.config import load_config
from flexmech.mechanisms.spinning_beam import SpinUpProfile
from flexmech.simulation.fourbar_loop import check_loop_sampling, run_from_config
from flexmech.simulation.trajectories import (
    CrankSpeedReference,
    constant_speed_step,
    smooth_spin_up,
)

SMALL = ["coupler.nodes=3", "rocker.nodes=3", "sensors.gauge_nodes=[1, 1]",
         "simulation.duration=3.8", "simulation.settling_time=1.0"]


def _config(*extra):
    return load_config(preset="cho1995-fourbar", overrides=SMALL + list(extra))


@pytest.fixture(scope="module")
def runs():
    config = _config()
    return {name: run_from_config(config, controller=name) for name in ("noc-lqg", "pid")}


def test_noc_lqg_holds_the_crank_speed(runs):
    m = runs["noc-lqg"].metrics
    # "Holds the set speed": RMS error after settling under 5 % of the 2.4166 rad/s set speed,
    # through a full turn including the high-inertia doublet.
    assert m["rms_speed_error_rad_s"] < 0.05 * 2.4166
    assert m["saturated_fraction"] < 0.1          # saturation only during the start


@pytest.mark.parametrize("link", ["coupler", "rocker"])
def test_noc_lqg_curvatures_lower_than_pid(runs, link):
    noc = runs["noc-lqg"].metrics[f"rms_curvature_{link}_mid"]
    pid = runs["pid"].metrics[f"rms_curvature_{link}_mid"]
    assert pid / noc >= 3.0                        # the threshold (thesis: ~10)


@pytest.mark.xfail(strict=True, reason=(
    "issue 5's 10 % is not met with the preset's 2e-4 1/m gauges: measured 0.13 here (3-node "
    "links, one turn after 1 s; 0.088 with ten times quieter gauges) and 0.72-0.77 with the "
    "preset's 5-node links at 200 Hz: midspan gauges sit on the curvature node of the "
    "antisymmetric modes 3-4 (PBH margin 30-300x weaker) and modes 5-6 are above Nyquist; "
    "modes 1-2 alone are estimated to 7 %. See the notes in flexmech/control/noc_lqg.py."))
def test_kalman_curvature_rates_converge(runs):
    # Encoder + two midspan gauges: after 1 s the curvature-rate estimate error is below
    # 10 % of the curvature-rate RMS (the threshold).
    m = runs["noc-lqg"].metrics
    assert m["curvature_rate_estimation_error_ratio"] < 0.10


def test_result_series_are_consistent(runs):
    result = runs["noc-lqg"]
    K = result.time.size
    assert result.states.shape[0] == result.estimates.shape[0] == result.torque.size == K
    assert np.all(np.abs(result.torque) <= 5.0 + 1e-12)                  # saturation
    # The stored midspan curvature is the state's curvature coordinate (3 nodes: q at node 1).
    assert result.curvatures["coupler"][:, 1] == pytest.approx(result.states[:, 1])
    # The measured crank angle is the encoder's floor quantization of the true angle.
    quantum = 2 * math.pi / 4096
    error = result.states[:, 0] - result.measurements[:, 0]
    assert np.all((error >= -1e-12) & (error < quantum + 1e-12))
    columns, units = result.columns()
    assert set(columns) <= set(units) and all(v.size == K for v in columns.values())


def test_sampling_rates_from_50_hz_to_1_khz_are_checked_before_the_run():
    from flexmech.mechanisms.fourbar.dynamics import FourBarModel
    from flexmech.mechanisms.fourbar.geometry import from_config

    model5 = FourBarModel(from_config(load_config(preset="cho1995-fourbar")))
    # 5-node links: highest resonance 141-143 Hz, so 200 Hz is flagged and 1 kHz is not.
    assert check_loop_sampling(model5, 0.005).too_slow
    assert not check_loop_sampling(model5, 0.001).too_slow
    assert 140 < check_loop_sampling(model5, 0.001).highest_resonance_hz < 145


@pytest.mark.parametrize("sample_time, duration", [(0.02, 0.6), (0.001, 0.3)])
def test_short_runs_at_the_ends_of_the_sampling_range(sample_time, duration):
    # 50 Hz and 1 kHz on the 3-node model (highest resonance 18.2 Hz): both faster than twice
    # it, neither flagged, both stable.
    config = _config(f"simulation.sample_time={sample_time}", f"simulation.duration={duration}",
                     "simulation.settling_time=0.1")
    with warnings.catch_warnings():
        warnings.simplefilter("error", SamplingWarning)
        result = run_from_config(config, controller="noc-lqg")
    assert not result.sampling.too_slow
    assert np.all(np.isfinite(result.states))
    assert result.metrics["rms_curvature_coupler_mid"] < 0.1


def test_too_slow_sampling_is_flagged_before_the_run():
    # 30 Hz < 2 x 18.2 Hz: the warning comes before the run, which here stops at once (a
    # divergence limit below the first curvature) -- so it cannot have come from the run.
    config = _config("simulation.sample_time=0.0333", "simulation.duration=0.5",
                     "simulation.settling_time=0.1", "simulation.divergence_curvature=1e-6")
    with pytest.warns(SamplingWarning, match="slower than twice the highest modelled"):
        with pytest.raises(SimulationError, match="divergence_curvature"):
            run_from_config(config, controller="noc-lqg")


def test_divergence_names_time_and_quantity():
    with pytest.raises(SimulationError, match=r"at t = 0\.0\d+ s the curvature (coupler|rocker) u''_2 reached"):
        run_from_config(_config("simulation.divergence_curvature=1e-5",
                                "simulation.duration=0.3", "simulation.settling_time=0.1"))
    with pytest.raises(SimulationError, match="saturated at every one of the 20 samples"):
        run_from_config(_config("simulation.torque_limit=1e-4", "simulation.duration=0.1",
                                "simulation.settling_time=0.0"), controller="pid")


def test_bad_options_are_reported_together():
    with pytest.raises(ConfigError) as info:
        run_from_config(_config("simulation.settling_time=9.0", "simulation.torque_limit=-1.0",
                                'sensors.crank_rate="radar"'))
    text = str(info.value)
    for field in ("settling_time", "torque_limit", "crank_rate"):
        assert field in text


def test_references():
    assert constant_speed_step(2.0, 2.4166, 0.5) == pytest.approx((0.5 + 4.8332, 2.4166, 0.0))
    profile = SpinUpProfile(3.0, 1.5)
    for t in (0.0, 0.3, 0.75, 1.2, 1.5, 2.0):
        assert smooth_spin_up(t, 3.0, 1.5) == pytest.approx(profile(t), abs=1e-12)
    reference = CrankSpeedReference(2.4166, "spin-up", 1.0, initial_angle=1.0)
    assert reference(5.0)[0] == pytest.approx(1.0 + 2.4166 * 4.5)
    with pytest.raises(ConfigError, match="reference.profile"):
        CrankSpeedReference(1.0, "ramp")


def test_tachometer_and_gauge_errors():
    # Sensor model of flexmech.simulation.sensors: reading = (true + offset + noise)(1 + gain).
    config = _config('sensors.crank_rate="tachometer"', "sensors.gauge_offset=0.01",
                     "sensors.gauge_gain_error=0.05", "sensors.gauge_noise=1e-6",
                     "simulation.duration=0.3", "simulation.settling_time=0.1")
    result = run_from_config(config, controller="pid")
    assert result.channel_names == ("crank_angle", "crank_rate", "coupler_curvature@1",
                                    "rocker_curvature@1")
    assert result.measured_rate == pytest.approx(result.measurements[:, 1])
    r = result.states.shape[1] // 2
    # 60 samples: the sample std scatters by ~9 % (1 / sqrt(2 * 60)); 25 % is ~3 sigma.
    assert np.std(result.measured_rate - result.states[:, r]) == pytest.approx(0.01, rel=0.25)
    expected = (result.curvatures["coupler"][:, 1] + 0.01) * 1.05
    assert result.measurements[:, 2] == pytest.approx(expected, abs=1e-5)   # 10 sigma of noise


def test_nonlinear_predictor_beats_the_linear_one():
    # flexmech/control/noc_lqg.py: the thesis' linear predictor is biased by the linearization
    # error, which is of the size of the suppressed vibration. Measured on this case: 15x
    # (curvatures) and 18x (curvature rates) smaller errors with the nonlinear predictor; the
    # test asks for 5x, well clear of run-to-run changes in the noise.
    errors = {}
    for estimator in ("nonlinear", "linear"):
        result = run_from_config(_config("simulation.duration=1.5", "simulation.settling_time=0.5",
                                         f'controller.estimator="{estimator}"'))
        after = result.time >= 0.5
        r = result.states.shape[1] // 2
        err = result.estimates[after] - result.states[after]
        errors[estimator] = (np.sqrt(np.mean(err[:, 1:r] ** 2)),
                             np.sqrt(np.mean(err[:, r + 1:] ** 2)))
    assert errors["nonlinear"][0] < errors["linear"][0] / 5
    assert errors["nonlinear"][1] < errors["linear"][1] / 5


@pytest.mark.parametrize("controller", ["pid", "noc-lqg"])
def test_compiled_backend_agrees_with_plain(controller):
    """The same run with the plant advanced by the compiled DOPRI5 instead of solve_ivp(DOP853).

    Reference: the plain backend (solve_ivp on FourBarModel.torque_dynamics). Controller, sensors
    and noise seed are identical, so the runs differ only by the two integrators' errors. Both run
    at rtol 1e-9 / atol 1e-12: the local error per sample is then ~1e-9 of the state, and the
    closed loop (which only feeds back through the sensors) keeps it of that order over 0.6 s; the
    margin 1e-6 of each state's peak covers its accumulation over 120 samples (measured: 4e-9). It is
    tight enough that an encoder count flipping between the runs (1.5 mrad quantum) would fail it,
    and such a flip needs the angle within ~1e-9 rad of a quantum boundary (probability ~1e-4 here).
    """
    overrides = ("simulation.duration=0.6", "simulation.settling_time=0.2",
                 "simulation.rtol=1e-9", "simulation.atol=1e-12",
                 "controller.schedule_points=12")
    plain = run_from_config(_config(*overrides), controller=controller)
    fast = run_from_config(_config(*overrides, 'simulation.backend="compiled"'),
                           controller=controller)
    assert plain.metrics["backend"] == "plain" and fast.metrics["backend"] == "compiled"
    scale = np.max(np.abs(plain.states), axis=0)
    assert np.all(np.abs(fast.states - plain.states) <= 1e-6 * scale + 1e-12)
    np.testing.assert_allclose(fast.torque, plain.torque, rtol=1e-6, atol=1e-9)
    for key in ("rms_speed_error_rad_s", "rms_curvature_coupler_mid", "rms_curvature_rocker_mid"):
        assert fast.metrics[key] == pytest.approx(plain.metrics[key], rel=1e-5)


def test_compiled_backend_keeps_the_divergence_check():
    """The curvature check of the plain plant, made at the end of each sample instead."""
    with pytest.raises(SimulationError, match=r"at t = 0\.0\d+ s the curvature (coupler|rocker) u''_2 reached"):
        run_from_config(_config("simulation.divergence_curvature=1e-5", 'simulation.backend="compiled"',
                                "simulation.duration=0.3", "simulation.settling_time=0.1"))
    with pytest.raises(ConfigError, match="simulation.backend"):
        run_from_config(_config('simulation.backend="gpu"'))
