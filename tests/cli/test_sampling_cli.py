"""``flexmech sampling`` run as a subprocess."""

import json
import subprocess
import sys

import numpy as np
import pytest


def flexmech(*args, check=True):
    result = subprocess.run([sys.executable, "-m", "flexmech", *args], capture_output=True,
                            text=True, timeout=300)
    if check and result.returncode != 0:
        raise AssertionError(f"exit {result.returncode}: {result.stderr}")
    return result


def test_sampling_json_contract():
    out = json.loads(flexmech("sampling", "--preset", "cho1995-rotating-beam", "--target", "0.5",
                              "--json").stdout)
    # Admissible limit pi / w_max with w_max = 899.762 rad/s (Table 5.1 spline model).
    assert out["admissible_sample_time_s"]["max"] == pytest.approx(np.pi / 899.762, rel=1e-5)
    T = out["recommended_sample_time_s"]
    assert 0 < T < out["admissible_sample_time_s"]["max"]
    assert out["zeta_e_over_zeta"] == pytest.approx(0.5, rel=1e-4)
    assert out["zeta_shift"] == pytest.approx(T * out["zeta_euler"], rel=1e-9)
    assert out["recommended_sampling_rate_hz"] == pytest.approx(1 / T)


def test_sampling_weights_change_the_answer():
    base = json.loads(flexmech("sampling", "--target", "0.5", "--json").stdout)
    other = json.loads(flexmech("sampling", "--target", "0.5", "--q-velocity", "1",
                                "--json").stdout)
    assert other["weights"]["q_velocity"] == 1.0
    assert other["zeta_continuous"] != base["zeta_continuous"]


def test_sampling_bad_target_is_one_line_error():
    result = flexmech("sampling", "--target", "1.5", check=False)
    assert result.returncode == 2
    assert "`--target` must lie strictly between 0 and 1" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_sampling_zero_velocity_weight_explains():
    result = flexmech("sampling", "--q-velocity", "0", check=False)
    assert result.returncode == 2 and "singular" in result.stderr
