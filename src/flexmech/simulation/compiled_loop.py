"""The sampled-data loop of Sec. 7.2 with the plant, or the whole loop, in compiled code (issue 6).

Same loop and same result as :func:`flexmech.simulation.sampled_data.simulate_sampled` (which
stays the reference): at every sample the sensors read the state, the controller returns the
torque, the torque is saturated and held, and the four-bar's coupled equations (eq. 4.67) are
integrated over the sample by :func:`flexmech.integrators.dopri5.dopri5`, one compiled call
per sample, on the kernels of :mod:`flexmech.mechanisms.fourbar.compiled`. Only the sensors and
the controller step remain in Python; the noise is drawn from the same generator in the same
order, so a run with the same seed sees the same noise samples as the reference loop.

:func:`simulate_noc_lqg_compiled` goes further for the NOC-LQG controller: sensors, controller
step (:func:`flexmech.control.compiled_noc_lqg.noc_lqg_step_kernel`), saturation, hold and plant all
run in one compiled call for the whole run. The sensor noise is drawn beforehand from the same
generator in the same order (one standard normal per noisy channel per sample, channel order),
so the run sees the same noise as the reference loop.

``tests/simulation/test_compiled_loop.py`` compares the loops sample by sample.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Sequence

import numpy as np

from flexmech._faults import test_hook
from flexmech._kernels import borrowed, kernel
from flexmech.control.compiled_noc_lqg import CompiledNocLqg, noc_lqg_step_kernel, reference_rows_kernel
from flexmech.errors import ConfigError, SimulationError, field_error
from flexmech.integrators import etdrk4 as exponential
from flexmech.integrators.dopri5 import dopri5
from flexmech.mechanisms.fourbar.compiled import CompiledFourBar
from flexmech.mechanisms.fourbar.terms import fourbar_torque_rhs, operator_table, status_message
from flexmech.simulation.sampled_data import (
    OPERATOR_POINTS,
    Advance,
    Controller,
    SampledDataResult,
    check_saturation,
    integrator_problems,
    run_sampled_loop,
    timing_problems,
)
from flexmech.simulation.sensors import Sensor

#: Status codes of :func:`_noc_lqg_loop` beyond the integrator's.
REFERENCE_FAILED, INPUT_NOT_FINITE, STATE_LIMIT = 10, 11, 12
#: Wall time [s] of one compiled call of the closed loop: how late an interrupt is seen at
#: most (about), and long enough that the calls cost nothing measurable (bench/README.md).
CHUNK_WALL_TIME = 0.1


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
    advance = dopri5_advance(plant, rtol=rtol, atol=atol)
    return run_sampled_loop(advance, x0, controller, sensors, sample_time=sample_time,
                            duration=duration, input_limit=input_limit, seed=seed,
                            state_limit=state_limit)


def dopri5_advance(plant: CompiledFourBar, *, rtol: float = 1e-6, atol: float = 1e-9) -> Advance:
    """Advance the torque-driven compiled four-bar over one sample by the compiled DOPRI5; the
    step size is carried from one sample to the next."""
    memory = {"h": 0.0, "work": None, "stats": np.zeros(3, dtype=np.int64)}

    def advance(t0: float, t1: float, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, int]:
        x = np.array(x, dtype=float)          # dopri5 integrates in place
        if memory["work"] is None or memory["work"].shape[1] != x.size:
            memory["work"] = np.zeros((8, x.size))
        before = int(memory["stats"][0])
        status, memory["h"] = dopri5(fourbar_torque_rhs, x, t0, t1, float(u[0]), plant.data,
                                     rtol, atol, memory["h"], memory["work"], memory["stats"])
        if status != 0:
            raise SimulationError(f"the integrator failed in [{t0:.4f}, {t1:.4f}] s: "
                                  f"{status_message(status)}")
        return x, int(memory["stats"][0]) - before

    return advance


def etdrk4_advance(plant: CompiledFourBar, sample_time: float, *, substeps: int = 1,
                   operator_points: int = OPERATOR_POINTS) -> Advance:
    """Advance the torque-driven compiled four-bar over one sample of ``sample_time`` [s] by
    ``substeps`` ETDRK4 steps (:mod:`flexmech.integrators.etdrk4`), with the operators of
    the crank angle nearest the state's among ``operator_points``, tabulated here once."""
    h = sample_time / substeps
    table = operator_table(plant, h, operator_points)
    stats = np.zeros(2, dtype=np.int64)
    scratch = exponential.scratch(2 * plant.num_dof)

    def advance(t0: float, t1: float, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, int]:
        x = np.array(x, dtype=float)
        ops = table[exponential.table_index(float(x[0]), table.shape[0])]
        before = int(stats[0])
        status = exponential.etdrk4(None, x, t0, substeps, h, float(u[0]), plant.data, ops,
                                    scratch, stats)
        if status != 0:
            raise SimulationError(f"the integrator failed in [{t0:.4f}, {t1:.4f}] s: "
                                  f"{status_message(status)}")
        return x, int(stats[0]) - before

    return advance


