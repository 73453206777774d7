"""The preset four-bar's NOC-LQG and PID set up as :func:`run_fourbar_loop` sets them up
(the same design call, C rows, noise standard deviations and reference), for runs on the
Exudyn plant. Not a test module: the tests and the evidence script import it."""

from __future__ import annotations

import math
import warnings

import numpy as np

from flexmech.control.digital import SamplingWarning
from flexmech.control.interface import DigitalController, noc_lqg_controller
from flexmech.control.noc_lqg import design_noc_lqg
from flexmech.control.pid import PIDOptions, crank_pid
from flexmech.experiments.fourbar_config import (
    noc_options_from_config,
    reference_from_config,
    sensors_from_config,
)
from flexmech.experiments.fourbar_loop import curvature_row
from flexmech.io.config import load_config
from flexmech.mechanisms.fourbar.dynamics import FourBarModel
from flexmech.mechanisms.fourbar.geometry import LINK_NAMES, from_config
from flexmech.simulation.plant_loop import PlantSensor, encoder_sensor
from flexmech.simulation.sensors import encoder_resolution

PRESET = "cho1995-fourbar"


def setup(overrides: tuple[str, ...] = (), *, controller: str = "noc-lqg",
          compiled: bool = True):
    """``(config, model, reference, DigitalController, [PlantSensor], record_abscissae)``."""
    config = load_config(preset=PRESET, overrides=list(overrides))
    model = FourBarModel(from_config(config))
    reference = reference_from_config(config)
    sim = config["simulation"]
    sensor_set = sensors_from_config(model, config)
    T, limit = sim["sample_time"], sim["torque_limit"]
    n = 2 * model.num_dof
    resolution = encoder_resolution(sensor_set.encoder_counts)
    angle_row = np.zeros(n)
    angle_row[0] = 1.0
    rows, stds = [angle_row], [resolution / math.sqrt(12.0)]
    sensors = [encoder_sensor("crank_angle", sensor_set.encoder_counts)]
    if sensor_set.crank_rate == "tachometer":
        raise NotImplementedError("the evidence runs use the preset's finite-difference rate")
    for gauge in sensor_set.gauges:
        rows.append(curvature_row(model, gauge.link, gauge.node))
        stds.append(max(gauge.noise_std, 1e-6))
        beam = model.fourbar.beams[LINK_NAMES.index(gauge.link)]
        sensors.append(PlantSensor(gauge.name, "curvature", gauge.link,
                                   float(beam.x[gauge.node]), noise_std=gauge.noise_std,
                                   offset=gauge.offset, gain_error=gauge.gain_error))
    names = [s.name for s in sensors]
    if controller == "noc-lqg":
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SamplingWarning)    # 200 Hz is flagged, as in the loop
            design = design_noc_lqg(model, reference, np.array(rows), np.array(stds),
                                    sample_time=T, options=noc_options_from_config(config),
                                    input_limit=limit)
        digital = noc_lqg_controller(design, names, compiled=compiled)
    else:
        pid = crank_pid(model.fourbar, reference, T, PIDOptions.from_config(config),
                        rate_source=sensor_set.crank_rate, rate_channel=None, angle_channel=0,
                        torque_limit=limit)
        digital = DigitalController(pid, names, input_limit=limit)
    record = {name: model.fourbar.beams[LINK_NAMES.index(name)].x for name in ("coupler", "rocker")}
    return config, model, reference, digital, sensors, record
