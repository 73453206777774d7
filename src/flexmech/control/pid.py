"""PID control of the crank, tuned by Ziegler-Nichols on the rigid-body motion (Sec. 7.5.2).

The baseline of the thesis: "a simple PID control scheme [whose] objective is to achieve
trajectory tracking associated with the rigid-body motion ... Control parameters are chosen
using the Ziegler-Nichols rule in which the desired rigid-body motion of the input link is used
as a reference", with the rate from a finite difference of the encoder and, optionally, a
fourth-order Butterworth low-pass filter on it.

Control law (per sample, positional form, on the crank speed)::

    u_k = Kp e_w,k + Ki e_theta,k + Kd (e_w,k - e_w,k-1) / T,
    e_w = theta2_r_dot - w_meas,   e_theta = theta2_r - theta_meas,

``e_theta`` is the exact time integral of the speed error, read from the encoder (no drifting
numerical integral). ``w_meas`` is the tachometer reading or the backward difference
``(theta_k - theta_k-1) / T`` of the encoder, optionally filtered.

Ziegler-Nichols (ultimate-cycle method, Ziegler and Nichols 1942; Astrom and Hagglund 1995,
Sec. 4.3): ``Kp = 0.6 Ku``, ``Ti = Tu / 2``, ``Td = Tu / 8``. ``Ku`` and ``Tu`` are those of the
sampled speed loop of the *rigid* crank under proportional control -- ZOH, measurement path
and filter included -- found where the phase of the loop's frequency response crosses -180 deg.
Closed forms (checked in tests/control/test_pid.py): tachometer, no filter:
``G(z) = (T / I) / (z - 1)`` gives ``Ku = 2 I / T``, ``Tu = 2 T``; finite difference:
``G(z) = T (z + 1) / (2 I z (z - 1))`` gives ``Ku = 2 I / T``, ``Tu = 4 T``. The rigid four-bar's
generalized inertia ``I(theta2)`` varies over a turn (25-fold for Table 7.1); the tuning uses
its minimum by default, where the loop gain is highest, so that the tuned loop keeps the
ultimate-cycle margin at every crank angle (``inertia="mean"`` is available and is unstable
near the minimum-inertia configuration when I varies this much).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from flexmech.errors import ConfigError, DesignError, field_error

RATE_SOURCES = ("finite-difference", "tachometer")

CrankReference = Callable[[float], tuple[float, float, float]]


@dataclass(frozen=True)
class UltimateCycle:
    """Ultimate gain ``Ku`` [N m s/rad] and period ``Tu`` [s] of the sampled rigid speed loop."""

    gain: float
    period: float


def butterworth(cutoff_hz: float, sample_time: float, order: int = 4
                ) -> tuple[np.ndarray, np.ndarray]:
    """Digital Butterworth low-pass ``(b, a)`` (bilinear, scipy.signal.butter) at ``cutoff_hz``.

    Raises
    ------
    ConfigError
        If the cutoff is not below the Nyquist frequency ``1 / (2 T)``.
    """
    nyquist = 0.5 / sample_time
    if not (math.isfinite(cutoff_hz) and 0 < cutoff_hz < nyquist):
        raise ConfigError(field_error("controller.pid_filter_cutoff_hz",
                                      f"must lie in (0, {nyquist:g}) Hz, below the Nyquist "
                                      f"frequency of T = {sample_time:g} s", cutoff_hz))
    import scipy.signal  # here, not at import: 0.4 s a NOC-LQG command does not need (B6)

    b, a = scipy.signal.butter(order, cutoff_hz, btype="low", fs=1.0 / sample_time)
    return np.asarray(b, dtype=float), np.asarray(a, dtype=float)


def rate_loop_response(z: np.ndarray, inertia: float, sample_time: float, rate_source: str,
                       filter_ba: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Frequency response from the held torque to the measured (filtered) crank rate.

    ``z`` on the unit circle; the rigid crank ``I w_dot = u`` under ZOH. Tachometer:
    ``(T / I) / (z - 1)``; finite difference of the encoder angle
    ``theta(z) / u(z) = T^2 (z + 1) / (2 I (z - 1)^2)`` times ``(1 - 1/z) / T``.
    """
    T = sample_time
    if rate_source == "tachometer":
        G = (T / inertia) / (z - 1.0)
    elif rate_source == "finite-difference":
        G = T * (z + 1.0) / (2.0 * inertia * z * (z - 1.0))
    else:
        raise ConfigError(field_error("sensors.crank_rate", f"must be one of {RATE_SOURCES}",
                                      rate_source))
    if filter_ba is not None:
        b, a = filter_ba
        zi = 1.0 / z
        G = G * np.polyval(b[::-1], zi) / np.polyval(a[::-1], zi)
    return G


