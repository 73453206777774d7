"""Robustness envelope of the NOC-LQG and the PID: plants the controllers were not designed on.

Both controllers are designed (NOC-LQG) or tuned (PID) on the config's design model, the
preset's 5-node links. Each is then run against a set of plants (:data:`PLANTS`), at three set
speeds (:data:`SPEEDS`: the thesis' 2.4166 rad/s and 0.6 / 1.4 times it): the default truth
plant of ``[plant]`` (17 nodes a link, chord shortening, 0.5 % modal damping), the same plant
with its mass per length or flexural rigidity off by +-10 % or its joint masses off by +-50 %,
with 9 nodes (2 x the design's intervals) instead of 17 (4 x), without chord shortening, and
the design model itself (the consistency check the others are measured against).

A run is *stable* when it neither diverged nor lost tracking
(:func:`~flexmech.experiments.fourbar_loop.tracking_failure`); its performance is the RMS speed
error and midspan curvatures after the settling time, and the midspan curvature split into
its quasi-static part (the bending the links' inertia imposes at the set speed, which no
controller that holds the speed can remove) and its vibration
(:func:`~flexmech.experiments.fourbar_loop.vibration_metrics`). The summary gives, for every
plant and speed, the PID / NOC-LQG ratios of the midspan RMS (the thesis reports about 10 on
the rig, Sec. 7.5.2) and of the vibration RMS, and the worst case over the envelope.
"""

from __future__ import annotations

import math

import numpy as np

from flexmech.errors import SimulationError
from flexmech.experiments import CONTROLLERS
from flexmech.experiments.fourbar_config import run_from_config
from flexmech.experiments.fourbar_loop import vibration_metrics
from flexmech.io.config import load_config, with_overrides
from flexmech.studies import Study, StudyData, register
from flexmech.studies.plots import figure, finish

PRESET = "cho1995-fourbar"
#: Set speeds [rad/s]: the thesis' 2.4166 rad/s (Sec. 7.5.3) and 0.6 / 1.4 times it.
SPEEDS = (1.45, 2.4166, 3.38)
#: Each run: 1 s to settle, then 5 s (1.2-2.7 turns) over which the RMS values are taken.
DURATION_S, SETTLING_S = 6.0, 1.0
#: The plants, as overrides of the config's ``[plant]`` truth model (``"design"``: the design
#: model itself).
PLANTS: dict[str, tuple[str, ...]] = {
    "design model": ('simulation.plant="design"',),
    "truth": (),
    "EI +10 %": ("plant.error.flexural_rigidity=0.1",),
    "EI -10 %": ("plant.error.flexural_rigidity=-0.1",),
    "mass +10 %": ("plant.error.mass_per_length=0.1",),
    "mass -10 %": ("plant.error.mass_per_length=-0.1",),
    "joint masses +50 %": ("plant.error.joint_mass=0.5",),
    "joint masses -50 %": ("plant.error.joint_mass=-0.5",),
    "9 nodes (2x)": ("plant.coupler.nodes=9", "plant.rocker.nodes=9"),
    "no chord shortening": ("plant.mechanism.chord_shortening=false",),
}
METRICS = ("rms_speed_error_rad_s", "max_abs_speed_error_after_settling_rad_s",
           "rms_curvature_coupler_mid", "rms_curvature_rocker_mid",
           "rms_vibration_coupler_mid", "rms_vibration_rocker_mid",
           "rms_quasi_static_coupler_mid", "rms_quasi_static_rocker_mid", "saturated_fraction")


def envelope(config: dict | None = None, *, speeds: tuple[float, ...] = SPEEDS,
             plants: dict[str, tuple[str, ...]] | None = None,
             controllers: tuple[str, ...] = CONTROLLERS,
             duration: float = DURATION_S, settling_time: float = SETTLING_S) -> StudyData:
    """Run every controller on every plant at every speed; one table row a run."""
    config = config if config is not None else load_config(preset=PRESET)
    plants = PLANTS if plants is None else plants
    rows: dict[str, list] = {"crank_speed": [], "plant": [], "controller": [], "stable": [],
                             **{key: [] for key in METRICS}}
    failures = []
    for speed in speeds:
        for plant, overrides in plants.items():
            for controller in controllers:
                cfg = with_overrides(config, overrides)
                cfg["drive"]["crank_speed"] = float(speed)
                cfg["simulation"]["duration"] = float(duration)
                cfg["simulation"]["settling_time"] = float(settling_time)
                try:
                    result = run_from_config(cfg, controller=controller)
                    # The quasi-static part from the plant model (for Exudyn: the [plant]
                    # mechanism's spline model), the vibration the rest.
                    model = result.plant or result.design
                    metrics = {**result.metrics, **vibration_metrics(
                        result, model, settling_time=settling_time)}
                    stable = True
                except SimulationError as error:
                    metrics, stable = {}, False
                    failures.append({"crank_speed_rad_s": speed, "plant": plant,
                                     "controller": controller, "reason": str(error)})
                rows["crank_speed"].append(float(speed))
                rows["plant"].append(plant)
                rows["controller"].append(controller)
                rows["stable"].append(stable)
                for key in METRICS:
                    rows[key].append(float(metrics.get(key, math.nan)))
    table = {key: np.array(values) for key, values in rows.items()}
    return StudyData({"envelope": table}, _summary(table, failures),
                     {"crank_speed": "rad/s", "rms_speed_error_rad_s": "rad/s",
                      "max_abs_speed_error_after_settling_rad_s": "rad/s",
                      **{key: "1/m" for key in METRICS if key.endswith("_mid")},
                      "saturated_fraction": "-"})


