"""``flexmech simulate --controller ...`` as a subprocess (closed loop, Ch. 7), and the open-loop
``--backend compiled``."""

import json

import numpy as np
import pytest

#: Short runs on the design model (the loop's machinery; truth plants: tests/simulation), too
#: short for the tracking check (a start-up transient is not a lost loop).
ON_DESIGN = ["--plant", "design", "--set", "simulation.tracking_limit=1e9",
             "--set", "simulation.saturation_limit=1.0"]
SMALL = ["--nodes", "3", "--duration", "0.4", "--set", "simulation.settling_time=0.2",
         "--set", "controller.schedule_points=12", *ON_DESIGN]
KEYS = {"rms_speed_error_rad_s", "rms_curvature_coupler_mid", "rms_curvature_rocker_mid",
        "max_abs_torque_Nm", "realtime_factor", "settling_time_s"}


def assert_cf(ds) -> None:
    """CF: every variable has units and a long_name, the globals Conventions and history; the
    names are Python identifiers (``ds.name`` works); the node abscissae are the coordinate
    ``<link>_node`` [m], as in the open-loop file (tests/mechanisms/fourbar/test_fourbar_cli)."""
    assert ds.attrs["Conventions"] == "CF-1.10" and ds.attrs["history"]
    for name, variable in ds.variables.items():
        assert name.isidentifier(), name
        assert variable.attrs.get("units") and variable.attrs.get("long_name"), name
    for link in ("coupler", "rocker"):
        node = ds[f"{link}_node"]
        assert node.attrs["units"] == "m" and node.attrs["long_name"] == f"{link} node abscissa"
        assert ds[f"{link}_curvature"].dims == ("time", f"{link}_node")


def test_closed_loop_json_and_files(flexmech, tmp_path):
    out = tmp_path / "run"
    result = flexmech("simulate", "--preset", "cho1995-fourbar", "--controller", "noc-lqg",
                      "--crank-speed", "2.4166", *SMALL, "--out", str(out), "--json")
    data = json.loads(result.stdout)
    assert KEYS <= set(data)
    assert data["settling_time_s"] == 0.2 and data["crank_speed_rad_s"] == 2.4166
    assert sorted(p.name for p in out.iterdir()) == ["config.toml", "fourbar.csv", "fourbar.nc",
                                                     "summary.json"]
    import xarray as xr

    with xr.open_dataset(out / "fourbar.nc", engine="h5netcdf") as ds:
        assert ds["torque"].attrs["units"] == "N m"
        assert ds["coupler_curvature"].shape == (80, 3)          # 0.4 s at 200 Hz, 3 nodes
        torque = ds["torque"].values
        assert_cf(ds)
        # The gauge channel's name without '@', its CSV name kept in an attribute.
        gauge = ds["measured_coupler_curvature_node1"]
        assert gauge.attrs["flexmech_name"] == "measured_coupler_curvature@1"
        # The elastic coordinates say their link and node: a spline coordinate is the nodal
        # curvature there, so q_coupler_1 is coupler_curvature at node 1, bit for bit.
        q = ds["q_coupler_1"]
        assert (q.attrs["link"], int(q.attrs["node"])) == ("coupler", 1)
        assert float(q.attrs["abscissa"]) == float(ds["coupler_node"][1])
        np.testing.assert_array_equal(q.values, ds["coupler_curvature"].values[:, 1])
        assert "design_q_rocker_1_est" in ds and "q1" not in ds
    header = (out / "fourbar.csv").read_text().splitlines()[0].split(",")
    assert "torque [N m]" in header and "theta2_dot_est [rad/s]" in header
    # RMS-independent check of the written series: the JSON peak torque is the file's.
    assert data["max_abs_torque_Nm"] == np.max(np.abs(torque))


