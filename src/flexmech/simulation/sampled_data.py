"""Sampled-data closed loop (Sec. 7.2): a digital controller, a zero-order hold and a
continuous plant integrated between samples.

At every sample ``t_k = k T`` the sensors read the plant state, the controller turns the
measurements into an input, the input is saturated and held constant over ``[t_k, t_k + T)``
(zero-order hold), and the plant's equations are integrated over that interval by an adaptive
SciPy integrator (``LSODA`` by default: it switches to BDF, i.e. Gear's method as in the thesis,
when the elastic modes make the problem stiff).

The plant is any right-hand side ``f(t, x, u, params) -> x_dot``; the controller any object with
``reset(x0) -> state`` and ``step(t, y, state) -> (u, state, estimate)``. A run that diverges
stops with a :class:`~flexmech.errors.SimulationError` naming the time and the quantity.
"""

from __future__ import annotations

import time as _time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from flexmech._progress import sample_instants
from flexmech.errors import ConfigError, SimulationError, field_error
from flexmech.simulation.sensors import Sensor, measure_all

#: Plant integrators of the compiled loops (:mod:`flexmech.simulation.compiled_loop`): the
#: adaptive DOPRI5 at ``rtol``/``atol`` (:func:`~flexmech.integrators.dopri5.dopri5`) or the
#: fixed-step exponential ETDRK4 (:mod:`flexmech.integrators.etdrk4`).
INTEGRATORS = ("dopri5", "etdrk4")

#: Crank angles at which ETDRK4 tabulates its operators over the turn by default
#: (:func:`flexmech.mechanisms.fourbar.terms.operator_table`): every 5 degrees, so the splitting
#: is taken within 0.044 rad of the crank (1.6e-5 1/m over the 1 s plant run of B1-plant,
#: against 2.1e-5 for an earlier version that rebuilt it at every sample's state).
OPERATOR_POINTS = 72


class Controller(Protocol):
    def reset(self, x0: np.ndarray) -> Any: ...

    def step(self, t: float, y: np.ndarray, state: Any) -> tuple[np.ndarray, Any, np.ndarray]: ...


@dataclass(frozen=True)
class SampledDataResult:
    """Samples of a closed-loop run: one row per sample instant ``time[k] = k T``.

    ``states`` (K+1, n) true plant states; ``measurements`` (K, p); ``inputs`` (K, m) the held
    (saturated) inputs; ``estimates`` (K, n_e) the controller's state estimates;
    ``rhs_evaluations`` the plant right-hand-side calls; ``wall_time_s`` the run time.
    """

    time: np.ndarray
    states: np.ndarray
    measurements: np.ndarray
    inputs: np.ndarray
    estimates: np.ndarray
    sensor_names: tuple[str, ...]
    sample_time: float
    rhs_evaluations: int
    wall_time_s: float
    saturated_fraction: float

    @property
    def realtime_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return (self.time[-1] - self.time[0]) / max(self.wall_time_s, 1e-12)


#: ``advance(t0, t1, x, u) -> (x(t1), rhs_evaluations)``: the plant over one held sample.
Advance = Callable[[float, float, np.ndarray, np.ndarray], tuple[np.ndarray, int]]


def scipy_advance(plant: Callable[[float, np.ndarray, np.ndarray, Any], np.ndarray], params: Any,
                  *, method: str = "LSODA", rtol: float = 1e-8, atol: float = 1e-10) -> Advance:
    """Integrate ``plant`` over one sample with ``scipy.integrate.solve_ivp``."""
    from scipy.integrate import solve_ivp  # here: the compiled loops never need it (B6, 0.15 s)

    def advance(t0: float, t1: float, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, int]:
        solution = solve_ivp(lambda tt, xx: plant(tt, xx, u, params), (t0, t1), x,
                             method=method, rtol=rtol, atol=atol)
        if not solution.success:
            raise SimulationError(f"the integrator failed at t = {t0:.4f} s: {solution.message}")
        return solution.y[:, -1], solution.nfev

    return advance


