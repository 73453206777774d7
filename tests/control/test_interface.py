"""DigitalController: the stateful wrapper gives exactly the torques of the functional
controller protocol driven by flexmech's own sampled-data loop (run_sampled_loop)."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from flexmech.control.interface import DigitalController, channel_unit, noc_lqg_controller
from flexmech.errors import ConfigError, SimulationError
from flexmech.mechanisms.fourbar.rigid import RigidFourBar
from flexmech.simulation.sampled_data import run_sampled_loop, scipy_advance
from flexmech.simulation.sensors import encoder_resolution, linear_sensor

sys.path.insert(0, str(Path(__file__).parents[1] / "plants"))
from fourbar_setup import setup  # noqa: E402

#: 3-node links and gauges at their midspans (node 1): a small design, quick to run.
SMALL = ("coupler.nodes=3", "rocker.nodes=3", "sensors.gauge_nodes=[1, 1]")


def _replay(digital: DigitalController, run) -> np.ndarray:
    digital.reset()
    return np.array([digital.step(t, y) for t, y in zip(run.time, run.measurements, strict=False)])


def test_pid_wrapper_reproduces_the_functional_loop():
    # The rigid four-bar under the PID, the torque saturating at the start: a 1 N m limit
    # (the preset's PID with its feedforward and anti-windup stays inside 5 N m).
    config, model, reference, digital, sensors, _ = setup(SMALL, controller="pid")
    rigid = RigidFourBar.from_fourbar(model.fourbar)
    channels = [linear_sensor("crank_angle", np.array([1.0, 0.0]),
                              resolution=encoder_resolution(4096))]
    pid = digital.controller
    plant = scipy_advance(lambda t, x, u, p: rigid.dynamics(t, x, float(u[0])), None)
    run = run_sampled_loop(plant, np.array([0.0, 0.0]), pid,
                           channels, sample_time=0.005, duration=0.5, input_limit=1.0)
    wrapper = DigitalController(pid, ["crank_angle"], input_limit=1.0)
    torques = _replay(wrapper, run)
    assert run.saturated_fraction > 0               # the saturation path is exercised
    np.testing.assert_array_equal(torques, run.inputs[:, 0])
    np.testing.assert_array_equal(wrapper.estimate, run.estimates[-1])


@pytest.mark.parametrize("compiled", [False, True])
def test_noc_lqg_wrapper_reproduces_the_functional_loop(compiled):
    """20 samples of the 3-node four-bar (flexmech's plant, solve_ivp) under the NOC-LQG; the
    wrapper replays the recorded measurements and must give the loop's torques bit for bit
    (the compiled step against itself: it shares no state with anything else)."""
    config, model, reference, digital, sensors, _ = setup(SMALL, compiled=compiled)
    functional = digital.controller
    n = 2 * model.num_dof
    rows = functional.C if not compiled else functional.controller.C
    channels = [linear_sensor(s.name, rows[j], noise_std=s.noise_std,
                              resolution=s.resolution) for j, s in enumerate(sensors)]
    run = run_sampled_loop(scipy_advance(lambda t, x, u, p: model.torque_dynamics(t, x, float(u[0])),
                                         None, method="DOP853", rtol=1e-6, atol=1e-9),
                           np.zeros(n), functional, channels, sample_time=0.005, duration=0.1,
                           input_limit=5.0, state_limit=math.inf)
    torques = _replay(digital, run)
    np.testing.assert_array_equal(torques, run.inputs[:, 0])
    np.testing.assert_array_equal(digital.estimate, run.estimates[-1])
    assert digital.channel_units == ("rad", "1/m", "1/m")
    # reset() really restarts: a second replay is the same.
    np.testing.assert_array_equal(_replay(digital, run), torques)


class _Constant:
    def __init__(self, value):
        self.value = value

    def reset(self, x0):
        return 0

    def step(self, t, y, state):
        return np.array([self.value]), state + 1, np.array([float(state)])


def test_saturation_flags_and_estimate():
    digital = DigitalController(_Constant(7.0), ["hub_angle", "curvature@0"], input_limit=2.0)
    assert digital.estimate is None
    assert digital.step(0.0, [0.0, 0.0]) == 2.0 and digital.saturated and digital.unsaturated == 7.0
    assert digital.step(0.005, [0.0, 0.0]) == 2.0 and digital.estimate.tolist() == [1.0]
    digital.reset()
    assert digital.estimate is None
    assert digital.channel_units == ("rad", "1/m")


def test_bad_inputs_are_config_errors_naming_the_field():
    with pytest.raises(ConfigError) as info:
        DigitalController(object(), ["crank_angle", "crank_angle"], input_limit=-1.0)
    text = str(info.value)
    for fragment in ("`channel_names` must be distinct", "`input_limit` must be a positive",
                     "`controller` must have a reset() method"):
        assert fragment in text
    with pytest.raises(ConfigError, match=r"`channel_names` must end in _angle"):
        channel_unit("torque")
    with pytest.raises(ConfigError, match=r"`channel_units` must give one of"):
        DigitalController(_Constant(1.0), ["a"], channel_units=["N"])
    digital = DigitalController(_Constant(1.0), ["crank_angle"])
    with pytest.raises(ConfigError, match=r"`y` must hold 1 finite numbers"):
        digital.step(0.0, [0.0, 1.0])
    with pytest.raises(ConfigError, match=r"`y` must hold 1 finite numbers"):
        digital.step(0.0, [math.nan])
    with pytest.raises(SimulationError, match=r"non-finite torque at t = 0.0100 s"):
        DigitalController(_Constant(math.inf), ["crank_angle"]).step(0.01, [0.0])


def test_noc_lqg_channel_count_must_match_the_design():
    config, model, reference, digital, sensors, _ = setup(SMALL, compiled=False)
    with pytest.raises(ConfigError, match=r"`channel_names` must name the 3 channels"):
        noc_lqg_controller(digital.controller, ["crank_angle"], compiled=False)
