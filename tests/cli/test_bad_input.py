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


# ---------------------------------------------------------------- in-process (fast) cases
def run_main(argv, capsys):
    """``flexmech.cli.main(argv)`` in this process: (exit code, stderr)."""
    from flexmech.cli import main

    try:
        code = main(argv)
    except SystemExit as exc:             # argparse's own usage errors
        code = exc.code
    return code, capsys.readouterr().err


def config_file(tmp_path, content: bytes) -> str:
    path = tmp_path / "config.toml"
    path.write_bytes(content)
    return str(path)


@pytest.mark.parametrize(("content", "message"), [
    (b"\x00\x01\xff\xfebinary", "`config` must be UTF-8 text"),
    ('preset = "cho1995-rotating-beam"\ntitle = "caf\xe9"\n'.encode("latin-1"),
     "`config` must be UTF-8 text"),
    (b"beam = 1\x00\n", "`config` must be TOML text, not a binary file"),
    (b"a = " + b"[" * 3000 + b"]" * 3000, "nests arrays or tables too deeply"),
    (b"a = " + b"{b=" * 3000 + b"1" + b"}" * 3000, "nests arrays or tables too deeply"),
    (b"preset = 5", "`preset` must be a string naming a shipped preset (got 5)"),
    (b'model = ["x"]', "`model` must be one of"),
    (b'preset = "cho1995-rotating-beam"\n[discretization]\nnodes = ["a", "b", "c"]\n',
     "`discretization.nodes` must be a list of numbers"),
    (b'preset = "cho1995-rotating-beam"\n[estimator]\nmeasurements = [1, 2]\n',
     "`estimator.measurements` must be a list of strings"),
])
def test_hostile_config_files(tmp_path, capsys, content, message):
    code, err = run_main(["design", "--config", config_file(tmp_path, content)], capsys)
    assert code == 2 and message in err and err.count("\n") == 1, err


def test_unknown_keys_are_named_without_their_value(tmp_path, capsys):
    text = b'preset = "cho1995-rotating-beam"\n[discretization]\napi_key = "sk-SECRET123"\n'
    code, err = run_main(["design", "--config", config_file(tmp_path, text)], capsys)
    assert code == 2 and "`discretization.api_key` is not a field" in err
    assert "SECRET" not in err
    code, err = run_main(["design", "--set", "token=hunter2-SECRET"], capsys)
    assert code == 2 and "`token` is not a field" in err and "SECRET" not in err


def test_a_key_with_a_newline_stays_on_one_line(tmp_path, capsys):
    code, err = run_main(["design", "--config",
                          config_file(tmp_path, b'"a\\nb\\u001b[31m" = 1\n')], capsys)
    assert code == 2 and err.count("\n") == 1 and "\x1b" not in err, err


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads unreadable files")
def test_unreadable_config(tmp_path, capsys):
    path = config_file(tmp_path, b"x = 1\n")
    os.chmod(path, 0)
    code, err = run_main(["design", "--config", path], capsys)
    assert code == 2 and "`config` must be readable" in err


@pytest.mark.parametrize(("args", "message"), [
    # magnitudes that overflowed or made singular matrices (rule: 1e-15 .. 1e15 in SI units)
    (["beam", "--length", "1e-300"], "`--length` must lie between 1e-15 and 1e+15"),
    (["beam", "--flexural-rigidity", "1e308"], "`--flexural-rigidity` must lie between"),
    (["design", "--set", "beam.flexural_rigidity=1e308"],
     "`beam.flexural_rigidity` must lie between"),
    # upper limits (flexmech.limits), named with the limit
    (["beam", "--nodes", "10000"], "`--nodes` must be at most 1000"),
    (["beam", "--method", "modes", "--modes", "1000"], "`--modes` must be at most 500"),
    (["design", "--nodes", "10000"], "`discretization.nodes` must be at most 1000"),
    (["design", "--nodes", "300"], "`discretization.nodes` must be at most 200"),
    (["design", "--discretization", "modes", "--modes", "300"],
     "`discretization.modes` must be at most 200"),
    (["fourbar", "describe", "--set", "coupler.nodes=10000"], "`coupler.nodes` must be at most"),
    (["spinup", "--nodes", "10000"], "`discretization.nodes` must be at most 1000"),
    (["spinup", "--nodes", "100"], "`discretization.nodes` must give at most 65 nodes"),
    (["spinup", "--duration", "1e9"], "`manoeuvre.duration` must give at most 1e+06 stored"),
    (["simulate", "--nodes", "10000"], "`coupler.nodes` must be at most 1000"),
    (["simulate", "--nodes", "100"], "`coupler.nodes` must give at most 65 nodes"),
    (["simulate", "--set", "drive.output_step=1e-10"], "`drive.duration` must give at most"),
    (["simulate", "--integrator", "etdrk4", "--substeps", "100000000"],
     "`--substeps` must give at most 1e+08 ETDRK4 steps"),
    (["simulate", "--controller", "pid", "--duration", "1e9"],
     "`simulation.duration` must give at most 1e+06 stored samples"),
    (["simulate", "--controller", "pid", "--sample-time", "1e-9"],
     "`simulation.duration` must give at most 1e+06 stored samples"),
    (["simulate", "--controller", "pid", "--set", "simulation.operator_points=10000000"],
     "`simulation.operator_points` must give at most 3600"),
    (["simulate", "--controller", "noc-lqg", "--set", "controller.schedule_points=100000"],
     "`controller.schedule_points` must give at most 3600"),
    # values and conflicts
    (["simulate", "--controller", "pid", "--seed", "-1"], "`simulation.seed` must be an integer"),
    (["simulate", "--backend", "plain", "--set", 'drive.method="FOO"'],
     "`drive.method` must be one of"),
    (["simulate", "--set", "drive.initial_angle=1e300"], "`drive.initial_angle` must be a finite"),
    (["simulate", "--controller", "noc-lqg", "--drive", "rigid-torque"],
     "`--drive` applies to the open loop, not with --controller"),
    (["design", "--discretization", "modes", "--nodes", "7"],
     "`--nodes` applies to --discretization spline"),
    (["beam", "--method", "modes", "--nodes", "7"], "`--nodes` applies to --method spline"),
    (["simulate", "--out", ""], "`--out` must name a folder"),
    (["simulate", "--out", "/dev/null"], "`--out` must be a folder, not a file"),
    (["design", "--config", ""], "`--config` must name a TOML file"),
])
def test_refused_before_computing(capsys, args, message):
    code, err = run_main(args, capsys)
    assert code == 2 and message in err and err.count("\n") == 1, err


def test_beam_at_200_nodes_prints_the_right_first_frequency(capsys):
    """It printed 0.0 rad/s (relative error -1.0) with exit 0 (closed form: eq. 2.32)."""
    import json

    from flexmech.cli import main

    assert main(["beam", "--nodes", "200", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert abs(data["relative_error"][0]) < 1e-8