def _summary(table: dict[str, np.ndarray], failures: list[dict]) -> dict:
    runs = []
    ratios = {"coupler": [], "rocker": []}
    vibration = {"coupler": [], "rocker": []}
    keys = sorted({(float(s), str(p)) for s, p in zip(table["crank_speed"], table["plant"],
                                                      strict=True)},
                  key=lambda k: (k[0], list(table["plant"]).index(k[1])))
    for speed, plant in keys:
        entry: dict = {"crank_speed_rad_s": speed, "plant": plant}
        picked = {}
        for controller in np.unique(table["controller"]):
            mask = ((table["crank_speed"] == speed) & (table["plant"] == plant)
                    & (table["controller"] == controller))
            k = int(np.flatnonzero(mask)[0])
            picked[str(controller)] = k
            entry[str(controller)] = {"stable": bool(table["stable"][k]),
                                      **{key: float(table[key][k]) for key in METRICS}}
        if {"noc-lqg", "pid"} <= picked.keys():
            noc, pid = picked["noc-lqg"], picked["pid"]
            both = bool(table["stable"][noc] and table["stable"][pid])
            for link in ("coupler", "rocker"):
                for quantity, store in (("curvature", ratios), ("vibration", vibration)):
                    key = f"rms_{quantity}_{link}_mid"
                    ratio = float(table[key][pid] / table[key][noc]) if both else math.nan
                    suffix = "" if quantity == "curvature" else "_vibration"
                    entry[f"rms_ratio_pid_over_noc_lqg{suffix}_{link}"] = ratio
                    if both:
                        store[link].append(ratio)
        runs.append(entry)
    stable = {str(c): int(np.sum(table["stable"][table["controller"] == c]))
              for c in np.unique(table["controller"])}
    total = {str(c): int(np.sum(table["controller"] == c)) for c in np.unique(table["controller"])}
    return {"runs": runs, "failures": failures,
            "stable_runs": {c: f"{stable[c]} of {total[c]}" for c in stable},
            "min_rms_ratio_pid_over_noc_lqg": {link: (min(v) if v else math.nan)
                                               for link, v in ratios.items()},
            "min_rms_vibration_ratio_pid_over_noc_lqg": {link: (min(v) if v else math.nan)
                                                         for link, v in vibration.items()},
            "thesis_ratio": "about 10 on the rig (Sec. 7.5.2)",
            "duration_s": DURATION_S, "settling_time_s": SETTLING_S}


def plot_envelope(data: StudyData):
    """Midspan RMS of both links for every plant, one panel a speed; unstable runs as x at the
    top of the panel."""
    table = data.tables["envelope"]
    speeds = np.unique(table["crank_speed"])
    plants = list(dict.fromkeys(table["plant"]))
    fig, axes = figure(len(speeds), 1, height=2.6 * len(speeds) + 1.2, sharex=True)
    axes = np.atleast_1d(axes)
    y = np.arange(len(plants))
    styles = {("noc-lqg", "coupler"): ("o", "C0"), ("noc-lqg", "rocker"): ("s", "C0"),
              ("pid", "coupler"): ("o", "C3"), ("pid", "rocker"): ("s", "C3")}
    for ax, speed in zip(axes, speeds, strict=True):
        top = np.nanmax(np.concatenate([table["rms_curvature_coupler_mid"],
                                        table["rms_curvature_rocker_mid"]]))
        for (controller, link), (marker, color) in styles.items():
            values, failed = [], []
            for plant in plants:
                mask = ((table["crank_speed"] == speed) & (table["plant"] == plant)
                        & (table["controller"] == controller))
                k = np.flatnonzero(mask)
                values.append(table[f"rms_curvature_{link}_mid"][k[0]] if k.size else np.nan)
                failed.append(bool(k.size and not table["stable"][k[0]]))
            offset = -0.15 if link == "coupler" else 0.15
            ax.plot(values, y + offset, marker, color=color, ls="none",
                    label=f"{controller.upper()} {link}",
                    fillstyle="full" if link == "coupler" else "none")
            for j, bad in enumerate(failed):
                if bad:
                    ax.plot(top * 1.3, y[j] + offset, "x", color=color, ms=8)
        ax.set_xscale("log")
        ax.set_yticks(y, plants)
        ax.invert_yaxis()
        title = f"crank speed {speed:g} rad/s (x: failed)"
        if speed == speeds[0]:
            title = "NOC-LQG and PID on plants they were not designed on\n" + title
        finish(fig, ax, title=title, xlabel="", ylabel="", legend=speed == speeds[0])
    axes[-1].set_xlabel("midspan curvature RMS after settling [1/m]")
    return fig


register(Study("robustness", "Robustness envelope of NOC-LQG and PID (plant errors, nodes, "
               "chord shortening, three speeds)", envelope, plot_envelope, model="fourbar",
               preset=PRESET))
