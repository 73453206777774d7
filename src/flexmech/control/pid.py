"""PID control of the crank: the thesis' Ziegler-Nichols baseline (Sec. 7.5.2) and a tuning that
holds the flexible four-bar.

The baseline of the thesis: "a simple PID control scheme [whose] objective is to achieve
trajectory tracking associated with the rigid-body motion ... Control parameters are chosen
using the Ziegler-Nichols rule in which the desired rigid-body motion of the input link is used
as a reference", with the rate from a finite difference of the encoder and, optionally, a
fourth-order Butterworth low-pass filter on it.

Control law (per sample, on the crank speed)::

    v_k = u_ff,k + s_k (Kp e_w,k + z_k + Kd (e_w,k - e_w,k-1) / T),      u_k = sat(v_k),
    z_k = z_k-1 + Ki (e_theta,k - e_theta,k-1) - (T / Tt) (v_k-1 - u_k-1) / s_k-1,
    z_0 = Ki e_theta,0,   e_w = theta2_r_dot - w_f,   e_theta = theta2_r - theta_meas,

``w_f`` is the measured rate (tachometer, or the backward difference ``(theta_k - theta_k-1) / T``
of the encoder) after the optional low-pass filter. The integral of the speed error is the
encoder's angle error, exact (no drifting numerical integral), added up sample by sample so that
the back-calculation term can unwind it while the torque is saturated (Astrom and Hagglund,
*Advanced PID Control*, ISA 2006, Ch. 3, windup: "back-calculation and tracking", tracking
time ``Tt``). Without saturation ``z_k = Ki e_theta,k`` exactly, the thesis' positional law.
``s_k = I(theta_meas) / I_0`` schedules the whole PID with the rigid generalized inertia at the
measured angle (``s = 1``: fixed gains tuned for ``I_0``), so that ``s I_0 / I`` -- the loop gain
of the rigid crank -- is the same at every angle. ``u_ff = I(theta_meas) theta2_r_ddot +
I'(theta_meas)/2 theta2_r_dot^2`` is the optional rigid-body feedforward: the torque the rigid
four-bar needs to follow the reference, the same term the NOC-LQG adds (eq. 6.22). Both use
``RigidFourBar.inertia_terms`` tabulated over a turn.

Two tuning rules, both on the *rigid* crank ``I(theta2) w_dot = u`` (the flexible links are what
the baseline does not model):

``"simc"`` (default). Skogestad's SIMC rule for an integrating process with delay,
``G(s) = k' e^{-theta s} / s`` (S. Skogestad, "Simple analytic rules for model reduction and PID
controller tuning", J. Process Control 13 (2003) 291-309, the rule for integrating processes):
``Kp = 1 / (k' (tau_c + theta))``, ``Ti = 4 (tau_c + theta)``, no derivative. Here ``k' = 1 / I``
and ``theta`` the effective delay of the sampled rate loop: ``T / 2`` of the hold, ``T / 2`` of
the backward difference, and the low-pass filter's group delay at zero frequency (Skogestad's
half rule counts a lag of time constant ``tau`` as a delay ``tau``). ``tau_c = theta`` (the rule's
"tight control") gives, for the continuous prototype, a gain margin 2.96 and a phase margin
46.9 deg (as Skogestad 2003 reports; recomputed in the tests);
``closed_loop_time_ratio = tau_c / theta`` above 1 detunes.
With ``inertia="scheduled"`` the gains follow ``I(theta_meas)``: the rigid loop has the same shape,
crossover and margins at every crank angle although the inertia varies 24-fold over a turn.
The preset detunes to ``tau_c = 2 theta`` (rigid loop: gain margin 4.4, phase margin 57 deg,
crossover 32 rad/s at 200 Hz) and filters the rate by a third-order Butterworth at 43 Hz. The
filter is what the rigid model cannot choose: the undamped second bending modes of coupler and
rocker (55-63 Hz, above the 2 x crossover of any useful tuning but below Nyquist) are
destabilized by rate feedback whose phase lag there lies between 90 and 270 deg (a first-order
filter at 20 Hz: growth 0.75 /s). The cutoff was chosen by the eigenvalues of the sampled loop
around the design model's linearization (``noc_lqg.linear_model``) frozen at 24 crank angles:
all inside the unit circle for cutoffs of 41-45 Hz at ``tau_c = 2 theta``, the 43 Hz in the
middle (the lag there passes 270 deg, which damps those modes; the 14-18 Hz first modes keep a lag
below 90 deg). tests/control/test_pid.py checks both.
The derivative-like term of this loop is the speed error itself (the law is PD on the angle,
PI on the speed); the low-pass filter on the measured rate is its derivative filter (Astrom and
Hagglund 2006, Ch. 3, filtering: ``Tf = Td / N``), needed because the backward difference of a
4096-count encoder at 200 Hz has a quantum of ``2 pi / 4096 / T = 0.31`` rad/s.

``"ziegler-nichols"`` (the thesis). Ultimate-cycle method (Ziegler and Nichols 1942; Astrom and
Hagglund 1995, Sec. 4.3): ``Kp = 0.6 Ku``, ``Ti = Tu / 2``, ``Td = Tu / 8``. ``Ku`` and ``Tu`` are those
of the sampled speed loop of the rigid crank under proportional control -- ZOH, measurement path
and filter included -- found where the phase of the loop's frequency response crosses -180 deg.
Closed forms (checked in tests/control/test_pid.py): tachometer, no filter:
``G(z) = (T / I) / (z - 1)`` gives ``Ku = 2 I / T``, ``Tu = 2 T``; finite difference:
``G(z) = T (z + 1) / (2 I z (z - 1))`` gives ``Ku = 2 I / T``, ``Tu = 4 T``. Its Kd acts on the
second difference of the encoder (quantum 61 rad/s^2 at 200 Hz) and its Kp sits at 0.6 of the
ultimate gain: on the flexible plant it is unstable at the preset's speed.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from flexmech.errors import ConfigError, DesignError, field_error

RATE_SOURCES = ("finite-difference", "tachometer")
TUNING_RULES = ("simc", "ziegler-nichols")
#: How the rigid inertia enters the gains: at the measured angle, or frozen at its min / mean.
PID_INERTIAS = ("scheduled", "min", "mean")
#: Crank angles [rad] over a turn at which the rigid inertia is tabulated for the schedule.
INERTIA_TABLE_POINTS = 720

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


def filter_delay(filter_ba: tuple[np.ndarray, np.ndarray] | None, sample_time: float) -> float:
    """Group delay [s] of a digital filter at zero frequency (0 for no filter).

    For ``H(z) = b(z^-1) / a(z^-1)``: ``T (sum k b_k / sum b_k - sum k a_k / sum a_k)``, the
    derivative of the phase at ``w = 0`` (a first-order bilinear low-pass of time constant tau
    gives tau; a unit delay gives T).
    """
    if filter_ba is None:
        return 0.0
    b, a = (np.asarray(c, dtype=float) for c in filter_ba)
    return float(sample_time * (np.arange(b.size) @ b / b.sum() - np.arange(a.size) @ a / a.sum()))


def effective_delay(sample_time: float, rate_source: str,
                    filter_ba: tuple[np.ndarray, np.ndarray] | None = None) -> float:
    """Effective delay [s] of the sampled rate loop (SIMC's ``theta``, module notes).

    ``T / 2`` of the zero-order hold, ``T / 2`` of the backward difference of the encoder (none
    for a tachometer), plus the filter's zero-frequency group delay (:func:`filter_delay`).
    """
    if rate_source not in RATE_SOURCES:
        raise ConfigError(field_error("sensors.crank_rate", f"must be one of {RATE_SOURCES}",
                                      rate_source))
    hold = 0.5 * sample_time
    difference = 0.5 * sample_time if rate_source == "finite-difference" else 0.0
    return hold + difference + filter_delay(filter_ba, sample_time)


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
    """``Kp`` [N m s/rad], ``Ki`` [N m/rad], ``Kd`` [N m s^2/rad] and their origin.

    ``inertia`` [kg m^2] is the rigid inertia the gains were tuned for; a scheduled
    :class:`CrankPID` scales all three by ``I(theta_meas) / inertia``.
    """

    Kp: float
    Ki: float
    Kd: float
    ultimate: UltimateCycle | None = None
    inertia: float | None = None
    delay: float | None = None


def ziegler_nichols(ultimate: UltimateCycle, *, inertia: float | None = None) -> PIDGains:
    """Classic ZN PID: ``Kp = 0.6 Ku``, ``Ti = Tu / 2``, ``Td = Tu / 8``."""
    Kp = 0.6 * ultimate.gain
    Ti, Td = ultimate.period / 2.0, ultimate.period / 8.0
    return PIDGains(Kp=Kp, Ki=Kp / Ti, Kd=Kp * Td, ultimate=ultimate, inertia=inertia)


def simc(inertia: float, delay: float, *, closed_loop_time_ratio: float = 1.0) -> PIDGains:
    """SIMC PI for the integrating process ``e^{-theta s} / (I s)`` (Skogestad 2003).

    ``Kp = I / (tau_c + theta)``, ``Ti = 4 (tau_c + theta)``, ``Kd = 0``, with
    ``tau_c = closed_loop_time_ratio * theta``.

    Parameters
    ----------
    inertia : float
        Rigid inertia ``I`` [kg m^2] (``k' = 1 / I``).
    delay : float
        Effective delay ``theta`` [s] (:func:`effective_delay`).
    closed_loop_time_ratio : float
        ``tau_c / theta``; 1 is SIMC's tight control, larger is slower and more robust.
    """
    if not (inertia > 0 and math.isfinite(inertia)):
        raise DesignError(field_error("inertia", "must be a positive number [kg m^2]", inertia))
    if not (delay > 0 and math.isfinite(delay)):
        raise DesignError(field_error("delay", "must be a positive number [s]", delay))
    if not (closed_loop_time_ratio > 0 and math.isfinite(closed_loop_time_ratio)):
        raise ConfigError(field_error("controller.pid_closed_loop_time_ratio",
                                      "must be a positive number", closed_loop_time_ratio,
                                      "1 is SIMC's tight control; 2-3 detune"))
    horizon = (1.0 + closed_loop_time_ratio) * delay          # tau_c + theta
    Kp = inertia / horizon
    return PIDGains(Kp=Kp, Ki=Kp / (4.0 * horizon), Kd=0.0, inertia=inertia, delay=delay)


def loop_response(z: np.ndarray, gains: PIDGains, inertia: float, sample_time: float,
                  rate_source: str, filter_ba: tuple[np.ndarray, np.ndarray] | None = None
                  ) -> np.ndarray:
    """Loop transfer ``L(z)`` of :class:`CrankPID` on the rigid crank, broken at the torque.

    ``L = (Kp + Kd (z - 1) / (T z)) F(z) G_w(z) + Ki P(z)``: ``G_w`` the held torque to the
    measured rate (:func:`rate_loop_response`, hold and backward difference included), ``F``
    the rate filter, ``P(z) = T^2 (z + 1) / (2 I (z - 1)^2)`` the held torque to the sampled angle
    (the ZOH of ``1 / (I s^2)``). The margins of ``1 + L`` are those of the loop.
    """
    T = sample_time
    G_w = rate_loop_response(z, inertia, T, rate_source, filter_ba)
    P = T * T * (z + 1.0) / (2.0 * inertia * (z - 1.0) ** 2)
    return (gains.Kp + gains.Kd * (z - 1.0) / (T * z)) * G_w + gains.Ki * P


@dataclass(frozen=True)
class Margins:
    """Gain margin (ratio), phase margin [deg] and their frequencies [rad/s] of a loop."""

    gain: float
    phase_deg: float
    phase_crossover: float
    gain_crossover: float


def loop_margins(gains: PIDGains, inertia: float, sample_time: float, rate_source: str,
                 filter_ba: tuple[np.ndarray, np.ndarray] | None = None, *,
                 points: int = 20001) -> Margins:
    """Classical margins of :func:`loop_response` on ``w in (0, pi / T)``.

    The first crossing of ``|L| = 1`` from above gives the phase margin, the first crossing of
    -180 deg of the unwrapped phase the gain margin (``inf`` if none below Nyquist); both are
    refined by linear interpolation on a log grid of ``points`` frequencies.
    """
    T = sample_time
    w = np.geomspace(1e-3 / T, math.pi / T, points)
    L = loop_response(np.exp(1j * w * T), gains, inertia, T, rate_source, filter_ba)
    magnitude = np.log(np.abs(L))
    phase = np.unwrap(np.angle(L))
    # Integrator(s) at low frequency: |L| starts far above 1 and the phase near -90 or -180 deg.
    phase -= 2 * math.pi * round((phase[0] + math.pi / 2) / (2 * math.pi))

    def first_crossing(values: np.ndarray) -> int | None:
        idx = np.flatnonzero((values[:-1] > 0) & (values[1:] <= 0))
        return int(idx[0]) if idx.size else None

    def interpolate(values: np.ndarray, k: int) -> float:
        s = values[k] / (values[k] - values[k + 1])
        return float(np.exp(np.log(w[k]) + s * (np.log(w[k + 1]) - np.log(w[k]))))

    k = first_crossing(magnitude)
    if k is None:
        raise DesignError("the PID loop's gain never falls below 1 before the Nyquist frequency")
    wc = interpolate(magnitude, k)
    pm = math.degrees(float(np.interp(math.log(wc), np.log(w), phase)) + math.pi)
    k = first_crossing(phase + math.pi)
    if k is None:
        return Margins(math.inf, pm, math.nan, wc)
    w180 = interpolate(phase + math.pi, k)
    gm = 1.0 / math.exp(float(np.interp(math.log(w180), np.log(w), magnitude)))
    return Margins(gm, pm, w180, wc)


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
        Digital low-pass on the measured rate (:func:`butterworth`).
    initial_angle : float
        Encoder reading assumed before the first sample (the start of the finite difference).
    inertia_table, half_slope_table : (N,) arrays or None
        Rigid inertia ``I`` [kg m^2] and ``I'/2`` [kg m^2/rad] at ``N`` equally spaced crank
        angles over a turn (from 0; :meth:`RigidFourBar.inertia_terms`).
    scheduled : bool
        Multiply the gains by ``I(theta_meas) / gains.inertia``, ``I`` interpolated linearly
        and periodically in ``inertia_table``; ``False``: fixed gains.
    feedforward : bool
        Add the rigid crank's reference torque ``I(theta_meas) theta2_r_ddot +
        I'(theta_meas)/2 theta2_r_dot^2`` (the inverse dynamics of the rigid four-bar, the
        feedforward the NOC-LQG also applies, eq. 6.22).
    torque_limit : float
        [N m] The actuator's saturation, the ``sat`` of the back-calculation; ``inf``: none.
    tracking_time : float or None
        ``Tt`` [s] of the back-calculation (Astrom and Hagglund 2006, Ch. 3); ``None``: no
        anti-windup (the integral keeps adding the angle error while saturated).

    The controller state is ``(previous angle, previous angle error, previous speed error,
    filter state, integral z, previous v - u)``; the estimate it reports is
    ``[angle, measured rate, filtered rate]``. It returns ``v``; the loop holds ``sat(v)``.
    """

    gains: PIDGains
    reference: CrankReference
    sample_time: float
    angle_channel: int = 0
    rate_channel: int | None = None
    filter_ba: tuple[np.ndarray, np.ndarray] | None = None
    initial_angle: float = 0.0
    inertia_table: np.ndarray | None = None
    half_slope_table: np.ndarray | None = None
    scheduled: bool = False
    feedforward: bool = False
    torque_limit: float = math.inf
    tracking_time: float | None = None

    def __post_init__(self):
        problems = []
        if (self.scheduled or self.feedforward) and self.inertia_table is None:
            problems.append(field_error("inertia_table", "is needed by a scheduled or "
                                        "feedforward PID", None, "build it with crank_pid()"))
        if self.scheduled and not (self.gains.inertia and self.gains.inertia > 0):
            problems.append(field_error("gains.inertia", "must be the positive inertia the "
                                        "gains were tuned for when scheduled",
                                        self.gains.inertia))
        if self.tracking_time is not None and not self.tracking_time > 0:
            problems.append(field_error("tracking_time", "must be a positive time [s]",
                                        self.tracking_time))
        if problems:
            raise DesignError("; ".join(problems))

    def reset(self, x0: np.ndarray):
        order = 0 if self.filter_ba is None else len(self.filter_ba[1]) - 1
        return (self.initial_angle, None, None, np.zeros(order), 0.0, 0.0)

    def rigid_terms(self, angle: float) -> tuple[float, float]:
        """``(I, I'/2)`` at ``angle``, interpolated linearly and periodically in the tables."""
        n = self.inertia_table.size
        s = (angle % (2 * math.pi)) * n / (2 * math.pi)
        i = int(s) % n
        j = (i + 1) % n
        frac = s - math.floor(s)
        slope = 0.0 if self.half_slope_table is None else \
            (1.0 - frac) * self.half_slope_table[i] + frac * self.half_slope_table[j]
        return (float((1.0 - frac) * self.inertia_table[i] + frac * self.inertia_table[j]),
                float(slope))

    def gain_scale(self, angle: float) -> float:
        """``I(angle) / gains.inertia`` (1 for fixed gains)."""
        if not self.scheduled:
            return 1.0
        return self.rigid_terms(angle)[0] / self.gains.inertia

    def gains_for_inertia(self, inertia: float) -> PIDGains:
        """The gains the controller applies where the rigid inertia is ``inertia`` [kg m^2]."""
        if not self.scheduled:
            return self.gains
        scale = inertia / self.gains.inertia
        g = self.gains
        return PIDGains(g.Kp * scale, g.Ki * scale, g.Kd * scale, g.ultimate, inertia, g.delay)

    def margins(self, inertia: float) -> Margins:
        """:func:`loop_margins` of this controller on the rigid crank of inertia ``inertia``."""
        source = "finite-difference" if self.rate_channel is None else "tachometer"
        return loop_margins(self.gains_for_inertia(inertia), inertia, self.sample_time, source,
                            self.filter_ba)

    def step(self, t: float, y: np.ndarray, state):
        previous_angle, previous_angle_error, previous_error, zi, integral, excess = state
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
        ref_angle, ref_rate, ref_acceleration = self.reference(t)
        speed_error = ref_rate - filtered
        angle_error = ref_angle - angle
        scale = self.gain_scale(angle)
        g = self.gains
        if previous_angle_error is None:
            integral = g.Ki * angle_error
        else:
            # The angle-error integral added up sample by sample (module notes), unwound by
            # back-calculation by the excess v - u of the previous sample (in the units of the
            # nominal gains: the excess divided by the gain scale it was applied with).
            integral += g.Ki * (angle_error - previous_angle_error)
            if self.tracking_time is not None:
                integral -= self.sample_time / self.tracking_time * excess
        derivative = 0.0 if previous_error is None else \
            (speed_error - previous_error) / self.sample_time
        feedforward = 0.0
        if self.feedforward:
            inertia, half_slope = self.rigid_terms(angle)
            feedforward = inertia * ref_acceleration + half_slope * ref_rate * ref_rate
        v = feedforward + scale * (g.Kp * speed_error + g.Kd * derivative + integral)
        u = min(max(v, -self.torque_limit), self.torque_limit)
        excess = (v - u) / scale
        # v, not u: the loop holds sat(v) and counts the saturated samples.
        return (np.array([v]), (angle, angle_error, speed_error, zi, integral, excess),
                np.array([angle, rate, filtered]))


@dataclass(frozen=True)
class PIDOptions:
    """How the crank PID is tuned (the ``pid_*`` fields of a config's ``[controller]``).

    Parameters
    ----------
    rule : {"simc", "ziegler-nichols"}
        Tuning rule on the rigid crank (module notes).
    inertia : {"scheduled", "min", "mean"}
        ``"scheduled"``: gains proportional to the rigid inertia at the measured crank angle;
        ``"min"`` / ``"mean"``: fixed gains for that inertia of a turn.
    closed_loop_time_ratio : float
        SIMC's ``tau_c / theta`` (``rule="simc"``).
    filter : bool
        Low-pass on the measured rate (the derivative filter).
    filter_order : int
        1: first-order (bilinear) low-pass; 4: the thesis' fourth-order Butterworth.
    filter_cutoff_hz : float
        [Hz], below the Nyquist frequency.
    anti_windup : bool
        Back-calculation on the torque limit (Astrom and Hagglund 2006, Ch. 3).
    tracking_time_ratio : float
        ``Tt / Ti`` of the back-calculation (Ti the integral time of the tuned gains).
    feedforward : bool
        Add the rigid reference torque (:class:`CrankPID`).
    """

    rule: str = "simc"
    inertia: str = "scheduled"
    closed_loop_time_ratio: float = 2.0
    filter: bool = True
    filter_order: int = 3
    filter_cutoff_hz: float = 43.0
    anti_windup: bool = True
    tracking_time_ratio: float = 0.5
    feedforward: bool = True

    def problems(self) -> list[str]:
        """Every invalid field, as ``field_error`` lines (empty if valid)."""
        out = []
        prefix = "controller.pid_"
        if self.rule not in TUNING_RULES:
            out.append(field_error(prefix + "rule", f"must be one of {TUNING_RULES}", self.rule))
        if self.inertia not in PID_INERTIAS:
            out.append(field_error(prefix + "inertia", f"must be one of {PID_INERTIAS}",
                                   self.inertia))
        for name in ("closed_loop_time_ratio", "filter_cutoff_hz", "tracking_time_ratio"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                out.append(field_error(prefix + name, "must be a positive number", value))
        if not (isinstance(self.filter_order, int) and 1 <= self.filter_order <= 8):
            out.append(field_error(prefix + "filter_order", "must be an integer in [1, 8]",
                                   self.filter_order, "1: first-order, 4: the thesis' "
                                   "Butterworth"))
        return out

    @classmethod
    def from_config(cls, config: dict) -> PIDOptions:
        """The options of a config's ``[controller]`` table (its ``pid_*`` fields)."""
        section = config["controller"]
        return cls(**{name: section[f"pid_{name}"] for name in cls.__dataclass_fields__
                      if f"pid_{name}" in section})


def tune_crank_pid(inertia: float, sample_time: float, options: PIDOptions | None = None, *,
                   rate_source: str = "finite-difference"
                   ) -> tuple[PIDGains, tuple[np.ndarray, np.ndarray] | None]:
    """Gains for the rigid crank of generalized inertia ``inertia`` [kg m^2].

    Returns ``(gains, filter_ba)``; ``filter_ba`` is the low-pass on the rate when
    ``options.filter`` (its phase lag enters the ultimate cycle, its delay SIMC's ``theta``).

    Raises
    ------
    ConfigError
        Every invalid option at once.
    """
    options = options or PIDOptions()
    problems = options.problems()
    if rate_source not in RATE_SOURCES:
        problems.append(field_error("sensors.crank_rate", f"must be one of {RATE_SOURCES}",
                                    rate_source))
    if problems:
        raise ConfigError(problems)
    filter_ba = (butterworth(options.filter_cutoff_hz, sample_time, options.filter_order)
                 if options.filter else None)
    if options.rule == "ziegler-nichols":
        ultimate = ultimate_cycle(inertia, sample_time, rate_source, filter_ba)
        return ziegler_nichols(ultimate, inertia=inertia), filter_ba
    delay = effective_delay(sample_time, rate_source, filter_ba)
    return simc(inertia, delay, closed_loop_time_ratio=options.closed_loop_time_ratio), filter_ba


def integral_time(gains: PIDGains) -> float:
    """``Ti = Kp / Ki`` [s]."""
    return gains.Kp / gains.Ki


def crank_pid(fourbar, reference: CrankReference, sample_time: float,
              options: PIDOptions | None = None, *, rate_source: str = "finite-difference",
              rate_channel: int | None = None, angle_channel: int = 0,
              torque_limit: float = math.inf) -> CrankPID:
    """The crank PID of a four-bar, tuned on its rigid model (Sec. 7.5.2, module notes).

    Parameters
    ----------
    fourbar : FourBar
        The mechanism (``FourBarModel.fourbar``); only its rigid-body inertia is used.
    reference : callable
        ``t -> (angle, rate, acceleration)``; the encoder is assumed to read ``reference(0)[0]``
        before the first sample.
    sample_time : float
        [s].
    options : PIDOptions
    rate_source, rate_channel, angle_channel
        The rate measurement (``rate_channel`` the tachometer's index, ``None`` for the
        backward difference of the encoder at ``angle_channel``).
    torque_limit : float
        [N m] The actuator saturation the anti-windup tracks.

    The rigid inertia is tabulated at :data:`INERTIA_TABLE_POINTS` angles over a turn; the
    gains are tuned for its minimum (``inertia="min"`` or ``"scheduled"``, then scaled at the
    measured angle) or its mean.
    """
    from flexmech.mechanisms.fourbar.rigid import RigidFourBar

    options = options or PIDOptions()
    rigid = RigidFourBar.from_fourbar(fourbar)
    angles = np.arange(INERTIA_TABLE_POINTS) * 2 * math.pi / INERTIA_TABLE_POINTS
    terms = np.array([rigid.inertia_terms(float(a)) for a in angles])
    table = terms[:, 0]
    nominal = float(table.mean() if options.inertia == "mean" else table.min())
    gains, filter_ba = tune_crank_pid(nominal, sample_time, options, rate_source=rate_source)
    tracking = options.tracking_time_ratio * integral_time(gains) if options.anti_windup \
        else None
    return CrankPID(gains, reference, sample_time, angle_channel=angle_channel,
                    rate_channel=rate_channel, filter_ba=filter_ba,
                    initial_angle=float(reference(0.0)[0]),
                    inertia_table=table, half_slope_table=terms[:, 1],
                    scheduled=options.inertia == "scheduled", feedforward=options.feedforward,
                    torque_limit=float(torque_limit), tracking_time=tracking)


def pid_details(pid: CrankPID, options: PIDOptions) -> dict[str, object]:
    """Headline numbers of a tuned :class:`CrankPID` for a result's metrics (``pid_*``), with
    the rigid loop's margins (:meth:`CrankPID.margins`) at the extreme inertias of a turn when
    the gains are scheduled."""
    g = pid.gains
    table = pid.inertia_table
    out: dict[str, object] = {
        "pid_rule": options.rule, "pid_inertia": options.inertia,
        "pid_Kp": g.Kp, "pid_Ki": g.Ki, "pid_Kd": g.Kd, "pid_inertia_kg_m2": g.inertia,
        "pid_filter_cutoff_hz": options.filter_cutoff_hz if options.filter else None,
        "pid_filter_order": options.filter_order if options.filter else None,
        "pid_tracking_time_s": pid.tracking_time, "pid_feedforward": options.feedforward}
    if table is not None:
        out["pid_inertia_range_kg_m2"] = [float(table.min()), float(table.max())]
        for name, inertia in (("min", table.min()), ("max", table.max())):
            m = pid.margins(float(inertia))
            out[f"pid_gain_margin_{name}_inertia"] = m.gain
            out[f"pid_phase_margin_deg_{name}_inertia"] = m.phase_deg
            out[f"pid_crossover_rad_s_{name}_inertia"] = m.gain_crossover
    if g.ultimate is not None:
        out.update(pid_ultimate_gain=g.ultimate.gain, pid_ultimate_period_s=g.ultimate.period)
    if g.delay is not None:
        out["pid_effective_delay_s"] = g.delay
    return out
