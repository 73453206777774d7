"""Study ``fig7.11``: the rigid-body torque applied open loop to the flexible four-bar (Sec. 7.5.1).

The thesis' procedure: (1) specify the desired crank motion; (2) compute the torque that drives
the *rigid* mechanism through it (inverse dynamics); (3) apply that torque to the flexible
mechanism. Fig. 7.11 shows the simulated crank speed against the desired one, with the toggle
configurations (types A and B, Figs. 7.12-7.13) marked, and the rigid-body torque profile.

The desired motion here is the smooth spin-up of ``[drive]`` (the thesis' step in speed would
need an impulsive torque), from rest to ``crank_speed`` over ``spin_up_time``.
"""

from __future__ import annotations

import math

import numpy as np

from flexmech.io.config import load_config
from flexmech.mechanisms.fourbar.dynamics import CrankTrajectory, FourBarModel
from flexmech.mechanisms.fourbar.geometry import from_config
from flexmech.mechanisms.fourbar.rigid import RigidFourBar
from flexmech.mechanisms.spinning_beam import SpinUpProfile
from flexmech.simulation.open_loop import simulate
from flexmech.studies import Study, StudyData, register
from flexmech.studies.plots import figure


def _crossing_times(time: np.ndarray, angle: np.ndarray, targets: list[float]) -> list[float]:
    """Times at which the unwrapped ``angle`` passes ``target + 2 pi k`` (linear interpolation)."""
    out = []
    for target in targets:
        lo = math.floor((np.min(angle) - target) / (2 * math.pi))
        hi = math.ceil((np.max(angle) - target) / (2 * math.pi))
        for k in range(lo, hi + 1):
            level = target + 2 * math.pi * k
            shifted = angle - level
            idx = np.nonzero(np.sign(shifted[:-1]) * np.sign(shifted[1:]) < 0)[0]
            for i in idx:
                frac = shifted[i] / (shifted[i] - shifted[i + 1])
                out.append(float(time[i] + frac * (time[i + 1] - time[i])))
    return sorted(out)


def compute(config: dict | None = None) -> StudyData:
    """Rigid inverse-dynamics torque, then the flexible mechanism driven by it open loop."""
    config = config or load_config(model="fourbar")
    fourbar = from_config(config)
    drive = config["drive"]
    crank = CrankTrajectory(SpinUpProfile(drive["crank_speed"], drive["spin_up_time"]),
                            drive["initial_angle"])
    rigid = RigidFourBar.from_fourbar(fourbar)
    model = FourBarModel(fourbar)
    duration = drive["duration"]
    times = np.linspace(0.0, duration, int(round(duration / drive["output_step"])) + 1)
    initial = np.zeros(model.num_dof)
    initial[0] = drive["initial_angle"]
    response = simulate(model, drive="torque", duration=duration, initial_phi=initial,
                        torque=lambda t, x: rigid.inverse_dynamics(*crank(t)),
                        output_times=times, method=drive["method"], rtol=drive["rtol"],
                        atol=drive["atol"])
    desired = np.array([crank(t) for t in response.time])
    toggles = rigid.toggle_angles()
    kinds = {t["type"]: t["crank_angle_rad"] for t in toggles}
    series = {"time": response.time, "desired_crank_rate": desired[:, 1],
              "crank_rate": response.v[:, 0], "desired_crank_angle": desired[:, 0],
              "crank_angle": response.phi[:, 0], "rigid_torque": response.torque}
    mids = {}
    names = [n for n, b in zip(("crank", "coupler", "rocker"), fourbar.beams, strict=True)
             if b is not None]
    for name, beam, curvature in zip(names, [b for b in fourbar.beams if b is not None],
                                     model.nodal_curvatures(response.phi), strict=True):
        k = int(np.argmin(np.abs(beam.x - beam.properties.length / 2)))
        series[f"{name}_midspan_curvature"] = curvature[:, k]
        mids[name] = float(np.max(np.abs(curvature[:, k])))
    error = response.v[:, 0] - desired[:, 1]
    summary = {
        "crank_speed_rad_s": drive["crank_speed"], "spin_up_time_s": drive["spin_up_time"],
        "duration_s": duration, "grashof_class": fourbar.grashof_class,
        "toggle_crank_angles_rad": {kind: angle for kind, angle in kinds.items()},
        "toggle_times_desired_s": {kind: _crossing_times(response.time, desired[:, 0], [angle])
                                   for kind, angle in kinds.items()},
        "toggle_times_simulated_s": {kind: _crossing_times(response.time, response.phi[:, 0],
                                                           [angle])
                                     for kind, angle in kinds.items()},
        "max_abs_rate_error_rad_s": float(np.max(np.abs(error))),
        "final_rate_error_rad_s": float(error[-1]),
        "final_angle_error_rad": float(response.phi[-1, 0] - desired[-1, 0]),
        "max_abs_rigid_torque_Nm": float(np.max(np.abs(response.torque))),
        "max_abs_midspan_curvature_per_m": mids,
        "max_loop_residual_m": float(np.max(response.loop_residual)),
    }
    units = {"time": "s", "desired_crank_rate": "rad/s", "crank_rate": "rad/s",
             "desired_crank_angle": "rad", "crank_angle": "rad", "rigid_torque": "N m",
             **{f"{n}_midspan_curvature": "1/m" for n in names}}
    return StudyData({"series": series}, summary, units)


def plot(data: StudyData):
    """Crank speed (desired dashed, simulated solid) with toggle times, and the rigid torque."""
    s = data.tables["series"]
    fig, (top, bottom) = figure(2, 1, height=6.5, sharex=True)
    t = s["time"]
    top.plot(t, s["crank_rate"], label="flexible mechanism, rigid-body torque")
    top.plot(t, s["desired_crank_rate"], "k--", lw=0.9, label="desired")
    styles = {"A": ("tab:red", "type A (extended)"), "B": ("tab:green", "type B (folded)")}
    for kind, times in data.summary["toggle_times_desired_s"].items():
        color, label = styles.get(kind, ("0.5", kind))
        for i, time in enumerate(times):
            for ax in (top, bottom):
                ax.axvline(time, color=color, ls="--", lw=0.7,
                           label=label if (ax is top and i == 0) else None)
    top.set_ylabel("crank speed [rad/s]")
    top.set_title("Fig. 7.11: rigid-body inverse-dynamics torque applied open loop")
    top.grid(True, alpha=0.3)
    top.legend(loc="best", fontsize="small")
    bottom.plot(t, s["rigid_torque"])
    bottom.set_xlabel("time t [s]")
    bottom.set_ylabel("rigid-body torque [N m]")
    bottom.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig


STUDY = register(Study("fig7.11", "Rigid-body torque applied open loop to the flexible four-bar "
                       "(Sec. 7.5.1)", compute, plot, model="fourbar"))