def test_truth_plant_is_recorded_in_every_file(flexmech, tmp_path):
    """``--set plant.*``: the controller designed on 3-node links runs a 9-node plant; the JSON
    and the NetCDF attributes say which ran, the curvatures are the plant's at its abscissae."""
    out = tmp_path / "truth"
    result = flexmech("simulate", "--controller", "noc-lqg", "--nodes", "3", "--duration", "0.4",
                      "--set", "simulation.settling_time=0.2", "--set",
                      "controller.schedule_points=12", "--set", "simulation.tracking_limit=1e9",
                      "--set", "simulation.saturation_limit=1.0", "--plant", "flexmech",
                      "--set", "plant.coupler.nodes=9", "--set", "plant.rocker.nodes=9",
                      "--out", str(out), "--json")
    data = json.loads(result.stdout)
    assert data["plant"]["links"]["coupler"]["nodes"] == 9
    assert data["plant"]["chord_shortening"] is True
    assert data["design"]["links"]["coupler"]["nodes"] == 3
    assert data["plant_is_design"] is False
    import xarray as xr

    with xr.open_dataset(out / "fourbar.nc", engine="h5netcdf") as ds:
        assert json.loads(ds.attrs["plant"]) == data["plant"]
        assert json.loads(ds.attrs["design"])["links"]["rocker"]["nodes"] == 3
        assert ds["coupler_curvature"].shape == (80, 9)
        assert ds["coupler_node"].attrs["units"] == "m"
        assert ds["coupler_node"].values[-1] == 0.7169
    saved = json.loads((out / "summary.json").read_text())
    assert saved["plant"] == data["plant"]


def test_provenance_of_a_run_with_overrides(flexmech, tmp_path):
    """Every file of a run says what was run: the effective config (preset + --set) as
    config.toml, in the JSON and in the NetCDF attributes, with the version, the command line,
    the seed and the date; ``--config config.toml`` runs the same thing again."""
    import tomllib

    import xarray as xr

    out = tmp_path / "prov"
    args = ("simulate", "--controller", "pid", *SMALL, "--seed", "7", "--set",
            "coupler.flexural_rigidity=4.5", "--out", str(out), "--json")
    data = json.loads(flexmech(*args).stdout)
    record = data["provenance"]
    assert record["seed"] == 7 and record["flexmech_version"]
    assert "--set coupler.flexural_rigidity=4.5" in record["command"]
    assert record["config"]["coupler"]["flexural_rigidity"] == 4.5
    assert record["config"]["simulation"]["seed"] == 7
    config = tomllib.loads((out / "config.toml").read_text())
    assert config == json.loads((out / "summary.json").read_text())["provenance"]["config"]
    with xr.open_dataset(out / "fourbar.nc", engine="h5netcdf") as ds:
        assert ds.attrs["Conventions"].startswith("CF-")
        assert record["command"] in ds.attrs["history"]
        assert tomllib.loads(ds.attrs["flexmech_config"]) == config
        assert ds.attrs["flexmech_seed"] == "7" and ds.attrs["flexmech_command"] == record["command"]
        assert ds.attrs["date_created"] == record["date"]
        assert ds.attrs["flexmech_version"] == record["flexmech_version"]
    again = json.loads(flexmech("simulate", "--controller", "pid", "--config",
                                str(out / "config.toml"), "--json").stdout)
    assert again["rms_speed_error_rad_s"] == data["rms_speed_error_rad_s"]


def test_pid_text_output(flexmech):
    result = flexmech("simulate", "--controller", "pid", *SMALL)
    assert "RMS speed error [rad/s]" in result.stdout and "controller" in result.stdout


def test_divergence_stops_with_time_and_quantity_and_writes_nothing(flexmech, tmp_path):
    out = tmp_path / "diverged"
    result = flexmech("simulate", "--controller", "noc-lqg", *SMALL, "--set",
                      "simulation.divergence_curvature=1e-5", "--out", str(out), check=False)
    assert result.returncode == 2
    assert "at t = " in result.stderr and "the curvature " in result.stderr
    assert "u''_2 reached" in result.stderr and "divergence_curvature" in result.stderr
    assert not out.exists() or not any(out.iterdir())


