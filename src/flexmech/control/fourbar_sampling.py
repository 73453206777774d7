"""Is a sample rate fast enough for a four-bar model? (Sec. 6.4.3, before a design or a run.)

A digital controller sampling at ``1 / T`` cannot see a mode above the Nyquist frequency
``1 / (2 T)``. :func:`check_loop_sampling` compares the rate with the highest resonance of the
four-bar's linearization (:func:`flexmech.control.noc_lqg.linear_model`) over a turn of the
crank, for any controller (NOC-LQG or PID) that is to run on that model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexmech.control.digital import resonances
from flexmech.control.noc_lqg import linear_model
from flexmech.mechanisms.fourbar.dynamics import FourBarModel


@dataclass(frozen=True)
class SamplingCheck:
    """The pre-run comparison of the sampling rate with the plant's resonances."""

    sample_time: float
    highest_resonance_hz: float
    too_slow: bool
    message: str


def check_loop_sampling(model: FourBarModel, sample_time: float, *, angles: int = 12
                        ) -> SamplingCheck:
    """Is ``1 / T`` faster than twice the highest resonance of the model (Sec. 6.4.3)?

    The resonances are those of :func:`~flexmech.control.noc_lqg.linear_model` at ``angles``
    equally spaced crank angles (they move by a few % over a turn).
    """
    highest = 0.0
    for angle in np.arange(angles) * 2 * math.pi / angles:
        w = resonances(linear_model(model, float(angle))[0])
        if w.size:
            highest = max(highest, float(w[-1]))
    f_max = highest / (2 * math.pi)
    rate = 1.0 / sample_time
    too_slow = rate < 2 * f_max
    message = (f"sampling at {rate:g} Hz (T = {sample_time:g} s) is slower than twice the highest "
               f"modelled resonance {f_max:.4g} Hz; the controller cannot see that mode "
               f"(Sec. 6.4.3); use T < {1 / (2 * f_max):.4g} s or fewer nodes"
               if too_slow else
               f"sampling at {rate:g} Hz is faster than twice the highest modelled resonance "
               f"{f_max:.4g} Hz")
    return SamplingCheck(float(sample_time), f_max, bool(too_slow), message)


