"""run_with_plant: the preset's NOC-LQG (designed on flexmech's 5-node model) on the Exudyn
four-bar for 0.5 s, and the loop's contract (records, errors)."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("exudyn")

from flexmech.errors import ConfigError, SimulationError  # noqa: E402
from flexmech.mechanisms.fourbar.geometry import from_config  # noqa: E402
from flexmech.plants.exudyn_ancf import AncfOptions, ExudynFourBar  # noqa: E402
from flexmech.simulation.plant_loop import PlantSensor, run_with_plant  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from fourbar_setup import setup  # noqa: E402


@pytest.fixture(scope="module")
def noc_lqg():
    # The preset's design (5-node links, midspan gauges) with its compiled step: the NumPy step
    # costs 0.1-0.3 s a sample here. The compiled kernels come from Numba's disk cache (a
    # fresh cache compiles them once, ~45 s, as tests/control/test_compiled_noc_lqg.py does).
    # A 3-node design is no substitute: on this plant it saturates the torque throughout.
    return setup(compiled=True)


def test_noc_lqg_on_the_exudyn_fourbar_stays_bounded(noc_lqg):
    config, model, reference, digital, sensors, record = noc_lqg
    plant = ExudynFourBar(from_config(config), initial_angle=config["drive"]["initial_angle"])
    sim = config["simulation"]
    result = run_with_plant(plant, digital, sensors, reference, sample_time=sim["sample_time"],
                            duration=0.5, torque_limit=sim["torque_limit"], seed=sim["seed"],
                            record_abscissae=record)
    K = 100
    assert result.time.shape == result.angle.shape == result.torque.shape == (K,)
    assert result.measurements.shape == (K, 3) and result.estimates.shape == (K, 2 * model.num_dof)
    assert result.curvatures["coupler"].shape == (K, 5)
    assert result.channel_names == ("crank_angle", "coupler_curvature@2", "rocker_curvature@2")
    # The encoder channel is the floor-quantized true angle (one 2 pi / 4096 quantum).
    quantum = 2 * math.pi / 4096
    assert np.all((result.angle - result.measurements[:, 0] >= -1e-12)
                  & (result.angle - result.measurements[:, 0] < quantum + 1e-12))
    # The recorded design node 2 (midspan) is the midspan record.
    np.testing.assert_array_equal(result.curvatures["rocker"][:, 2],
                                  result.midspan_curvature["rocker"])
    # Bounded: the start (5 N m, saturated for the first samples) bends the links by the
    # rigid motion's inertial loads, measured 0.063 / 0.057 1/m peak (the same order as in
    # flexmech's own 5-node loop); a loop going unstable in 0.5 s passes 0.1 1/m first.
    for link in ("coupler", "rocker"):
        assert np.max(np.abs(result.midspan_curvature[link])) < 0.1
    # The crank follows the 2.4166 rad/s step: measured 2.85 then 2.54 rad/s mean over
    # 0.25-0.5 s (the overshoot of the start); within 25 % of the set speed.
    late = result.time >= 0.25
    assert np.mean(result.rate[late]) == pytest.approx(2.4166, rel=0.25)
    assert result.saturated_fraction < 0.05
    assert result.plant["elements"] == 16 and result.plant["type"] == "ExudynFourBar"


def test_divergence_names_time_and_quantity(noc_lqg):
    config, model, reference, digital, sensors, record = noc_lqg
    plant = ExudynFourBar(from_config(config), initial_angle=0.0, options=AncfOptions(elements=4))
    with pytest.raises(SimulationError, match=r"at t = 0\.\d{4} s the (coupler|rocker) midspan curvature "
                                              r"reached .* beyond simulation.divergence_curvature"):
        run_with_plant(plant, digital, sensors, reference, sample_time=0.005, duration=0.1,
                       torque_limit=5.0, max_curvature=1e-3)


def test_bad_setup_reports_every_problem(noc_lqg):
    config, model, reference, digital, sensors, record = noc_lqg
    plant = ExudynFourBar(from_config(config), initial_angle=0.0, options=AncfOptions(elements=2))
    bad = [sensors[0], PlantSensor("coupler_curvature@2", "curvature", "crank", 0.1),
           PlantSensor("rocker_curvature@2", "curvature", "rocker", 5.0)]
    with pytest.raises(ConfigError) as info:
        run_with_plant(plant, digital, bad, reference, sample_time=-0.005, duration=0.1,
                       record_abscissae={"ground": [0.0]})
    text = str(info.value)
    for fragment in ("`sample_time` must be a positive", "`sensors.coupler_curvature@2.link` "
                     "must be one of", "`sensors.rocker_curvature@2.abscissa` must lie in",
                     "`record_abscissae` must name links"):
        assert fragment in text
    with pytest.raises(ConfigError, match=r"`sensors` must be the controller's channels"):
        run_with_plant(plant, digital, sensors[:2], reference, sample_time=0.005, duration=0.1)
