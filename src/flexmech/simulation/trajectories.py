"""Reference trajectories (Sec. 7.1)."""

from __future__ import annotations

import math

from flexmech.errors import ConfigError, field_error


def cycloidal_rest_to_rest(t: float, angle: float, duration: float) -> tuple[float, float, float]:
    """Angle, rate and acceleration of a cycloidal move from 0 to ``angle`` in ``duration``.

    ``theta = angle (s - sin(2 pi s) / (2 pi))``, ``s = t / duration``: zero rate and acceleration
    at both ends, so the move itself excites no step in torque.
    """
    if not duration > 0:
        raise ConfigError(field_error("trajectory.duration", "must be positive", duration))
    if t <= 0:
        return 0.0, 0.0, 0.0
    if t >= duration:
        return angle, 0.0, 0.0
    s = t / duration
    w = 2 * math.pi / duration
    return (angle * (s - math.sin(2 * math.pi * s) / (2 * math.pi)),
            angle / duration * (1 - math.cos(w * t)),
            angle / duration * w * math.sin(w * t))
