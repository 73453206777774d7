"""The sampled-data loop of Sec. 7.2 around any :class:`~flexmech.plants.Plant`.

Per sample ``t_k = k T``: the sensors read the plant (:class:`PlantSensor`, the noise and
quantization of :class:`flexmech.simulation.sensors.Sensor`, drawn from one
``numpy.random.default_rng(seed)`` channel by channel in order, sample by sample, as
:func:`flexmech.simulation.sampled_data.run_sampled_loop` does), the
:class:`~flexmech.control.interface.DigitalController` turns them into a torque, saturated at the
torque limit, and the plant holds it over ``[t_k, t_k + T]`` (``plant.advance``). The plant
knows nothing of this module; this module composes plant, sensors and controller.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from flexmech._progress import sample_instants
from flexmech.control.interface import DigitalController
from flexmech.errors import ConfigError, SimulationError, field_error, is_finite_number
from flexmech.plants import Plant
from flexmech.simulation.sampled_data import check_saturation, timing_problems
from flexmech.simulation.sensors import Sensor, encoder_resolution, measure_all

QUANTITIES = ("angle", "rate", "curvature")


@dataclass(frozen=True)
class PlantSensor:
    """One measured channel of a plant.

    Parameters
    ----------
    name : str
        Channel name (e.g. ``"crank_angle"``, ``"coupler_curvature@2"``).
    quantity : {"angle", "rate", "curvature"}
        The actuated joint's angle [rad] or rate [rad/s], or a link's curvature [1/m].
    link : str or None
        The flexible link of a curvature channel.
    abscissa : float or None
        Its position [m] from the link's proximal end.
    noise_std, offset, gain_error, resolution : float
        As :class:`flexmech.simulation.sensors.Sensor` (channel units).
    """

    name: str
    quantity: str
    link: str | None = None
    abscissa: float | None = None
    noise_std: float = 0.0
    offset: float = 0.0
    gain_error: float = 0.0
    resolution: float = 0.0

    def problems(self, plant: Plant) -> list[str]:
        found = []
        where = f"sensors.{self.name}"
        if self.quantity not in QUANTITIES:
            found.append(field_error(f"{where}.quantity", f"must be one of {QUANTITIES}",
                                     self.quantity))
        if self.quantity == "curvature":
            if self.link not in plant.links:
                found.append(field_error(f"{where}.link", f"must be one of {plant.links}",
                                         self.link))
            elif not (is_finite_number(self.abscissa)
                      and 0 <= self.abscissa <= plant.link_length(self.link)):
                found.append(field_error(f"{where}.abscissa", "must lie in [0, "
                                         f"{plant.link_length(self.link):g}] m", self.abscissa))
        return found


def encoder_sensor(name: str, counts_per_revolution: int) -> PlantSensor:
    """The actuated joint's encoder: quantum ``2 pi / counts`` [rad], no noise."""
    return PlantSensor(name, "angle", resolution=encoder_resolution(counts_per_revolution))


@dataclass(frozen=True)
class PlantLoopResult:
    """A closed-loop run on a plant, one row per sample ``time[k] = k T``: the plant before the
    torque of that sample is applied (as :class:`flexmech.experiments.fourbar_loop.FourBarLoopResult`).

    Attributes
    ----------
    time : (K,) [s]
    reference : (K, 3)
        ``[angle, rate, acceleration]`` demanded [rad, rad/s, rad/s^2].
    angle, rate : (K,)
        True angle [rad] and rate [rad/s] of the actuated joint (crank or hub).
    torque : (K,)
        Held, saturated torque [N m].
    measurements : (K, p)
        Raw sensor readings, channels ``channel_names`` (units ``channel_units``).
    estimates : (K, n_e) or None
        The controller's reported estimates (:attr:`DigitalController.estimate`; the NOC-LQG's
        a-priori ``xhat_k``), None if it reports none.
    curvatures : dict link -> (K, m_link)
        True curvature [1/m] at ``abscissae[link]`` (e.g. the design model's node abscissae).
    abscissae : dict link -> (m_link,) [m]
    midspan_curvature : dict link -> (K,)
        True curvature [1/m] at ``L / 2`` of each flexible link (the metrics' quantity).
    saturated_fraction : float
        Fraction of samples whose torque was clipped.
    wall_time_s : float
        Wall time of the loop (controller and plant), plant construction excluded.
    plant : dict
        What the plant reports about itself (:func:`describe_plant`).
    probes : dict name -> (K,)
        The values of ``run_with_plant``'s ``probes`` at every sample.
    """

    time: np.ndarray
    reference: np.ndarray
    angle: np.ndarray
    rate: np.ndarray
    torque: np.ndarray
    measurements: np.ndarray
    channel_names: tuple[str, ...]
    channel_units: tuple[str, ...]
    estimates: np.ndarray | None
    curvatures: dict[str, np.ndarray]
    abscissae: dict[str, np.ndarray]
    midspan_curvature: dict[str, np.ndarray]
    sample_time: float
    saturated_fraction: float
    wall_time_s: float
    plant: dict[str, Any] = field(default_factory=dict)
    probes: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def speed_error(self) -> np.ndarray:
        """True minus demanded rate [rad/s], (K,)."""
        return self.rate - self.reference[:, 1]

    @property
    def realtime_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return self.time.size * self.sample_time / max(self.wall_time_s, 1e-12)


