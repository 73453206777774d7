"""Controllers on plants they were not designed on: the ``[plant]`` truth model.

The design model is the preset's (5 nodes a link); the plant is built from the same config with
the ``[plant]`` overrides (:func:`flexmech.io.config.plant_config`). References: the spline's
curvature is linear between nodes (Sec. 2.4; a cubic's second derivative), so a gauge read
between plant nodes is the linear interpolation of the nodal curvatures and a gauge at a shared
node reads the plant's coordinate there; the relative errors are plain products of the preset's
numbers.
"""

import numpy as np
import pytest

from flexmech.errors import ConfigError, SimulationError
from flexmech.experiments.fourbar_config import plant_from_config, run_from_config
from flexmech.experiments.fourbar_loop import curvature_row_at, design_view, tracking_failure
from flexmech.io.config import load_config, plant_config
from flexmech.mechanisms.fourbar.dynamics import FourBarModel
from flexmech.mechanisms.fourbar.geometry import from_config


def _config(*overrides):
    return load_config(preset="cho1995-fourbar", overrides=list(overrides))


def test_plant_overrides_and_relative_errors():
    config = _config("coupler.nodes=7", "plant.rocker.nodes=9", "plant.error.mass_per_length=0.1",
                     "plant.error.flexural_rigidity=-0.1", "plant.error.joint_mass=0.5")
    plant = plant_config(config)
    assert "plant" not in plant
    assert plant["coupler"]["nodes"] == 17 and plant["rocker"]["nodes"] == 9   # preset, --set
    assert config["coupler"]["nodes"] == 7 and config["rocker"]["nodes"] == 5  # design untouched
    assert plant["mechanism"]["chord_shortening"] is True
    assert config["mechanism"]["chord_shortening"] is False
    for link in ("crank", "coupler", "rocker"):
        assert plant[link]["mass_per_length"] == pytest.approx(1.1 * config[link]["mass_per_length"])
        assert plant[link]["flexural_rigidity"] == pytest.approx(
            0.9 * config[link]["flexural_rigidity"])
        assert plant[link]["distal_mass"] == pytest.approx(1.5 * config[link]["distal_mass"])
    assert plant["coupler"]["damping_model"] == "modal"
    assert plant["coupler"]["modal_damping_ratio"] == 0.005


def test_plant_fields_are_checked_like_the_design_fields():
    with pytest.raises(ConfigError, match=r"`plant\.coupler\.nodse` is not a field.*plant\.coupler\.nodes"):
        _config("plant.coupler.nodse=9")
    with pytest.raises(ConfigError, match=r"`plant\.coupler\.nodes` must be an integer"):
        _config("plant.coupler.nodes=1.5")
    with pytest.raises(ConfigError, match=r"`plant\.error\.flexural_rigidity` must be > -1"):
        plant_config(_config("plant.error.flexural_rigidity=-1.0"))
    with pytest.raises(ConfigError, match=r"`plant\.coupler\.nodes`"):
        plant_from_config(_config("plant.coupler.nodes=2"), None)
    with pytest.raises(ConfigError, match=r"`plant\.error\.joint_mass` applies to a plant that is "
                                          r"not the design model"):
        plant_from_config(_config('simulation.plant="design"', "plant.error.joint_mass=0.5"), None)


def test_gauges_read_the_plant_at_the_design_abscissae():
    design = FourBarModel(from_config(_config()))
    plant = FourBarModel(from_config(plant_config(_config("plant.mechanism.chord_shortening=false"))))
    view = design_view(design, plant)
    # 17 nodes hold the 5 design nodes: the view selects the plant's coordinates there.
    assert view.shape == (design.num_dof, plant.num_dof)
    assert np.count_nonzero(view) == design.num_dof
    assert np.allclose(view.sum(axis=1), 1.0)
    assert np.array_equal(design_view(design, design), np.eye(design.num_dof))
    # Between plant nodes: the linear interpolation of the two nodal curvatures.
    beam = plant.fourbar.beams[1]
    left, right = curvature_row_at(plant, "coupler", beam.x[3]), curvature_row_at(plant, "coupler",
                                                                                   beam.x[4])
    quarter = curvature_row_at(plant, "coupler", 0.75 * beam.x[3] + 0.25 * beam.x[4])
    assert np.allclose(quarter, 0.75 * left + 0.25 * right, atol=1e-12)


