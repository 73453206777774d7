"""Chapter 5 studies: spline versus normal-mode models of the rotating beam (Figs. 5.3-5.8).

Both models come from the same rotating-beam config (Table 5.1 by default) with
``discretization.method`` set to ``"spline"`` and ``"modes"``; both designs use the same weights.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from flexmech.control.design import StateFeedbackDesign, lq_design
from flexmech.control.frequency import (
    bands_where,
    closed_loop_response,
    loop_response,
    transfer_response,
)
from flexmech.io.config import load_config
from flexmech.mechanisms.rotating_beam import RotatingBeam, from_config
from flexmech.studies import Study, StudyData, register
from flexmech.studies.plots import figure, finish

LABELS = {"spline": "cubic splines", "modes": "normal modes"}
OMEGA = np.logspace(0, 4, 1500)  # [rad/s]; the thesis' plots span the first four resonances


def _models(config: dict | None) -> dict[str, RotatingBeam]:
    config = config or load_config(model="rotating-beam")
    base = from_config(config)
    return {method: replace(base, discretization=method) for method in ("spline", "modes")}


def _designs(config: dict | None, **weights) -> dict[str, StateFeedbackDesign]:
    config = config or load_config(model="rotating-beam")
    w = dict(config["design"]) | weights
    return {method: lq_design(model.state_space(), q_position=w["q_position"],
                              q_velocity=w["q_velocity"], r=w["r"])
            for method, model in _models(config).items()}


# ----------------------------------------------------------------------------- fig 5.3
def open_loop(config: dict | None = None) -> StudyData:
    """|psi(j omega) / tau(j omega)|: tip angle over hub torque, both discretizations."""
    columns = {"omega": OMEGA}
    summary = {}
    for method, model in _models(config).items():
        plant = model.state_space()
        H = transfer_response(plant.A, plant.B, plant.output("tip_angle"), OMEGA)
        columns[f"magnitude_{method}"] = np.abs(H)
        summary[f"frequencies_rad_s_{method}"] = model.frequencies()
    w_s, w_m = summary["frequencies_rad_s_spline"], summary["frequencies_rad_s_modes"]
    count = min(w_s.size, w_m.size)
    summary["relative_frequency_difference"] = (w_s[:count] - w_m[:count]) / w_m[:count]
    return StudyData({"response": columns}, summary,
                     {"omega": "rad/s", "magnitude_spline": "rad/(N m)",
                      "magnitude_modes": "rad/(N m)"})


def _plot_magnitudes(data: StudyData, prefix: str, title: str, ylabel: str):
    columns = data.tables["response"]
    fig, ax = figure()
    for method, label in LABELS.items():
        ax.loglog(columns["omega"], columns[f"{prefix}_{method}"], label=label)
    return fig, ax, columns


def plot_open_loop(data: StudyData):
    fig, ax, _ = _plot_magnitudes(data, "magnitude", "", "")
    return finish(fig, ax, title="Fig. 5.3: open-loop tip-angle response",
                  xlabel="frequency ω [rad/s]", ylabel="|ψ(jω)/τ(jω)| [rad/(N m)]")


# ----------------------------------------------------------------------------- fig 5.4 / 5.5
def _loops(config: dict | None):
    """The loop responses ``S``, ``T`` of both LQ designs (eqs. 5.17-5.18) and their designs."""
    return {method: (design, loop_response(design.plant.A, design.plant.B, design.gain, OMEGA))
            for method, design in _designs(config).items()}


def sensitivity(config: dict | None = None) -> StudyData:
    """|S(j omega)| of both LQ designs (eq. 5.17, Fig. 5.4)."""
    columns = {"omega": OMEGA}
    summary: dict = {}
    for method, (design, loop) in _loops(config).items():
        mag = np.abs(loop.sensitivity)
        columns[f"S_{method}"] = mag
        # |S| <= 1 at every frequency is Kalman's return-difference inequality for LQ state
        # feedback, |1 + L(jw)| >= 1; the bands where |S| > 1 are therefore expected empty, and
        # the informative measure is where |S| stays near 1 (no sensitivity reduction).
        summary[method] = {
            "bands_abs_S_above_1_rad_s": bands_where(OMEGA, mag > 1.0 + 1e-9),
            "max_abs_S": float(np.max(mag)),
            "bands_abs_S_above_0.9_rad_s": bands_where(OMEGA, mag > 0.9),
            "fraction_of_band_abs_S_below_0.5": float(np.mean(mag < 0.5)),
            "gain": design.gain,
        }
    return StudyData({"response": columns}, summary, {"omega": "rad/s"})


def complementary_sensitivity(config: dict | None = None) -> StudyData:
    """|T(j omega)| = |1 - S(j omega)| of both LQ designs (eq. 5.18, Fig. 5.5).

    Summary per design: the peak of |T| and where it lies, the bandwidth (the lowest
    frequency of the grid above which |T| stays below 1/sqrt(2); None if |T| is still above
    it at the grid's end), and the bands where |T| > 1
    (amplification of measurement noise, the observation spillover of Sec. 5.4)."""
    columns = {"omega": OMEGA}
    summary: dict = {}
    for method, (_, loop) in _loops(config).items():
        mag = np.abs(loop.complementary)
        columns[f"T_{method}"] = mag
        above = np.flatnonzero(mag >= 1 / np.sqrt(2))
        summary[method] = {
            "max_abs_T": float(np.max(mag)),
            "omega_at_max_abs_T_rad_s": float(OMEGA[np.argmax(mag)]),
            "bandwidth_rad_s": float(OMEGA[above[-1] + 1]) if above.size and
            above[-1] + 1 < OMEGA.size else None,
            "bands_abs_T_above_1_rad_s": bands_where(OMEGA, mag > 1.0 + 1e-9),
            "abs_T_at_highest_omega": float(mag[-1]),
        }
    return StudyData({"response": columns}, summary, {"omega": "rad/s"})


def plot_sensitivity(data: StudyData):
    fig, ax, _ = _plot_magnitudes(data, "S", "", "")
    ax.axhline(1.0, color="k", lw=0.8, ls="--")
    return finish(fig, ax, title="Fig. 5.4: sensitivity of the LQ designs",
                  xlabel="frequency ω [rad/s]", ylabel="|S(jω)| [-]")


def plot_complementary(data: StudyData):
    fig, ax, _ = _plot_magnitudes(data, "T", "", "")
    return finish(fig, ax, title="Fig. 5.5: complementary sensitivity of the LQ designs",
                  xlabel="frequency ω [rad/s]", ylabel="|T(jω)| [-]")


# ----------------------------------------------------------------------------- fig 5.6
# v = 0 is left out: there D = diag(p 1, 0) + k k^T / r has rank n + 1 < 2n, so sigma_min(D) = 0
# and zeta = 0 exactly for every model (Theorem 5.1 degenerates).
VELOCITY_WEIGHTS = np.concatenate([[0.01], np.linspace(0.05, 1.0, 20)])


def robustness_vs_weight(config: dict | None = None) -> StudyData:
    """zeta of Theorem 5.1 against the velocity weight v, p = 100 (eq. 5.36, Fig. 5.6)."""
    p = 100.0
    zeta = {method: [] for method in LABELS}
    for v in VELOCITY_WEIGHTS:
        for method, design in _designs(config, q_position=p, q_velocity=float(v)).items():
            zeta[method].append(design.zeta)
    spline, modes = np.array(zeta["spline"]), np.array(zeta["modes"])
    ratio = spline / modes
    summary = {"q_position": p, "spline_exceeds_modes_everywhere": bool(np.all(ratio > 1)),
               "zeta_ratio_spline_over_modes_min": float(ratio.min()),
               "zeta_ratio_spline_over_modes_max": float(ratio.max()),
               "zeta_ratio_spline_over_modes_at_v_0.1": float(np.interp(0.1, VELOCITY_WEIGHTS,
                                                                        ratio)),
               "zeta_spline_range": [float(spline.min()), float(spline.max())],
               "zeta_modes_range": [float(modes.min()), float(modes.max())]}
    return StudyData({"zeta": {"v": VELOCITY_WEIGHTS, "zeta_spline": spline,
                               "zeta_modes": modes, "ratio": ratio}}, summary,
                     {"zeta_spline": "1/s", "zeta_modes": "1/s"})


def plot_robustness(data: StudyData):
    columns = data.tables["zeta"]
    fig, ax = figure()
    for method, label in LABELS.items():
        ax.semilogy(columns["v"], columns[f"zeta_{method}"], marker="o", ms=3, label=label)
    return finish(fig, ax, title="Fig. 5.6: robustness bound ζ (Theorem 5.1), p = 100",
                  xlabel="velocity weight v [-]", ylabel="ζ [1/s]")


# ----------------------------------------------------------------------------- fig 5.7 / 5.8
NYQUIST_WEIGHTS = (0.01, 0.1, 1.0)
NYQUIST_OMEGA = np.logspace(-1, 4, 4000)


def _nyquist(method: str, config: dict | None) -> StudyData:
    columns = {"omega": NYQUIST_OMEGA}
    summary = {"discretization": method, "q_position": 100.0}
    high = NYQUIST_OMEGA > 1.5 * _models(config)[method].frequencies()[0]
    for v in NYQUIST_WEIGHTS:
        design = _designs(config, q_position=100.0, q_velocity=v)[method]
        plant = design.plant
        H = closed_loop_response(plant.A, plant.B, plant.output("tip_angle"), design.gain,
                                 NYQUIST_OMEGA)
        columns[f"re_v{v:g}"] = H.real
        columns[f"im_v{v:g}"] = H.imag
        summary[f"v={v:g}"] = {"max_abs_H": float(np.max(np.abs(H))),
                               "max_abs_H_above_first_resonance": float(np.max(np.abs(H[high])))}
    return StudyData({"nyquist": columns}, summary, {"omega": "rad/s"})


def nyquist_modes(config: dict | None = None) -> StudyData:
    return _nyquist("modes", config)


def nyquist_spline(config: dict | None = None) -> StudyData:
    return _nyquist("spline", config)


#: What H is, on every Nyquist figure (eqs. 5.30-5.32).
NYQUIST_DEFINITION = ("H(jω) = H_k(jω) / H_k(0),  H_k(s) = cᵀ(sI − A + b kᵀ)⁻¹ b:  the LQ closed "
                      "loop from a constant\ncommand to the tip angle ψ, normalized to 1 at "
                      "ω = 0 (eqs. 5.30-5.32); p = 100, weights v")
#: Fractions of each locus' arc length where an arrow marks the direction of increasing ω.
ARROW_POSITIONS = (0.08, 0.3, 0.55, 0.8)


def frequency_arrows(ax, x: np.ndarray, y: np.ndarray, color, *,
                     positions: tuple[float, ...] = ARROW_POSITIONS) -> list:
    """Arrows along the locus ``(x, y)`` (ordered by increasing frequency) at the fractions
    ``positions`` of its arc length, each pointing from sample ``i`` to the next sample that is
    visibly apart (1 % of the locus' extent): the direction of increasing frequency. Returns
    the :class:`~matplotlib.text.Annotation` objects."""
    step = np.hypot(np.diff(x), np.diff(y))
    arc = np.concatenate([[0.0], np.cumsum(step)])
    extent = max(np.ptp(x), np.ptp(y), 1e-300)
    arrows = []
    for fraction in positions:
        i = int(np.searchsorted(arc, fraction * arc[-1]))
        j = int(np.searchsorted(arc, arc[i] + 0.01 * extent))
        if j >= x.size or j == i:
            continue
        arrows.append(ax.annotate("", xy=(x[j], y[j]), xytext=(x[i], y[i]),
                                  arrowprops={"arrowstyle": "-|>", "color": color, "lw": 1.2,
                                              "mutation_scale": 14}))
    return arrows


def _plot_nyquist(data: StudyData, title: str):
    columns = data.tables["nyquist"]
    fig, ax = figure(width=6.5, height=6.5)
    for v in NYQUIST_WEIGHTS:
        x, y = columns[f"re_v{v:g}"], columns[f"im_v{v:g}"]
        (line,) = ax.plot(x, y, label=f"v = {v:g}")
        frequency_arrows(ax, x, y, line.get_color())
    ax.plot([1.0], [0.0], "k+", ms=10)
    ax.annotate("ω = 0 (H = 1)", xy=(1.0, 0.0), xytext=(-10, 10), textcoords="offset points",
                ha="right", fontsize=8)
    ax.set_aspect("equal", adjustable="datalim")
    fig.text(0.5, 0.005, NYQUIST_DEFINITION, ha="center", va="bottom", fontsize=7.5)
    finish(fig, ax, title=title, xlabel="Re H(jω) [-]", ylabel="Im H(jω) [-]")
    ax.legend(title="arrows: increasing ω", fontsize=8, title_fontsize=8)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    return fig


register(Study("fig5.3", "Open-loop tip-angle frequency response, splines vs modes",
               open_loop, plot_open_loop))
register(Study("fig5.4", "Sensitivity |S(jω)| of the LQ designs", sensitivity,
               plot_sensitivity))
register(Study("fig5.5", "Complementary sensitivity |T(jω)| of the LQ designs",
               complementary_sensitivity, plot_complementary))
register(Study("fig5.6", "Robustness bound ζ against the velocity weight v",
               robustness_vs_weight, plot_robustness))
register(Study("fig5.7", "Closed-loop Nyquist plot, normal modes, several weights",
               nyquist_modes,
               lambda d: _plot_nyquist(d, "Fig. 5.7: normalized closed loop H(jω), normal modes")))
register(Study("fig5.8", "Closed-loop Nyquist plot, cubic splines, several weights",
               nyquist_spline,
               lambda d: _plot_nyquist(d, "Fig. 5.8: normalized closed loop H(jω), cubic "
                                          "splines")))


#: Eq. (5.35): the thesis' LQ gain k_c for Table 5.1, 5 nodes, Q = diag(100 1, 0.1 1), r = 1.
PUBLISHED_SPLINE_GAIN = np.array([10.0000, -57.3803, 120.8451, -97.4219, 64.4285,
                                  2.5610, -0.1325, 0.1771, 0.1215, -0.0237])


def published_gain_check(config: dict | None = None) -> dict:
    """Our Table 5.1 spline gain against eq. (5.35): per-entry relative and absolute errors."""
    gain = _designs(config)["spline"].gain
    error = gain - PUBLISHED_SPLINE_GAIN
    return {"gain": gain, "published": PUBLISHED_SPLINE_GAIN,
            "max_relative_error": float(np.max(np.abs(error) / np.abs(PUBLISHED_SPLINE_GAIN))),
            "max_absolute_error": float(np.max(np.abs(error)))}
