"""The sampled-data loop of Sec. 7.2 with the plant integrated in compiled code (issue 6).

Same loop and same result as :func:`flexmech.simulation.sampled_data.simulate_sampled` (which
stays the reference): at every sample the sensors read the state, the controller returns the
torque, the torque is saturated and held, and the four-bar's coupled equations (eq. 4.67) are
integrated over the sample by :func:`flexmech.simulation.integrators.dopri5`, one compiled call
per sample, on the kernels of :mod:`flexmech.mechanisms.fourbar.compiled`. Only the sensors and
the controller step remain in Python; the noise is drawn from the same generator in the same
order, so a run with the same seed sees the same noise samples as the reference loop.

``tests/simulation/test_compiled_loop.py`` compares the two loops sample by sample.
"""

from __future__ import annotations

import time as _time
from collections.abc import Sequence

import numpy as np

from flexmech.errors import ConfigError, SimulationError, field_error
from flexmech.mechanisms.fourbar.compiled import CompiledFourBar
from flexmech.simulation.integrators import (
    NOT_FINITE,
    STEP_TOO_SMALL,
    TOO_MANY_STEPS,
    dopri5,
    fourbar_torque_rhs,
)
from flexmech.simulation.sampled_data import Controller, SampledDataResult
from flexmech.simulation.sensors import Sensor, measure_all

_MESSAGES = {1: "the loop cannot close (B^2 - AC < 0, eqs. 3.25-3.31)",
             2: "singular configuration (det J = 0, eq. 7.2)",
             STEP_TOO_SMALL: "the step size fell below the rounding level",
             TOO_MANY_STEPS: "more than 100000 steps in one sample",
             NOT_FINITE: "the state is not finite"}


def simulate_fourbar_sampled(plant: CompiledFourBar, x0: np.ndarray, controller: Controller,
                             sensors: Sequence[Sensor], *, sample_time: float, duration: float,
                             input_limit: float = np.inf, rtol: float = 1e-6,
                             atol: float = 1e-9, seed: int = 0,
                             state_limit: float = 1e6) -> SampledDataResult:
    """Closed loop of the compiled four-bar under ``controller`` (the contract of
    :func:`~flexmech.simulation.sampled_data.simulate_sampled` with a torque-driven four-bar).

    Parameters
    ----------
    plant : CompiledFourBar
        From :func:`flexmech.mechanisms.fourbar.compiled.compile_model`.
    x0 : (2 r,) array
        Initial ``[phi, v]``.
    rtol, atol : float
        Tolerances of the compiled DOPRI5 between samples.

    Raises
    ------
    ConfigError
        For a non-positive sample time or duration.
    SimulationError
        When the integration fails (the message names the time and the reason), a state
        exceeds ``state_limit``, or the input saturates at every sample.
    """
    problems = []
    for name, value in (("sample_time", sample_time), ("duration", duration)):
        if not np.isfinite(value) or value <= 0:
            problems.append(field_error(name, "must be a positive number of seconds", value))
    if problems:
        raise ConfigError(problems)
    steps = int(round(duration / sample_time))
    rng = np.random.default_rng(seed)
    x = np.asarray(x0, dtype=float).copy()
    n = x.size
    state = controller.reset(x)
    states = np.empty((steps + 1, n))
    states[0] = x
    measurements, inputs, estimates = [], [], []
    work = np.zeros((8, n))
    stats = np.zeros(3, dtype=np.int64)
    h = 0.0
    saturated = 0
    data = plant.data
    start = _time.perf_counter()
    for k in range(steps):
        t = k * sample_time
        y = measure_all(sensors, x, rng)
        u, state, estimate = controller.step(t, y, state)
        u = np.atleast_1d(np.asarray(u, dtype=float))
        if not np.all(np.isfinite(u)):
            raise SimulationError(f"the controller returned a non-finite input at t = {t:.4f} s")
        held = np.clip(u, -input_limit, input_limit)
        saturated += bool(np.any(held != u))
        status, h = dopri5(fourbar_torque_rhs, x, t, t + sample_time, float(held[0]), data,
                           rtol, atol, h, work, stats)
        if status != 0:
            raise SimulationError(f"the integrator failed in [{t:.4f}, {t + sample_time:.4f}] s: "
                                  f"{_MESSAGES.get(int(status), f'status {status}')}")
        bad = np.flatnonzero(np.abs(x) > state_limit)
        if bad.size:
            raise SimulationError(f"state {bad[0]} diverged at t = {t + sample_time:.4f} s "
                                  f"(value {x[bad[0]]:.3g}, limit {state_limit:g})")
        states[k + 1] = x
        measurements.append(y)
        inputs.append(held)
        estimates.append(np.asarray(estimate, dtype=float))
    wall = _time.perf_counter() - start
    if steps and saturated == steps:
        raise SimulationError(f"the input saturated at every one of the {steps} samples up to "
                              f"t = {duration:g} s: the controller cannot act within the limit "
                              f"{input_limit}")
    return SampledDataResult(np.arange(steps + 1) * sample_time, states, np.array(measurements),
                             np.array(inputs), np.array(estimates),
                             tuple(s.name for s in sensors), sample_time, int(stats[0]), wall,
                             saturated / max(steps, 1))