def describe_plant(plant: Plant) -> dict[str, Any]:
    """Type, options and links of a plant (for result metadata)."""
    out: dict[str, Any] = {"type": type(plant).__name__, "links": list(plant.links)}
    options = getattr(plant, "options", None)
    if options is not None and hasattr(options, "__dataclass_fields__"):
        out.update({name: getattr(options, name) for name in options.__dataclass_fields__})
    return out


def run_with_plant(plant: Plant, controller: DigitalController, sensors: Sequence[PlantSensor],
                   reference: Callable[[float], tuple[float, float, float]], *,
                   sample_time: float, duration: float, torque_limit: float = math.inf,
                   seed: int = 0, record_abscissae: dict[str, Sequence[float]] | None = None,
                   max_curvature: float = 10.0,
                   probes: dict[str, Callable[[Plant], float]] | None = None) -> PlantLoopResult:
    """Run ``controller`` on ``plant`` for ``duration`` seconds at ``sample_time``.

    Parameters
    ----------
    plant : Plant
        Reset here (``plant.reset()``): the run starts from the plant's initial state.
    controller : DigitalController
        Reset here; its channels must be the ``sensors``' names, in order.
    sensors : sequence of PlantSensor
    reference : callable
        ``t -> (angle, rate, acceleration)``, recorded beside the run.
    sample_time, duration : float
        [s]; ``round(duration / sample_time)`` samples.
    torque_limit : float
        Actuator saturation [N m] applied to the controller's torque (as well as the
        controller's own ``input_limit``).
    seed : int
        Seed of the sensor noise.
    record_abscissae : dict link -> abscissae [m] or None
        Where to record the true curvature beside the midspans (e.g. the design model's nodes).
    max_curvature : float
        [1/m] A recorded curvature beyond this is a divergence (10 1/m: a 1.5 % strain in the
        3 mm Table 7.1 links, as in :func:`~flexmech.experiments.fourbar_loop.run_fourbar_loop`).
    probes : dict name -> callable, optional
        Further readouts of the plant (``plant -> float``, e.g. a tip deflection), recorded at
        every sample into :attr:`PlantLoopResult.probes`.

    Raises
    ------
    ConfigError
        Bad timing, sensors or channel names (all problems at once).
    SimulationError
        Naming time and quantity: a non-finite angle, rate or curvature, a curvature beyond
        ``max_curvature``, the plant's integrator failing, or the torque saturated at every
        sample.
    """
    problems = timing_problems(sample_time, duration)
    for sensor in sensors:
        problems += sensor.problems(plant)
    names = tuple(sensor.name for sensor in sensors)
    if names != controller.channel_names:
        problems.append(field_error("sensors", "must be the controller's channels, in order "
                                    f"{controller.channel_names}", list(names)))
    if not (is_finite_number(torque_limit) or torque_limit == math.inf) or torque_limit <= 0:
        problems.append(field_error("simulation.torque_limit", "must be a positive torque [N m]",
                                    torque_limit))
    record = {link: np.asarray(record_abscissae.get(link, ()), dtype=float)
              for link in plant.links} if record_abscissae else {}
    for link in (record_abscissae or {}):
        if link not in plant.links:
            problems.append(field_error("record_abscissae", f"must name links of {plant.links}",
                                        link))
        elif np.any(~np.isfinite(record[link])) or np.any(record[link] < 0) or \
                np.any(record[link] > plant.link_length(link)):
            problems.append(field_error(f"record_abscissae.{link}", "must lie in [0, "
                                        f"{plant.link_length(link):g}] m", record[link].tolist()))
    if problems:
        raise ConfigError(problems)
    steps = int(round(duration / sample_time))
    plant.reset()
    controller.reset()
    midspans = {link: 0.5 * plant.link_length(link) for link in plant.links}
    # Channel j of the truth vector z is what sensor j reads; flexmech's Sensor adds the noise,
    # offset, gain error and quantization, in the same order and from the same generator as
    # run_sampled_loop.
    channels = [Sensor(s.name, (lambda z, j=j: float(z[j])), noise_std=s.noise_std,
                       offset=s.offset, gain_error=s.gain_error, resolution=s.resolution)
                for j, s in enumerate(sensors)]
    rng = np.random.default_rng(seed)

    def truth(sensor: PlantSensor) -> float:
        if sensor.quantity == "angle":
            return plant.angle
        if sensor.quantity == "rate":
            return plant.rate
        return plant.curvature(sensor.link, sensor.abscissa)

    def checked(t: float, name: str, value: float, limit: float = math.inf) -> float:
        if not math.isfinite(value):
            raise SimulationError(f"at t = {t:.4f} s the plant's {name} is not finite "
                                  f"(held torque {plant_torque:.4g} N m)")
        if abs(value) > limit:
            raise SimulationError(f"at t = {t:.4f} s the {name} reached {value:.3g} 1/m, beyond "
                                  f"simulation.divergence_curvature = {limit:g} 1/m: the loop "
                                  f"diverged (held torque {plant_torque:.4g} N m)")
        return value

    time = np.arange(steps) * sample_time
    angle, rate, torque = np.empty(steps), np.empty(steps), np.empty(steps)
    measurements = np.empty((steps, len(sensors)))
    curvatures = {link: np.empty((steps, values.size)) for link, values in record.items()}
    mid = {link: np.empty(steps) for link in plant.links}
    estimates: list[np.ndarray] = []
    probes = dict(probes or {})
    probed = {name: np.empty(steps) for name in probes}
    saturated = 0
    plant_torque = 0.0
    start = _time.perf_counter()
    for k, t in sample_instants(steps, sample_time, duration):
        angle[k] = checked(t, "angle", plant.angle)
        rate[k] = checked(t, "rate", plant.rate)
        for link in plant.links:
            mid[link][k] = checked(t, f"{link} midspan curvature",
                                   plant.curvature(link, midspans[link]), max_curvature)
        for link, values in record.items():
            for j, x in enumerate(values):
                curvatures[link][k, j] = checked(t, f"{link} curvature at x = {x:.4g} m",
                                                 plant.curvature(link, float(x)), max_curvature)
        for name, probe in probes.items():
            probed[name][k] = probe(plant)
        z = np.array([truth(sensor) for sensor in sensors])
        y = measure_all(channels, z, rng)
        measurements[k] = y
        u = controller.step(t, y)
        held = min(max(u, -torque_limit), torque_limit)
        saturated += bool(controller.saturated or held != u)
        torque[k] = plant_torque = held
        if controller.estimate is not None:
            estimates.append(controller.estimate)
        plant.advance(held, sample_time)
    # The state after the last held sample must not have diverged either.
    t_end = steps * sample_time
    checked(t_end, "angle", plant.angle)
    checked(t_end, "rate", plant.rate)
    for link in plant.links:
        checked(t_end, f"{link} midspan curvature", plant.curvature(link, midspans[link]),
                max_curvature)
    wall = _time.perf_counter() - start
    check_saturation(saturated, steps, duration, torque_limit)
    reference_rows = np.array([reference(float(t)) for t in time]).reshape(steps, 3)
    return PlantLoopResult(
        time=time, reference=reference_rows, angle=angle, rate=rate, torque=torque,
        measurements=measurements, channel_names=names, channel_units=controller.channel_units,
        estimates=np.array(estimates) if len(estimates) == steps else None,
        curvatures=curvatures, abscissae=record, midspan_curvature=mid,
        sample_time=float(sample_time), saturated_fraction=saturated / max(steps, 1),
        wall_time_s=wall, plant=describe_plant(plant), probes=probed)
