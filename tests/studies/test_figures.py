"""The study figures as objects: what a reader must be able to see in them.

The plot functions return the Figure; these tests draw it (Agg) and inspect the artists, on
synthetic tables where the computation is not what is tested.
"""

import numpy as np
import pytest
from matplotlib.text import Annotation

from flexmech.studies import StudyData, get_study
from flexmech.studies.ch5 import NYQUIST_WEIGHTS, OMEGA
from flexmech.studies.ch7_fourbar import plot_comparison
from flexmech.studies.plots import STYLES, time_series


def _bbox(fig, artist):
    return artist.get_window_extent(fig.canvas.get_renderer())


def test_fig7_15_suptitle_clears_the_subplot_titles():
    t = np.linspace(0, 5, 200)
    table = {"time": t}
    for link in ("coupler", "rocker"):
        for name in ("noc_lqg", "pid"):
            table[f"{link}_mid_curvature_{name}"] = 0.01 * np.sin(7 * t)
    fig = plot_comparison(StudyData({"curvatures": table}, {}))
    fig.canvas.draw()
    sup = _bbox(fig, fig._suptitle)
    titles = [_bbox(fig, ax.title) for ax in fig.axes]
    assert len(titles) == 4
    for box in titles:
        assert not sup.overlaps(box), (sup, box)
        assert sup.y0 >= box.y1                     # above every subplot title


def _styles(ax):
    return {line.get_label(): (line.get_linestyle(), line.get_linewidth(), line.get_marker(),
                               line.get_color(), line.get_zorder())
            for line in ax.get_lines() if not line.get_label().startswith("_")}


def test_true_measured_estimate_have_distinct_styles_and_a_difference_panel():
    t = np.linspace(0, 3, 600)
    true = np.sin(3 * t)
    rng = np.random.default_rng(0)
    data = StudyData({"run": {"time": t, "true": true, "measured": true + 1e-3 * rng.standard_normal(t.size),
                              "estimate": true + 1e-4}}, {})
    fig = time_series(data, [("measured", "strain gauge", "measured"), ("true", "true", "true"),
                             ("estimate", "Kalman estimate", "estimate")],
                      "curvature", "curvature [1/m]", difference_from="true")
    top, low = fig.axes
    styles = _styles(top)
    assert set(styles) == {"strain gauge", "true", "Kalman estimate"}
    # Every pair differs in line style, width or marker (not only in colour) ...
    keys = [value[:3] for value in styles.values()]
    assert len(set(keys)) == 3
    # ... the estimate is drawn over the true band, the measurement under it.
    assert styles["Kalman estimate"][4] > styles["true"][4] > styles["strain gauge"][4]
    assert styles["true"][1] > styles["Kalman estimate"][1] > styles["strain gauge"][1]
    # The lower panel shows each as a difference from the true curve.
    diffs = {line.get_label(): line.get_ydata() for line in low.get_lines()
             if not line.get_label().startswith("_")}
    assert set(diffs) == {"strain gauge − true", "Kalman estimate − true"}
    np.testing.assert_allclose(diffs["Kalman estimate − true"], 1e-4, rtol=1e-9)
    assert low.get_ylabel() == "difference from true [1/m]"
    assert set(STYLES) >= {"true", "measured", "estimate", "reference"}


