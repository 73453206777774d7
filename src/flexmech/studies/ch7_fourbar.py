"""Chapter 7 studies of the flexible four-bar in closed loop (Secs. 7.1, 7.4.1, 7.5.2).

* ``fig7.1``: the desired crank speed (a step to ``drive.crank_speed``) and the consequent
  angular accelerations of coupler and rocker of the rigid linkage, ``theta_i_ddot = L_i W^2``
  (velocity/acceleration coefficients of :class:`~flexmech.mechanisms.fourbar.rigid.RigidFourBar`).
* ``fig7.4``-``fig7.7``: the NOC-LQG run (Fig. 6.1) -- torque, crank speed, midspan curvatures of
  coupler and rocker (true, measured by the gauge, Kalman estimate). The JSON of the estimation
  figures ``fig7.6``/``fig7.7`` also compares issue 5's curvature-rate estimate (error RMS over
  signal RMS after 1 s, threshold 10 %) for the config's sensors and for the change that closes
  it on the preset (:data:`CLOSING_CHANGE`, measured in ``flexmech/control/noc_lqg.py``).
* ``fig7.14``: the ZN PID run (Sec. 7.5.2) -- true and measured (finite-difference, optionally
  filtered) crank speed.
* ``fig7.15``: midspan curvatures under NOC-LQG and PID at the same set speed; the JSON reports
  both RMS ratios PID / NOC-LQG after the settling time (the thesis: "almost ten times").
* ``fig7.16``: NOC-LQG crank speed at ``FIG7_16_SPEED_FACTORS`` times the set speed with the
  same controller settings; the JSON gives the notch size (largest speed error after settling)
  at each speed.

Every run uses the config's ``[simulation]``, ``[sensors]`` and ``[controller]`` tables; the
runs are cached per (config, controller, speed) for the life of the process, so the figures of
one run are computed once.
"""

from __future__ import annotations

import copy
import json
import math

import numpy as np

from flexmech.experiments.fourbar_config import run_from_config
from flexmech.experiments.fourbar_loop import FourBarLoopResult, midspan_node, vibration_metrics
from flexmech.io.config import load_config
from flexmech.mechanisms.fourbar.dynamics import FourBarModel
from flexmech.mechanisms.fourbar.geometry import from_config
from flexmech.mechanisms.fourbar.rigid import RigidFourBar
from flexmech.studies import Study, StudyData, register
from flexmech.studies.plots import figure, finish, time_series

PRESET = "cho1995-fourbar"
#: Multiples of ``drive.crank_speed`` for Fig. 7.16 (the thesis' speeds are not legible).
FIG7_16_SPEED_FACTORS = (0.6, 1.0, 1.4)

#: Issue 5's threshold on the curvature-rate estimate: error RMS / signal RMS after 1 s.
RATE_ESTIMATE_THRESHOLD = 0.10
#: The change that brings the curvature-rate estimate of the preset (5-node links) under the
#: threshold (measured in flexmech/control/noc_lqg.py, tested in
#: tests/experiments/test_fourbar_loop.py): a gauge at the quarter point of each flexible link
#: beside the midspan one, sampling at 500 Hz (above twice the 143 Hz highest mode), and a Kalman
#: filter whose torque-disturbance intensity matches the simulated plant, which has none.
CLOSING_CHANGE = {"sample_time": 0.002, "torque_noise": 0.0, "gauges": ("quarter", "midspan")}

_RUNS: dict[str, FourBarLoopResult] = {}


def closed_loop_run(config: dict, controller: str) -> FourBarLoopResult:
    """The closed-loop run of ``config`` with ``controller``, computed once per process."""
    key = json.dumps(config, sort_keys=True, default=str) + controller
    if key not in _RUNS:
        _RUNS[key] = run_from_config(config, controller=controller)
    return _RUNS[key]


def _config(config: dict | None) -> dict:
    return config if config is not None else load_config(preset=PRESET)


