"""Bad input gets exit 2 and one line naming the field, the rule and the value, before anything
is computed; nothing is written."""

import os

import pytest

FAST = ["--nodes", "3", "--duration", "0.05"]


@pytest.mark.parametrize(("out", "message"), [
    ("", "`--out` must name a folder"),
    ("FILE", "`--out` must be a folder, not a file"),
    ("FILE/sub", "must not lie under the file"),
    ("LINK", "must not be a dangling symbolic link"),
])
def test_output_folder_is_checked_before_the_run(flexmech, tmp_path, out, message):
    (tmp_path / "FILE").write_text("x")
    os.symlink(tmp_path / "missing", tmp_path / "LINK")
    target = out if out == "" else str(tmp_path / out)
    for command in (["simulate", *FAST, "--out", target],
                    ["simulate", "--controller", "pid", *FAST, "--out", target],
                    ["study", "fig5.3", "--out", target]):
        result = flexmech(*command, check=False)
        assert result.returncode == 2, command
        assert message in result.stderr and result.stderr.count("\n") == 1, result.stderr
    assert (tmp_path / "FILE").read_text() == "x"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_unwritable_output_folder(flexmech, tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    result = flexmech("simulate", *FAST, "--out", str(locked / "run"), check=False)
    assert result.returncode == 2 and "must be writable" in result.stderr


@pytest.mark.parametrize(("args", "message"), [
    (["--controller", "pid", "--drive", "rigid-torque"], "`--drive` applies to the open loop"),
    (["--sample-time", "0.002"], "`--sample-time` applies to the closed loop"),
    (["--controller", "pid", "--set", "simulation.rtol=0"], "`simulation.rtol` must be a positive"),
    (["--controller", "pid", "--set", "simulation.atol=-1e-9"],
     "`simulation.atol` must be a positive"),
    (["--controller", "pid", "--sample-time", "0.1"], "`simulation.sample_time` must not exceed"),
    (["--controller", "pid", "--set", "drive.initial_angle=1e300"],
     "`drive.initial_angle` must be a finite angle"),
    (["--controller", "pid", "--sample-time", "-1e-3"], "`simulation.sample_time` must be a "
                                                        "positive number"),
])
def test_conflicts_and_ranges_of_the_closed_loop(flexmech, args, message):
    result = flexmech("simulate", *FAST, *args, check=False)
    assert result.returncode == 2, result.stderr
    assert message in result.stderr and result.stderr.count("\n") == 1, result.stderr