def simulate_noc_lqg_compiled(plant: CompiledFourBar, x0: np.ndarray, controller: CompiledNocLqg,
                              sensors: Sequence[Sensor], *, sample_time: float, duration: float,
                              input_limit: float = np.inf, rtol: float = 1e-6, atol: float = 1e-9,
                              seed: int = 0, state_limit: float = 1e6,
                              elastic_limit: float = np.inf, integrator: str = "dopri5",
                              substeps: int = 1,
                              operator_points: int = OPERATOR_POINTS,
                              chunk_samples: int | None = None) -> SampledDataResult:
    """The whole NOC-LQG closed loop in one compiled call (module notes); the contract of
    :func:`simulate_fourbar_sampled`, with the controller compiled.

    Parameters
    ----------
    plant : CompiledFourBar
        The simulated four-bar. It may differ from the controller's design model, in its
        parameters and in its number of nodes: the sensors read the plant's state (their rows
        have the plant's ``2 r`` entries), the estimates have the design model's states.
    controller : CompiledNocLqg
        From :func:`flexmech.control.compiled_noc_lqg.compile_controller`; its
        ``sample_time`` must be ``sample_time``.
    sensors : sequence of Sensor
        Linear sensors only (``Sensor.row`` set, as :func:`~flexmech.simulation.sensors.linear_sensor`
        makes them).
    state_limit : float
        A state entry beyond this in magnitude is a divergence (as in the reference loop).
    elastic_limit : float
        A curvature coordinate beyond this [1/m] is a divergence.
    integrator : {"dopri5", "etdrk4"}
        The plant integrator over a sample
        (:data:`~flexmech.simulation.sampled_data.INTEGRATORS`): DOPRI5 controls its error at
        ``rtol``/``atol``; ETDRK4 takes ``substeps`` fixed steps a sample (no error control;
        ``rtol``/``atol`` unused) with its operators tabulated at ``operator_points`` crank
        angles before the run (:mod:`flexmech.integrators.etdrk4` gives its accuracy).
    chunk_samples : int, optional
        Samples per compiled call; by default chosen as the run goes, for calls of about
        :data:`CHUNK_WALL_TIME`. The result does not depend on it (to the last bit).

    Raises
    ------
    ConfigError
        Bad sample time or duration, a nonlinear sensor, a controller sampled differently.
    SimulationError
        As :func:`simulate_fourbar_sampled`; the message names the time and the quantity.
        ``error.state`` holds the state at that time (for the caller's own message).
    """
    problems = timing_problems(sample_time, duration)
    if not problems and abs(controller.sample_time - sample_time) > 1e-12 * sample_time:
        problems.append(field_error("sample_time", "must be the controller's sample time",
                                    sample_time, f"design the controller at {sample_time:g} s"))
    n = 2 * plant.num_dof
    n_design = controller.controller.num_states
    if len(sensors) != controller.controller.C.shape[0]:
        problems.append(field_error("sensors", "must be the channels the controller's Kalman "
                                    f"filter reads ({controller.controller.C.shape[0]})",
                                    len(sensors)))
    if np.shape(x0) != (n,):
        problems.append(field_error("x0", f"must be the ({n},) state [phi, v]", np.shape(x0)))
    for sensor in sensors:
        if sensor.row is not None and np.shape(sensor.row) != (n,):
            problems.append(field_error(f"sensors.{sensor.name}.row", f"must have {n} entries",
                                        np.shape(sensor.row)))
        if sensor.row is None:
            problems.append(field_error(f"sensors.{sensor.name}",
                                        "must be linear (made by linear_sensor) in the compiled loop",
                                        sensor.name, "use the plain loop for nonlinear sensors"))
    problems += integrator_problems(integrator, substeps, operator_points)
    if problems:
        raise ConfigError(problems)
    steps = int(round(duration / sample_time))
    p = len(sensors)
    rows = np.array([np.asarray(s.row, dtype=float) for s in sensors]).reshape(p, n)
    std = np.array([s.noise_std for s in sensors])
    offset = np.array([s.offset for s in sensors])
    gain = np.array([s.gain_error for s in sensors])
    resolution = np.array([s.resolution for s in sensors])
    noisy = np.flatnonzero(std > 0)
    noise = np.zeros((steps, p))
    noise[:, noisy] = np.random.default_rng(seed).standard_normal((steps, noisy.size)) * std[noisy]
    # The plant's integrator is the one whose array is given, ETDRK4's table or DOPRI5's
    # scratch (exponential.advance), chosen when the loop is typed: a DOPRI5 run does not
    # compile ETDRK4 and the reverse (B6 cold start).
    table = (operator_table(plant, sample_time / substeps, operator_points)
             if integrator == "etdrk4" else None)
    x = np.array(x0, dtype=float)
    xhat = np.array(controller.reset(x), dtype=float)      # the design model's (n_design,)
    start = _time.perf_counter()
    # The reference rows' terms are the loop's first work (reference_rows_kernel).
    refs = controller.references(np.arange(steps) * sample_time, terms=False)
    states = np.empty((steps + 1, n))
    measurements = np.empty((steps, p))
    inputs = np.full(steps, np.nan)          # a failure before the hold reports nan
    estimates = np.empty((steps, n_design))
    stats = np.zeros(4, dtype=np.int64)
    work = np.zeros((8, n)) if table is None else None       # DOPRI5's scratch
    scratch, etd_scratch = np.zeros((2, max(n, n_design, p))), exponential.scratch(n)
    # The samples in chunks of about CHUNK_WALL_TIME of wall time, so that Ctrl-C and SIGTERM
    # (seen by Python between two compiled calls) end a long run at once. The loop's whole
    # state is carried from one chunk to the next (x, xhat, the DOPRI5 step h, the arrays),
    # so the result is bit-identical to one call for the whole run (test_compiled_loop.py).
    status, k, h = 0, 0, 0.0
    chunk = 1 if chunk_samples is None else chunk_samples
    while k < steps:
        stop = min(steps, k + chunk)
        began = _time.perf_counter()
        status, k, h = _noc_lqg_loop(x, xhat, refs, noise, rows, offset, gain, resolution,
                                     controller.data, controller.plant.data, plant.data,
                                     float(sample_time), float(input_limit), float(rtol),
                                     float(atol), float(state_limit), float(elastic_limit),
                                     states, measurements, inputs, estimates, work, scratch,
                                     stats, int(substeps), table, etd_scratch, k, stop, h)
        if status != 0:
            break
        if chunk_samples is None:          # the first call also compiles: start small
            took = max(_time.perf_counter() - began, 1e-6)
            chunk = max(1, min(8 * chunk, int(chunk * CHUNK_WALL_TIME / took)))
        test_hook("simulate")
    wall = _time.perf_counter() - start
    if status != 0:
        t = k * sample_time
        if status == REFERENCE_FAILED:
            message = f"at t = {t:.4f} s the reference motion cannot close (the controller step)"
        elif status == INPUT_NOT_FINITE:
            message = f"the controller returned a non-finite input at t = {t:.4f} s"
        elif status == STATE_LIMIT:
            message = f"the state diverged at t = {t + sample_time:.4f} s (limit {state_limit:g})"
        else:
            message = (f"the integrator failed in [{t:.4f}, {t + sample_time:.4f}] s: "
                       f"{status_message(status)}")
        error = SimulationError(message)
        # Controller-side failures happen at t_k, plant-side ones during [t_k, t_k + T].
        controller_side = status in (REFERENCE_FAILED, INPUT_NOT_FINITE)
        error.time = t if controller_side else t + sample_time
        error.state, error.input = x.copy(), float(inputs[k])
        error.status = int(status)
        raise error
    saturated = int(stats[3])
    check_saturation(saturated, steps, duration, input_limit)
    return SampledDataResult(np.arange(steps + 1) * sample_time, states, measurements,
                             inputs[:, None], estimates, tuple(s.name for s in sensors),
                             sample_time, int(stats[0]), wall, saturated / max(steps, 1))


