"""Exponential integration between samples: ETDRK4 on the four-bar's elastic modes (issue 6).

Between two samples the torque is held and the four-bar obeys ``x_dot = f(x)``, ``x = [phi, v]``
(eq. 4.67). Its stiff part is linear: the curvature coordinates carry the constant link stiffness
``K`` and damping ``D`` (Table 4.2), and the generalized mass ``M''(phi)`` (eq. 4.61) changes
slowly with the crank angle. Split

    x_dot = A x + g(x),   A = [[0, I], [-M''^-1 K, -M''^-1 D]] at a recent state,
                          g(x) = f(x) - A x  (computed from the exact right-hand side),

and integrate the linear part exactly: the fourth-order exponential Runge-Kutta scheme ETDRK4 of
Cox and Matthews (J. Comput. Phys. 176, 430-455, 2002, eqs. 26-29) takes one step per sample
with four right-hand-side evaluations, where the explicit DOPRI5 needs ~30 (it resolves the
130-143 Hz third modes of the 5-node links by its step size; bench/run.py B1-plant).
``A`` only splits the equations: ``g`` is the exact remainder, so an ``A`` computed at an older
crank angle changes the accuracy, not the equations solved. It is refreshed when the crank has
turned by ``refresh_angle`` since the last refresh.

The matrix functions ``phi_k(z) = sum_j z^j / (j + k)!`` of ``h A`` are computed per mode. With
``M'' = L L^T`` and the symmetric eigenproblem of ``L^-1 K L^-T``, ``V^T M'' V = I`` and
``V^T K V = diag(lambda)``; with the diagonal of ``V^T D V`` as modal damping ``c`` (the exact
``D`` for Rayleigh damping; otherwise the rest stays in ``g``) every mode is the 2x2 system
``[[0, 1], [-lambda, -c]]`` and its ``phi_0..phi_3`` are the first block row of the exponential
of an 8x8 block matrix (Higham, *Functions of Matrices*, Thm. 10.40), by scaling and squaring a
Taylor series. The rigid crank mode (``lambda = 0``) needs no special case.

Accuracy (bench/run.py B1-plant, 5 nodes, 1 s of the held-torque test sequence, against DOPRI5 at
rtol 1e-11): max midspan-curvature error 2.1e-5 1/m with one step per 5 ms sample (4 evaluations),
7.2e-7 with two (fourth order), against 1.7e-4 for DOPRI5 at rtol 1e-3 (31 evaluations a sample)
and 8.0e-6 at rtol 1e-4 (42). There is no error estimate: the step is ``sample / substeps``;
``tests/simulation/test_exponential.py`` checks the order and the agreement with DOPRI5.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from flexmech._kernels import kernel
from flexmech.mechanisms.fourbar.compiled import (
    SINGULAR,
    cholesky_solve,
    coupled_terms,
    torque_rhs,
)
from flexmech.simulation.integrators import NOT_FINITE

#: Number of operator matrices in the ``ops`` workspace: ``A``, ``e^{hA/2}``, ``h/2 phi_1(hA/2)``,
#: ``e^{hA}`` and the three ETDRK4 weights ``F1, F2, F3``.
NUM_OPERATORS = 7


def workspace(n: int) -> tuple[np.ndarray, np.ndarray]:
    """``(ops (7, n, n), scratch (9, n))`` for :func:`etdrk4` on an ``n``-state plant."""
    return np.zeros((NUM_OPERATORS, n, n)), np.zeros((9, n))


@kernel
def _mat2(A, B, out):
    """``out = A B`` for 2x2 arrays (``out`` may not alias ``A`` or ``B``)."""
    out[0, 0] = A[0, 0] * B[0, 0] + A[0, 1] * B[1, 0]
    out[0, 1] = A[0, 0] * B[0, 1] + A[0, 1] * B[1, 1]
    out[1, 0] = A[1, 0] * B[0, 0] + A[1, 1] * B[1, 0]
    out[1, 1] = A[1, 0] * B[0, 1] + A[1, 1] * B[1, 1]


@njit(cache=True)
def mode_phis(lam, damp, h, out):
    """``out[m, k]`` (2, 4, 2, 2) = ``t^k phi_k(t B)``, ``k = 0..3``, for ``t = h/2`` (``m = 0``)
    and ``t = h`` (``m = 1``), of one mode ``B = [[0, 1], [-lam, -damp]]``.

    They are the first block row of ``exp(Z(t))``, ``Z(t) = [[t B, t I, 0, 0], [0, 0, t I, 0],
    [0, 0, 0, t I], 0]`` (Higham, *Functions of Matrices*, Thm. 10.40), computed by scaling and
    squaring: a degree-12 Taylor series at ``t / 2^s`` (scaled norm <= 1/4, truncation below
    1e-17 relative), then ``exp(Z(2t)) = exp(Z(t))^2``, which on the first block row reads
    ``E <- E^2``, ``P1 <- E P1 + P1``, ``P2 <- E P2 + t P1 + P2``,
    ``P3 <- E P3 + t^2/2 P1 + t P2 + P3`` (all 2x2, the lower block rows of ``exp(Z)`` being
    ``[I, t I, t^2/2 I]``, ``[I, t I]``, ``[I]``).
    """
    t = 0.5 * h
    norm = t * max(abs(lam), 1.0 + abs(damp))      # 1-norm of t B
    if not norm < 1e300:                           # inf or nan: no finite scaling exists
        out[:] = math.nan
        return
    s = 0
    while norm > 0.25:
        norm *= 0.5
        t *= 0.5
        s += 1
    X = np.empty((2, 2))
    X[0, 0], X[0, 1], X[1, 0], X[1, 1] = 0.0, t, -lam * t, -damp * t
    P = np.zeros((4, 2, 2))                         # E, P1, P2, P3 at t
    power = np.eye(2)
    nxt = np.empty((2, 2))
    fact = np.ones(16)
    for j in range(1, 16):
        fact[j] = fact[j - 1] * j
    for j in range(13):
        for k in range(4):
            scale = t ** k / fact[j + k]
            for a in range(2):
                for b in range(2):
                    P[k, a, b] += scale * power[a, b]
        _mat2(X, power, nxt)
        power[:, :] = nxt
    tmp = np.empty((2, 2))
    for step in range(s + 2):
        if step >= s:                               # t = h/2, then t = h
            out[step - s] = P
        if step == s + 1:
            break
        E, P1, P2, P3 = P[0].copy(), P[1].copy(), P[2].copy(), P[3].copy()
        _mat2(E, P3, tmp)
        P[3] = tmp + 0.5 * t * t * P1 + t * P2 + P3
        _mat2(E, P2, tmp)
        P[2] = tmp + t * P1 + P2
        _mat2(E, P1, tmp)
        P[1] = tmp + P1
        _mat2(E, E, tmp)
        P[0] = tmp
        t *= 2.0


@njit(cache=True)
def refresh(x, h, plant, ops):
    """The splitting ``A`` at the state ``x`` and the ETDRK4 operators for the step ``h`` into
    ``ops`` (module notes). Returns a status: 0, the kernels' (loop cannot close, SINGULAR), or
    ``NOT_FINITE`` (a step ``h`` that is not a positive number, an operator that overflows)."""
    ints, Omega, Lambda = plant[0], plant[8], plant[9]
    r = ints[0]
    n = 2 * r
    if not 0.0 < h < 1e300:
        return NOT_FINITE
    mass = np.zeros((r, r))
    rhs = np.zeros(r)
    status = coupled_terms(x[:r], x[r:], plant, mass, rhs)
    if status != 0:
        return status
    K = np.zeros((r, r))
    D = np.zeros((r, r))
    off = 1
    for i in range(3):
        nq = ints[2 + i]
        K[off:off + nq, off:off + nq] = Omega[i, :nq, :nq]
        D[off:off + nq, off:off + nq] = Lambda[i, :nq, :nq]
        off += nq
    L = mass.copy()
    if not cholesky_solve(L, rhs, r, np.empty(r)):     # L: the factor, in the lower triangle
        return SINGULAR
    for i in range(r):
        for j in range(i + 1, r):
            L[i, j] = 0.0
    Linv = np.linalg.inv(L)
    C = Linv @ K @ Linv.T
    for i in range(r):
        for j in range(r):
            if not math.isfinite(C[i, j]):
                return NOT_FINITE
    lam, Wm = np.linalg.eigh(0.5 * (C + C.T))
    V = Linv.T @ Wm                            # V^T M'' V = I, V^T K V = diag(lam)
    W = V.T @ mass                             # V^-1
    damp = np.zeros(r)
    VD = D @ V
    for j in range(r):
        for a in range(r):
            damp[j] += V[a, j] * VD[a, j]
    # Per mode: the 2x2 blocks of the seven operators, modal[k, j] = [[p11, p12], [p21, p22]].
    modal = np.zeros((NUM_OPERATORS, r, 2, 2))
    phis = np.empty((2, 4, 2, 2))
    for j in range(r):
        mode_phis(lam[j], damp[j], h, phis)
        modal[0, j, 0, 1] = 1.0
        modal[0, j, 1, 0] = -lam[j]
        modal[0, j, 1, 1] = -damp[j]
        modal[1, j] = phis[0, 0]                   # e^{hA/2}
        modal[2, j] = phis[0, 1]                   # h/2 phi1(hA/2)
        modal[3, j] = phis[1, 0]                   # e^{hA}
        p1, p2, p3 = phis[1, 1], phis[1, 2] / h, phis[1, 3] / (h * h)   # h phi_k(hA)
        modal[4, j] = p1 - 3.0 * p2 + 4.0 * p3     # Cox-Matthews eq. 29
        modal[5, j] = p2 - 2.0 * p3
        modal[6, j] = -p2 + 4.0 * p3
    # Back to [phi, v]: block (a, b) of an operator is V diag(p_ab) W.
    for k in range(NUM_OPERATORS):
        for a in range(2):
            for b in range(2):
                for i in range(r):
                    for c in range(r):
                        acc = 0.0
                        for j in range(r):
                            acc += V[i, j] * modal[k, j, a, b] * W[j, c]
                        ops[k, a * r + i, b * r + c] = acc
    for k in range(NUM_OPERATORS):
        for i in range(n):
            for c in range(n):
                if not math.isfinite(ops[k, i, c]):
                    return NOT_FINITE
    return 0


@kernel(no_cpython_wrapper=True)
def _remainder(x, torque, plant, A, out, fx):
    """``g(x) = f(x) - A x`` into ``out`` (``fx`` scratch). Returns the RHS status."""
    status = torque_rhs(x, torque, plant, fx)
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
def etdrk4(x, steps, torque, plant, ops, scratch, stats):
    """``steps`` ETDRK4 steps of the size ``ops`` was made for (:func:`refresh`), in place on
    ``x``, under the held crank ``torque`` [N m]. ``stats[0]`` counts RHS evaluations and
    ``stats[1]`` steps. Returns a status: 0, the RHS' own, or ``NOT_FINITE``."""
    A, E2, P1h, E, F1, F2, F3 = ops[0], ops[1], ops[2], ops[3], ops[4], ops[5], ops[6]
    Nu, Na, Nb, Nc = scratch[0], scratch[1], scratch[2], scratch[3]
    a, b, c, tmp, fx = scratch[4], scratch[5], scratch[6], scratch[7], scratch[8]
    n = x.size
    for _ in range(steps):
        status = _remainder(x, torque, plant, A, Nu, fx)
        if status != 0:
            return status
        _matvec_add(E2, x, tmp, 1.0, False)            # e^{hA/2} x, used twice
        for i in range(n):
            a[i] = tmp[i]
            b[i] = tmp[i]
        _matvec_add(P1h, Nu, a, 1.0, True)
        status = _remainder(a, torque, plant, A, Na, fx)
        if status != 0:
            return status
        _matvec_add(P1h, Na, b, 1.0, True)
        status = _remainder(b, torque, plant, A, Nb, fx)
        if status != 0:
            return status
        _matvec_add(E2, a, c, 1.0, False)
        for i in range(n):
            tmp[i] = 2.0 * Nb[i] - Nu[i]
        _matvec_add(P1h, tmp, c, 1.0, True)
        status = _remainder(c, torque, plant, A, Nc, fx)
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
