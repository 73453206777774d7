"""Adaptive Dormand-Prince 5(4) in compiled code, for any right-hand side (issue 6).

Between two samples of the sampled-data loop (Sec. 7.2) the torque is held, so the plant is an
autonomous ODE ``x_dot = f(x, u)`` over ``[t_k, t_k + T]``. :func:`dopri5` integrates it with the
Dormand-Prince 5(4) pair (Dormand and Prince 1980; coefficients as in Hairer, Norsett and
Wanner, *Solving ODEs I*, Table II.5.2, the tableau of SciPy's ``RK45``), local extrapolation,
FSAL, the error norm of Hairer-Wanner eq. (II.4.11) (RMS of ``err / (atol + rtol max(|x|, |x_new|))``)
and the step-size controller ``h *= min(10, max(0.2, 0.9 err^-1/5))`` (SciPy's rule), all inside
compiled code: one call per sample, no Python per step. The last accepted step size is handed
to the next sample so that the controller does not restart from a guess every 5 ms.

The integrator knows no mechanism. It evaluates the right-hand side through
:func:`rhs_call`, which compiled code resolves by the type of ``rhs``: a compiled function
``rhs(x, u, data, out) -> status`` works as it is (but a function-typed argument cannot be
cached on disk); a model layer teaches :func:`rhs_call` its own, cacheable ``rhs`` types with
``@overload(rhs_call)`` -- the four-bar does so in :mod:`flexmech.mechanisms.fourbar.terms`
(``None``: the four-bar under a held crank torque; ``SpinUpDrive``: its elastic state under a
prescribed crank motion, the open-loop run of :mod:`flexmech.simulation.compiled_open_loop`).

Why an explicit method (measured in ``bench/run.py``, B1/B5, numbers in ``bench/README.md``):
for the Table 7.1 discretization (5 nodes per link) the fastest elastic mode is ~900 rad/s, so
DOPRI5's stability limit (``|h lambda| <~ 3.3`` on the imaginary axis) allows ~3.7 ms steps,
near the 5 ms sample; a step of an implicit method costs a Jacobian factorization and Newton
iterations and does not pay off. The eigenvalues grow as ``nodes^2`` (94 000 rad/s at 33
nodes): there the explicit steps are stability-limited; B5 reports that growth. Both limits
are lifted by the exponential ETDRK4 of :mod:`flexmech.integrators.etdrk4`, which solves
the linear elastic part exactly and takes one step a sample (no error control, so DOPRI5 stays
the default).

Why not CyRK (measured, ``bench/run.py`` case B1-integrators: the same plant, one call per
sample from a compiled loop, 1 s simulated, same machine and run): at rtol 1e-4 our DOPRI5
takes 0.030 s, CyRK 0.20's ``nbsolve_ivp`` RK45 0.034 s and DOP853 0.031 s (midspan errors
8.0e-6, 7.5e-6, 4.1e-6 1/m); at rtol 1e-6 0.065, 0.073 and 0.049 s (7.2e-8, 7.1e-8,
3.2e-8). So CyRK's DOP853 is up to 1.3 times faster at tight tolerances and equal at the
loop's working tolerances, but its first call compiles for 18 s in every fresh process (it
is not disk-cached), which alone is above issue 6's 10 s cold-start budget, and it allocates
its output arrays at every call and has no way to return the right-hand side's status (loop
cannot close, singular configuration). This scheme keeps the step size across samples,
allocates nothing per call, returns a status, and is cached on disk with the kernels.
"""

from __future__ import annotations

import math

import numpy as np
from numba import types
from numba.extending import overload

from flexmech._kernels import OVERLOAD_OPTIONS, borrowed, kernel

# Dormand-Prince 5(4) tableau (Hairer-Norsett-Wanner Table II.5.2).
_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0])
_A = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0],
    [1 / 5, 0.0, 0.0, 0.0, 0.0],
    [3 / 40, 9 / 40, 0.0, 0.0, 0.0],
    [44 / 45, -56 / 15, 32 / 9, 0.0, 0.0],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0.0],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
])
_B = np.array([35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84])
#: b - b_hat (the 4th-order weights of the embedded pair), last entry the FSAL stage.
_E = np.array([71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40])

#: Status codes: 0 ok; 1-2 are left to the right-hand sides (the four-bar's: loop cannot close,
#: singular configuration, :data:`flexmech.mechanisms.fourbar.terms.RHS_STATUS`); 3 step too
#: small, 4 too many steps, 5 non-finite state; 6 :func:`flexmech.integrators.etdrk4.advance`
#: was given neither integrator's arrays.
STEP_TOO_SMALL, TOO_MANY_STEPS, NOT_FINITE, NO_INTEGRATOR = 3, 4, 5, 6

#: What each status of the integrator itself means, for the errors the Python wrappers raise.
STATUS_MESSAGES = {STEP_TOO_SMALL: "the step size fell below the rounding level",
                   TOO_MANY_STEPS: "more than 100000 steps in one call",
                   NOT_FINITE: "the state is not finite",
                   NO_INTEGRATOR: "neither ETDRK4's operators nor DOPRI5's scratch was given"}


def rhs_call(rhs, t, x, u, data, out):
    """``rhs`` evaluated at time ``t`` and state ``x`` under the held input ``u`` into ``out``;
    returns the right-hand side's status (0 ok). Compiled code only: the implementation is
    chosen by the type of ``rhs`` (module notes; a compiled function ``rhs(x, u, data, out)``
    here, other types by the model layers' overloads)."""
    raise NotImplementedError("only callable from compiled code")


