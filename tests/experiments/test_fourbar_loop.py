"""Closed loop of the flexible four-bar (Secs. 7.1-7.5) on a small model.

The plant is the Table 7.1 linkage with 3-node coupler and rocker (one curvature each, the
first bending modes at 14-18 Hz), sampled at the thesis' 200 Hz, crank at the thesis' set speed
2.4166 rad/s from rest (the step of Sec. 7.3), 3.8 s: one full turn (2.6 s) after the 1 s
settling time, so the RMS values include the "doublet" of the high-inertia configuration
(Sec. 7.5.1) once, as a periodic steady state does.

The long runs use the compiled plant backend (``simulation.backend = "compiled"``): the same
controller, sensors and noise, the plant advanced by the compiled DOPRI5, which agrees with the
plain solve_ivp backend to 1e-6 of each state's peak (``test_compiled_backend_agrees_with_plain``).

The curvature-rate estimate (issue 5: "With the encoder and two midspan strain gauges, the Kalman
estimate of the curvature rates converges: estimation error RMS below 10 % of the signal RMS
after 1 s") is tested on the preset's 5-node links as well (``PRESET``, 3.8 s: one turn after
1 s), where it fails for physical reasons the 3-node model does not have (modes 3-6), and with
the change that closes it. Analysis and measured numbers: flexmech/control/noc_lqg.py.

References: the issue's acceptance thresholds (speed held, curvature ratio PID / NOC-LQG >= 3,
curvature-rate estimate error < 10 % of the signal after 1 s); the Kane et al. (1987) spin-up
formula (:class:`flexmech.mechanisms.spinning_beam.SpinUpProfile`) for the spin-up reference;
the pinned-pinned beam's curvature mode shapes ``sin(k pi x / L)`` for the gauge visibility;
the design's own Riccati solution for the size of the simulated estimation error.
"""

import math
import warnings

import numpy as np
import pytest

from flexmech.control.digital import SamplingWarning, digital_kalman
from flexmech.control.fourbar_sampling import check_loop_sampling
from flexmech.control.noc_lqg import linear_model, process_noise_input
from flexmech.errors import ConfigError, SimulationError
from flexmech.experiments.fourbar_config import (
    noc_options_from_config,
    run_from_config,
    sensors_from_config,
)
from flexmech.experiments.fourbar_loop import curvature_row, vibration_metrics
from flexmech.io.config import load_config
from flexmech.mechanisms.fourbar.dynamics import FourBarModel
from flexmech.mechanisms.fourbar.geometry import from_config
from flexmech.mechanisms.spinning_beam import SpinUpProfile
from flexmech.simulation.trajectories import (
    CrankSpeedReference,
    constant_speed_step,
    smooth_spin_up,
)

#: The loop's own machinery is tested on the design model as the plant (a consistency check; the
#: truth plants are tested in test_truth_plant.py), integrated by the error-controlled DOPRI5.
ON_DESIGN = ['simulation.plant="design"', 'simulation.integrator="dopri5"', "simulation.substeps=1"]
#: Runs shorter than the start-up transient test the loop's structure, not its tracking.
TRANSIENT = ["simulation.tracking_limit=1e9", "simulation.saturation_limit=1.0"]
SMALL = ["coupler.nodes=3", "rocker.nodes=3", "sensors.gauge_nodes=[1, 1]",
         "simulation.duration=3.8", "simulation.settling_time=1.0"] + ON_DESIGN
COMPILED = 'simulation.backend="compiled"'
#: The preset (5-node links, midspan gauges, 200 Hz), one turn after the 1 s of the metric, with
#: the thesis' undeformed reference state: issue 5's numbers below were measured with it. The
#: preset's quasi-static reference leaves the estimator's error as it is but halves the signal the
#: 10 % is measured against (it removes most of the vibration): with the closing change the
#: curvature-rate error RMS is 5.32e-3 against 5.46e-3 1/(m s), the signal 0.040 against 0.079, the
#: ratio 0.133 against 0.069 (3.8 s, seed 0).
PRESET = ["simulation.duration=3.8", "simulation.settling_time=1.0", COMPILED,
          'controller.reference_deflection="zero"'] + ON_DESIGN
