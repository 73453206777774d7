"""Rotating beam under Euler-form LQG with reduced measurements (Sec. 7.4.2, Figs. 7.8-7.10).

The controller's model is the config's spline beam (Table 7.2: 5 nodes, slope-rate damping
c = 0.0095 N s of eq. 4.3); it measures only the hub angle (encoder) and the curvature at one
strain gauge. The simulated plant is a spline model of the same beam with ``PLANT_NODES`` = 17
nodes (16 elastic modes, up to 1.2e4 rad/s, against the design model's 4), so the result counts on
a plant the controller was not designed on. The hub follows a cycloidal rest-to-rest move; the
study reports observability and controllability of the design model, tracking error, the
tip-vibration decay time after the move, the Kalman estimation error, and the spillover
analysis below.

Spillover (Sec. 5.3; Balas 1978). The loop is linear, so its stability on a given plant is
decided by the spectral radius of the sampled closed loop of plant and compensator
(:func:`flexmech.control.compensator.closed_loop_spectral_radius`), not by a simulation. With the
earlier choices (gauge at the root, Kalman process noise 1e-4 (N m)^2 s, i.e. torque noise of
0.22 N m rms per 2 ms sample) the loop has ``rho = 1.49`` on the 17-node plant (diverges within
0.1 s) although ``rho = 0.992`` on the design model: the filter's gains (up to 4e5) feed the
gauge's view of the unmodelled modes back into the torque; the unstable eigenvalue is
``z = -1.487``, at the Nyquist frequency, where 10 of the plant's 16 modes (above 1571 rad/s)
fold. No low-pass filter is needed; what matters, one choice at a time
from the chosen design (:func:`spillover_table`, 17-node plant, 2 ms), is

* the Kalman filter's bandwidth: process noise ``W`` <= 1e-6 (chosen 1e-8, rho 0.9961; 1e-4
  gives 1.0097), and a gauge noise no lower than the gauge's true 1e-3 1/m (1e-4: 1.0013);
* the gauge position: at 0.1 m the 5-node spline's curvature agrees with the true beam's over
  the unmodelled modes far better than at the clamped root (root: 1.054, 0.05 m: 1.008,
  0.1-0.5 m: 0.994-0.996). A root gauge works only with W <= 1e-9 (0.9985), and then needs
  at least 0.8 of Table 7.2's damping at T = 2 ms;
* plant damping: with no damping the loop is unstable on every plant of 9 or more nodes
  (1.002); the slope-rate damping of eq. (4.3) must be at least half of Table 7.2's c for
  T = 1-4 ms and plants of 5-33 nodes (:func:`stability_boundary`). Kelvin-Voigt damping
  ``D = eta K`` instead (damping ratio growing with frequency) stabilizes from eta = 1e-6 s.

Design-model nodes (3-9), Q/R weights and T (0.5-8 ms) move rho by less than 1 % once the
filter is slow (all stable); each value is in the JSON. On the 17-node plant the 1 rad
cycloidal move leaves a tip vibration that decays to 5 % of its peak 0.25 s after the move.

Choices the thesis leaves open (documented here, shown in the JSON): a 4096-count encoder, a
strain-gauge noise of 1e-3 1/m rms, T = 2 ms (500 Hz; at the four-bar's 200 Hz the 4th mode of
the 5-node model, 143 Hz, would alias), a 1 rad move in 1 s.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from flexmech.control.compensator import EulerLQG, closed_loop_spectral_radius, euler_lqg
from flexmech.control.design import weights
from flexmech.control.lq import uncontrollable_modes
from flexmech.control.sampling import zoh
from flexmech.errors import ConfigError, DesignError, field_error
from flexmech.io.config import load_config
from flexmech.linear.state_space import StateSpaceModel, second_order_state_space
from flexmech.mechanisms.rotating_beam import RotatingBeam, from_config
from flexmech.simulation.sampled_data import run_sampled_loop
from flexmech.simulation.sensors import encoder_resolution, linear_sensor
from flexmech.simulation.trajectories import cycloidal_rest_to_rest
from flexmech.studies import Study, StudyData, register
from flexmech.studies.plots import time_series

PLANT_NODES = 17
EXPERIMENT = "cho1995-rotating-beam-experiment"
MOVE_ANGLE, MOVE_TIME, DURATION = 1.0, 1.0, 3.0
ENCODER_COUNTS = 4096
GAUGE_NOISE = 1e-3    # true strain-gauge noise [1/m rms] in the simulation


@dataclass(frozen=True)
class LoopChoices:
    """The design choices of the reduced-measurement LQG loop.

    Attributes
    ----------
    design_nodes : int
        Spline nodes of the controller's model (Table 7.2: 5).
    gauge_position : float
        Strain-gauge abscissa [m] (Sec. 7.4.2 puts it at the root; 0.1 m is chosen, see the
        module docstring).
    process_noise : float
        Kalman torque process-noise intensity ``W`` [(N m)^2 s].
    gauge_noise : float
        Strain-gauge noise the Kalman filter assumes [1/m rms per sample].
    sample_time : float
        ``T`` [s].
    q_position, q_velocity, r : float or None
        Eq. (5.36) weights; None takes the config's ``design`` section.
    """

    design_nodes: int = 5
    gauge_position: float = 0.1
    process_noise: float = 1e-8
    gauge_noise: float = GAUGE_NOISE
    sample_time: float = 0.002
    q_position: float | None = None
    q_velocity: float | None = None
    r: float | None = None


#: The choices before this analysis (root gauge, the preset's process noise 1e-4).
EARLIER = LoopChoices(gauge_position=0.0, process_noise=1e-4)
CHOSEN = LoopChoices()


def measurements(choices: LoopChoices) -> list[str]:
    return ["hub_angle", f"curvature@{choices.gauge_position:g}"]


def beam_model(config: dict, nodes: int, gauge_position: float) -> RotatingBeam:
    """The config's rotating beam with ``nodes`` spline nodes and one strain gauge."""
    return replace(from_config(config), nodes=nodes, strain_gauges=(gauge_position,))