@overload(rhs_call, jit_options=OVERLOAD_OPTIONS)
def _rhs_call_function(rhs, t, x, u, data, out):
    if isinstance(rhs, (types.Dispatcher, types.FunctionType)):
        return lambda rhs, t, x, u, data, out: rhs(x, u, data, out)
    return None


@kernel
def dopri5(rhs, x, t0, t1, u, data, rtol, atol, h, work, stats, max_steps=100000):
    """:func:`dopri5_kernel` from Python: the same arguments and result. Compiled code calls
    ``dopri5_kernel`` itself, which has no CPython wrapper and so no machine code of its own
    (:mod:`flexmech._kernels`, "Machine code on demand")."""
    return dopri5_kernel(rhs, x, t0, t1, u, data, rtol, atol, h, work, stats, max_steps)


@kernel(no_cpython_wrapper=True)
def dopri5_kernel(rhs, x, t0, t1, u, data, rtol, atol, h, work, stats, max_steps=100000):
    """Integrate ``x_dot = rhs(x, u, data)`` from ``t0`` to ``t1`` in place.

    Parameters
    ----------
    rhs : compiled function, or a type a model taught :func:`rhs_call`
        ``rhs(x, u, data, out) -> status`` (0 ok); the four-bar's ``None`` and ``SpinUpDrive``
        are described in :mod:`flexmech.mechanisms.fourbar.terms`.
    x : (n,) array
        State at ``t0``; overwritten by the state at ``t1``.
    u : float
        Held input.
    rtol, atol : float
        Tolerances of the error norm (module notes).
    h : float
        Initial step size [s]; ``<= 0``: ``0.01 (t1 - t0)``.
    work : (8, n) array
        Scratch: the seven stages and the trial state.
    stats : (3,) int array
        Incremented by ``[rhs evaluations, accepted steps, rejected steps]``.

    Returns
    -------
    status : int
        0 ok, else the RHS' status or one of ``STEP_TOO_SMALL``, ``TOO_MANY_STEPS``,
        ``NOT_FINITE``.
    h : float
        The step size proposed for the next interval.
    """
    x, data, work, stats = borrowed((x, data, work, stats))
    n = x.size
    K = work[:7]
    y = work[7]
    span = t1 - t0
    if h <= 0.0:
        h = 0.01 * span
    t = t0
    status = rhs_call(rhs, t, x, u, data, K[0])
    stats[0] += 1
    if status != 0:
        return status, h
    steps = 0
    while t < t1:
        if steps >= max_steps:
            return TOO_MANY_STEPS, h
        last = False
        h_full = h
        if t + h >= t1 - 1e-14 * abs(span):
            h = t1 - t
            last = True
        if h <= 1e-14 * max(abs(t), abs(span)):
            return STEP_TOO_SMALL, h
        for s in range(1, 6):
            for i in range(n):
                acc = x[i]
                for j in range(s):
                    acc += h * _A[s, j] * K[j, i]
                y[i] = acc
            status = rhs_call(rhs, t + _C[s] * h, y, u, data, K[s])
            if status != 0:
                return status, h
        for i in range(n):
            acc = x[i]
            for j in range(6):
                acc += h * _B[j] * K[j, i]
            y[i] = acc
        status = rhs_call(rhs, t + h, y, u, data, K[6])
        stats[0] += 6
        if status != 0:
            return status, h
        err = 0.0
        for i in range(n):
            e = 0.0
            for j in range(7):
                e += _E[j] * K[j, i]
            scale = atol + rtol * max(abs(x[i]), abs(y[i]))
            e = h * e / scale
            err += e * e
        err = math.sqrt(err / n)
        if not math.isfinite(err):
            # A stage left the domain: retry smaller, the usual remedy for a too-large step.
            h *= 0.2
            stats[2] += 1
            continue
        if err <= 1.0:
            t = t1 if last else t + h
            for i in range(n):
                x[i] = y[i]
                K[0, i] = K[6, i]
            factor = 10.0 if err == 0.0 else min(10.0, 0.9 * err ** -0.2)
            # After a step shortened to land on t1, keep the step that was planned.
            h = h_full if (last and h < h_full) else h * factor
            stats[1] += 1
            steps += 1
        else:
            h *= max(0.2, 0.9 * err ** -0.2)
            stats[2] += 1
    for i in range(n):
        if not math.isfinite(x[i]):
            return NOT_FINITE, h
    return 0, h




def integrate_held(rhs, x0: np.ndarray, t0: float, t1: float, u: float, data: tuple, *,
                   rtol: float = 1e-6, atol: float = 1e-9, h: float = 0.0
                   ) -> tuple[np.ndarray, float, np.ndarray, int]:
    """Python entry point of :func:`dopri5`: ``(x(t1), next h, stats, status)`` (tests, B1).

    ``stats`` is ``[rhs evaluations, accepted steps, rejected steps]``.
    """
    x = np.array(x0, dtype=float)
    work = np.zeros((8, x.size))
    stats = np.zeros(3, dtype=np.int64)
    status, h = dopri5(rhs, x, float(t0), float(t1), float(u), data, float(rtol), float(atol),
                       float(h), work, stats)
    return x, h, stats, int(status)