def ultimate_cycle(inertia: float, sample_time: float, rate_source: str,
                   filter_ba: tuple[np.ndarray, np.ndarray] | None = None) -> UltimateCycle:
    """``Ku`` and ``Tu`` of proportional speed control of the rigid crank, sampled (ZN 1942).

    The phase of ``G(e^{j theta})`` is unwrapped on ``theta in (0, pi]`` and the first
    crossing of -180 deg refined by Brent's method; ``Ku = 1 / |G|`` there and
    ``Tu = 2 pi T / theta``.

    Raises
    ------
    DesignError
        If the phase never reaches -180 deg below the Nyquist frequency.
    """
    if not (inertia > 0 and math.isfinite(inertia)):
        raise DesignError(field_error("inertia", "must be a positive number [kg m^2]", inertia))

    def response(theta):
        return rate_loop_response(np.exp(1j * np.asarray(theta, dtype=float)), inertia,
                                  sample_time, rate_source, filter_ba)

    grid = np.linspace(1e-4, math.pi, 4001)
    phases = np.unwrap(np.angle(response(grid)))
    values = phases + math.pi
    # The phase starts near -90 deg (an integrator); find the first point at or below -180.
    below = np.flatnonzero(values <= 1e-12)
    if below.size == 0:
        raise DesignError(f"the rigid speed loop's phase never reaches -180 deg below the "
                          f"Nyquist frequency at T = {sample_time:g} s: no ultimate cycle")
    k = int(below[0])
    if abs(values[k]) <= 1e-12 or k == 0:
        theta_u = float(grid[k])
    else:
        from scipy.optimize import brentq  # imported where used (start-up, B6)

        def crossing(theta: float) -> float:
            raw = float(np.angle(response(np.array([theta]))[0]))
            guess = float(np.interp(theta, grid, phases))
            return raw + 2 * math.pi * round((guess - raw) / (2 * math.pi)) + math.pi

        theta_u = float(brentq(crossing, grid[k - 1], grid[k], xtol=1e-14))
    G = rate_loop_response(np.exp(1j * np.array([theta_u])), inertia, sample_time, rate_source,
                           filter_ba)[0]
    return UltimateCycle(gain=float(1.0 / abs(G)), period=float(2 * math.pi * sample_time
                                                                / theta_u))


@dataclass(frozen=True)
class PIDGains:
    """``Kp`` [N m s/rad], ``Ki`` [N m/rad], ``Kd`` [N m s^2/rad] and their origin."""

    Kp: float
    Ki: float
    Kd: float
    ultimate: UltimateCycle | None = None
    inertia: float | None = None


def ziegler_nichols(ultimate: UltimateCycle, *, inertia: float | None = None) -> PIDGains:
    """Classic ZN PID: ``Kp = 0.6 Ku``, ``Ti = Tu / 2``, ``Td = Tu / 8``."""
    Kp = 0.6 * ultimate.gain
    Ti, Td = ultimate.period / 2.0, ultimate.period / 8.0
    return PIDGains(Kp=Kp, Ki=Kp / Ti, Kd=Kp * Td, ultimate=ultimate, inertia=inertia)


@dataclass(frozen=True)
class CrankPID:
    """Sampled PID on the crank speed (module notes), controller protocol of
    :func:`flexmech.simulation.sampled_data.simulate_sampled`.

    Parameters
    ----------
    gains : PIDGains
    reference : callable
        ``t -> (angle, rate, acceleration)`` of the crank.
    sample_time : float
        [s].
    angle_channel : int
        Index of the encoder angle in the measurement vector.
    rate_channel : int or None
        Index of the tachometer reading; ``None``: backward difference of the encoder.
    filter_ba : (b, a) or None
        Digital low-pass on the measured rate (e.g. :func:`butterworth`).
    initial_angle : float
        Encoder reading assumed before the first sample (the start of the finite difference).

    The controller state is ``(previous angle, previous speed error, filter state)``; the
    estimate it reports is ``[angle, measured rate, filtered rate]``.
    """

    gains: PIDGains
    reference: CrankReference
    sample_time: float
    angle_channel: int = 0
    rate_channel: int | None = None
    filter_ba: tuple[np.ndarray, np.ndarray] | None = None
    initial_angle: float = 0.0

    def reset(self, x0: np.ndarray):
        order = 0 if self.filter_ba is None else len(self.filter_ba[1]) - 1
        return (self.initial_angle, None, np.zeros(order))

    def step(self, t: float, y: np.ndarray, state):
        previous_angle, previous_error, zi = state
        angle = float(y[self.angle_channel])
        if self.rate_channel is None:
            rate = (angle - previous_angle) / self.sample_time
        else:
            rate = float(y[self.rate_channel])
        filtered = rate
        if self.filter_ba is not None:
            b, a = self.filter_ba
            # Direct form II transposed, one sample (scipy.signal.lfilter's recursion).
            filtered = (b[0] * rate + zi[0]) / a[0] if zi.size else b[0] * rate / a[0]
            new = np.empty_like(zi)
            for i in range(zi.size):
                nxt = zi[i + 1] if i + 1 < zi.size else 0.0
                new[i] = (b[i + 1] * rate - a[i + 1] * filtered) / a[0] + nxt
            zi = new
        ref_angle, ref_rate, _ = self.reference(t)
        speed_error = ref_rate - filtered
        derivative = 0.0 if previous_error is None else \
            (speed_error - previous_error) / self.sample_time
        g = self.gains
        u = g.Kp * speed_error + g.Ki * (ref_angle - angle) + g.Kd * derivative
        return np.array([u]), (angle, speed_error, zi), np.array([angle, rate, filtered])


def tune_crank_pid(inertia: float, sample_time: float, *, rate_source: str = "finite-difference",
                   filter_cutoff_hz: float | None = None) -> tuple[PIDGains,
                                                                   tuple | None]:
    """ZN gains for the rigid crank of generalized inertia ``inertia`` [kg m^2].

    Returns ``(gains, filter_ba)``; ``filter_ba`` is the 4th-order Butterworth on the rate when
    ``filter_cutoff_hz`` is given (its phase lag enters the ultimate cycle).
    """
    if rate_source not in RATE_SOURCES:
        raise ConfigError(field_error("sensors.crank_rate", f"must be one of {RATE_SOURCES}",
                                      rate_source))
    filter_ba = None if filter_cutoff_hz is None else butterworth(filter_cutoff_hz, sample_time)
    ultimate = ultimate_cycle(inertia, sample_time, rate_source, filter_ba)
    return ziegler_nichols(ultimate, inertia=inertia), filter_ba