def test_slow_sampling_is_flagged_before_the_run(flexmech):
    # 5-node links at 200 Hz: the 130-143 Hz third modes exceed the 100 Hz Nyquist rate.
    result = flexmech("simulate", "--controller", "noc-lqg", "--duration", "0.05", "--set",
                      "simulation.settling_time=0.0", "--set", "controller.schedule_points=2",
                      *ON_DESIGN, "--json")
    data = json.loads(result.stdout)
    assert data["sampling_too_slow"] is True
    assert any("slower than twice" in w for w in data["sampling_warnings"])
    assert "slower than twice the highest modelled resonance" in data["sampling_check"]


def test_compiled_backend_gives_the_plain_summary(flexmech):
    """``--backend compiled`` against the plain backend on the same run (reference: plain).

    Same controller, sensors and noise seed; only the plant integrator differs (compiled DOPRI5
    vs solve_ivp DOP853, both at the preset's rtol 1e-6 / atol 1e-9), so the RMS values agree to
    the integrators' error: measured <= 2e-6 relative here, checked at 1e-4 (50x margin; an encoder
    count flipped between the runs, 1.5 mrad, would change the torque by far more).
    """
    runs = {}
    for backend in ("plain", "compiled"):
        result = flexmech("simulate", "--controller", "pid", "--crank-speed", "2.4166", *SMALL,
                          "--backend", backend, "--json")
        runs[backend] = json.loads(result.stdout)
    plain, fast = runs["plain"], runs["compiled"]
    assert set(fast) == set(plain) and KEYS <= set(fast)
    assert plain["backend"] == "plain" and fast["backend"] == "compiled"
    for key in ("rms_speed_error_rad_s", "rms_curvature_coupler_mid", "rms_curvature_rocker_mid",
                "max_abs_torque_Nm"):
        assert np.isclose(fast[key], plain[key], rtol=1e-4, atol=0), key
    refused = flexmech("simulate", "--drive", "rigid-torque", "--backend", "compiled",
                       check=False)
    assert refused.returncode == 2 and "not to --drive rigid-torque" in refused.stderr


def test_open_loop_compiled_backend_gives_the_plain_summary(flexmech):
    """``--drive prescribed --backend compiled`` against the plain backend (reference).

    Same crank motion and tolerances (the preset's drive.rtol 1e-8 / atol 1e-10); DOP853 with
    dense output vs compiled DOPRI5 stopping at every output time, so the summaries agree to
    the integrators' global error: measured ~1e-9 relative in the library test
    (tests/mechanisms/fourbar/test_compiled_open_loop.py at rtol 1e-10); checked at 1e-5 here.
    """
    runs = {}
    for backend in ("plain", "compiled"):
        result = flexmech("simulate", "--drive", "prescribed", "--crank-speed", "8",
                          "--spin-up-time", "0.1", "--duration", "0.2", "--backend", backend,
                          "--json")
        runs[backend] = json.loads(result.stdout)
    plain, fast = runs["plain"], runs["compiled"]
    assert set(fast) == set(plain)
    assert plain["backend"] == "plain" and fast["backend"] == "compiled"
    assert fast["samples"] == plain["samples"]
    for key in ("final_theta2_rad", "final_crank_rate_rad_s", "max_abs_crank_torque_Nm"):
        assert np.isclose(fast[key], plain[key], rtol=1e-5, atol=0), key
    for link, value in plain["max_abs_midspan_curvature_per_m"].items():
        assert np.isclose(fast["max_abs_midspan_curvature_per_m"][link], value, rtol=1e-5,
                          atol=0), link
    assert fast["max_loop_residual_m"] < 1e-12


