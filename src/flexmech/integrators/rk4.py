"""The classical fourth-order Runge-Kutta method, fixed steps, in NumPy.

``k1 = f(t, x)``, ``k2 = f(t + h/2, x + h/2 k1)``, ``k3 = f(t + h/2, x + h/2 k2)``,
``k4 = f(t + h, x + h k3)``, ``x <- x + h/6 (k1 + 2 k2 + 2 k3 + k4)`` (Hairer, Norsett and
Wanner, *Solving ODEs I*, Sec. II.1). On an oscillation of frequency ``w`` its amplification
is ``|R(i y)| ~ 1 - y^6 / 144`` at ``y = h w`` (the step-size rule of the NOC-LQG predictor,
:mod:`flexmech.control.noc_lqg`). The compiled controller has the same scheme in compiled code
(:mod:`flexmech.control.compiled_noc_lqg`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def rk4(f: Callable[[float, np.ndarray], np.ndarray], t: float, x: np.ndarray, h: float,
        steps: int) -> np.ndarray:
    """``x(t + steps h)`` of ``x_dot = f(t, x)`` by ``steps`` classical RK4 steps of size ``h``
    [s] from ``x`` at time ``t``; ``x`` is not modified."""
    for _ in range(steps):
        k1 = f(t, x)
        k2 = f(t + 0.5 * h, x + 0.5 * h * k1)
        k3 = f(t + 0.5 * h, x + 0.5 * h * k2)
        k4 = f(t + h, x + h * k3)
        x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += h
    return x
