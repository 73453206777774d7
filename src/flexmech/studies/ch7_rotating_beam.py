"""Rotating beam under Euler-form LQG with reduced measurements (Sec. 7.4.2, Figs. 7.8-7.10).

The controller's model is the config's spline beam (Table 7.2: 5 nodes, damping 0.0095); it
measures only the hub angle (encoder) and the root curvature (one strain gauge). The simulated
plant is a spline model of the same beam with ``PLANT_NODES`` nodes (see the note there on
spillover). The hub follows a cycloidal rest-to-rest move; the study reports
observability and controllability of the design model, tracking error, the tip-vibration decay
time after the move and the Kalman estimation error.

Choices the thesis leaves open (documented here, shown in the JSON): a 4096-count encoder, a
strain-gauge noise of 1e-3 1/m rms, a torque process noise of intensity ``estimator.process_noise``,
T = 2 ms (500 Hz; at the four-bar's 200 Hz the 4th mode of the 5-node model, 143 Hz, would alias), a 1 rad move in 1 s.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from flexmech.control.compensator import euler_lqg
from flexmech.control.design import weights
from flexmech.control.lq import uncontrollable_modes
from flexmech.io.config import load_config
from flexmech.mechanisms.rotating_beam import from_config
from flexmech.simulation.sampled_data import simulate_sampled
from flexmech.simulation.sensors import encoder_resolution, linear_sensor
from flexmech.simulation.trajectories import cycloidal_rest_to_rest
from flexmech.studies import Study, StudyData, register
from flexmech.studies.plots import time_series

# The simulated plant is the design model itself (nominal case). With a 9-node plant the loop is
# unstable at 500 Hz (divergence at t = 0.08 s): the root strain gauge sees the unmodelled modes
# (up to 2760 rad/s, above the 250 Hz Nyquist rate) and the slope-rate damping of eq. (4.3)
# barely damps them -- the observation spillover of Sec. 5.3. Closing that needs an
# anti-aliasing filter or a design model with more nodes; it is left open (issue 5).
PLANT_NODES = 5
EXPERIMENT = "cho1995-rotating-beam-experiment"
SAMPLE_TIME = 0.002   # 500 Hz: the 5-node model's 4th mode (900 rad/s, 143 Hz) needs T < 3.5 ms
MOVE_ANGLE, MOVE_TIME, DURATION = 1.0, 1.0, 3.0
ENCODER_COUNTS = 4096
GAUGE_NOISE = 1e-3


def reduced_measurement_run(config: dict | None = None) -> StudyData:
    config = config or load_config(preset=EXPERIMENT)
    model = replace(from_config(config), strain_gauges=(0.0,))
    plant_model = replace(model, nodes=PLANT_NODES)
    design_ss = model.state_space().select_outputs(["hub_angle", "curvature@0"])
    truth = plant_model.state_space()
    n = design_ss.num_states
    unobservable = uncontrollable_modes(design_ss.A.T, design_ss.C.T, stable_ok=False)
    unreachable = uncontrollable_modes(design_ss.A, design_ss.B, stable_ok=False)
    w = config["design"]
    Q = weights(n // 2, w["q_position"], w["q_velocity"])
    resolution = encoder_resolution(ENCODER_COUNTS)
    sigma = np.array([resolution / np.sqrt(12.0), GAUGE_NOISE])
    V = np.diag(sigma**2 * SAMPLE_TIME)           # R_q = V / T equals the per-sample variance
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

    controller = euler_lqg(design_ss.A, design_ss.B, design_ss.C, Q, w["r"],
                           [[config["estimator"]["process_noise"]]], V, SAMPLE_TIME,
                           reference=reference)
    sensors = [linear_sensor("hub_angle", truth.output("hub_angle"), resolution=resolution),
               linear_sensor("curvature@0", truth.output("curvature@0"), noise_std=GAUGE_NOISE)]
    result = simulate_sampled(lambda t, x, u, p: truth.A @ x + truth.B @ u,
                              np.zeros(truth.num_states), controller, sensors,
                              sample_time=SAMPLE_TIME, duration=DURATION, seed=1)
    t = result.time[:-1]
    x = result.states[:-1]
    tip_deflection = (truth.output("tip_angle") - truth.output("hub_angle")) @ x.T * model.beam.length
    hub = x[:, 0]
    hub_ref = np.array([reference(tk)[0][0] for tk in t])
    root = truth.output("curvature@0") @ x.T
    root_est = design_ss.output("curvature@0") @ result.estimates.T
    after = t >= MOVE_TIME
    peak = np.max(np.abs(tip_deflection))
    outside = np.flatnonzero(after & (np.abs(tip_deflection) > 0.05 * peak))
    decay = float(t[outside[-1]] - MOVE_TIME) if outside.size else 0.0
    settled = t > 0.1   # after the estimator's initial transient
    est_error = root_est[settled] - root[settled]
    summary = {
        "observable": unobservable.size == 0, "controllable": unreachable.size == 0,
        "measurements": ["hub_angle", "curvature@0"], "plant_nodes": PLANT_NODES,
        "model_nodes": model.discretized.num_nodes, "sample_time_s": SAMPLE_TIME,
        "encoder_counts_per_rev": ENCODER_COUNTS, "gauge_noise_rms_per_m": GAUGE_NOISE,
        "max_abs_tip_deflection_m": peak,
        "tip_decay_time_to_5_percent_s": decay,
        "hub_tracking_rms_error_rad": float(np.sqrt(np.mean((hub - hub_ref) ** 2))),
        "final_hub_error_rad": float(hub[-1] - MOVE_ANGLE),
        "root_curvature_estimation_error_rms_over_signal_rms": float(
            np.sqrt(np.mean(est_error**2)) / max(np.sqrt(np.mean(root[settled] ** 2)), 1e-30)),
        "max_abs_torque_Nm": float(np.max(np.abs(result.inputs))),
        "realtime_factor": result.realtime_factor,
    }
    return StudyData({"run": {"time": t, "torque": result.inputs[:, 0], "hub_angle": hub,
                              "hub_angle_reference": hub_ref,
                              "hub_angle_measured": result.measurements[:, 0],
                              "root_curvature": root,
                              "root_curvature_measured": result.measurements[:, 1],
                              "root_curvature_estimate": root_est,
                              "tip_deflection": tip_deflection}}, summary,
                     {"time": "s", "torque": "N m", "hub_angle": "rad",
                      "hub_angle_reference": "rad", "hub_angle_measured": "rad",
                      "root_curvature": "1/m", "root_curvature_measured": "1/m",
                      "root_curvature_estimate": "1/m", "tip_deflection": "m"})




register(Study("fig7.8", "Rotating beam, reduced measurements: torque", reduced_measurement_run,
               lambda d: time_series(d, [("torque", "applied torque")],
                               "Fig. 7.8: LQG torque, rotating beam", "torque τ [N m]"),
               preset=EXPERIMENT))
register(Study("fig7.9", "Rotating beam, reduced measurements: hub angle",
               reduced_measurement_run,
               lambda d: time_series(d, [("hub_angle", "hub angle"),
                                   ("hub_angle_reference", "reference")],
                               "Fig. 7.9: hub angle", "hub angle θ [rad]"), preset=EXPERIMENT))
register(Study("fig7.10", "Rotating beam, reduced measurements: root curvature",
               reduced_measurement_run,
               lambda d: time_series(d, [("root_curvature_measured", "strain gauge"),
                                   ("root_curvature", "true"),
                                   ("root_curvature_estimate", "Kalman estimate")],
                               "Fig. 7.10: curvature at the root", "curvature u''(0) [1/m]"),
               preset=EXPERIMENT))
