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

from collections.abc import Sequence

import numpy as np

from flexmech.errors import SimulationError
from flexmech.mechanisms.fourbar.compiled import CompiledFourBar
from flexmech.simulation.integrators import (
    NOT_FINITE,
    STEP_TOO_SMALL,
    TOO_MANY_STEPS,
    dopri5,
    fourbar_torque_rhs,
)
from flexmech.simulation.sampled_data import Advance, Controller, SampledDataResult, run_sampled_loop
from flexmech.simulation.sensors import Sensor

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
                                  f"{_MESSAGES.get(int(status), f'status {status}')}")
        return x, int(memory["stats"][0]) - before

    return advance