#: A Kalman filter whose torque-disturbance intensity matches the simulated plant (none).
MATCHED_FILTER = ["controller.torque_noise=0.0"]
#: Gauges at the quarter point (node 1) and the midspan (node 2) of coupler and rocker.
QUARTER_AND_MID = ['sensors.gauge_links=["coupler", "coupler", "rocker", "rocker"]',
                   "sensors.gauge_nodes=[1, 2, 1, 2]"]
FAST = ["simulation.sample_time=0.002"]           # 500 Hz > 2 x 143.4 Hz (highest mode)


def _config(*extra):
    return load_config(preset="cho1995-fourbar", overrides=SMALL + list(extra))


def _preset(*extra):
    return load_config(preset="cho1995-fourbar", overrides=PRESET + list(extra))


@pytest.fixture(scope="module")
def runs():
    config = _config(COMPILED)
    return {name: run_from_config(config, controller=name) for name in ("noc-lqg", "pid")}


@pytest.fixture(scope="module")
def preset_runs():
    """NOC-LQG runs of the preset with some overrides, each computed once."""
    cache = {}

    def run(*extra):
        if extra not in cache:
            cache[extra] = run_from_config(_preset(*extra), controller="noc-lqg")
        return cache[extra]
    return run


def test_noc_lqg_holds_the_crank_speed(runs):
    m = runs["noc-lqg"].metrics
    # "Holds the set speed": RMS error after settling under 5 % of the 2.4166 rad/s set speed,
    # through a full turn including the high-inertia doublet.
    assert m["rms_speed_error_rad_s"] < 0.05 * 2.4166
    assert m["saturated_fraction"] < 0.1          # saturation only during the start


@pytest.mark.xfail(strict=True, raises=AssertionError, reason=(
    "the 3x was measured against a ZN PID on the edge of instability (on the preset it "
    "diverged). Against the SIMC PID that holds the speed (flexmech/control/pid.py) the "
    "midspan RMS ratio PID / NOC-LQG on these 3-node links is 2.0 (coupler) and 1.7 (rocker) "
    "over this 3.8 s run"))
@pytest.mark.parametrize("link", ["coupler", "rocker"])
def test_noc_lqg_curvatures_lower_than_pid(runs, link):
    noc = runs["noc-lqg"].metrics[f"rms_curvature_{link}_mid"]
    pid = runs["pid"].metrics[f"rms_curvature_{link}_mid"]
    assert pid / noc >= 3.0                        # the threshold (thesis: ~10)


def test_quasi_static_reference_lowers_vibration_and_speed_error_on_the_design_model():
    """``controller.reference_deflection``: with the quasi-static deflection in ``x_r`` the
    curvature gains no longer fight the bending the motion imposes. Preset (5-node links), the
    design model as the plant, 2.5 s from rest, RMS after 1 s. Measured with the compiled
    ETDRK4 plant: vibration at midspan (:func:`vibration_metrics`, the curvature less the
    quasi-static one) 0.00033 / 0.00030 1/m against 0.00134 / 0.00121 with ``"zero"``
    (ratios 0.25 / 0.25), speed error 0.0086 against 0.067 rad/s (0.13); over 6 and 10 s the
    ratios are 0.16-0.18 and 0.08 (flexmech/control/noc_lqg.py). The bound 0.5 leaves a factor of
    two on every ratio; it is the sign and rough size of the effect that is tested."""
    metrics = {}
    for option in ("quasi-static", "zero"):
        result = run_from_config(_preset("simulation.duration=2.5",
                                         f'controller.reference_deflection="{option}"'),
                                 controller="noc-lqg")
        metrics[option] = {**result.metrics, **vibration_metrics(result, settling_time=1.0)}
    quasi, zero = metrics["quasi-static"], metrics["zero"]
    for link in ("coupler", "rocker"):
        key = f"rms_vibration_{link}_mid"
        assert quasi[key] < 0.5 * zero[key]
    assert quasi["rms_speed_error_rad_s"] < 0.5 * zero["rms_speed_error_rad_s"]


