"""The compiled Dormand-Prince 5(4) integrator (flexmech.integrators.dopri5).

References: the closed-form solution of a damped harmonic oscillator (its global error must
fall with the 5th power of the step, the order of the pair), and SciPy's DOP853 at rtol 1e-12
on the compiled four-bar right-hand side (itself checked against the plain path in
tests/mechanisms/fourbar/test_compiled.py).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.integrate
from numba import njit

from flexmech.integrators.dopri5 import dopri5, integrate_held
from flexmech.io.config import load_config
from flexmech.mechanisms.fourbar.compiled import compile_model
from flexmech.mechanisms.fourbar.dynamics import FourBarModel
from flexmech.mechanisms.fourbar.geometry import from_config
from flexmech.mechanisms.fourbar.terms import fourbar_torque_rhs

OMEGA, ZETA = 3.0, 0.1


@njit(cache=True)
def _oscillator(x, u, data, out):
    out[0] = x[1]
    out[1] = -OMEGA * OMEGA * x[0] - 2 * ZETA * OMEGA * x[1] + u
    return 0


def _oscillator_exact(t, u):
    """x'' + 2 zeta w x' + w^2 x = u from rest: x = u/w^2 (1 - e^{-zeta w t}(cos wd t +
    zeta w / wd sin wd t))."""
    wd = OMEGA * math.sqrt(1 - ZETA**2)
    decay = math.exp(-ZETA * OMEGA * t)
    x = u / OMEGA**2 * (1 - decay * (math.cos(wd * t) + ZETA * OMEGA / wd * math.sin(wd * t)))
    xdot = u / OMEGA**2 * decay * (OMEGA**2 / wd) * math.sin(wd * t)
    return np.array([x, xdot])


def test_fifth_order_convergence_on_closed_form():
    """With the tolerance so loose that the controller cannot shrink the steps, the step is the
    initial one; halving it must divide the error by ~2^5 (local extrapolation: the 5th-order
    solution is propagated). Accepted slope window 4.6-5.4 (asymptotic range, h w <= 0.3)."""
    errors = []
    steps = [0.1, 0.05, 0.025]
    for h in steps:
        x = np.zeros(2)
        work = np.zeros((8, 2))
        stats = np.zeros(3, dtype=np.int64)
        t, t_end = 0.0, 2.0
        while t < t_end - 1e-12:
            status, _ = dopri5(_oscillator, x, t, t + h, 1.0, (np.zeros(1),), 1e3, 1e3, h,
                               work, stats)
            assert status == 0
            t += h
        errors.append(np.max(np.abs(x - _oscillator_exact(t_end, 1.0))))
    slopes = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((slopes > 4.6) & (slopes < 5.4)), slopes


def test_adaptive_error_meets_tolerance_on_closed_form():
    """The adaptive run lands on t1 and its error is of the order of the tolerance (a factor
    100 above rtol allows for the accumulation over ~50 steps)."""
    x, h, stats, status = integrate_held(_oscillator, np.zeros(2), 0.0, 5.0, 2.0,
                                         (np.zeros(1),), rtol=1e-8, atol=1e-10)
    assert status == 0 and stats[1] > 0 and h > 0
    assert np.max(np.abs(x - _oscillator_exact(5.0, 2.0))) < 1e-6 * 2.0 / OMEGA**2


def test_fourbar_interval_matches_scipy():
    """Over one 5 ms sample and over 20 samples (held torques), against DOP853 at rtol 1e-12.
    Tolerance: rtol 1e-9 of DOPRI5 gives ~1e-8 relative over 100 ms (global accumulation)."""
    model = FourBarModel(from_config(load_config(preset="cho1995-fourbar")))
    fast = compile_model(model)
    r = model.num_dof
    x0 = np.zeros(2 * r)
    x0[r] = 2.4
    x = x0.copy()
    h = 0.0
    ref = x0.copy()
    for k in range(20):
        torque = 0.3 * math.sin(40 * k * 0.005)
        x, h, _, status = integrate_held(fourbar_torque_rhs, x, k * 0.005, (k + 1) * 0.005,
                                         torque, fast.data, rtol=1e-9, atol=1e-12, h=h)
        assert status == 0
        ref = scipy.integrate.solve_ivp(lambda t, y, u=torque: fast.torque_dynamics(t, y, u),
                                        (k * 0.005, (k + 1) * 0.005), ref, method="DOP853",
                                        rtol=1e-12, atol=1e-14).y[:, -1]
    scale = np.max(np.abs(ref))
    assert np.max(np.abs(x - ref)) < 1e-7 * scale
