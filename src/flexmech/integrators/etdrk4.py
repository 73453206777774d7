"""Exponential integration between samples: ETDRK4 on the four-bar's elastic modes (issue 6).

Between two samples the torque is held and the four-bar obeys ``x_dot = f(x)``, ``x = [phi, v]``
(eq. 4.67). Its stiff part is linear: the curvature coordinates carry the constant link stiffness
``K`` and damping ``D`` (Table 4.2), and the generalized mass ``M''(phi)`` (eq. 4.61) changes
slowly with the crank angle. Split

    x_dot = A x + g(x),   A = [[0, I], [-M''^-1 K, -M''^-1 D]] at the undeformed mechanism,
                          g(x) = f(x) - A x  (computed from the exact right-hand side),

and integrate the linear part exactly: the fourth-order exponential Runge-Kutta scheme ETDRK4 of
Cox and Matthews (J. Comput. Phys. 176, 430-455, 2002, eqs. 26-29) takes one step per sample
with four right-hand-side evaluations, where the explicit DOPRI5 needs ~30 (it resolves the
130-143 Hz third modes of the 5-node links by its step size; bench/run.py B1-plant).
``A`` only splits the equations: ``g`` is the exact remainder, so an ``A`` taken at a nearby
crank angle changes the accuracy, not the equations solved. :func:`operator_table` computes the
step's operators once, before the run, at ``points`` crank angles over the turn (mode by mode,
:func:`flexmech.control.sampling.modal_etdrk4_operators`); each step uses those of the angle
nearest the crank (:func:`table_index`).

Accuracy (bench/run.py B1-plant, 5 nodes, 1 s of the held-torque test sequence, against DOPRI5 at
rtol 1e-11): max midspan-curvature error 1.6e-5 1/m with one step per 5 ms sample and the
72-angle table (2.1e-5 in an earlier version that rebuilt ``A`` at every sample's state, 4.6e-4
with ``A`` of the start for the whole second), 9.0e-7 with two steps a sample (fourth order).
DOPRI5 reaches 1.7e-4 at rtol 1e-3 (31 evaluations a sample) and 7.9e-6 at rtol 1e-4 (42); in
time, 2.1 ms against 20.6 ms at rtol 1e-4. There is no error estimate: the step is ``sample / substeps``;
``tests/simulation/test_exponential.py`` checks the order and the agreement with DOPRI5.

Where it fails (measured, ``tests/mechanisms/fourbar/test_compiled_open_loop.py``): a flexible
*crank* under a prescribed spin-up to 8 rad/s in 0.1 s. Its own modes (4200 and 9100 rad/s, so
``h w`` = 21-45 at 5 ms) are exact in ``A``, but the velocity-dependent couplings left in ``g``
act on them explicitly, and the error grows four-fold every 15 ms to 6 % of the peak curvature
(1 ms steps: 0.2 %), where DOPRI5 at rtol 1e-6 stays within 1e-6. Exponential integrators of
highly oscillatory problems are known to need filter functions at large ``h w`` (Hochbruck and
Ostermann, Acta Numerica 19, 2010); none is applied here, so keep DOPRI5 for such runs.
"""

from __future__ import annotations

import math

import numpy as np
from numba import types
from numba.extending import overload

from flexmech._kernels import OVERLOAD_OPTIONS, kernel
from flexmech.control.sampling import modal_etdrk4_operators
from flexmech.mechanisms.fourbar.compiled import CompiledFourBar
from flexmech.simulation.integrators import NOT_FINITE, dopri5_kernel, rhs_call
from flexmech.simulation.sampled_data import OPERATOR_POINTS


def operator_table(plant: CompiledFourBar, h: float, points: int = OPERATOR_POINTS, *,
                   prescribed: bool = False) -> np.ndarray:
    """``(points, 7, m, m)`` ETDRK4 operators of the step ``h`` [s] (layout of
    :data:`flexmech.control.sampling.ETDRK4_OPERATORS`) for the four-bar at the crank angles
    ``2 pi j / points``, undeformed and at rest: ``A`` is the stiff part of the Jacobian
    (:meth:`FourBarModel.stiff_terms`) there, ``M''`` from the compiled kernels and the
    operators mode by mode (:func:`flexmech.control.sampling.modal_etdrk4_operators`; 72 angles:
    35 ms on 5-node links, 0.12 s on 17-node ones, before the run). ``prescribed``: for the
    elastic state ``[q, q_dot]`` under a prescribed crank motion (``m = 2 (r - 1)``), else for
    ``[phi, v]`` under a crank torque (``m = 2 r``)."""
    r = plant.num_dof
    m = 2 * (r - 1) if prescribed else 2 * r
    table = np.empty((points, 7, m, m))
    for j in range(points):
        phi, v = np.zeros(r), np.zeros(r)
        phi[0] = 2 * math.pi * j / points
        mass, _ = plant.coupled(phi, v)
        terms = plant.model.stiff_terms(phi, v, prescribed=prescribed, mass=mass)
        table[j] = modal_etdrk4_operators(*terms, h)
    return table


def scratch(n: int) -> np.ndarray:
    """The ``(9, n)`` scratch memory of :func:`etdrk4` on an ``n``-state plant."""
    return np.zeros((9, n))


@kernel(inline="always")
def table_index(angle, points):
    """Index of the angle ``2 pi j / points`` nearest ``angle`` [rad] (periodically)."""
    position = (angle % (2 * math.pi)) / (2 * math.pi) * points
    j = int(math.floor(position + 0.5))
    return j % points


