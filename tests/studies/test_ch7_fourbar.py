"""Chapter 7 four-bar studies (fig7.1, fig7.4-7.7, fig7.14-7.16) on a tiny configuration.

References: the rigid linkage's coupler/rocker angles differenced twice in time (central
differences, independent of the acceleration coefficients L3, L4 used by fig7.1); the RMS
definitions recomputed from the written tables; the node abscissae of equally spaced nodes for
the quarter-point and midspan gauges of the closing change.
"""

import json
import math

import numpy as np
import pytest

from flexmech.io.config import load_config
from flexmech.mechanisms.fourbar.geometry import from_config
from flexmech.mechanisms.fourbar.rigid import RigidFourBar
from flexmech.studies import ch7_fourbar, get_study, write_study

#: The studies' machinery on a tiny design model as the plant, runs shorter than the start-up
#: transient (so not checked for tracking); the truth plant runs in the demo test.
TINY = ["coupler.nodes=3", "rocker.nodes=3", "sensors.gauge_nodes=[1, 1]",
        "simulation.duration=0.5", "simulation.settling_time=0.25", "controller.schedule_points=12",
        'simulation.plant="design"', 'simulation.integrator="dopri5"', "simulation.substeps=1",
        "simulation.tracking_limit=1e9", "simulation.saturation_limit=1.0"]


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
    assert {p.name for p in paths} == {"fig7.15.csv", "fig7.15.png", "fig7.15.json",
                                       "fig7.15-timing.json"}
    summary = json.loads((tmp_path / "fig7.15.json").read_text())
    # Run-dependent numbers are kept out of the results file (byte-identical run to run).
    timing = json.loads((tmp_path / "fig7.15-timing.json").read_text())
    assert "realtime_factor" not in summary["noc_lqg"] and timing["noc_lqg"]["realtime_factor"] > 0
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


def test_closing_change_places_gauges_at_quarter_point_and_midspan():
    # Equally spaced nodes x_k = k L / (n - 1): with 5 nodes the quarter point is node 1 and the
    # midspan node 2; with 9 nodes 2 and 4; with 3 nodes the only interior node is the midspan.
    for nodes, expected in ((5, [1, 2]), (9, [2, 4]), (3, [1])):
        config = load_config(preset="cho1995-fourbar", overrides=[
            f"coupler.nodes={nodes}", f"rocker.nodes={nodes}",
            f"sensors.gauge_nodes=[{(nodes - 1) // 2}, {(nodes - 1) // 2}]"])
        closing = ch7_fourbar.closing_config(config)
        assert closing["sensors"]["gauge_links"] == ["coupler"] * len(expected) + ["rocker"] * len(expected)
        assert closing["sensors"]["gauge_nodes"] == expected * 2
        assert closing["simulation"]["sample_time"] == 0.002
        assert closing["controller"]["torque_noise"] == 0.0
        assert config["controller"]["torque_noise"] == 1e-6       # the input is not modified


def test_fig7_6_reports_the_rate_estimate_for_both_setups(tmp_path):
    # 1.5 s so that the metric's window (t >= 1 s) is not empty; the numbers themselves are
    # tested in tests/experiments/test_fourbar_loop.py, here only that the JSON carries them.
    config = load_config(preset="cho1995-fourbar", overrides=TINY + [
        "simulation.duration=1.5", 'simulation.backend="compiled"'])
    study = get_study("fig7.6")
    data = study.compute(config)
    report = data.summary["curvature_rate_estimate"]
    assert report["threshold"] == 0.10
    closing_config = ch7_fourbar.closing_config(config)
    for name, cfg in (("issue_setup", config), ("closing_change", closing_config)):
        metrics = ch7_fourbar.closed_loop_run(cfg, "noc-lqg").metrics
        row = report[name]
        for key in ("curvature_rate_estimation_error_ratio",
                    "coupler_mid_curvature_rate_estimation_error_ratio",
                    "rocker_mid_curvature_rate_estimation_error_ratio"):
            assert row[key] == metrics[key] and math.isfinite(row[key])
        assert row["below_threshold"] == (row["curvature_rate_estimation_error_ratio"] < 0.10)
    assert report["issue_setup"]["gauges"] == ["coupler@1", "rocker@1"]
    assert report["issue_setup"]["sample_rate_hz"] == pytest.approx(200.0)
    assert report["closing_change"]["sample_rate_hz"] == pytest.approx(500.0)
    write_study(study, data, study.plot(data), tmp_path)
    written = json.loads((tmp_path / "fig7.6.json").read_text())
    assert written["curvature_rate_estimate"]["closing_change"]["gauges"] == ["coupler@1", "rocker@1"]
