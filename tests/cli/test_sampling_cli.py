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


def _undamped_hz(nodes: int) -> np.ndarray:
    """Reference: the hub + beam natural frequencies [Hz] of the Table 5.1 spline model with
    ``nodes`` nodes, from its mass and stiffness matrices (the command reads them off A)."""
    from dataclasses import replace

    from flexmech.io.config import load_config
    from flexmech.mechanisms.rotating_beam import from_config

    model = from_config(load_config(preset="cho1995-rotating-beam", model="rotating-beam"))
    return replace(model, nodes=nodes).frequencies() / (2 * np.pi)


def test_sampling_at_the_thesis_200_hz_names_the_folded_mode_and_the_node_count(flexmech):
    """At T = 5 ms (200 Hz, the default --sample-time) the Nyquist frequency is 100 Hz: mode 4
    of the 5-node beam (143.2 Hz) folds onto 200 - 143.2 = 56.8 Hz; 4 nodes keep every mode
    below 100 Hz (5 do not), checked on the models' own frequencies."""
    result = flexmech("sampling", "--json")
    out = json.loads(result.stdout)
    at = out["at_sample_time"]
    assert at["sample_time_s"] == 0.005 and at["nyquist_hz"] == pytest.approx(100.0)
    f5 = _undamped_hz(5)
    above = [(i, f) for i, f in enumerate(f5, 1) if f > 100.0]
    assert [m["mode"] for m in at["folded_modes"]] == [i for i, _ in above] == [4]
    # The command's resonances are eig(A)'s (damped); Table 5.1's damping moves them < 0.1 %.
    for m, (_, f) in zip(at["folded_modes"], above, strict=True):
        assert m["hz"] == pytest.approx(f, rel=1e-3)
        assert m["alias_hz"] == pytest.approx(200.0 - f, rel=1e-3)
    assert at["admissible"] is False
    advice = at["finest_discretization_below_nyquist"]
    assert advice["parameter"] == "nodes" and advice["count"] == 4
    assert _undamped_hz(4)[-1] < 100.0 < _undamped_hz(5)[-1]
    assert advice["highest_resonance_hz"] == pytest.approx(_undamped_hz(4)[-1], rel=1e-3)
    # The Euler bound at 5 ms is far below the 0.9 target that sets the recommendation.
    assert at["zeta_e_over_zeta"] < 0.9
    text = flexmech("sampling").stdout
    assert "mode 4 143.2 Hz (seen at 56.8 Hz)" in text
    assert "at most 4 nodes (highest mode 95.3 Hz < 100 Hz)" in text


def test_sampling_coarser_models_show_what_forces_the_recommendation(flexmech):
    """The recommended T is set by the highest modelled modes: each coarser model (fewer nodes,
    lower top resonance) allows a longer T, and its admissible limit is pi / w_max."""
    out = json.loads(flexmech("sampling", "--sample-time", "0.002", "--json").stdout)
    rows = out["coarser_discretizations"]
    assert [r["count"] for r in rows] == [3, 4]
    recommended = [r["recommended_s"] for r in rows] + [out["recommended_sample_time_s"]]
    assert recommended == sorted(recommended, reverse=True)
    for row in rows:
        f = _undamped_hz(row["count"])[-1]
        assert row["highest_resonance_hz"] == pytest.approx(f, rel=1e-3)
        assert row["admissible_max_s"] == pytest.approx(1 / (2 * f), rel=1e-3)
    at = out["at_sample_time"]             # 500 Hz: every mode of the 5-node beam is below 250
    assert at["folded_modes"] == [] and at["admissible"] is True
    assert _undamped_hz(at["finest_discretization_below_nyquist"]["count"])[-1] < 250.0
    assert _undamped_hz(at["finest_discretization_below_nyquist"]["count"] + 1)[-1] >= 250.0


def test_sampling_bad_sample_time_is_one_line_error(flexmech):
    result = flexmech("sampling", "--sample-time", "0", check=False)
    assert result.returncode == 2 and "`--sample-time` must be a positive" in result.stderr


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