@kernel(no_cpython_wrapper=True)
def _remainder(rhs, t, x, u, plant, A, out, fx):
    """``g(t, x) = f(t, x) - A x`` into ``out`` (``fx`` scratch). Returns the RHS status."""
    status = rhs_call(rhs, t, x, u, plant, fx)
    n = x.size
    for i in range(n):
        acc = fx[i]
        for j in range(n):
            acc -= A[i, j] * x[j]
        out[i] = acc
    return status


@kernel(no_cpython_wrapper=True)
def _matvec_add(M, v, out, scale, accumulate):
    """``out = (out if accumulate else 0) + scale M v``."""
    n = v.size
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += M[i, j] * v[j]
        out[i] = (out[i] if accumulate else 0.0) + scale * acc


@kernel
def etdrk4(rhs, x, t, steps, h, u, plant, ops, scratch, stats):
    """:func:`etdrk4_kernel` from Python: the same arguments and result (compiled code calls
    ``etdrk4_kernel``, as :func:`~flexmech.simulation.integrators.dopri5` says)."""
    return etdrk4_kernel(rhs, x, t, steps, h, u, plant, ops, scratch, stats)


@kernel(no_cpython_wrapper=True)
def etdrk4_kernel(rhs, x, t, steps, h, u, plant, ops, scratch, stats):
    """``steps`` ETDRK4 steps of size ``h`` (the step ``ops`` was made for,
    :func:`operator_table`) from time ``t``, in place on ``x``. ``rhs`` as for
    :func:`~flexmech.simulation.integrators.dopri5`: ``None``, the four-bar under the held crank
    torque ``u`` [N m]; a :class:`~flexmech.simulation.integrators.SpinUpDrive`, its elastic
    state under that crank motion (the stages are taken at ``t``, ``t + h/2``, ``t + h``).
    ``stats[0]`` counts RHS evaluations and ``stats[1]`` steps. Returns a status: 0, the RHS'
    own, or ``NOT_FINITE``."""
    A, E2, P1h, E, F1, F2, F3 = ops[0], ops[1], ops[2], ops[3], ops[4], ops[5], ops[6]
    Nu, Na, Nb, Nc = scratch[0], scratch[1], scratch[2], scratch[3]
    a, b, c, tmp, fx = scratch[4], scratch[5], scratch[6], scratch[7], scratch[8]
    n = x.size
    for k in range(steps):
        t0 = t + k * h
        status = _remainder(rhs, t0, x, u, plant, A, Nu, fx)
        if status != 0:
            return status
        _matvec_add(E2, x, tmp, 1.0, False)            # e^{hA/2} x, used twice
        for i in range(n):
            a[i] = tmp[i]
            b[i] = tmp[i]
        _matvec_add(P1h, Nu, a, 1.0, True)
        status = _remainder(rhs, t0 + 0.5 * h, a, u, plant, A, Na, fx)
        if status != 0:
            return status
        _matvec_add(P1h, Na, b, 1.0, True)
        status = _remainder(rhs, t0 + 0.5 * h, b, u, plant, A, Nb, fx)
        if status != 0:
            return status
        _matvec_add(E2, a, c, 1.0, False)
        for i in range(n):
            tmp[i] = 2.0 * Nb[i] - Nu[i]
        _matvec_add(P1h, tmp, c, 1.0, True)
        status = _remainder(rhs, t0 + h, c, u, plant, A, Nc, fx)
        if status != 0:
            return status
        for i in range(n):
            tmp[i] = Na[i] + Nb[i]
        _matvec_add(E, x, a, 1.0, False)
        _matvec_add(F1, Nu, a, 1.0, True)
        _matvec_add(F2, tmp, a, 2.0, True)
        _matvec_add(F3, Nc, a, 1.0, True)
        stats[0] += 4
        stats[1] += 1
        for i in range(n):
            if not math.isfinite(a[i]):
                return NOT_FINITE
            x[i] = a[i]
    return 0


def advance(table, rhs, x, t, t1, u, angle, plant, rtol, atol, h, h_etd, work, etd_scratch,
            stats):
    """Integrate ``x`` in place from ``t`` to ``t1`` (``rhs``, ``u``, ``plant`` as for
    :func:`~flexmech.simulation.integrators.dopri5`); returns ``(status, h)``.

    ``table`` None: the adaptive DOPRI5 at ``rtol``/``atol`` from the step ``h`` (``h`` returns
    its last accepted step). Else ETDRK4 steps of ``h_etd`` (``t1 - t`` a whole number of them)
    with the operators of the table angle nearest ``angle`` [rad]. Which one is decided when
    the caller is typed (the overload below), so that a DOPRI5 run never compiles ETDRK4 (and
    the reverse): issue 6, B6, 36.9 -> 27.5 s of cold compilation for the NOC-LQG command."""
    raise NotImplementedError("only callable from compiled code")


def _advance_etdrk4(table, rhs, x, t, t1, u, angle, plant, rtol, atol, h, h_etd, work,
                    etd_scratch, stats):
    steps = int(round((t1 - t) / h_etd))
    ops = table[table_index(angle, table.shape[0])]
    return etdrk4_kernel(rhs, x, t, steps, h_etd, u, plant, ops, etd_scratch, stats), h


@overload(advance, jit_options=OVERLOAD_OPTIONS)
def _advance_overload(table, rhs, x, t, t1, u, angle, plant, rtol, atol, h, h_etd, work,
                      etd_scratch, stats):
    if isinstance(table, types.NoneType):
        return lambda table, rhs, x, t, t1, u, angle, plant, rtol, atol, h, h_etd, work, \
            etd_scratch, stats: dopri5_kernel(rhs, x, t, t1, u, plant, rtol, atol, h, work, stats)
    return _advance_etdrk4
