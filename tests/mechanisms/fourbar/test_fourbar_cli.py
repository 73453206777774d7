"""`flexmech fourbar` and `flexmech simulate`, run as subprocesses."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from fourbar_cases import A1, A2, A3, A4


def flexmech(*args):
    return subprocess.run([sys.executable, "-m", "flexmech", *args], capture_output=True,
                          text=True, timeout=300)


def test_singularities_json():
    result = flexmech("fourbar", "singularities", "--preset", "cho1995-fourbar", "--json")
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    # Law of cosines in triangle O2 O4 B (see test_fourbar_rigid), branch K = -1.
    beta_A = np.arccos((A1**2 + (A2 + A3) ** 2 - A4**2) / (2 * A1 * (A2 + A3)))
    beta_B = np.arccos((A1**2 + (A3 - A2) ** 2 - A4**2) / (2 * A1 * (A3 - A2)))
    assert np.allclose(out["toggle_crank_angles_rad"], sorted([beta_A, beta_B + np.pi]))
    assert out["det_j_zero_crank_angles_rad"] == []
    assert [t["type"] for t in out["toggles"]] == ["A", "B"]


def test_bad_geometry_lists_every_problem_with_exit_code_2():
    result = flexmech("fourbar", "singularities", "--set", "crank.length=2.0",
                      "--set", "coupler.nodes=2", "--set", "rocker.mass_per_length=-1.0",
                      "--set", "mechanism.branch=0")
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1       # one error message ...
    for text in ("`crank.length` must be shorter than the sum of the other three links",
                 "`coupler.nodes` must be an integer >= 3 (got 2)",
                 "`rocker.mass_per_length` must be a positive finite number (got -1.0)",
                 "`mechanism.branch` must be +1 or -1"):
        assert text in lines[0]   # ... naming every problem


def test_describe_text():
    result = flexmech("fourbar", "describe")
    assert result.returncode == 0 and "crank-rocker" in result.stdout


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    # h5netcdf writes through h5py, which it does not require; pyproject must list h5py
    # (reported to the lead). Skip visibly rather than fail the CLI test on a missing package.
    pytest.importorskip("h5py", reason="h5py missing: add it to pyproject dependencies")
    out = tmp_path_factory.mktemp("fourbar")
    result = flexmech("simulate", "--preset", "cho1995-fourbar", "--drive", "prescribed",
                      "--crank-speed", "8", "--spin-up-time", "0.1", "--duration", "0.2",
                      "--nodes", "3", "--out", str(out), "--json")
    assert result.returncode == 0, result.stderr
    return out, json.loads(result.stdout)


def test_simulate_writes_netcdf_and_csv(simulated):
    import xarray as xr

    out, summary = simulated
    assert summary["files"] == ["fourbar.nc", "fourbar.csv", "config.toml", "summary.json"]
    ds = xr.load_dataset(out / "fourbar.nc", engine="h5netcdf")
    assert ds["theta2"].attrs["units"] == "rad" and ds["crank_torque"].attrs["units"] == "N m"
    assert ds["coupler_curvature"].shape == (ds.sizes["time"], 3)   # 3 nodes, ends included
    assert ds["coupler_curvature"].attrs["units"] == "1/m"
    # CF: units and long_name everywhere, Conventions and history; names usable as attributes;
    # the node coordinates as in the closed-loop file (tests/cli/test_simulate_cli.py).
    assert ds.attrs["Conventions"] == "CF-1.10" and ds.attrs["history"]
    for name, variable in ds.variables.items():
        assert name.isidentifier(), name
        assert variable.attrs.get("units") and variable.attrs.get("long_name"), name
    for link in ("coupler", "rocker"):
        assert ds[f"{link}_node"].attrs["long_name"] == f"{link} node abscissa"
        assert ds[f"{link}_curvature"].dims == ("time", f"{link}_node")
    # Spin-up profile: theta2 = W (t - Ts/2) after Ts.
    assert float(ds["theta2"][-1]) == pytest.approx(8 * (0.2 - 0.05), rel=1e-12)
    # Pinned ends carry no curvature.
    assert np.all(ds["rocker_curvature"][:, 0] == 0) and np.all(ds["rocker_curvature"][:, -1] == 0)
    header = (out / "fourbar.csv").read_text().splitlines()[0]
    assert header.startswith("time [s],theta2 [rad],theta3 [rad],theta4 [rad]")
    assert "crank_torque [N m]" in header and "rocker_curvature_1 [1/m]" in header
    assert summary["max_loop_residual_m"] < 1e-14
    assert summary["max_abs_midspan_curvature_per_m"]["coupler"] > 0


def test_simulate_rejects_bad_drive_values():
    result = flexmech("simulate", "--duration", "-1", "--crank-speed", "8")
    assert result.returncode == 2 and "`drive.duration` must be positive" in result.stderr