def test_etdrk4_integrator_from_the_command_line(flexmech):
    """``--integrator etdrk4`` in the closed loop (with ``--predictor etdrk4``) and the open loop
    against the DOPRI5 runs of the same command. Closed loop: same controller, sensors and noise;
    two ETDRK4 steps a sample agree with DOPRI5 at the preset's rtol 1e-6 to ~1e-5 relative in
    the library test (tests/integrators/test_etdrk4.py), checked at 1e-3 here. Open loop:
    one step per 5 ms output step (drive.output_step), the peak curvatures within 1e-3 (fourth order, measured
    ~1e-6 at 5 ms in tests/mechanisms/fourbar/test_compiled_open_loop.py)."""
    runs = {}
    for integrator in ("dopri5", "etdrk4"):
        result = flexmech("simulate", "--controller", "noc-lqg", "--crank-speed", "2.4166",
                          *SMALL, "--integrator", integrator, "--substeps", "2", "--json")
        runs[integrator] = json.loads(result.stdout)
    assert runs["etdrk4"]["integrator"] == "etdrk4" and runs["etdrk4"]["substeps"] == 2
    for key in ("rms_speed_error_rad_s", "rms_curvature_coupler_mid", "max_abs_torque_Nm"):
        assert np.isclose(runs["etdrk4"][key], runs["dopri5"][key], rtol=1e-3, atol=0), key
    predicted = flexmech("simulate", "--controller", "noc-lqg", *SMALL, "--predictor", "etdrk4",
                         "--integrator", "etdrk4", "--json")
    assert json.loads(predicted.stdout)["predictor"] == "etdrk4"
    assert runs["dopri5"]["predictor"] == "rk4"
    open_loop = {}
    for integrator in ("dopri5", "etdrk4"):
        result = flexmech("simulate", "--drive", "prescribed", "--crank-speed", "8",
                          "--spin-up-time", "0.1", "--duration", "0.2", "--backend", "compiled",
                          "--integrator", integrator, "--json")
        open_loop[integrator] = json.loads(result.stdout)
    assert open_loop["etdrk4"]["integrator"] == "etdrk4"
    for link, value in open_loop["dopri5"]["max_abs_midspan_curvature_per_m"].items():
        assert np.isclose(open_loop["etdrk4"]["max_abs_midspan_curvature_per_m"][link], value,
                          rtol=1e-3, atol=0), link
    refused = flexmech("simulate", "--drive", "prescribed", "--integrator", "etdrk4",
                       "--backend", "plain", check=False)
    assert refused.returncode == 2 and "--backend compiled" in refused.stderr


def test_exudyn_plant_from_the_command_line(flexmech, tmp_path):
    """``--plant exudyn-ancf``: the same controller on Exudyn's ANCF four-bar; the same keys
    and files, the plant described as Exudyn's (elements, not nodes)."""
    pytest.importorskip("exudyn")
    out = tmp_path / "exudyn"
    result = flexmech("simulate", "--controller", "noc-lqg", "--plant", "exudyn-ancf",
                      "--duration", "0.3", "--set", "simulation.settling_time=0.1",
                      "--set", "plant.exudyn.elements=8", "--set", "simulation.tracking_limit=1e9",
                      "--set", "simulation.saturation_limit=1.0", "--out", str(out), "--json")
    data = json.loads(result.stdout)
    assert KEYS <= set(data)
    assert data["plant"]["kind"] == "exudyn-ancf" and data["plant"]["elements"] == 8
    assert data["backend"] == "exudyn" and data["design"]["links"]["coupler"]["nodes"] == 5
    assert np.isfinite(data["rms_curvature_coupler_mid"])
    import xarray as xr

    with xr.open_dataset(out / "fourbar.nc", engine="h5netcdf") as ds:
        assert ds["coupler_curvature"].shape == (60, 9)        # 8 elements: 9 boundaries
        assert ds["theta2_est"].shape == (60,)


@pytest.mark.parametrize("extra", [(), ("--backend", "compiled")])
def test_open_loop_divergence_fails_and_writes_nothing(flexmech, tmp_path, extra):
    """A crank driven at 1000 rad/s leaves the small-deflection theory within the spin-up:
    exit 2, the time and the quantity named, nothing written (before: exit 0, 8e94 1/m)."""
    out = tmp_path / "d1"
    result = flexmech("simulate", "--preset", "cho1995-fourbar", "--drive", "prescribed",
                      "--crank-speed", "1000", "--spin-up-time", "0.1", "--duration", "0.5",
                      "--nodes", "3", *extra, "--out", str(out), check=False)
    assert result.returncode == 2 and result.stdout == ""
    assert "beyond drive.divergence_curvature = 10 1/m" in result.stderr
    assert "at t = " in result.stderr
    assert not out.exists()