def _headline(result: FourBarLoopResult) -> dict:
    keys = ("rms_speed_error_rad_s", "rms_curvature_coupler_mid", "rms_curvature_rocker_mid",
            "max_abs_torque_Nm", "settling_time_s", "max_abs_speed_error_after_settling_rad_s",
            "saturated_fraction", "sample_time_s", "duration_s", "crank_speed_rad_s",
            "sampling_too_slow", "highest_resonance_hz", "realtime_factor")
    return {k: result.metrics[k] for k in keys if k in result.metrics}


# ---------------------------------------------------------------------------- fig 7.1
def desired_trajectory(config: dict | None = None) -> StudyData:
    config = _config(config)
    rigid = RigidFourBar.from_fourbar(from_config(config))
    speed = config["drive"]["crank_speed"]
    theta0 = config["drive"]["initial_angle"]
    duration = config["simulation"]["duration"]
    time = np.linspace(0.0, duration, 1001)
    angle = theta0 + speed * time
    coeffs = np.array([rigid.coefficients(float(a)) for a in angle])
    coupler_acc = coeffs[:, 4] * speed**2        # theta3_ddot = L3 W^2 (theta2_ddot = 0)
    rocker_acc = coeffs[:, 5] * speed**2
    toggles = {t["type"]: t["crank_angle_rad"] for t in rigid.toggle_angles()}
    summary = {"crank_speed_rad_s": speed, "period_s": 2 * math.pi / abs(speed),
               "max_abs_coupler_acceleration_rad_s2": float(np.max(np.abs(coupler_acc))),
               "max_abs_rocker_acceleration_rad_s2": float(np.max(np.abs(rocker_acc))),
               "toggle_crank_angles_rad": toggles}
    return StudyData({"trajectory": {"time": time, "crank_speed": np.full_like(time, speed),
                                     "crank_angle": angle, "coupler_acceleration": coupler_acc,
                                     "rocker_acceleration": rocker_acc}}, summary,
                     {"time": "s", "crank_speed": "rad/s", "crank_angle": "rad",
                      "coupler_acceleration": "rad/s^2", "rocker_acceleration": "rad/s^2"})


def plot_desired(data: StudyData):
    s = data.tables["trajectory"]
    fig, axes = figure(2, 1, height=6.0, sharex=True)
    axes[0].plot(s["time"], s["crank_speed"], label="desired crank speed")
    finish(fig, axes[0], title="Fig. 7.1: desired trajectory", xlabel="",
           ylabel="crank speed [rad/s]")
    axes[1].plot(s["time"], s["coupler_acceleration"], label="coupler")
    axes[1].plot(s["time"], s["rocker_acceleration"], label="rocker")
    return finish(fig, axes[1], title="", xlabel="time t [s]",
                  ylabel="angular acceleration [rad/s²]")


