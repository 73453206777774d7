"""Chapter 5 studies: the thesis' qualitative claims, checked on the computed data."""

import numpy as np

from flexmech.studies import get_study


def test_fig5_6_spline_more_robust_for_every_v():
    # Sec. 5.6.2 / Fig. 5.6: the spline design tolerates larger perturbations for all v.
    data = get_study("fig5.6").compute(None)
    table = data.tables["zeta"]
    assert np.all(table["zeta_spline"] > table["zeta_modes"])
    assert data.summary["zeta_ratio_spline_over_modes_min"] > 100
    # the bound grows with the velocity weight for the spline model (Fig. 5.6 trend)
    assert np.all(np.diff(table["zeta_spline"][:8]) > 0)


def test_fig5_4_spline_sensitivity_lower():
    # Sec. 5.6.1: "the sensitivity with the cubic-spline description are lower over all
    # frequency ranges and the insensitive regions are wider".
    data = get_study("fig5.4").compute(None)
    table = data.tables["response"]
    assert np.mean(table["S_spline"] <= table["S_modes"] * 1.0001) > 0.95
    assert data.summary["spline"]["fraction_of_band_abs_S_below_0.5"] > \
        2 * data.summary["modes"]["fraction_of_band_abs_S_below_0.5"]
    assert data.summary["spline"]["bands_abs_S_above_1_rad_s"] == []


def test_figures_are_labelled():
    for name in ("fig5.3", "fig5.6", "fig5.8"):
        study = get_study(name)
        fig = study.plot(study.compute(None))
        ax = fig.axes[0]
        assert ax.get_xlabel() and ax.get_ylabel() and ax.get_title().startswith("Fig. 5.")
        if name == "fig5.3":
            assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