def test_noc_lqg_on_a_truth_plant_records_both_models():
    """The NOC-LQG of the 5-node design model on a 9-node plant with chord shortening and 0.5 %
    modal damping: it tracks (bounded speed error, no sustained saturation) and the result says
    which plant ran. 2 s: one settling second and 0.4 of a turn; the truth-plant evidence over
    10 s and more is in ``flexmech study robustness``."""
    config = _config("plant.coupler.nodes=9", "plant.rocker.nodes=9", "simulation.duration=2.0")
    result = run_from_config(config, controller="noc-lqg")
    metrics = result.metrics
    assert metrics["plant"]["links"]["coupler"]["nodes"] == 9
    assert metrics["plant"]["chord_shortening"] is True
    assert metrics["plant"]["links"]["rocker"]["damping_model"] == "modal"
    assert metrics["design"]["links"]["coupler"]["nodes"] == 5
    assert metrics["plant_is_design"] is False
    assert result.states.shape[1] == 2 * (1 + 7 + 7)       # the plant's states
    assert result.estimates.shape[1] == 2 * (1 + 3 + 3)    # the design model's
    assert result.curvatures["coupler"].shape[1] == 9
    # The thesis' speed is held: the error after settling stays below 40 % of the set speed.
    assert metrics["max_abs_speed_error_after_settling_rad_s"] < 0.4 * 2.4166
    assert metrics["rms_curvature_coupler_mid"] < 0.02


def test_tracking_failure_needs_sustained_loss():
    time = np.arange(0, 2, 0.005)
    error = np.zeros_like(time)
    torque = np.zeros_like(time)
    kwargs = dict(settling_time=1.0, set_speed=2.0, torque_limit=5.0)
    assert tracking_failure(time, error, torque, **kwargs) is None
    error[(time > 1.0) & (time < 1.04)] = 3.0             # 2 % of the samples after settling
    assert tracking_failure(time, error, torque, **kwargs) is None
    error[(time > 1.0) & (time < 1.2)] = 3.0              # 20 %
    assert "speed error was beyond" in tracking_failure(time, error, torque, **kwargs)
    torque[time >= 1.5 - 1e-9] = 5.0                   # 100 of the 200 samples from t = 1 s
    assert "saturated at 50.0 %" in tracking_failure(time, 0 * error, torque, **kwargs)


def test_a_loop_that_lost_tracking_fails():
    """The earlier NOC-LQG design (the filter's torque noise through the actuator column) on
    the five-node plant with mass +10 % and EI -10 %: its loop goes bang-bang (70 % of the
    samples saturated over 3 s when first tried); that run fails, naming what was lost."""
    config = _config("plant.coupler.nodes=5", "plant.rocker.nodes=5",
                     "plant.mechanism.chord_shortening=false", "plant.error.mass_per_length=0.1",
                     "plant.error.flexural_rigidity=-0.1", "simulation.duration=3.0",
                     'controller.torque_noise_input="actuator"')
    with pytest.raises(SimulationError, match="lost tracking|diverged"):
        run_from_config(config, controller="noc-lqg")


def test_misplaced_gauges_read_the_plant_elsewhere():
    """``plant.error.gauge_position``: the plant's gauge sits a quarter-span distal of the
    design's midspan, so with no noise it reads the plant's curvature at the 3/4 node."""
    config = _config("plant.coupler.nodes=5", "plant.rocker.nodes=5",
                     "plant.mechanism.chord_shortening=false", "sensors.gauge_noise=0.0",
                     "simulation.duration=0.2", "simulation.settling_time=0.1",
                     "simulation.tracking_limit=1e9", "simulation.saturation_limit=1.0",
                     f"plant.error.gauge_position={0.7169 / 4}")
    result = run_from_config(config, controller="noc-lqg")
    j = result.channel_names.index("coupler_curvature@2")
    assert np.allclose(result.measurements[:, j], result.curvatures["coupler"][:, 3],
                       rtol=1e-12, atol=1e-15)
    assert not np.allclose(result.measurements[:, j], result.curvatures["coupler"][:, 2])