@kernel
def _noc_lqg_loop(x, xhat, refs, noise, rows, offset, gain, resolution, ctrl, design, plant, T, limit,
                  rtol, atol, state_limit, elastic_limit, states, measurements, inputs,
                  estimates, work, scratch, stats, substeps, table, etd_scratch, start, stop,
                  h):
    """Samples ``start <= k < stop`` of the loop of :func:`simulate_noc_lqg_compiled`; returns
    ``(status, sample, h)``, ``x`` and ``xhat`` the states where it stopped, ``h`` the DOPRI5
    step to carry into the next call (0.0 at the start of a run). ``refs``:
    :meth:`CompiledNocLqg.references` without their terms, which the first call computes;
    ``design``, ``plant``: the controller's model's data and the simulated one's. ``stats``:
    ``[rhs evaluations, accepted, rejected steps, saturated samples]``. One of ``table`` and
    ``work`` is None, and it chooses the plant's integrator: ``table`` the ETDRK4 operators
    (:func:`~flexmech.mechanisms.fourbar.terms.operator_table`) and ``work`` None, or ``work``
    the DOPRI5 scratch and ``table`` None."""
    ctrl, design, plant = borrowed((ctrl, design, plant))
    x, xhat, refs, noise, rows, offset, gain, resolution = borrowed(
        (x, xhat, refs, noise, rows, offset, gain, resolution))
    # Not ``table`` and ``work``: exponential.advance chooses its integrator by which of the two
    # is None, on the loop's own arguments.
    states, measurements, inputs, estimates, scratch, stats, etd_scratch = borrowed(
        (states, measurements, inputs, estimates, scratch, stats, etd_scratch))
    n = x.size
    r = n // 2
    p = rows.shape[0]
    n_design = xhat.size                     # the design model's states: not the plant's
    y, xnext = scratch[0, :p], scratch[1, :n_design]
    if start == 0:
        reference_rows_kernel(refs, ctrl, design)
        for a in range(n):
            states[0, a] = x[a]
    for k in range(start, stop):
        t = k * T
        for j in range(p):                   # Sensor.measure, channel by channel
            value = 0.0
            for b in range(n):
                value += rows[j, b] * x[b]
            value = (value + offset[j] + noise[k, j]) * (1.0 + gain[j])
            if resolution[j] > 0.0:
                value = resolution[j] * math.floor(value / resolution[j])
            y[j] = value
            measurements[k, j] = value
        status, u = noc_lqg_step_kernel(refs[k], y, xhat, ctrl, design, xnext)
        if status != 0:
            return REFERENCE_FAILED, k, h
        if not math.isfinite(u):
            return INPUT_NOT_FINITE, k, h
        held = min(max(u, -limit), limit)
        if held != u:
            stats[3] += 1
        inputs[k] = held
        for a in range(n_design):
            estimates[k, a] = xhat[a]
            xhat[a] = xnext[a]
        status, h = exponential.advance(table, None, x, t, t + T, held, x[0], plant, rtol, atol,
                                        h, T / substeps, work, etd_scratch, stats)
        if status != 0:
            return status, k, h
        for a in range(n):
            if abs(x[a]) > state_limit or (0 < a < r and abs(x[a]) > elastic_limit):
                return STATE_LIMIT, k, h
            states[k + 1, a] = x[a]
    return 0, stop, h