@pytest.mark.parametrize("name", ["fig5.7", "fig5.8"])
def test_nyquist_says_what_H_is_and_which_way_frequency_runs(name):
    # A locus that winds clockwise from H = 1 as omega grows: a first-order lag 1 / (1 + j w).
    H = 1 / (1 + 1j * OMEGA / 30.0)
    columns = {"omega": OMEGA}
    for v in NYQUIST_WEIGHTS:
        columns[f"re_v{v:g}"], columns[f"im_v{v:g}"] = H.real, H.imag
    fig = get_study(name).plot(StudyData({"nyquist": columns}, {}))
    texts = " ".join(t.get_text() for t in fig.texts)
    assert "H_k(jω) / H_k(0)" in texts and "(eqs. 5.30-5.32)" in texts
    ax = fig.axes[0]
    assert "normalized closed loop" in ax.get_title()
    assert ax.get_legend().get_title().get_text() == "arrows: increasing ω"
    arrows = [a for a in ax.texts if isinstance(a, Annotation) and a.arrow_patch is not None]
    assert len(arrows) >= 3 * len(NYQUIST_WEIGHTS)
    points = np.column_stack([H.real, H.imag])
    for arrow in arrows:
        if arrow.get_text():                       # the "omega = 0" label, not an arrow
            continue
        start = int(np.argmin(np.hypot(*(points - arrow.xyann).T)))
        end = int(np.argmin(np.hypot(*(points - arrow.xy).T)))
        assert OMEGA[end] > OMEGA[start]           # it points towards higher frequency


def test_fig5_5_records_complementary_sensitivity_not_fig5_4s_data():
    """fig5.4 and fig5.5 each compute and record their own quantity (the JSONs were copies)."""
    s = get_study("fig5.4").compute(None)
    t = get_study("fig5.5").compute(None)
    assert set(s.tables["response"]) == {"omega", "S_spline", "S_modes"}
    assert set(t.tables["response"]) == {"omega", "T_spline", "T_modes"}
    for method in ("spline", "modes"):
        T = t.tables["response"][f"T_{method}"]
        summary = t.summary[method]
        assert summary["max_abs_T"] == float(np.max(T))
        assert "max_abs_S" not in summary and "max_abs_T" not in s.summary[method]
        # An LQ loop with a rigid-body integrator tracks at low frequency: |T(0)| = 1 (at the
        # grid's 1 rad/s, below crossover, within a few % of it).
        assert T[0] == pytest.approx(1.0, abs=5e-2)
        # S + T = 1 (eqs. 5.17-5.18), so the two studies' magnitudes obey the triangle
        # inequality ||S| - 1| <= |T| <= |S| + 1 at every frequency (rounding: 1e-12).
        S = s.tables["response"][f"S_{method}"]
        assert np.all(T <= S + 1 + 1e-12) and np.all(T >= np.abs(S - 1) - 1e-12)
        if summary["bandwidth_rad_s"] is None:      # |T| >= 1/sqrt(2) up to the grid's end
            assert T[-1] >= 1 / np.sqrt(2)
        else:
            assert T[OMEGA >= summary["bandwidth_rad_s"]].max() < 1 / np.sqrt(2)


# ----------------------------------------------------------------------------- result files
def test_split_timing_moves_run_dependent_values_at_any_depth():
    from flexmech.studies import split_timing

    results, timing = split_timing({"a": 1, "realtime_factor": 3.0,
                                    "pid": {"rms": 0.1, "wall_time_s": 2.0, "deep": {"x": 1}}})
    assert results == {"a": 1, "pid": {"rms": 0.1, "deep": {"x": 1}}}
    assert timing == {"realtime_factor": 3.0, "pid": {"wall_time_s": 2.0}}


def test_a_study_writes_byte_identical_results_on_every_run(tmp_path):
    """The same study computed twice writes the same NAME.json and CSV bytes; what depends on
    the run (here a wall time that differs) goes to NAME-timing.json."""
    from flexmech.studies import write_study

    study = get_study("fig5.3")
    written = []
    for run, seconds in enumerate((0.5, 7.25)):
        data = study.compute(None)
        data = StudyData(data.tables, {**data.summary, "wall_time_s": seconds}, data.units)
        written.append(write_study(study, data, None, tmp_path / str(run)))
    names = [p.name for p in written[0]]
    assert names == ["fig5.3.csv", "fig5.3.json", "fig5.3-timing.json"]
    for name in ("fig5.3.csv", "fig5.3.json"):
        assert (tmp_path / "0" / name).read_bytes() == (tmp_path / "1" / name).read_bytes()
    assert b"wall_time_s" not in (tmp_path / "0" / "fig5.3.json").read_bytes()
    assert b"7.25" in (tmp_path / "1" / "fig5.3-timing.json").read_bytes()
