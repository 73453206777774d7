"""``flexmech sampling`` run as a subprocess."""

import json

import numpy as np
import pytest


def test_sampling_json_contract(flexmech):
    out = json.loads(flexmech("sampling", "--preset", "cho1995-rotating-beam", "--target", "0.5",
                              "--json").stdout)
    # Admissible limit pi / w_max with w_max = 899.762 rad/s (Table 5.1 spline model).
    assert out["admissible_sample_time_s"]["max"] == pytest.approx(np.pi / 899.762, rel=1e-5)
    T = out["recommended_sample_time_s"]
    assert 0 < T < out["admissible_sample_time_s"]["max"]
    assert out["zeta_e_over_zeta"] == pytest.approx(0.5, rel=1e-4)
    assert out["zeta_shift"] == pytest.approx(T * out["zeta_euler"], rel=1e-9)
    assert out["recommended_sampling_rate_hz"] == pytest.approx(1 / T)


def test_sampling_weights_change_the_answer(flexmech):
    base = json.loads(flexmech("sampling", "--target", "0.5", "--json").stdout)
    other = json.loads(flexmech("sampling", "--target", "0.5", "--q-velocity", "1",
                                "--json").stdout)
    assert other["weights"]["q_velocity"] == 1.0
    assert other["zeta_continuous"] != base["zeta_continuous"]


def test_sampling_bad_target_is_one_line_error(flexmech):
    result = flexmech("sampling", "--target", "1.5", check=False)
    assert result.returncode == 2
    assert "`--target` must lie strictly between 0 and 1" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_sampling_zero_velocity_weight_explains(flexmech):
    result = flexmech("sampling", "--q-velocity", "0", check=False)
    assert result.returncode == 2 and "singular" in result.stderr


# ------------------------------------------------------------ flexmech design --operator
def test_design_operator_json_contract(flexmech):
    base = json.loads(flexmech("design", "--json").stdout)
    assert base["operator"] == "continuous" and base["sample_time_s"] is None
    euler = json.loads(flexmech("design", "--operator", "euler", "--sample-time", "1e-6",
                                "--json").stdout)
    shift = json.loads(flexmech("design", "--operator", "shift", "--sample-time", "1e-6",
                                "--json").stdout)
    # existing keys kept
    assert set(base) <= set(euler) and set(base) <= set(shift)
    assert euler["operator"] == "euler" and euler["sample_time_s"] == 1e-6
    # T -> 0: Euler gain and bound tend to the continuous ones (7e-3 relative at 1e-6 s, set
    # by the -1.4e4 rad/s closed-loop pole; zeta to 2e-4), zeta_q = T zeta_e.
    np.testing.assert_allclose(euler["gain"], base["gain"], rtol=0,
                               atol=1e-2 * np.max(np.abs(base["gain"])))
    assert euler["zeta"] == pytest.approx(base["zeta"], rel=1e-2)
    assert shift["zeta"] == pytest.approx(1e-6 * euler["zeta"], rel=1e-6)
    np.testing.assert_allclose(shift["gain"], euler["gain"], rtol=1e-6, atol=1e-9)


def test_design_slow_sampling_reports_warning(flexmech):
    out = json.loads(flexmech("design", "--operator", "euler", "--sample-time", "5e-3",
                              "--json").stdout)
    assert any("slower than twice" in w and "899.762 rad/s" in w for w in out["warnings"])


def test_design_operator_errors(flexmech):
    result = flexmech("design", "--operator", "euler", check=False)
    assert result.returncode == 2 and "`--sample-time` must be a positive" in result.stderr
    result = flexmech("design", "--sample-time", "1e-3", check=False)
    assert result.returncode == 2 and "applies only to --operator" in result.stderr
    # T = pi / w_4 aliases the highest mode onto itself: the error names T and the resonance.
    result = flexmech("design", "--operator", "shift", "--sample-time",
                      repr(np.pi / 899.7620110314163), check=False)
    assert result.returncode == 2
    assert "T = 0.00349158 s" in result.stderr and "899.762 rad/s" in result.stderr
