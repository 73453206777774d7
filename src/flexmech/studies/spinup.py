"""Study ``spinup``: tip deflection of the Kane-Ryan-Banerjee spin-up, stiffened vs linear model.

Both models are the crank-link :class:`~flexmech.mechanisms.links.LinkModel` on a hub with the
prescribed spin-up angle: with the axial-shortening terms (centrifugal stiffening) and without
them (the linear model, which diverges once the spin exceeds the first bending frequency). A
second table repeats the stiffened run over the spin-up at several node counts to show the
convergence of the minimum tip deflection (published: about -0.400 m near t = 6.95 s).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from flexmech.io.config import load_config
from flexmech.mechanisms.spinning_beam import SpinningBeam, from_config, simulate_spinup
from flexmech.studies import Study, StudyData, register
from flexmech.studies.plots import figure

#: Published reference (Kane, Ryan and Banerjee 1987, Fig. 4, Omega_s = 4 rad/s, T_s = 15 s).
REFERENCE_MIN_TIP_DEFLECTION = -0.400   # [m]
REFERENCE_TIME_OF_MIN = 6.95            # [s]
CONVERGENCE_NODES = (3, 4, 5, 7, 9)


def compute(config: dict | None = None) -> StudyData:
    """Both models over the configured manoeuvre plus a node-convergence table."""
    config = config or load_config(model="spinning-beam")
    case = from_config(config)
    stiff_model = replace(case.model, stiffening=True)
    linear_model = replace(case.model, stiffening=False)
    count = int(round(case.samples_per_second * case.duration)) + 1
    options = dict(method=case.method, rtol=case.rtol, atol=case.atol)
    stiff = simulate_spinup(stiff_model, case.profile, case.duration, num_output=count,
                            **options)
    # The linear model is stopped at 100 beam lengths: past that it only overflows.
    linear = simulate_spinup(linear_model, case.profile, case.duration, num_output=count,
                             divergence_limit=100.0 * case.model.properties.length, **options)
    # The same output grid; the linear run stops early (its last point is the stop time).
    linear_tip = np.full(stiff.time.size, np.nan)
    n = min(linear.time.size, stiff.time.size)
    same = linear.time[:n] == stiff.time[:n]
    linear_tip[:n][same] = linear.tip_deflection[:n][same]
    series = {"time": stiff.time, "hub_rate": stiff.hub_rate,
              "tip_deflection_stiffened": stiff.tip_deflection,
              "tip_deflection_linear": linear_tip, "hub_torque_stiffened": stiff.hub_torque}

    horizon = min(case.duration, case.profile.spin_up_time)
    minima, times = [], []
    for nodes in CONVERGENCE_NODES:
        run = simulate_spinup(SpinningBeam(case.model.properties, nodes, True,
                                           case.model.hub_inertia, case.model.tip_mass),
                              case.profile, horizon,
                              num_output=int(round(case.samples_per_second * horizon)) + 1,
                              **options)
        minima.append(run.min_tip_deflection)
        times.append(run.time_of_min)
    minima_arr = np.array(minima)
    convergence = {"nodes": np.array(CONVERGENCE_NODES), "min_tip_deflection": minima_arr,
                   "time_of_min": np.array(times),
                   "change_from_previous": np.concatenate([[np.nan], np.diff(minima_arr)])}
    after = stiff.time >= case.profile.spin_up_time + 1.0
    summary = {
        "omega_s_rad_per_s": case.profile.final_speed,
        "spin_up_time_s": case.profile.spin_up_time,
        "nodes": stiff.nodes,
        "first_bending_frequency_rad_s": case.model.first_bending_frequency,
        "stiffened": stiff.summary(),
        "linear": linear.summary(),
        "max_abs_tip_after_spin_up_m": (float(np.max(np.abs(stiff.tip_deflection[after])))
                                        if after.any() else None),
        "reference_min_tip_deflection_m": REFERENCE_MIN_TIP_DEFLECTION,
        "reference_time_of_min_s": REFERENCE_TIME_OF_MIN,
        "relative_difference_to_reference": (stiff.min_tip_deflection
                                             - REFERENCE_MIN_TIP_DEFLECTION)
        / abs(REFERENCE_MIN_TIP_DEFLECTION),
        "convergence": {"nodes": list(CONVERGENCE_NODES), "min_tip_deflection_m": minima},
    }
    units = {"time": "s", "hub_rate": "rad/s", "tip_deflection_stiffened": "m",
             "tip_deflection_linear": "m", "hub_torque_stiffened": "N m", "nodes": "-",
             "min_tip_deflection": "m", "time_of_min": "s", "change_from_previous": "m"}
    return StudyData({"series": series, "convergence": convergence}, summary, units)


def plot(data: StudyData):
    """Tip deflection of both models (linear axis) and |tip| on a log axis."""
    series = data.tables["series"]
    fig, (top, bottom) = figure(2, 1, height=7.0, sharex=True)
    t = series["time"]
    top.plot(t, series["tip_deflection_stiffened"], label="with stiffening (shortening)")
    top.plot(t, series["tip_deflection_linear"], "--", label="linear (no shortening)")
    top.axhline(data.summary["reference_min_tip_deflection_m"], color="0.5", lw=0.8, ls=":",
                label="published minimum -0.400 m")
    top.set_ylim(-1.0, 0.6)
    top.set_ylabel("tip deflection u(L) [m]")
    top.set_title(f"Spin-up, Ω_s = {data.summary['omega_s_rad_per_s']:g} rad/s, "
                  f"T_s = {data.summary['spin_up_time_s']:g} s, {data.summary['nodes']} nodes")
    top.grid(True, alpha=0.3)
    top.legend(loc="lower right")
    bottom.semilogy(t, np.abs(series["tip_deflection_stiffened"]), label="with stiffening")
    bottom.semilogy(t, np.abs(series["tip_deflection_linear"]), "--", label="linear")
    bottom.set_xlabel("time t [s]")
    bottom.set_ylabel("|u(L)| [m]")
    bottom.grid(True, which="both", alpha=0.3)
    bottom.legend(loc="upper left")
    fig.tight_layout()
    return fig


STUDY = register(Study("spinup", "Spin-up tip deflection: centrifugal stiffening vs linear model "
                       "(Kane, Ryan and Banerjee 1987)", compute, plot, model="spinning-beam"))
