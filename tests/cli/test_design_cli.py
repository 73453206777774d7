"""``flexmech design`` on stiff models and sampled designs, run as a subprocess."""

import json

import numpy as np
import pytest

BEAM = ("design", "--preset", "cho1995-rotating-beam", "--discretization", "spline")


@pytest.mark.parametrize("nodes", ["21", "33"])
def test_continuous_design_with_many_nodes(flexmech, nodes):
    # Every mode of the hub-driven beam is reachable; the design must exist and be stable.
    out = json.loads(flexmech(*BEAM, "--nodes", nodes, "--json").stdout)
    assert len(out["gain"]) == 2 * int(nodes)
    assert max(out["closed_loop_poles"]["real"]) < 0
    assert max(out["kalman"]["poles"]["real"]) < 0


@pytest.mark.parametrize("operator", ["euler", "shift"])
@pytest.mark.parametrize("T", ["0.002", "0.02", "0.05"])
def test_sampled_design_with_many_nodes(flexmech, operator, T):
    # The user's failing command (Euler, T = 20 ms) and its neighbours, at 21 nodes.
    out = json.loads(flexmech(*BEAM, "--nodes", "21", "--operator", operator, "--sample-time", T,
                              "--json").stdout)
    poles = np.array(out["closed_loop_poles"]["real"]) + 1j * np.array(
        out["closed_loop_poles"]["imag"])
    z = 1 + float(T) * poles if operator == "euler" else poles
    assert np.abs(z).max() < 1


def test_user_command_euler_default_nodes(flexmech):
    out = json.loads(flexmech(*BEAM, "--operator", "euler", "--sample-time", "0.02",
                              "--json").stdout)
    assert out["operator"] == "euler" and out["sample_time_s"] == 0.02


def test_unstabilizable_sampling_is_one_line_exit_2(flexmech):
    # T = pi / w_1 maps the first resonance onto its own mirror image (Kalman, Ho and
    # Narendra 1963): the sampled pair loses that mode, no design exists.
    w = json.loads(flexmech(*BEAM, "--json").stdout)["frequencies_rad_s"]
    T = repr(np.pi / w[0])
    result = flexmech(*BEAM, "--operator", "shift", "--sample-time", T, check=False)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "not stabilizable" in lines[0] and "T = " in lines[0]
