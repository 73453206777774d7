"""Chapter 6 studies: robustness of the sampled LQ state feedback (Figs. 6.2-6.4, Sec. 6.4.3).

The spline rotating beam of Table 5.1 (the rotating-beam config, spline discretization) is
designed with the weights of eq. (5.36), ``Q = diag(p 1, v 1)``, ``r``, and

* fig6.2: zeta of Theorem 5.1 (continuous) against the velocity weight v;
* fig6.3: zeta_q of Theorem 6.1 (shift operator) over the (T, v) plane;
* fig6.4: zeta_e of Theorem 6.2 (Euler operator) over the (T, v) plane.

Both discrete designs minimize the exact discrete equivalent of the continuous cost (eq. 6.30),
so they are compared on the same footing (Sec. 6.4.3). The *unacceptable region* is where the
sampling is slower than twice an open-loop resonance, ``T > pi / w_i`` (Sec. 6.4.3): every grid
point records how many resonances it fails to sample, and points where sampling destroys
stabilizability (aliasing, :func:`flexmech.control.digital.check_sampling`) are recorded as
failed with zeta = NaN in the CSV, never silently dropped.
"""

from __future__ import annotations

import warnings
from dataclasses import replace

import numpy as np

from flexmech.control.design import weights
from flexmech.control.digital import SamplingWarning, digital_lqr, resonances
from flexmech.control.lq import lqr
from flexmech.control.robustness import continuous_zeta, euler_zeta, shift_zeta
from flexmech.errors import DesignError
from flexmech.io.config import load_config
from flexmech.mechanisms.rotating_beam import from_config
from flexmech.studies import Study, StudyData, register
from flexmech.studies.plots import figure, finish

#: Velocity weights v of eq. (5.36) for fig6.2 (v = 0 gives zeta = 0 exactly, see ch5).
VELOCITY_WEIGHTS = np.concatenate([[0.01], np.linspace(0.05, 1.0, 20)])
#: Velocity weights of the (T, v) envelopes; 0.1 is the Sec. 5.6 design.
ENVELOPE_VELOCITY_WEIGHTS = np.array([0.01, 0.1, 0.25, 0.5, 0.75, 1.0])
#: Sampling intervals [s]: from 1e-6 s (where the Euler bound has converged to 0.02 %) to 5e-2 s,
#: beyond pi / w_1 = 0.043 s, so every resonance's "slower than twice" boundary is crossed.
SAMPLE_TIMES = np.logspace(-6, np.log10(5e-2), 41)


def _plant(config: dict | None):
    config = config or load_config(model="rotating-beam")
    model = replace(from_config(config), discretization="spline")
    return model.state_space(), dict(config["design"])


