"""The command line, run as a subprocess as a user would."""

import json

import numpy as np
import pytest

from flexmech.cli import COMMAND_MODULES


def test_help_for_every_command(flexmech):
    assert "COMMAND" in flexmech("--help").stdout
    for name in COMMAND_MODULES:
        assert "usage: flexmech " + name in flexmech(name, "--help").stdout


def test_beam_json(flexmech):
    out = json.loads(flexmech("beam", "--bc", "pinned-pinned", "--method", "modes", "--modes",
                              "3", "--length", "2", "--mass-per-length", "1",
                              "--flexural-rigidity", "16", "--json").stdout)
    # eq. (2.27): (r pi)^2 sqrt(EI/(m L^4)) = (r pi)^2
    np.testing.assert_allclose(out["frequencies_rad_s"], (np.pi * np.arange(1, 4)) ** 2)


def test_design_json_contract(flexmech):
    out = json.loads(flexmech("design", "--preset", "cho1995-rotating-beam", "--discretization",
                              "spline", "--nodes", "5", "--q-position", "100", "--q-velocity",
                              "0.1", "--r", "1", "--json").stdout)
    assert {"gain", "zeta", "frequencies_rad_s", "state_names"} <= set(out)
    assert out["state_names"][:2] == ["theta", "q1"] and out["state_names"][5] == "theta_dot"
    # Cho 1995 eq. (5.35), first entries
    np.testing.assert_allclose(out["gain"][:3], [10.0, -57.3803, 120.8451], rtol=2e-3)
    modal = json.loads(flexmech("design", "--discretization", "modes", "--modes", "4",
                                "--json").stdout)
    assert len(modal["gain"]) == 10 and modal["zeta"] < out["zeta"]


@pytest.mark.parametrize("args, message", [
    (["design", "--preset", "nope"], "`preset` must be one of"),
    (["design", "--nodes", "2"], "`discretization.nodes` must be an integer >= 3 (got 2)"),
    (["design", "--set", "beam.length=-1"], "`beam.length` must be a positive finite number"),
    (["design", "--set", "beam.flexural_rigidity=nan"], "`beam.flexural_rigidity` must be finite"),
    (["beam", "--mass-per-length", "0"], "`--mass-per-length` must be a positive finite number"),
    (["beam", "--length", "nan"], "`--length` must be a positive finite number (got nan)"),
    (["design", "--q-position", "0", "--q-velocity", "0"], "`design.q_position` must be a positive finite number"),
    (["design", "--r", "0"], "`design.r` must be a positive finite number"),
    (["design", "--set", "beam.colour=1"], "`beam.colour` is not a field"),
    (["study", "fig9.9"], "`study` must be one of"),
])
def test_bad_input_exits_2_with_one_line(flexmech, args, message):
    result = flexmech(*args, check=False)
    assert result.returncode == 2
    assert message in result.stderr
    assert "Traceback" not in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_preset_show_and_list(flexmech):
    assert "flexural_rigidity = 14.8535" in flexmech("preset", "show",
                                                     "cho1995-rotating-beam").stdout
    names = [p["name"] for p in json.loads(flexmech("preset", "list", "--json").stdout)["presets"]]
    assert "cho1995-rotating-beam-experiment" in names


def test_study_writes_png_csv_json(flexmech, tmp_path):
    listing = json.loads(flexmech("study", "--list", "--json").stdout)["studies"]
    assert {"fig5.3", "fig5.8"} <= {s["name"] for s in listing}
    out = json.loads(flexmech("study", "fig5.6", "--out", str(tmp_path), "--json").stdout)
    assert {p.rsplit("/", 1)[-1] for p in out["files"]} == {"fig5.6.csv", "fig5.6.png",
                                                             "fig5.6.json"}
    summary = json.loads((tmp_path / "fig5.6.json").read_text())
    assert summary["spline_exceeds_modes_everywhere"] is True
    assert not list(tmp_path.glob(".*.tmp"))   # no temporary files left behind


def test_demo(flexmech, tmp_path):
    out = json.loads(flexmech("demo", "--out", str(tmp_path / "o"), "--json").stdout)
    assert out["gain_check"]["max_relative_error"] < 2e-3
    assert (tmp_path / "o" / "fig5.4.png").is_file()
    # The four-bar headline runs on the truth plant, not on the design model; both controllers
    # hold the speed there. Neither removes the quasi-static bending the motion imposes, so
    # the PID / NOC-LQG ratio stays near 1 against a PID that works (the thesis' ~10 is out of
    # reach: tests/experiments/test_fourbar_loop.py, test_noc_lqg_curvatures_lower_than_pid).
    fig715 = json.loads((tmp_path / "o" / "fig7.15.json").read_text())
    assert fig715["plant"]["links"]["coupler"]["nodes"] == 17
    for name in ("noc_lqg", "pid"):
        run = fig715[name]
        assert run["max_abs_speed_error_after_settling_rad_s"] < 2.4166
        for link in ("coupler", "rocker"):
            assert run[f"rms_curvature_{link}_mid"] >= run[f"rms_quasi_static_{link}_mid"]
    assert 0.5 < fig715["rms_ratio_pid_over_noc_lqg_coupler"] < 3.0


def test_every_help_example_of_set_is_a_field_of_its_preset():
    """The ``--set`` example each command's ``--help`` shows is valid for its default preset."""
    from flexmech.cli.common import SET_EXAMPLES
    from flexmech.io.config import load_config

    for preset, example in SET_EXAMPLES.items():
        load_config(preset=preset, overrides=[example])