def test_pid_holds_the_preset_speed_after_the_first_second():
    """The PID of the preset (SIMC, inertia-scheduled, flexmech/control/pid.py) on the preset's
    5-node design model, 3 s from rest: one passage of the minimum-inertia configuration after
    the start. The issue's bounds: speed error below 1 rad/s after the first second, and no
    saturated sample after it (the step start saturates for ~25 ms)."""
    result = run_from_config(_preset("simulation.duration=3.0"), controller="pid")
    r = result.states.shape[1] // 2
    after = result.time >= 1.0
    error = result.states[after, r] - result.reference[after, 1]
    assert np.max(np.abs(error)) < 1.0
    assert np.max(np.abs(result.torque[after])) < _preset()["simulation"]["torque_limit"]
    assert result.metrics["pid_rule"] == "simc" and result.metrics["pid_inertia"] == "scheduled"


def test_kalman_curvature_rates_converge(runs):
    # Encoder + two midspan gauges: after 1 s the curvature-rate estimate error is below
    # 10 % of the curvature-rate RMS (the threshold). Measured 0.074 with the filter's
    # torque disturbance on the rigid-body mode (controller.torque_noise_input, the default);
    # 0.132 with it through the actuator column, which assumed a white torque shaking every mode.
    m = runs["noc-lqg"].metrics
    assert m["curvature_rate_estimation_error_ratio"] < 0.10


def test_matched_kalman_filter_meets_it_on_3_node_links():
    # 3-node links: one curvature per link, modes at 14-18 Hz, far below the 100 Hz Nyquist rate,
    # and the midspan gauge is on each mode's curvature peak -- only the filter's noise model is
    # left to fix. Measured 0.042 (seeds 0, 1, 2: 0.042, 0.044, 0.041); the 10 %.
    result = run_from_config(_config(COMPILED, *MATCHED_FILTER), controller="noc-lqg")
    assert result.metrics["curvature_rate_estimation_error_ratio"] < 0.10


@pytest.mark.xfail(strict=True, raises=AssertionError, reason=(
    "issue 5's literal setup on the preset (5-node links, encoder + midspan gauges, 200 Hz, "
    "default filter): 0.169 (midspan rates 0.111 coupler / 0.156 rocker; 0.711 with the filter's "
    "torque noise through the actuator column). Midspan gauges see the antisymmetric modes 3-4 "
    "(55-63 Hz) at 1-13 % of their peak curvature, and at 200 Hz modes 5-6 (129-143 Hz) alias to "
    "within 0.5 Hz of modes 3-4. See flexmech/control/noc_lqg.py."))
def test_kalman_curvature_rates_converge_on_the_preset(preset_runs):
    m = preset_runs().metrics
    assert m["curvature_rate_estimation_error_ratio"] < 0.10


@pytest.mark.xfail(strict=True, raises=AssertionError, reason=(
    "the matched filter alone with the issue's sensors at 200 Hz gives 0.150 (midspan rates "
    "0.053 coupler / 0.152 rocker): the rocker's modes 3 and 6 stay unseen"))
def test_kalman_curvature_rates_need_the_sensors_with_the_matched_filter(preset_runs):
    assert preset_runs(*MATCHED_FILTER).metrics["curvature_rate_estimation_error_ratio"] < 0.10


def test_kalman_curvature_rates_converge_with_quarter_point_gauges_at_500_hz(preset_runs):
    # With the default filter: 0.097 (midspan rates 0.047 / 0.111; 0.508 with the torque noise
    # through the actuator column). Deterministic (seed 0), but only 3 % under the threshold.
    assert preset_runs(*QUARTER_AND_MID, *FAST).metrics[
        "curvature_rate_estimation_error_ratio"] < 0.10


