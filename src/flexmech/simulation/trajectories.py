"""Reference trajectories (Sec. 7.1)."""

from __future__ import annotations

import math

from flexmech.errors import ConfigError, field_error
from flexmech.mechanisms.spinning_beam import spin_up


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


# ---------------------------------------------------------------------------- crank speed (Sec. 7.1)
#: The thesis' set speed of the experiment (Sec. 7.5.3) [rad/s].
THESIS_CRANK_SPEED = 2.4166

CRANK_PROFILES = ("step", "spin-up")


def constant_speed_step(t: float, speed: float, initial_angle: float = 0.0
                        ) -> tuple[float, float, float]:
    """The step in desired crank speed of Sec. 7.1/7.3: ``theta2_r = theta0 + W t`` for t >= 0.

    Returns ``(angle [rad], rate [rad/s], acceleration [rad/s^2])``; the acceleration is zero
    (the step itself is at t = 0, where the mechanism starts from rest).
    """
    if t < 0:
        return initial_angle, 0.0, 0.0
    return initial_angle + speed * t, speed, 0.0


def smooth_spin_up(t: float, speed: float, spin_up_time: float, initial_angle: float = 0.0
                   ) -> tuple[float, float, float]:
    """Spin-up from rest to ``speed`` in ``spin_up_time`` (Kane, Ryan and Banerjee 1987, eq. 61).

    ``rate = W (t / T_s - sin(2 pi t / T_s) / (2 pi))``, acceleration
    ``(W / T_s)(1 - cos(2 pi t / T_s))``: both continuous, the jerk starts and ends at zero; then
    constant speed ``W`` and angle ``theta0 + W (t - T_s / 2)``.
    """
    if not spin_up_time > 0:
        raise ConfigError(field_error("reference.spin_up_time", "must be positive",
                                      spin_up_time))
    angle, rate, acc = spin_up(t, speed, spin_up_time)      # the one spin-up formula
    return initial_angle + angle, rate, acc


class CrankSpeedReference:
    """A crank reference ``t -> (angle, rate, acceleration)``: ``"step"`` or ``"spin-up"``.

    Parameters
    ----------
    speed : float
        Set crank speed W [rad/s] (the thesis: 2.4166).
    profile : {"step", "spin-up"}
    spin_up_time : float
        [s], for ``"spin-up"``.
    initial_angle : float
        ``theta2(0)`` [rad].
    """

    __slots__ = ("speed", "profile", "spin_up_time", "initial_angle")

    def __init__(self, speed: float, profile: str = "step", spin_up_time: float = 1.0,
                 initial_angle: float = 0.0) -> None:
        problems = []
        if not (isinstance(speed, (int, float)) and math.isfinite(speed)):
            problems.append(field_error("reference.crank_speed", "must be a finite number",
                                        speed))
        if profile not in CRANK_PROFILES:
            problems.append(field_error("reference.profile", f"must be one of {CRANK_PROFILES}",
                                        profile))
        if profile == "spin-up" and not (isinstance(spin_up_time, (int, float))
                                         and spin_up_time > 0):
            problems.append(field_error("reference.spin_up_time", "must be positive",
                                        spin_up_time))
        if problems:
            raise ConfigError(problems)
        self.speed = float(speed)
        self.profile = profile
        self.spin_up_time = float(spin_up_time)
        self.initial_angle = float(initial_angle)

    def __call__(self, t: float) -> tuple[float, float, float]:
        if self.profile == "step":
            return constant_speed_step(t, self.speed, self.initial_angle)
        return smooth_spin_up(t, self.speed, self.spin_up_time, self.initial_angle)

    def __repr__(self) -> str:
        return (f"CrankSpeedReference(speed={self.speed}, profile={self.profile!r}, "
                f"spin_up_time={self.spin_up_time}, initial_angle={self.initial_angle})")
