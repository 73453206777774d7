"""Chapter 6 studies (Figs. 6.2-6.4): the trends of Sec. 6.4.3 checked on computed data.

Small (T, v) grids keep the tests fast; the full grids are what ``flexmech study`` writes.
"""

import json

import numpy as np
import pytest

from flexmech.studies import Study, ch6, write_study

# T below and above pi / w_max = 3.49e-3 s; v around the Sec. 5.6 design value.
TS = np.array([1e-6, 1e-5, 1e-4, 1e-3, 3e-3, 5e-3, 2e-2])
VS = np.array([0.1, 0.5, 1.0])


@pytest.fixture(scope="module")
def euler():
    return ch6.euler_envelope(None, sample_times=TS, velocity_weights=VS)


@pytest.fixture(scope="module")
def shift():
    return ch6.shift_envelope(None, sample_times=TS, velocity_weights=VS)


def test_fig6_2_bound_grows_with_v():
    # Sec. 6.4.3 on Fig. 6.2: "the robustness bound increases as the weighting factor v
    # increases" (continuous design, Theorem 5.1).
    data = ch6.continuous_envelope(None)
    assert data.summary["zeta_grows_with_v"]


def test_fig6_4_euler_bound_converges_to_continuous(euler):
    # Must-show: zeta_e / zeta at the smallest T (1e-6 s) within 1 %, reported in the JSON.
    assert euler.summary["smallest_T_s"] == 1e-6
    assert euler.summary["zeta_e_over_zeta_at_smallest_T"] == pytest.approx(1.0, rel=1e-2)
    np.testing.assert_allclose(euler.summary["zeta_e_over_zeta_at_smallest_T_all_v"], 1.0,
                               rtol=1e-2)


def test_fig6_4_euler_bound_rises_with_sampling_rate(euler):
    # "the robustness bound increases as both the penalizing factor and sampling rate are
    # increased": zeta_e rises as T falls over the acceptable part 1e-6..1e-4 s of the grid.
    t = euler.tables["envelope"]
    for v in VS:
        sel = (t["v"] == v) & (t["T"] <= 1e-4)
        z = t["zeta"][sel][np.argsort(t["T"][sel])]
        assert np.all(np.diff(z) < 0)  # larger T, smaller bound


def test_fig6_3_shift_bound_falls_with_sampling_rate(shift):
    # "the bound decreases as the sampling rate is increased", and is orders of magnitude
    # below the continuous one.
    t = shift.tables["envelope"]
    ok = t["T"] < shift.summary["unacceptable_above_T_s"]
    for v in VS:
        sel = (t["v"] == v) & ok
        z = t["zeta"][sel][np.argsort(t["T"][sel])]
        assert np.all(np.diff(z) > 0)
    assert shift.summary["zeta_q_over_zeta_at_largest_acceptable_T"] < 1e-2


def test_unacceptable_regions_at_same_T_for_both_operators(euler, shift):
    # The region T > pi / w_max is a property of the plant, and the bound collapses there for
    # both operators: the largest drop between neighbouring T lies across pi / w_max.
    assert euler.summary["unacceptable_above_T_s"] == shift.summary["unacceptable_above_T_s"]
    limit = euler.summary["unacceptable_above_T_s"]
    assert limit == pytest.approx(np.pi / 899.762, rel=1e-5)
    for data in (euler, shift):
        t = data.tables["envelope"]
        sel = t["v"] == 0.1
        T, z, flag = t["T"][sel], t["zeta"][sel], t["unsampled_resonances"][sel]
        np.testing.assert_array_equal(flag > 0, T > limit)
        rate = z / T if data is shift else z  # zeta_q / T is the per-second bound
        ratios = rate[1:] / rate[:-1]
        assert T[int(np.argmin(ratios))] < limit < T[int(np.argmin(ratios)) + 1]
    np.testing.assert_allclose(shift.tables["envelope"]["zeta"],
                               euler.tables["envelope"]["T"] * euler.tables["envelope"]["zeta"],
                               rtol=1e-6)  # zeta_q = T zeta_e, two Riccati solvers


def test_study_writes_png_csv_json(tmp_path, euler):
    study = Study("fig6.4", "test", ch6.euler_envelope, ch6.plot_envelope)
    paths = write_study(study, euler, ch6.plot_envelope(euler), tmp_path)
    names = sorted(p.name for p in paths)
    assert names == ["fig6.4.csv", "fig6.4.json", "fig6.4.png"]
    summary = json.loads((tmp_path / "fig6.4.json").read_text())
    assert summary["zeta_e_over_zeta_at_smallest_T"] == pytest.approx(1.0, rel=1e-2)
    header = (tmp_path / "fig6.4.csv").read_text().splitlines()[0]
    assert "zeta" in header and "unsampled_resonances" in header


def test_plots_are_labelled(euler, shift):
    for data, symbol in ((euler, "ζ_e"), (shift, "ζ_q")):
        ax = ch6.plot_envelope(data).axes[0]
        assert ax.get_xscale() == "log" and symbol in ax.get_ylabel()
        assert "T" in ax.get_xlabel()