def damped_plant(model: RotatingBeam, *, slope_damping_scale: float = 1.0,
                 kelvin_voigt: float = 0.0) -> StateSpaceModel:
    """The model's state space with its damping matrix replaced by
    ``slope_damping_scale * Lambda + kelvin_voigt * K``.

    ``Lambda`` is the slope-rate damping of eq. (4.3) (``c = beam.damping``), ``K`` the stiffness
    matrix: ``kelvin_voigt = eta`` [s] is Kelvin-Voigt damping (modal damping ratio
    ``eta omega / 2``, growing with frequency). Built here only to show the effect of the damping
    model on spillover; the outputs are position outputs, unchanged by damping.
    """
    if not (np.isfinite(slope_damping_scale) and slope_damping_scale >= 0):
        raise ConfigError(field_error("slope_damping_scale", "must be a finite number >= 0",
                                      slope_damping_scale))
    if not (np.isfinite(kelvin_voigt) and kelvin_voigt >= 0):
        raise ConfigError(field_error("kelvin_voigt", "must be a finite number of seconds >= 0",
                                      kelvin_voigt))
    nominal = model.state_space()
    damping = slope_damping_scale * model.damping_matrix + kelvin_voigt * model.stiffness_matrix
    torque = np.zeros((model.num_elastic + 1, 1))
    torque[0, 0] = 1.0
    A, B = second_order_state_space(model.mass_matrix, model.stiffness_matrix, damping, torque)
    return replace(nominal, A=A, B=B)


def zoh_advance(plant: StateSpaceModel, T: float):
    """Advance a linear plant over one sample of a ZOH input exactly:
    ``x(t + T) = A_q x(t) + B_q u`` (eq. 6.5), for :func:`run_sampled_loop`.

    Exact for a linear plant and a held input, so the stiff modes of the 17-node plant
    (1.2e4 rad/s) cost nothing; LSODA at rtol 1e-8 agrees with it to its own tolerance
    (tests/studies/test_ch7_rotating_beam.py).
    """
    sampled = zoh(plant.A, plant.B, T)

    def advance(t0: float, t1: float, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, int]:
        if abs((t1 - t0) - T) > 1e-9 * T:
            raise ConfigError(field_error("sample_time", f"must equal the plant's ZOH interval "
                                          f"{T:g} s", t1 - t0))
        return sampled.A_q @ x + sampled.B_q @ u, 0

    return advance


