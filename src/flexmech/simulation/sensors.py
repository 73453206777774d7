"""Sensors of the sampled-data loop (Sec. 7.3): encoders, tachometers, strain gauges.

Each sensor reads one true quantity from the plant state and returns what the hardware would:
``gain * (true + offset + noise)`` quantized to its resolution. Noise is white, Gaussian and drawn
from the generator the simulator passes in, so a seed reproduces a run exactly.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from flexmech.errors import ConfigError, field_error


@dataclass(frozen=True)
class Sensor:
    """One measured channel.

    Parameters
    ----------
    name : str
        Channel name, e.g. ``"hub_angle"`` or ``"curvature@0"``.
    read : callable
        ``read(x) -> float``: the true value from the plant state.
    noise_std : float
        Standard deviation of the additive white noise, in the channel's unit.
    offset : float
        Constant bias (e.g. a strain-gauge bridge imbalance).
    gain_error : float
        Relative scale error: the reading is multiplied by ``1 + gain_error``.
    resolution : float
        Quantization step (an encoder's ``2 pi / counts``); 0 means none.
    row : (n,) array or None
        For a linear sensor (:func:`linear_sensor`), the row with ``read(x) = row @ x``; compiled
        loops need it, since they cannot call ``read``.
    """

    name: str
    read: Callable[[np.ndarray], float]
    noise_std: float = 0.0
    offset: float = 0.0
    gain_error: float = 0.0
    resolution: float = 0.0
    row: np.ndarray | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        problems = []
        for field_name in ("noise_std", "resolution"):
            value = getattr(self, field_name)
            if not math.isfinite(value) or value < 0:
                problems.append(field_error(f"sensors.{self.name}.{field_name}",
                                            "must be a non-negative finite number", value))
        for field_name in ("offset", "gain_error"):
            if not math.isfinite(getattr(self, field_name)):
                problems.append(field_error(f"sensors.{self.name}.{field_name}", "must be finite",
                                            getattr(self, field_name)))
        if problems:
            raise ConfigError(problems)

    def measure(self, x: np.ndarray, rng: np.random.Generator) -> float:
        value = self.read(x) + self.offset
        if self.noise_std:
            value += self.noise_std * rng.standard_normal()
        value *= 1.0 + self.gain_error
        if self.resolution:
            value = self.resolution * math.floor(value / self.resolution)
        return value


def linear_sensor(name: str, row: np.ndarray, **errors) -> Sensor:
    """A sensor reading ``row @ x`` (a row of a state-space C matrix)."""
    row = np.asarray(row, dtype=float).copy()
    return Sensor(name, lambda x: float(row @ x), row=row, **errors)


def encoder_resolution(counts_per_revolution: int) -> float:
    """Angle quantum [rad] of an incremental encoder with the given counts per revolution."""
    if counts_per_revolution < 1:
        raise ConfigError(field_error("counts_per_revolution", "must be a positive integer",
                                      counts_per_revolution))
    return 2.0 * math.pi / counts_per_revolution


def measure_all(sensors: Sequence[Sensor], x: np.ndarray, rng: np.random.Generator
                ) -> np.ndarray:
    return np.array([sensor.measure(x, rng) for sensor in sensors])
