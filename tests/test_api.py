"""The Python API (flexmech.api): the dataset of ``fm.simulate`` is the NetCDF file of
``flexmech simulate`` for the same config, and bad options name their field."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import flexmech as fm

SRC = str(Path(__file__).resolve().parents[1] / "src")
# Short runs on the plain (NumPy) backend with 3 nodes a link: no kernel compilation, a few
# seconds each; the midspan gauges move to node 1 of 0..2.
NODES = {"coupler.nodes": 3, "rocker.nodes": 3, "sensors.gauge_nodes": [1, 1]}
SET_NODES = ("--set", "coupler.nodes=3", "--set", "rocker.nodes=3",
             "--set", "sensors.gauge_nodes=[1, 1]")


def cli(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", "")}
    return subprocess.run([sys.executable, "-m", "flexmech", "simulate", *args], env=env,
                          capture_output=True, text=True, timeout=300)


def assert_same_set(path: Path, ds) -> None:
    """The file and the dataset: same variables, coordinates, dimensions, units and numbers.
    rtol 1e-9: one computation in two processes (the command limits BLAS to one thread, the
    API leaves the process as it is, so a sum may round differently in its last bits)."""
    xarray = pytest.importorskip("xarray")
    with xarray.open_dataset(path, engine="h5netcdf") as f:
        assert sorted(f.data_vars) == sorted(ds.data_vars)
        assert sorted(f.coords) == sorted(ds.coords)
        for name in [*f.data_vars, *f.coords]:
            assert f[name].dims == ds[name].dims, name
            assert f[name].attrs["units"] == ds[name].attrs["units"], name
            np.testing.assert_allclose(ds[name].values, f[name].values, rtol=1e-9, atol=1e-15,
                                       err_msg=name)
        for key in ("Conventions", "source", "title", "preset", "flexmech_config"):
            assert f.attrs[key] == ds.attrs[key], key
    assert ds.attrs["history"].endswith(")") and "flexmech.simulate(" in ds.attrs["history"]


def test_open_loop_dataset_is_the_cli_file(tmp_path):
    result = cli("--drive", "prescribed", "--duration", "0.2", "--backend", "plain",
                 *SET_NODES, "--out", str(tmp_path), "--json")
    assert result.returncode == 0, result.stderr
    system = fm.FourBarSystem.from_preset("cho1995-fourbar", overrides=NODES)
    ds = fm.simulate(system, duration=0.2, backend="plain")
    assert_same_set(tmp_path / "fourbar.nc", ds)
    # Node abscissae in metres: 3 equally spaced nodes over the coupler's 0.7169 m (Table 7.1).
    np.testing.assert_allclose(ds["coupler_node"].values, [0.0, 0.35845, 0.7169], rtol=1e-12)
    assert ds["coupler_curvature"].dims == ("time", "coupler_node")
    assert ds["time"].attrs["units"] == "s" and ds["crank_torque"].attrs["units"] == "N m"


@pytest.mark.parametrize("controller", ["pid", "noc-lqg"])
def test_closed_loop_dataset_is_the_cli_file(tmp_path, controller):
    result = cli("--controller", controller, "--plant", "design", "--duration", "0.3",
                 "--backend", "plain", *SET_NODES, "--set", "simulation.settling_time=0.1",
                 "--out", str(tmp_path), "--json")
    assert result.returncode == 0, result.stderr
    system = fm.FourBarSystem.from_preset(
        overrides={**NODES, "simulation.settling_time": 0.1})
    ds = fm.simulate(system, controller=controller, plant="design", duration=0.3,
                     backend="plain")
    assert_same_set(tmp_path / "fourbar.nc", ds)
    assert ds.attrs["controller"] == controller
    assert json.loads(ds.attrs["plant"])["links"]["coupler"]["nodes"] == 3
    # The summary's RMS midspan curvature is the dataset's midspan column after 0.1 s.
    summary = json.loads((tmp_path / "summary.json").read_text())
    mid = ds["coupler_curvature"].sel(coupler_node=0.35845, method="nearest")
    after = mid.where(ds["time"] >= 0.1, drop=True).values
    assert np.sqrt(np.mean(after**2)) == pytest.approx(summary["rms_curvature_coupler_mid"],
                                                       rel=1e-9)


def test_system_from_file_runs_a_result_folders_config(tmp_path):
    system = fm.FourBarSystem.from_preset(overrides={"coupler.nodes": 7})
    path = tmp_path / "config.toml"
    from flexmech.io.config import dumps

    path.write_text(dumps(system.config))
    again = fm.FourBarSystem.from_file(path)
    assert again.config == system.config
    assert again.model.fourbar.beams[1].num_nodes == 7
    assert system.plant_model.fourbar.beams[1].num_nodes == 17     # the preset's [plant]


def test_system_is_immutable():
    system = fm.FourBarSystem.from_preset()
    system.config["coupler"]["nodes"] = 99
    assert system.config["coupler"]["nodes"] == 5
    changed = system.with_overrides({"coupler.nodes": 9})
    assert (system.model.fourbar.beams[1].num_nodes,
            changed.model.fourbar.beams[1].num_nodes) == (5, 9)


@pytest.mark.parametrize(("overrides", "match"), [
    ({"coupler.nodez": 9}, r"`coupler.nodez` is not a field .* did you mean 'coupler.nodes'"),
    ({"coupler.nodes": "nine"}, r"`coupler.nodes` must be an integer \(got 'nine'\)"),
    ({"coupler.nodes": 2}, r"`coupler.nodes` must be an integer >= 3 \(got 2\)"),
    ({"plant.error.mass_per_length": True}, r"`plant.error.mass_per_length` must be a number"),
])
def test_bad_override_names_the_field(overrides, match):
    with pytest.raises(fm.ConfigError, match=match):
        fm.FourBarSystem.from_preset(overrides=overrides)


@pytest.mark.parametrize(("options", "match"), [
    ({"controller": "lqr"}, r"`controller` must be one of \('noc-lqg', 'pid'\) \(got 'lqr'\)"),
    ({"controller": "pid", "plant": "rig"}, r"`plant` must be one of"),
    ({"plant": "design"}, r"`plant` applies to the closed loop"),
    ({"controller": "pid", "drive": "prescribed"}, r"`drive` applies to the open loop"),
    ({"duration": -1.0}, r"`drive.duration` must be positive \(got -1.0\)"),
    ({"duration": "long"}, r"`drive.duration` must be a number \(got 'long'\)"),
    ({"controller": "pid", "duration": -1.0}, r"`simulation.duration` must be a positive"),
    ({"integrator": "etdrk4", "backend": "plain"}, r"`integrator` etdrk4 runs on the compiled"),
])
def test_bad_option_names_the_field(options, match):
    system = fm.FourBarSystem.from_preset()
    with pytest.raises(fm.ConfigError, match=match):
        fm.simulate(system, **options)


def test_rotating_beam_system_is_the_design_command():
    """The LQ gain of the preset against the thesis' eq. (5.35) (Table 5.1 data; to 0.1 %,
    the agreement tests/reference/README.md records: the thesis prints 4-5 digits)."""
    system = fm.RotatingBeamSystem.from_preset("cho1995-rotating-beam")
    published = [10.0000, -57.3803, 120.8451, -97.4219, 64.4285, 2.5610, -0.1325, 0.1771,
                 0.1215, -0.0237]
    np.testing.assert_allclose(system.lq_design().gain, published, rtol=1e-3, atol=1e-4)
    assert system.state_space().to_control().nstates == 2 * (system.model.num_elastic + 1)
    with pytest.raises(fm.ConfigError, match=r"`discretization.nodes` must be"):
        fm.RotatingBeamSystem.from_preset(overrides={"discretization.nodes": 1})
    with pytest.raises(TypeError, match="runs a FourBarSystem"):
        fm.simulate(system)


def test_import_is_cheap_and_lazy():
    code = ("import sys, flexmech as fm; heavy = [m for m in ('xarray', 'scipy', 'numba', "
            "'matplotlib', 'flexmech.api') if m in sys.modules]; print(heavy); "
            "fm.FourBarSystem; print('flexmech.api' in sys.modules, 'xarray' in sys.modules)")
    env = {**os.environ, "PYTHONPATH": SRC}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True).stdout.split("\n")
    assert out[0] == "[]" and out[1] == "True False"
