"""Chapter 7 four-bar studies (fig7.1, fig7.4-7.7, fig7.14-7.16) on a tiny configuration.

References: the rigid linkage's coupler/rocker angles differenced twice in time (central
differences, independent of the acceleration coefficients L3, L4 used by fig7.1); the RMS
definitions recomputed from the written tables.
"""

import json

import numpy as np
import pytest

from flexmech.io.config import load_config
from flexmech.mechanisms.fourbar.geometry import from_config
from flexmech.mechanisms.fourbar.rigid import RigidFourBar
from flexmech.studies import ch7_fourbar, get_study, write_study

TINY = ["coupler.nodes=3", "rocker.nodes=3", "sensors.gauge_nodes=[1, 1]",
        "simulation.duration=0.5", "simulation.settling_time=0.25", "controller.schedule_points=12"]


@pytest.fixture(scope="module")
def config():
    return load_config(preset="cho1995-fourbar", overrides=TINY)


def test_fig7_1_accelerations_match_differenced_rigid_angles(config):
    data = ch7_fourbar.desired_trajectory(config)
    s = data.tables["trajectory"]
    rigid = RigidFourBar.from_fourbar(from_config(config))
    speed = config["drive"]["crank_speed"]
    h = 1e-4   # [s]; central second difference, error ~h^2 theta'''' ~ 1e-7 rad/s^2
    for k in (10, 400, 777):
        angles = [rigid.angles(s["crank_angle"][k] + speed * d) for d in (-h, 0.0, h)]
        theta3 = np.unwrap([a[0] for a in angles])
        theta4 = np.unwrap([a[1] for a in angles])
        assert s["coupler_acceleration"][k] == pytest.approx(
            (theta3[0] - 2 * theta3[1] + theta3[2]) / h**2, rel=1e-4, abs=1e-4)
        assert s["rocker_acceleration"][k] == pytest.approx(
            (theta4[0] - 2 * theta4[1] + theta4[2]) / h**2, rel=1e-4, abs=1e-4)
    assert set(data.summary["toggle_crank_angles_rad"]) == {"A", "B"}


def test_fig7_15_reports_both_ratios_and_writes_files(config, tmp_path):
    study = get_study("fig7.15")
    data = study.compute(config)
    table = data.tables["curvatures"]
    after = table["time"] >= config["simulation"]["settling_time"]
    for link in ("coupler", "rocker"):
        rms = {name: np.sqrt(np.mean(table[f"{link}_mid_curvature_{name}"][after] ** 2))
               for name in ("noc_lqg", "pid")}
        assert data.summary[f"rms_ratio_pid_over_noc_lqg_{link}"] == pytest.approx(
            rms["pid"] / rms["noc_lqg"], rel=1e-12)
    paths = write_study(study, data, study.plot(data), tmp_path)
    assert {p.name for p in paths} == {"fig7.15.csv", "fig7.15.png", "fig7.15.json"}
    summary = json.loads((tmp_path / "fig7.15.json").read_text())
    assert "rms_ratio_pid_over_noc_lqg_coupler" in summary
    assert "rms_ratio_pid_over_noc_lqg_rocker" in summary


def test_noc_lqg_figures_share_one_run(config):
    first = ch7_fourbar.closed_loop_run(config, "noc-lqg")
    data = get_study("fig7.6").compute(config)
    assert ch7_fourbar.closed_loop_run(config, "noc-lqg") is first
    run = data.tables["run"]
    # The gauge reads the true curvature plus noise of 2e-4 1/m rms (no offset, no gain error).
    noise = run["coupler_mid_curvature_measured"] - run["coupler_mid_curvature"]
    assert 1e-4 < np.std(noise) < 4e-4
    fig = get_study("fig7.4").plot(get_study("fig7.4").compute(config))
    assert fig.axes[0].get_ylabel() == "torque τ [N m]"


def test_fig7_14_pid_and_fig7_16_speeds(config):
    pid = get_study("fig7.14").compute(config)
    assert pid.summary["pid_Kp"] > 0 and pid.summary["rate_source"] == "finite-difference"
    speeds = get_study("fig7.16").compute(config)
    assert [r["crank_speed_rad_s"] for r in speeds.summary["runs"]] == pytest.approx(
        [2.4166 * f for f in ch7_fourbar.FIG7_16_SPEED_FACTORS])