def simulate_sampled(plant: Callable[[float, np.ndarray, np.ndarray, Any], np.ndarray],
                     x0: np.ndarray, controller: Controller, sensors: Sequence[Sensor], *,
                     sample_time: float, duration: float, params: Any = None,
                     input_limit: float | np.ndarray = np.inf, method: str = "LSODA",
                     rtol: float = 1e-8, atol: float = 1e-10, seed: int = 0,
                     state_limit: float = 1e6) -> SampledDataResult:
    """Run the sampled-data loop of Sec. 7.2 for ``duration`` seconds, the plant integrated
    between samples by ``solve_ivp(method, rtol, atol)``.

    Raises
    ------
    ConfigError
        For a non-positive sample time or duration.
    SimulationError
        When the integrator fails, a state becomes non-finite or exceeds ``state_limit``, or the
        input is saturated at every sample of the run.
    """
    return run_sampled_loop(scipy_advance(plant, params, method=method, rtol=rtol, atol=atol),
                            x0, controller, sensors, sample_time=sample_time, duration=duration,
                            input_limit=input_limit, seed=seed, state_limit=state_limit)


def timing_problems(sample_time: float, duration: float) -> list[str]:
    """The problems with a loop's sample time and duration (empty if none)."""
    problems = []
    if not np.isfinite(sample_time) or sample_time <= 0:
        problems.append(field_error("sample_time", "must be a positive number of seconds",
                                    sample_time))
    if not np.isfinite(duration) or duration <= 0:
        problems.append(field_error("duration", "must be a positive number of seconds",
                                    duration))
    return problems


def integrator_problems(integrator: str, substeps: int, operator_points: int) -> list[str]:
    """The problems with the compiled loops' integrator options (empty if none)."""
    problems = []
    if integrator not in INTEGRATORS:
        problems.append(field_error("simulation.integrator", f"must be one of {INTEGRATORS}",
                                    integrator))
    if not (isinstance(substeps, (int, np.integer)) and not isinstance(substeps, bool)
            and substeps >= 1):
        problems.append(field_error("simulation.substeps", "must be a positive integer",
                                    substeps, "1 (one ETDRK4 step a sample) or more"))
    if not (isinstance(operator_points, (int, np.integer)) and not isinstance(operator_points, bool)
            and operator_points >= 1):
        problems.append(field_error("simulation.operator_points", "must be a positive integer",
                                    operator_points, f"{OPERATOR_POINTS} (every 5 degrees)"))
    return problems


def check_saturation(saturated: int, steps: int, duration: float, input_limit) -> None:
    """A run whose input saturated at every sample diverged: raise SimulationError."""
    if steps and saturated == steps:
        raise SimulationError(f"the input saturated at every one of the {steps} samples up to "
                              f"t = {duration:g} s: the controller cannot act within the limit "
                              f"{input_limit}")


def run_sampled_loop(advance: Advance, x0: np.ndarray, controller: Controller,
                     sensors: Sequence[Sensor], *, sample_time: float, duration: float,
                     input_limit: float | np.ndarray = np.inf, seed: int = 0,
                     state_limit: float = 1e6) -> SampledDataResult:
    """The loop itself, for any way of advancing the plant over a sample (``advance``)."""
    problems = timing_problems(sample_time, duration)
    if problems:
        raise ConfigError(problems)
    steps = int(round(duration / sample_time))
    rng = np.random.default_rng(seed)
    x = np.asarray(x0, dtype=float).copy()
    state = controller.reset(x)
    states, measurements, inputs, estimates = [x.copy()], [], [], []
    evaluations = 0
    saturated = 0
    start = _time.perf_counter()
    for _, t in sample_instants(steps, sample_time, duration):
        y = measure_all(sensors, x, rng)
        u, state, estimate = controller.step(t, y, state)
        u = np.atleast_1d(np.asarray(u, dtype=float))
        if not np.all(np.isfinite(u)):
            raise SimulationError(f"the controller returned a non-finite input at t = {t:.4f} s")
        held = np.clip(u, -input_limit, input_limit)
        saturated += bool(np.any(held != u))
        x, nfev = advance(t, t + sample_time, x, held)
        evaluations += nfev
        bad = np.flatnonzero(~np.isfinite(x) | (np.abs(x) > state_limit))
        if bad.size:
            raise SimulationError(f"state {bad[0]} diverged at t = {t + sample_time:.4f} s "
                                  f"(value {x[bad[0]]:.3g}, limit {state_limit:g})")
        states.append(x.copy())
        measurements.append(y)
        inputs.append(held)
        estimates.append(np.asarray(estimate, dtype=float))
    wall = _time.perf_counter() - start
    check_saturation(saturated, steps, duration, input_limit)
    return SampledDataResult(np.arange(steps + 1) * sample_time, np.array(states),
                             np.array(measurements), np.array(inputs), np.array(estimates),
                             tuple(s.name for s in sensors), sample_time, evaluations, wall,
                             saturated / max(steps, 1))