def design_compensator(config: dict, choices: LoopChoices, reference=None
                       ) -> tuple[RotatingBeam, StateSpaceModel, EulerLQG]:
    """The Euler-form LQG (eqs. 6.10-6.16, 6.44) of the design model for ``choices``.

    The measurement noise intensity is ``V = diag(sigma^2) T`` so that the per-sample variance
    ``R_q = V / T`` is ``sigma^2``; the encoder's ``sigma`` is its quantum over sqrt(12).
    """
    model = beam_model(config, choices.design_nodes, choices.gauge_position)
    design_ss = model.state_space().select_outputs(measurements(choices))
    n = design_ss.num_states
    w = config["design"]
    Q = weights(n // 2, w["q_position"] if choices.q_position is None else choices.q_position,
                w["q_velocity"] if choices.q_velocity is None else choices.q_velocity)
    r = w["r"] if choices.r is None else choices.r
    sigma = np.array([encoder_resolution(ENCODER_COUNTS) / np.sqrt(12.0), choices.gauge_noise])
    V = np.diag(sigma**2 * choices.sample_time)
    controller = euler_lqg(design_ss.A, design_ss.B, design_ss.C, Q, r,
                           [[choices.process_noise]], V, choices.sample_time, reference=reference)
    return model, design_ss, controller


def _controller(config: dict, choices: LoopChoices) -> EulerLQG | None:
    import warnings

    from flexmech.control.digital import SamplingWarning

    with warnings.catch_warnings():
        # Designs with more nodes sample below twice their top resonance on purpose here.
        warnings.simplefilter("ignore", SamplingWarning)
        try:
            return design_compensator(config, choices)[2]
        except DesignError:
            return None


def spectral_radius(config: dict, choices: LoopChoices, *, plant_nodes: int = PLANT_NODES,
                    slope_damping_scale: float = 1.0, kelvin_voigt: float = 0.0,
                    controller: EulerLQG | None = None) -> float:
    """``rho`` of the sampled loop of the ``plant_nodes`` plant with the ``choices`` design
    (``inf`` if the design itself does not exist). ``controller``: the design of ``choices``
    if already computed."""
    controller = controller or _controller(config, choices)
    if controller is None:
        return float("inf")
    plant = damped_plant(beam_model(config, plant_nodes, choices.gauge_position),
                         slope_damping_scale=slope_damping_scale, kelvin_voigt=kelvin_voigt)
    return closed_loop_spectral_radius(plant.select_outputs(measurements(choices)), controller)


#: One-at-a-time variations of the chosen design: (choice, field or plant option, values).
VARIATIONS: tuple[tuple[str, str, tuple], ...] = (
    ("gauge position [m]", "gauge_position", (0.0, 0.05, 0.1, 0.2, 0.3, 0.5)),
    ("design-model nodes", "design_nodes", (3, 5, 7, 9)),
    ("Kalman process noise W [(N m)^2 s]", "process_noise", (1e-10, 1e-9, 1e-8, 1e-6, 1e-4)),
    ("Kalman gauge noise [1/m rms]", "gauge_noise", (1e-4, 1e-3, 1e-2, 1e-1)),
    ("LQ position weight p", "q_position", (1.0, 10.0, 100.0, 1000.0)),
    ("LQ velocity weight v", "q_velocity", (0.01, 0.1, 1.0, 10.0)),
    ("LQ input weight r", "r", (0.01, 0.1, 1.0, 10.0, 100.0)),
    ("sample time T [s]", "sample_time", (5e-4, 1e-3, 2e-3, 4e-3, 8e-3)),
    ("plant slope-rate damping / Table 7.2", "slope_damping_scale", (0.0, 0.1, 0.2, 0.5, 1.0)),
    ("plant Kelvin-Voigt eta [s] (with c = 0)", "kelvin_voigt", (1e-6, 1e-5, 1e-4)),
    ("plant nodes", "plant_nodes", (5, 9, 13, 17, 25, 33)),
)