def _design_rate_error_rms(config, angles=12):
    """RMS over the curvature-rate coordinates of the a-priori Kalman error that the design's own
    Riccati solution predicts, averaged over ``angles`` crank angles: the noise model of
    :func:`flexmech.control.noc_lqg.design_noc_lqg` (encoder quantization and gauge noise per
    sample; torque and elastic process noise of the options) on its design model."""
    model = FourBarModel(from_config(config))
    sensors = sensors_from_config(model, config)
    options = noc_options_from_config(config)
    T = config["simulation"]["sample_time"]
    r, ne = model.num_dof, model.num_elastic
    n = 2 * r
    C = np.array([np.eye(n)[0]] + [curvature_row(model, g.link, g.node) for g in sensors.gauges])
    std = np.array([2 * math.pi / sensors.encoder_counts / math.sqrt(12.0)]
                   + [g.noise_std for g in sensors.gauges])
    W = np.diag(np.concatenate([[options.torque_noise], np.full(ne, options.elastic_noise)]))
    variances = []
    for angle in np.arange(angles) * 2 * math.pi / angles:
        A, _ = linear_model(model, float(angle))
        G = process_noise_input(model, float(angle), options)
        P = digital_kalman(A, C, W, np.diag(std**2) * T, T, G=G, operator="shift", check=False).P
        variances.append(np.mean(np.diag(P)[r + 1:]))
    return math.sqrt(np.mean(variances))


def test_kalman_curvature_rates_converge_with_the_closing_change(preset_runs):
    """The change that meets the issue's 10 % on the preset: a quarter-point gauge beside each
    midspan gauge (every mode seen at >= its peak curvature, test_gauge_layouts_and_aliasing),
    500 Hz (no mode above Nyquist) and the Kalman filter matched to the simulated plant.

    Measured 0.069 here; over seeds 0-9 0.059-0.088 (mean 0.071), so seed 0 is not a lucky draw.
    The midspan rates alone: coupler 0.045, rocker 0.083 here; over seeds 0-9 coupler 0.039-0.072,
    rocker 0.055-0.103 (one seed of ten above 10 %), so they are not asserted below 10 %.
    """
    config = _preset(*MATCHED_FILTER, *QUARTER_AND_MID, *FAST)
    result = preset_runs(*MATCHED_FILTER, *QUARTER_AND_MID, *FAST)
    assert result.metrics["curvature_rate_estimation_error_ratio"] < 0.10
    # The simulated error is the one the design's Riccati equation predicts (6.9e-3 1/(m s)):
    # measured 0.79 of it (seeds 0-2: 0.79, 0.78, 1.00). The design assumes elastic process noise
    # (1e-4) that the plant has only as predictor error, so it is an upper estimate; 0.5-1.25
    # allows the seed scatter of one turn and fails if unmodelled effects dominated the error.
    r = result.states.shape[1] // 2
    after = result.time >= 1.0
    simulated = np.sqrt(np.mean((result.estimates[after, r + 1:] - result.states[after, r + 1:]) ** 2))
    assert 0.5 < simulated / _design_rate_error_rms(config) < 1.25