# ---------------------------------------------------------------------------- figs 7.4-7.7
def noc_lqg_run(config: dict | None = None) -> StudyData:
    config = _config(config)
    result = closed_loop_run(config, "noc-lqg")
    r = result.states.shape[1] // 2
    table = {"time": result.time, "torque": result.torque,
             "crank_speed": result.states[:, r], "crank_speed_reference": result.reference[:, 1],
             "crank_speed_estimate": result.estimates[:, result.estimates.shape[1] // 2],
             "crank_speed_measured": result.measured_rate}
    units = {"time": "s", "torque": "N m", "crank_speed": "rad/s",
             "crank_speed_reference": "rad/s", "crank_speed_estimate": "rad/s",
             "crank_speed_measured": "rad/s"}
    for link, node in result.midspan_nodes.items():
        table[f"{link}_mid_curvature"] = result.curvatures[link][:, node]
        units[f"{link}_mid_curvature"] = "1/m"
        name = f"{link}_curvature@{midspan_node(result.design, link)}"   # the design's node
        if name in result.channel_names:
            table[f"{link}_mid_curvature_measured"] = \
                result.measurements[:, result.channel_names.index(name)]
            units[f"{link}_mid_curvature_measured"] = "1/m"
        table[f"{link}_mid_curvature_estimate"] = result.estimated_curvature(link, node)
        units[f"{link}_mid_curvature_estimate"] = "1/m"
    summary = _headline(result) | {
        k: v for k, v in result.metrics.items() if "estimation_error_ratio" in k}
    return StudyData({"run": table}, summary, units)


def closing_config(config: dict) -> dict:
    """``config`` with :data:`CLOSING_CHANGE` applied (gauges at the quarter point and the
    midspan of every flexible link, 500 Hz, ``controller.torque_noise = 0``) and the compiled
    plant backend (same result as the plain one to 1e-6 of each state, see
    tests/experiments/test_fourbar_loop.py; 20 times faster here). A link with a single interior
    node (3 nodes) has no quarter-point node distinct from the midspan and keeps one gauge."""
    model = FourBarModel(from_config(config))
    links, nodes = [], []
    for name, beam in zip(("crank", "coupler", "rocker"), model.fourbar.beams, strict=True):
        if beam is None or name not in config["sensors"]["gauge_links"]:
            continue
        mid = midspan_node(model, name)
        interior = np.arange(1, beam.x.size - 1)
        quarter = int(interior[np.argmin(np.abs(beam.x[interior] - beam.properties.length / 4))])
        for node in sorted({quarter, mid}):
            links.append(name)
            nodes.append(node)
    cfg = copy.deepcopy(config)
    cfg["sensors"]["gauge_links"], cfg["sensors"]["gauge_nodes"] = links, nodes
    cfg["simulation"]["sample_time"] = CLOSING_CHANGE["sample_time"]
    cfg["simulation"]["backend"] = "compiled"
    cfg["controller"]["torque_noise"] = CLOSING_CHANGE["torque_noise"]
    return cfg


def _rate_estimate(config: dict, result: FourBarLoopResult) -> dict:
    m = result.metrics
    ratio = m.get("curvature_rate_estimation_error_ratio", math.nan)
    return {"gauges": [f"{link}@{node}" for link, node in
                       zip(config["sensors"]["gauge_links"], config["sensors"]["gauge_nodes"],
                           strict=True)],
            "encoder_counts": config["sensors"]["encoder_counts"],
            "gauge_noise_1_m": config["sensors"]["gauge_noise"],
            "sample_rate_hz": 1.0 / config["simulation"]["sample_time"],
            "controller_torque_noise": config["controller"]["torque_noise"],
            "plant_backend": config["simulation"]["backend"],
            "duration_s": config["simulation"]["duration"],
            "curvature_rate_estimation_error_ratio": ratio,
            **{k: v for k, v in m.items() if k.endswith("_mid_curvature_rate_estimation_error_ratio")},
            "below_threshold": bool(ratio < RATE_ESTIMATE_THRESHOLD)}


def estimation_run(config: dict | None = None) -> StudyData:
    """:func:`noc_lqg_run` plus, in the summary, issue 5's curvature-rate estimate for the
    config's sensors (``issue_setup``) and with :data:`CLOSING_CHANGE` (``closing_change``).

    Node indices count from 0 at the proximal joint, ends included (5 nodes: 1 = quarter point,
    2 = midspan). The ratios are those of ``metrics`` (all curvature-rate coordinates; and the
    rate of each link's midspan curvature), over ``t >= 1 s``.
    """
    config = _config(config)
    data = noc_lqg_run(config)
    closing = closing_config(config)
    summary = dict(data.summary)
    summary["curvature_rate_estimate"] = {
        "threshold": RATE_ESTIMATE_THRESHOLD,
        "issue_setup": _rate_estimate(config, closed_loop_run(config, "noc-lqg")),
        "closing_change": _rate_estimate(closing, closed_loop_run(closing, "noc-lqg")),
        "closing_change_is": "a quarter-point gauge beside the midspan one on each flexible "
                             "link, 500 Hz sampling, Kalman torque-disturbance intensity 0 "
                             "(the simulated plant has no torque disturbance)"}
    return StudyData(data.tables, summary, data.units)


# ---------------------------------------------------------------------------- fig 7.14
def pid_run(config: dict | None = None) -> StudyData:
    config = _config(config)
    result = closed_loop_run(config, "pid")
    r = result.states.shape[1] // 2
    table = {"time": result.time, "crank_speed": result.states[:, r],
             "crank_speed_reference": result.reference[:, 1],
             "crank_speed_measured": result.measured_rate, "torque": result.torque}
    units = {"time": "s", "crank_speed": "rad/s", "crank_speed_reference": "rad/s",
             "crank_speed_measured": "rad/s", "torque": "N m"}
    summary = _headline(result) | {k: v for k, v in result.metrics.items()
                                   if k.startswith("pid_")}
    summary["rate_source"] = config["sensors"]["crank_rate"]
    return StudyData({"run": table}, summary, units)


# ---------------------------------------------------------------------------- fig 7.15
def comparison(config: dict | None = None) -> StudyData:
    config = _config(config)
    noc = closed_loop_run(config, "noc-lqg")
    pid = closed_loop_run(config, "pid")
    table = {"time": noc.time}
    units = {"time": "s"}
    summary: dict = {"noc_lqg": _headline(noc), "pid": _headline(pid)}
    for link in noc.midspan_nodes:
        for name, result in (("noc_lqg", noc), ("pid", pid)):
            table[f"{link}_mid_curvature_{name}"] = \
                result.curvatures[link][:, result.midspan_nodes[link]]
            units[f"{link}_mid_curvature_{name}"] = "1/m"
        key = f"rms_curvature_{link}_mid"
        summary[f"rms_ratio_pid_over_noc_lqg_{link}"] = pid.metrics[key] / noc.metrics[key]
    # The curvature split into the quasi-static bending of the motion at the set speed, which
    # neither controller can remove while it holds the speed, and the vibration about it.
    settling = config["simulation"]["settling_time"]
    parts = {name: vibration_metrics(result, result.plant or result.design,
                                     settling_time=settling)
             for name, result in (("noc_lqg", noc), ("pid", pid))}
    for name, values in parts.items():
        summary[name].update(values)
    for link in noc.midspan_nodes:
        key = f"rms_vibration_{link}_mid"
        summary[f"rms_vibration_ratio_pid_over_noc_lqg_{link}"] = \
            parts["pid"][key] / parts["noc_lqg"][key]
    summary["plant"] = noc.metrics["plant"]
    summary["thesis_ratio"] = "about 10 (Sec. 7.5.2)"
    return StudyData({"curvatures": table}, summary, units)


def plot_comparison(data: StudyData):
    s = data.tables["curvatures"]
    links = sorted({k.split("_mid_")[0] for k in s if "_mid_" in k})
    fig, axes = figure(len(links), 2, height=3.0 * len(links), sharex=True, sharey="row")
    axes = np.atleast_2d(axes)
    for i, link in enumerate(links):
        for j, (name, label) in enumerate((("noc_lqg", "NOC-LQG"), ("pid", "PID"))):
            axes[i, j].plot(s["time"], s[f"{link}_mid_curvature_{name}"], lw=0.8)
            axes[i, j].set_title(f"{label}: {link} midspan")
            axes[i, j].set_xlabel("time t [s]" if i == len(links) - 1 else "")
            axes[i, j].set_ylabel("curvature [1/m]" if j == 0 else "")
            axes[i, j].grid(True, which="both", alpha=0.3)
    # The suptitle before the layout: tight_layout then leaves room for it above the titles.
    fig.suptitle("Fig. 7.15: midspan curvatures, NOC-LQG (left) and PID (right)")
    fig.tight_layout()
    return fig


# ---------------------------------------------------------------------------- fig 7.16
def speeds(config: dict | None = None) -> StudyData:
    config = _config(config)
    base = config["drive"]["crank_speed"]
    table: dict = {}
    units = {"time": "s"}
    per_speed = []
    for factor in FIG7_16_SPEED_FACTORS:
        cfg = copy.deepcopy(config)
        cfg["drive"]["crank_speed"] = base * factor
        result = closed_loop_run(cfg, "noc-lqg")
        r = result.states.shape[1] // 2
        table.setdefault("time", result.time)
        name = f"crank_speed_{base * factor:.4g}"
        table[name] = result.states[:, r]
        units[name] = "rad/s"
        per_speed.append({"crank_speed_rad_s": base * factor,
                          "rms_speed_error_rad_s": result.metrics["rms_speed_error_rad_s"],
                          "notch_rad_s": result.metrics["max_abs_speed_error_after_settling_rad_s"],
                          "rms_curvature_coupler_mid": result.metrics["rms_curvature_coupler_mid"],
                          "rms_curvature_rocker_mid": result.metrics["rms_curvature_rocker_mid"]})
    notches = [p["notch_rad_s"] for p in per_speed]
    summary = {"runs": per_speed,
               "notch_grows_with_speed": bool(all(np.diff(notches) > 0))}
    return StudyData({"speeds": table}, summary, units)


def plot_speeds(data: StudyData):
    s = data.tables["speeds"]
    fig, ax = figure()
    for name in s:
        if name != "time":
            ax.plot(s["time"], s[name], lw=1.0, label=f"W = {name.rsplit('_', 1)[1]} rad/s")
    return finish(fig, ax, title="Fig. 7.16: crank speed at several set speeds (NOC-LQG)",
                  xlabel="time t [s]", ylabel="crank speed [rad/s]")


def _study(name, title, compute, plot):
    return register(Study(name, title, compute, plot, model="fourbar", preset=PRESET))


_study("fig7.1", "Desired crank speed and the consequent coupler/rocker accelerations",
       desired_trajectory, plot_desired)
_study("fig7.4", "NOC-LQG: crank torque", noc_lqg_run,
       lambda d: time_series(d, [("torque", "applied torque")],
                              "Fig. 7.4: torque, NOC-LQG", "torque τ [N m]"))
_study("fig7.5", "NOC-LQG: crank speed", noc_lqg_run,
       lambda d: time_series(d, [("crank_speed_measured", "measured (encoder difference)",
                                   "measured"),
                                  ("crank_speed", "true", "true"),
                                  ("crank_speed_reference", "desired", "reference"),
                                  ("crank_speed_estimate", "Kalman estimate", "estimate")],
                              "Fig. 7.5: crank speed, NOC-LQG", "crank speed [rad/s]",
                              difference_from="crank_speed"))


def _midspan_estimate_plot(link: str, figure: str):
    """Fig. 7.6 / 7.7: a link's midspan curvature as the gauge measures it, as it is, and as
    the Kalman filter estimates it (with the difference from the true curvature)."""
    name = f"{link}_mid_curvature"
    return lambda d: time_series(d, [(f"{name}_measured", "strain gauge", "measured"),
                                     (name, "true", "true"),
                                     (f"{name}_estimate", "Kalman estimate", "estimate")],
                                 f"Fig. {figure}: {link} midspan curvature", "curvature [1/m]",
                                 difference_from=name)


_study("fig7.6", "NOC-LQG: coupler midspan curvature", estimation_run,
       _midspan_estimate_plot("coupler", "7.6"))
_study("fig7.7", "NOC-LQG: rocker midspan curvature", estimation_run,
       _midspan_estimate_plot("rocker", "7.7"))
_study("fig7.14", "PID (the preset's controller.pid_rule, SIMC): crank speed", pid_run,
       lambda d: time_series(d, [("crank_speed_measured", "measured (encoder difference)",
                                   "measured"),
                                  ("crank_speed", "true", "true"),
                                  ("crank_speed_reference", "desired", "reference")],
                              "Fig. 7.14: crank speed, PID", "crank speed [rad/s]"))
_study("fig7.15", "Midspan curvatures, NOC-LQG vs PID (RMS ratios)", comparison,
       plot_comparison)
_study("fig7.16", "NOC-LQG crank speed at several set speeds", speeds, plot_speeds)