def spillover_table(config: dict, base: LoopChoices = CHOSEN) -> list[dict]:
    """``rho`` on the 17-node plant for each choice of :data:`VARIATIONS`, one at a time from
    ``base`` (Kelvin-Voigt rows replace the slope-rate damping, i.e. c = 0). Rows:
    ``{"choice", "value", "spectral_radius", "stable"}``; the earlier and the chosen design
    head the table. From :data:`EARLIER` it shows which single change would have sufficed:
    of the values tried only W <= 1e-9; no gauge position, design-model size (3-9 nodes), Q/R
    weight, T (0.5-8 ms), slope-rate damping up to Table 7.2's or Kelvin-Voigt eta up to
    1e-4 s does."""
    controller = _controller(config, base)
    rows = [{"choice": "earlier design (root gauge, W = 1e-4)", "value": None,
             "spectral_radius": spectral_radius(config, EARLIER)},
            {"choice": "earlier design on the design model itself", "value": None,
             "spectral_radius": spectral_radius(config, EARLIER,
                                                plant_nodes=EARLIER.design_nodes)},
            {"choice": "chosen design", "value": None,
             "spectral_radius": spectral_radius(config, base)}]
    for W in (1e-9, 1e-10):
        rows.append({"choice": "root gauge, Kalman process noise W", "value": W,
                     "spectral_radius": spectral_radius(
                         config, replace(base, gauge_position=0.0, process_noise=W))})
    for label, name, values in VARIATIONS:
        for value in values:
            if name == "plant_nodes":
                rho = spectral_radius(config, base, plant_nodes=value, controller=controller)
            elif name == "slope_damping_scale":
                rho = spectral_radius(config, base, slope_damping_scale=value,
                                      controller=controller)
            elif name == "kelvin_voigt":
                rho = spectral_radius(config, base, slope_damping_scale=0.0, kelvin_voigt=value,
                                      controller=controller)
            else:
                rho = spectral_radius(config, replace(base, **{name: value}))
            rows.append({"choice": label, "value": value, "spectral_radius": rho})
    for row in rows:
        row["stable"] = bool(row["spectral_radius"] < 1)
    return rows


def stability_boundary(config: dict, base: LoopChoices = CHOSEN, *,
                       plant_nodes=(5, 9, 13, 17, 25, 33), sample_times=(1e-3, 2e-3, 4e-3),
                       damping_scales=(0.0, 0.1, 0.2, 0.5, 1.0)) -> list[dict]:
    """``rho`` of ``base``'s loop over plant nodes x sample time x slope-rate damping scale."""
    rows = []
    for T in sample_times:
        choices = replace(base, sample_time=T)
        controller = _controller(config, choices)
        for scale in damping_scales:
            for nodes in plant_nodes:
                rho = spectral_radius(config, choices, plant_nodes=nodes,
                                      slope_damping_scale=scale, controller=controller)
                rows.append({"sample_time_s": T, "slope_damping_scale": scale,
                             "plant_nodes": nodes, "spectral_radius": rho,
                             "stable": bool(rho < 1)})
    return rows


