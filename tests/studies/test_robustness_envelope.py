"""The robustness envelope on a small grid: one speed, two plants, the PID (the fast runs).

The quasi-static deflection itself is checked against an open-loop run in
tests/mechanisms/fourbar/test_quasi_static.py; here its consistency across plants.
"""

import math

import numpy as np
import pytest

from flexmech.io.config import load_config
from flexmech.studies import robustness


@pytest.fixture(scope="module")
def data():
    config = load_config(preset=robustness.PRESET)
    nine = ("plant.coupler.nodes=9", "plant.rocker.nodes=9")
    plants = {"9 nodes": nine, "9 nodes, EI -10 %": (*nine, "plant.error.flexural_rigidity=-0.1")}
    return robustness.envelope(config, speeds=(2.4166,), plants=plants, controllers=("pid",),
                               duration=3.0)


def test_envelope_table_and_summary(data):
    table = data.tables["envelope"]
    assert list(table["plant"]) == ["9 nodes", "9 nodes, EI -10 %"]
    assert table["stable"].all()
    assert np.all(table["max_abs_speed_error_after_settling_rad_s"] < 1.0)
    runs = data.summary["runs"]
    assert runs[0]["pid"]["stable"] and data.summary["stable_runs"] == {"pid": "2 of 2"}
    # No NOC-LQG in this grid: no ratio, and the summary says so with NaN, not a number.
    assert math.isnan(data.summary["min_rms_ratio_pid_over_noc_lqg"]["coupler"])


def test_quasi_static_part_scales_with_the_stiffness(data):
    table = data.tables["envelope"]
    # A softer plant bends more under the same inertia loads (quasi-static: ~ 1 / EI); the
    # crank turns through nearly the same angles in both runs (speed error < 1 rad/s).
    assert table["rms_quasi_static_coupler_mid"][1] == pytest.approx(
        table["rms_quasi_static_coupler_mid"][0] / 0.9, rel=0.02)
    assert np.all(table["rms_vibration_coupler_mid"] < table["rms_curvature_coupler_mid"])


def test_plot_draws_every_plant(data):
    fig = robustness.plot_envelope(data)
    labels = [t.get_text() for t in fig.axes[0].get_yticklabels()]
    assert labels == ["9 nodes", "9 nodes, EI -10 %"]