def _continuous_zeta(plant, p: float, v: float, r: float) -> float:
    Q = weights(plant.num_states // 2, p, v)
    return continuous_zeta(lqr(plant.A, plant.B, Q, r), plant.B)


# ----------------------------------------------------------------------------- fig 6.2
def continuous_envelope(config: dict | None = None, *,
                        velocity_weights: np.ndarray | None = None) -> StudyData:
    """zeta of Theorem 5.1 against v (Fig. 6.2), p and r from the config."""
    plant, w = _plant(config)
    vs = VELOCITY_WEIGHTS if velocity_weights is None else np.asarray(velocity_weights, float)
    zeta = np.array([_continuous_zeta(plant, w["q_position"], float(v), w["r"]) for v in vs])
    summary = {"q_position": w["q_position"], "r": w["r"],
               "zeta_range": [float(zeta.min()), float(zeta.max())],
               "zeta_grows_with_v": bool(np.all(np.diff(zeta) > 0))}
    return StudyData({"zeta": {"v": vs, "zeta": zeta}}, summary, {"zeta": "1/s"})


def plot_continuous(data: StudyData):
    columns = data.tables["zeta"]
    fig, ax = figure()
    ax.plot(columns["v"], columns["zeta"], marker="o", ms=3, label="continuous, Theorem 5.1")
    return finish(fig, ax, title="Fig. 6.2: robustness bound ζ of the continuous LQ design",
                  xlabel="velocity weight v [-]", ylabel="ζ [1/s]")


# ----------------------------------------------------------------------------- fig 6.3 / 6.4
def envelope(config: dict | None = None, *, operator: str = "euler",
             sample_times: np.ndarray | None = None,
             velocity_weights: np.ndarray | None = None) -> StudyData:
    """The bound of Theorem 6.1 (``operator="shift"``) or 6.2 (``"euler"``) over (T, v).

    Returns one long table (a row per (T, v)) with ``zeta`` (thesis form, kappa corrected),
    ``zeta_tight``, ``zeta_continuous``, ``unsampled_resonances`` (how many resonances have
    ``T > pi / w``) and ``failed`` (sampling destroyed stabilizability).
    """
    plant, w = _plant(config)
    Ts = SAMPLE_TIMES if sample_times is None else np.asarray(sample_times, dtype=float)
    vs = ENVELOPE_VELOCITY_WEIGHTS if velocity_weights is None else \
        np.asarray(velocity_weights, dtype=float)
    bound = euler_zeta if operator == "euler" else shift_zeta
    res = resonances(plant.A)
    rows = {name: [] for name in ("T", "v", "zeta", "zeta_tight", "zeta_continuous",
                                  "unsampled_resonances", "failed")}
    failures = []
    for v in vs:
        Q = weights(plant.num_states // 2, w["q_position"], float(v))
        zc = _continuous_zeta(plant, w["q_position"], float(v), w["r"])
        for T in Ts:
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", SamplingWarning)
                    design = digital_lqr(plant.A, plant.B, Q, w["r"], float(T),
                                         operator=operator)
                z, zt, failed = bound(design), bound(design, form="tight"), False
            except DesignError as exc:
                z, zt, failed = np.nan, np.nan, True
                failures.append({"T": float(T), "v": float(v), "reason": str(exc)})
            rows["T"].append(T)
            rows["v"].append(v)
            rows["zeta"].append(z)
            rows["zeta_tight"].append(zt)
            rows["zeta_continuous"].append(zc)
            rows["unsampled_resonances"].append(int(np.sum(T > np.pi / res)))
            rows["failed"].append(int(failed))
    columns = {k: np.asarray(v) for k, v in rows.items()}
    summary = _envelope_summary(columns, Ts, vs, res, w, operator)
    summary["failures"] = failures
    units = {"T": "s", "zeta": "1/s" if operator == "euler" else "-",
             "zeta_tight": "1/s" if operator == "euler" else "-", "zeta_continuous": "1/s"}
    return StudyData({"envelope": columns}, summary, units)


def _grid(columns: dict, key: str, Ts: np.ndarray, vs: np.ndarray) -> np.ndarray:
    return columns[key].reshape(vs.size, Ts.size)  # rows: v, columns: T


def _envelope_summary(columns, Ts, vs, res, w, operator) -> dict:
    zeta = _grid(columns, "zeta", Ts, vs)
    zc = _grid(columns, "zeta_continuous", Ts, vs)[:, 0]
    limit = float(np.pi / res[-1])
    acceptable = Ts < limit
    i_small = int(np.argmin(Ts))
    design_v = float(w["q_velocity"])
    row = int(np.argmin(np.abs(vs - design_v)))
    # Trends of Sec. 6.4.3, evaluated over the acceptable part of the grid.
    z_ok = zeta[:, acceptable]
    order = np.argsort(Ts[acceptable])[::-1]  # decreasing T = rising sampling rate
    rising_rate = np.diff(z_ok[:, order], axis=1)
    with_v = np.diff(z_ok, axis=0)
    summary = {
        "operator": operator,
        "q_position": w["q_position"], "r": w["r"],
        "resonances_rad_s": res,
        "unacceptable_above_T_s": limit,
        "slower_than_twice_resonance_T_s": {f"{x:.6g} rad/s": float(np.pi / x) for x in res},
        "smallest_T_s": float(Ts[i_small]),
        "v_of_headline": float(vs[row]),
        "zeta_continuous_at_v": float(zc[row]),
        "zeta_at_smallest_T": float(zeta[row, i_small]),
        "fraction_rising_with_sampling_rate": float(np.mean(rising_rate > 0)),
        "fraction_growing_with_v": float(np.mean(with_v > 0)),
        "failed_points": int(columns["failed"].sum()),
    }
    if operator == "euler":
        summary["zeta_e_over_zeta_at_smallest_T"] = float(zeta[row, i_small] / zc[row])
        summary["zeta_e_over_zeta_at_smallest_T_all_v"] = zeta[:, i_small] / zc
    else:
        big = Ts[acceptable].max()
        j = int(np.argmax(np.where(acceptable, Ts, -np.inf)))
        summary["zeta_q_over_zeta_at_largest_acceptable_T"] = float(zeta[row, j] / zc[row])
        summary["largest_acceptable_T_s"] = float(big)
        summary["zeta_q_over_zeta_at_smallest_T"] = float(zeta[row, i_small] / zc[row])
    return summary


def shift_envelope(config: dict | None = None, **grid) -> StudyData:
    """Fig. 6.3: zeta_q (Theorem 6.1) over (T, v)."""
    return envelope(config, operator="shift", **grid)


def euler_envelope(config: dict | None = None, **grid) -> StudyData:
    """Fig. 6.4: zeta_e (Theorem 6.2) over (T, v)."""
    return envelope(config, operator="euler", **grid)


def plot_envelope(data: StudyData):
    columns = data.tables["envelope"]
    operator = data.summary["operator"]
    fig, ax = figure()
    for v in np.unique(columns["v"]):
        sel = columns["v"] == v
        ax.loglog(columns["T"][sel], columns["zeta"][sel], marker=".", ms=3, label=f"v = {v:g}")
    limit = data.summary["unacceptable_above_T_s"]
    ax.axvspan(limit, columns["T"].max(), color="red", alpha=0.12,
               label="slower than twice a resonance")
    for T_i in data.summary["slower_than_twice_resonance_T_s"].values():
        ax.axvline(T_i, color="red", lw=0.6, ls="--")
    if operator == "euler":
        zc = np.unique(columns["zeta_continuous"][columns["v"] == data.summary["v_of_headline"]])
        ax.axhline(float(zc[0]), color="k", lw=0.8, ls=":", label="continuous ζ (v of design)")
        title, ylabel = "Fig. 6.4: bound ζ_e, Euler operator (Theorem 6.2)", "ζ_e [1/s]"
    else:
        title, ylabel = "Fig. 6.3: bound ζ_q, shift operator (Theorem 6.1)", "ζ_q [-]"
    return finish(fig, ax, title=title, xlabel="sampling interval T [s]", ylabel=ylabel)


register(Study("fig6.2", "Robustness bound ζ of the continuous LQ design against v",
               continuous_envelope, plot_continuous))
register(Study("fig6.3", "Robustness bound ζ_q (shift operator) over sampling interval and v",
               shift_envelope, plot_envelope))
register(Study("fig6.4", "Robustness bound ζ_e (Euler operator) over sampling interval and v",
               euler_envelope, plot_envelope))