def reduced_measurement_run(config: dict | None = None) -> StudyData:
    config = config or load_config(preset=EXPERIMENT)
    choices = CHOSEN
    T = choices.sample_time
    gauge = f"curvature@{choices.gauge_position:g}"
    model = beam_model(config, choices.design_nodes, choices.gauge_position)
    n = 2 * (model.num_elastic + 1)
    # Reference state: the hub move with the beam in quasi-static equilibrium under the move's
    # acceleration, Omega q = -gamma theta_dd (the elastic rows of eq. 4.93 without q_dd); a
    # reference with straight-beam curvatures would make the curvature gains fight the bending
    # the move itself requires. Feedforward: the torque of that quasi-static motion.
    quasi_static = -np.linalg.solve(model.discretized.Omega, model.coupling)
    inertia = model.total_inertia

    def reference(t):
        angle, rate, accel = cycloidal_rest_to_rest(t, MOVE_ANGLE, MOVE_TIME)
        x_ref = np.zeros(n)
        x_ref[0], x_ref[n // 2] = angle, rate
        x_ref[1:n // 2] = quasi_static * accel
        return x_ref, np.array([inertia * accel])

    model, design_ss, controller = design_compensator(config, choices, reference)
    unobservable = uncontrollable_modes(design_ss.A.T, design_ss.C.T, stable_ok=False)
    unreachable = uncontrollable_modes(design_ss.A, design_ss.B, stable_ok=False)
    plant_model = beam_model(config, PLANT_NODES, choices.gauge_position)
    truth = plant_model.state_space()
    rho = closed_loop_spectral_radius(truth.select_outputs(measurements(choices)), controller)
    resolution = encoder_resolution(ENCODER_COUNTS)
    sensors = [linear_sensor("hub_angle", truth.output("hub_angle"), resolution=resolution),
               linear_sensor(gauge, truth.output(gauge), noise_std=GAUGE_NOISE)]
    result = run_sampled_loop(zoh_advance(truth, T), np.zeros(truth.num_states), controller,
                              sensors, sample_time=T, duration=DURATION, seed=1)
    t = result.time[:-1]
    x = result.states[:-1]
    tip_deflection = (truth.output("tip_angle") - truth.output("hub_angle")) @ x.T \
        * model.beam.length
    hub = x[:, 0]
    hub_ref = np.array([reference(tk)[0][0] for tk in t])
    curvature = truth.output(gauge) @ x.T
    curvature_est = design_ss.output(gauge) @ result.estimates.T
    after = t >= MOVE_TIME
    peak = np.max(np.abs(tip_deflection))
    outside = np.flatnonzero(after & (np.abs(tip_deflection) > 0.05 * peak))
    decay = float(t[outside[-1]] - MOVE_TIME) if outside.size else 0.0
    settled = t > 0.1   # after the estimator's initial transient
    est_error = curvature_est[settled] - curvature[settled]
    summary = {
        "observable": unobservable.size == 0, "controllable": unreachable.size == 0,
        "measurements": measurements(choices), "plant_nodes": PLANT_NODES,
        "model_nodes": model.discretized.num_nodes, "sample_time_s": T,
        "gauge_position_m": choices.gauge_position,
        "kalman_process_noise": choices.process_noise,
        "kalman_gauge_noise_rms_per_m": choices.gauge_noise,
        "encoder_counts_per_rev": ENCODER_COUNTS, "gauge_noise_rms_per_m": GAUGE_NOISE,
        "closed_loop_spectral_radius": rho,
        "max_abs_tip_deflection_m": peak,
        "tip_decay_time_to_5_percent_s": decay,
        "hub_tracking_rms_error_rad": float(np.sqrt(np.mean((hub - hub_ref) ** 2))),
        "final_hub_error_rad": float(hub[-1] - MOVE_ANGLE),
        "gauge_curvature_estimation_error_rms_over_signal_rms": float(
            np.sqrt(np.mean(est_error**2))
            / max(np.sqrt(np.mean(curvature[settled] ** 2)), 1e-30)),
        "max_abs_torque_Nm": float(np.max(np.abs(result.inputs))),
        "realtime_factor": result.realtime_factor,
        "spillover_table": spillover_table(config),
        "spillover_table_from_earlier_design": spillover_table(config, EARLIER),
        "stability_boundary": stability_boundary(config),
    }
    return StudyData({"run": {"time": t, "torque": result.inputs[:, 0], "hub_angle": hub,
                              "hub_angle_reference": hub_ref,
                              "hub_angle_measured": result.measurements[:, 0],
                              "gauge_curvature": curvature,
                              "gauge_curvature_measured": result.measurements[:, 1],
                              "gauge_curvature_estimate": curvature_est,
                              "tip_deflection": tip_deflection}}, summary,
                     {"time": "s", "torque": "N m", "hub_angle": "rad",
                      "hub_angle_reference": "rad", "hub_angle_measured": "rad",
                      "gauge_curvature": "1/m", "gauge_curvature_measured": "1/m",
                      "gauge_curvature_estimate": "1/m", "tip_deflection": "m"})


def exudyn_run(config: dict | None = None, *, duration: float = DURATION,
               elements: int = 16) -> StudyData:
    """The loop of :func:`reduced_measurement_run` (the same compensator, sensors, noise and
    move) on Exudyn's ANCF model of the Table 7.2 beam
    (:class:`flexmech.plants.exudyn_ancf.ExudynRotatingBeam`, ``elements`` cable elements, steps
    of T/10; the slope-rate damping matched on the first hub-beam mode), through the controller
    interface any plant can drive. The tip deflection is the tip node's displacement in the
    hub frame."""
    from flexmech.control.interface import DigitalController
    from flexmech.plants.exudyn_ancf import AncfOptions, ExudynRotatingBeam
    from flexmech.simulation.plant_loop import PlantSensor, encoder_sensor, run_with_plant

    config = config or load_config(preset=EXPERIMENT)
    choices = CHOSEN
    T = choices.sample_time
    model = beam_model(config, choices.design_nodes, choices.gauge_position)
    n = 2 * (model.num_elastic + 1)
    quasi_static = -np.linalg.solve(model.discretized.Omega, model.coupling)

    def reference(t):
        angle, rate, accel = cycloidal_rest_to_rest(t, MOVE_ANGLE, MOVE_TIME)
        x_ref = np.zeros(n)
        x_ref[0], x_ref[n // 2] = angle, rate
        x_ref[1:n // 2] = quasi_static * accel
        return x_ref, np.array([model.total_inertia * accel])

    model, design_ss, controller = design_compensator(config, choices, reference)
    gauge = f"curvature@{choices.gauge_position:g}"
    sensors = [encoder_sensor("hub_angle", ENCODER_COUNTS),
               PlantSensor(gauge, "curvature", "beam", choices.gauge_position,
                           noise_std=GAUGE_NOISE)]
    plant = ExudynRotatingBeam(beam_model(config, PLANT_NODES, choices.gauge_position),
                               options=AncfOptions(elements=elements, time_step=T / 10))
    run = run_with_plant(plant, DigitalController(controller, [s.name for s in sensors]),
                         sensors, lambda t: cycloidal_rest_to_rest(t, MOVE_ANGLE, MOVE_TIME),
                         sample_time=T, duration=duration, seed=1,
                         probes={"tip_deflection": lambda p: p.tip_deflection})
    t, tip = run.time, run.probes["tip_deflection"]
    peak = float(np.max(np.abs(tip)))
    outside = np.flatnonzero((t >= MOVE_TIME) & (np.abs(tip) > 0.05 * peak))
    hub_ref = run.reference[:, 0]
    summary = {"plant": "exudyn-ancf", "elements": elements, "time_step_s": T / 10,
               "bending_damping_N_m2_s": plant.bending_damping(),
               "sample_time_s": T, "gauge_position_m": choices.gauge_position,
               "max_abs_tip_deflection_m": peak,
               "tip_decay_time_to_5_percent_s": float(t[outside[-1]] - MOVE_TIME)
               if outside.size else 0.0,
               "hub_tracking_rms_error_rad": float(np.sqrt(np.mean((run.angle - hub_ref) ** 2))),
               "final_hub_error_rad": float(run.angle[-1] - MOVE_ANGLE),
               "max_abs_torque_Nm": float(np.max(np.abs(run.torque))),
               "realtime_factor": run.realtime_factor}
    return StudyData({"run": {"time": t, "torque": run.torque, "hub_angle": run.angle,
                              "hub_angle_reference": hub_ref, "tip_deflection": tip,
                              "gauge_curvature_measured": run.measurements[:, 1]}}, summary,
                     {"time": "s", "torque": "N m", "hub_angle": "rad",
                      "hub_angle_reference": "rad", "tip_deflection": "m",
                      "gauge_curvature_measured": "1/m"})


register(Study("fig7.8", "Rotating beam, reduced measurements: torque", reduced_measurement_run,
               lambda d: time_series(d, [("torque", "applied torque")],
                                     "Fig. 7.8: LQG torque, rotating beam", "torque τ [N m]"),
               preset=EXPERIMENT))
register(Study("fig7.9", "Rotating beam, reduced measurements: hub angle",
               reduced_measurement_run,
               lambda d: time_series(d, [("hub_angle", "hub angle", "true"),
                                         ("hub_angle_reference", "reference", "reference")],
                                     "Fig. 7.9: hub angle", "hub angle θ [rad]"),
               preset=EXPERIMENT))
register(Study("fig7.10", "Rotating beam, reduced measurements: gauge curvature",
               reduced_measurement_run,
               lambda d: time_series(d, [("gauge_curvature_measured", "strain gauge",
                                          "measured"),
                                         ("gauge_curvature", "true", "true"),
                                         ("gauge_curvature_estimate", "Kalman estimate",
                                          "estimate")],
                                     "Fig. 7.10: curvature at the strain gauge",
                                     "curvature u''(x_g) [1/m]",
                                     difference_from="gauge_curvature"),
               preset=EXPERIMENT))
register(Study("rotating-beam-exudyn", "Rotating beam, reduced-measurement LQG on Exudyn's ANCF "
               "beam: tip deflection", exudyn_run,
               lambda d: time_series(d, [("tip_deflection", "tip deflection (Exudyn)")],
                                     "Reduced-measurement LQG on the Exudyn beam",
                                     "tip deflection [m]"),
               preset=EXPERIMENT))