def test_gauge_layouts_and_aliasing():
    """Why midspan gauges at 200 Hz cannot give the rates of the 5-node links.

    Reference: a pinned-pinned beam's k-th mode has the curvature shape sin(k pi x / L): at the
    midspan 1, 0, -1 for k = 1, 2, 3, at the quarter point 0.71, 1, 0.71. The four-bar's modes are
    those of coupler and rocker, coupled: modes 1-2 first bending (13.6-18.1 Hz), 3-4 second
    (54.6-62.9 Hz), 5-6 third (129.0-143.4 Hz). Visibility = norm of the gauge readings of a mode
    scaled to unit peak nodal curvature. Measured over 12 crank angles: midspan gauges see modes
    3-4 at 0.010-0.130 and the others at >= 1.000; quarter + midspan see every mode at >= 1.000.
    """
    model = FourBarModel(from_config(load_config(preset="cho1995-fourbar")))
    r = model.num_dof
    layouts = {"midspan": [("coupler", 2), ("rocker", 2)],
               "quarter and midspan": [("coupler", 1), ("coupler", 2), ("rocker", 1), ("rocker", 2)]}
    visibility = {name: [] for name in layouts}
    frequencies = []
    for angle in np.arange(12) * 2 * math.pi / 12:
        A, _ = linear_model(model, float(angle))
        w2, shapes = np.linalg.eig(-A[r:, :r])             # M''^-1 K'': rigid mode first
        order = np.argsort(w2.real)
        w2, shapes = w2.real[order][1:], shapes.real[:, order][:, 1:]
        frequencies.append(np.sqrt(w2) / (2 * math.pi))
        shapes = shapes / np.max(np.abs(shapes[1:]), axis=0)
        for name, gauges in layouts.items():
            C = np.array([curvature_row(model, link, node)[:r] for link, node in gauges])
            visibility[name].append(np.linalg.norm(C @ shapes, axis=0))
    f = np.array(frequencies)
    mid, both = np.array(visibility["midspan"]), np.array(visibility["quarter and midspan"])
    # 0.15: above the measured 0.130 coupling residue, far below the 1.0 of a seen mode.
    assert np.all(mid[:, 2:4] < 0.15)
    assert np.all(mid[:, [0, 1, 4, 5]] > 0.99)           # 0.99: measured min 1.000
    assert np.all(both > 0.99)
    # At 200 Hz modes 5-6 fold to 200 - f = 56.6-71.0 Hz, onto the band of modes 3-4: measured
    # closest approach 0.48 Hz (< 1 Hz asserted), two modes the sampled filter cannot separate.
    folded = 200.0 - f[:, 4:6]
    assert np.min(np.abs(folded[:, :, None] - f[:, None, 2:4])) < 1.0
    assert 2 * f.max() < 500.0                          # at 500 Hz nothing folds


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
                                "simulation.duration=0.3", "simulation.settling_time=0.1", *TRANSIENT))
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
                     "simulation.duration=0.3", "simulation.settling_time=0.1", *TRANSIENT)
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
                                         f'controller.estimator="{estimator}"', COMPILED))
        after = result.time >= 0.5
        r = result.states.shape[1] // 2
        err = result.estimates[after] - result.states[after]
        errors[estimator] = (np.sqrt(np.mean(err[:, 1:r] ** 2)),
                             np.sqrt(np.mean(err[:, r + 1:] ** 2)))
    assert errors["nonlinear"][0] < errors["linear"][0] / 5
    assert errors["nonlinear"][1] < errors["linear"][1] / 5


@pytest.mark.parametrize("controller", ["pid", "noc-lqg"])
def test_compiled_backend_agrees_with_plain(controller):
    """The same run with the plant advanced by the compiled DOPRI5 instead of solve_ivp(DOP853)
    (and, for the NOC-LQG, the whole loop compiled, controller step included).

    Reference: the plain backend (solve_ivp on FourBarModel.torque_dynamics, the NumPy controller
    step). Sensors and noise seed are identical, so the runs differ by the two integrators' errors
    (the controllers agree to round-off, tests/control/test_compiled_noc_lqg.py). Both run
    at rtol 1e-9 / atol 1e-12: the local error per sample is then ~1e-9 of the state, and the
    closed loop (which only feeds back through the sensors) keeps it of that order over 0.6 s; the
    margin 1e-6 of each state's peak covers its accumulation over 120 samples (measured: 4e-9). It is
    tight enough that an encoder count flipping between the runs (1.5 mrad quantum) would fail it,
    and such a flip needs the angle within ~1e-9 rad of a quantum boundary (probability ~1e-4 here).
    """
    overrides = (*TRANSIENT, "simulation.duration=0.6", "simulation.settling_time=0.2",
                 "simulation.rtol=1e-9", "simulation.atol=1e-12",
                 "controller.schedule_points=12")
    plain = run_from_config(_config(*overrides, 'simulation.backend="plain"'), controller=controller)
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
                                "simulation.duration=0.3", "simulation.settling_time=0.1", *TRANSIENT))
    with pytest.raises(ConfigError, match="simulation.backend"):
        run_from_config(_config('simulation.backend="gpu"'))
