"""The exponential Runge-Kutta scheme ETDRK4: its operators, a NumPy step and the compiled step.

For ``x_dot = A x + g(t, x)`` with a stiff linear part ``A``, ETDRK4 (Cox and Matthews,
J. Comput. Phys. 176, 430-455, 2002, eqs. 26-29) integrates ``A`` exactly and ``g`` explicitly,
with four evaluations of the right-hand side a step::

    a = e^{hA/2} x + h/2 phi_1(hA/2) g(t, x)
    b = e^{hA/2} x + h/2 phi_1(hA/2) g(t + h/2, a)
    c = e^{hA/2} a + h/2 phi_1(hA/2) (2 g(t + h/2, b) - g(t, x))
    x_next = e^{hA} x + F1 g(t, x) + 2 F2 (g(t + h/2, a) + g(t + h/2, b)) + F3 g(t + h, c)

with ``F1 = h (phi_1 - 3 phi_2 + 4 phi_3)``, ``F2 = h (phi_2 - 2 phi_3)``,
``F3 = h (4 phi_3 - phi_2)`` at ``hA`` and ``phi_k(z) = sum_j z^j / (j + k)!``.
:func:`etdrk4_operators` and :func:`modal_etdrk4_operators` compute the seven operators before
a run; :func:`etdrk4_step` takes the step in NumPy (a Python ``f``: the NOC-LQG controller's
predictor of :mod:`flexmech.control.noc_lqg`), :func:`etdrk4_kernel` in compiled code, in place
and allocation-free, for any right-hand side :func:`flexmech.integrators.dopri5.rhs_call` can
evaluate. The two write the same stages (above) in the two languages; the tests hold them to
each other and to the order (``tests/integrators/test_etdrk4.py``). Nothing here knows a
mechanism: the four-bar's splitting and its table of operators over the crank angle are in
:mod:`flexmech.mechanisms.fourbar.terms`.

On the four-bar (what the scheme is used for, and the measurements behind it): between two
samples the torque is held and the four-bar obeys ``x_dot = f(x)``, ``x = [phi, v]``
(eq. 4.67). Its stiff part is linear: the curvature coordinates carry the constant link
stiffness ``K`` and damping ``D`` (Table 4.2), and the generalized mass ``M''(phi)`` (eq. 4.61) changes
slowly with the crank angle. Split

    x_dot = A x + g(x),   A = [[0, I], [-M''^-1 K, -M''^-1 D]] at the undeformed mechanism,
                          g(x) = f(x) - A x  (computed from the exact right-hand side),

and integrate the linear part exactly: the fourth-order exponential Runge-Kutta scheme ETDRK4 of
Cox and Matthews (J. Comput. Phys. 176, 430-455, 2002, eqs. 26-29) takes one step per sample
with four right-hand-side evaluations, where the explicit DOPRI5 needs ~30 (it resolves the
130-143 Hz third modes of the 5-node links by its step size; bench/run.py B1-plant).
``A`` only splits the equations: ``g`` is the exact remainder, so an ``A`` taken at a nearby
crank angle changes the accuracy, not the equations solved.
:func:`flexmech.mechanisms.fourbar.terms.operator_table` computes the
step's operators once, before the run, at ``points`` crank angles over the turn (mode by mode,
:func:`modal_etdrk4_operators`); each step uses those of the angle
nearest the crank (:func:`table_index`).

Accuracy (bench/run.py B1-plant, 5 nodes, 1 s of the held-torque test sequence, against DOPRI5 at
rtol 1e-11): max midspan-curvature error 1.6e-5 1/m with one step per 5 ms sample and the
72-angle table (2.1e-5 in an earlier version that rebuilt ``A`` at every sample's state, 4.6e-4
with ``A`` of the start for the whole second), 9.0e-7 with two steps a sample (fourth order).
DOPRI5 reaches 1.7e-4 at rtol 1e-3 (31 evaluations a sample) and 7.9e-6 at rtol 1e-4 (42); in
time, 2.1 ms against 20.6 ms at rtol 1e-4. There is no error estimate: the step is ``sample / substeps``;
``tests/integrators/test_etdrk4.py`` checks the order and the agreement with DOPRI5.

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
import scipy.linalg

from flexmech._kernels import borrowed, kernel
from flexmech.integrators.dopri5 import NO_INTEGRATOR, NOT_FINITE, dopri5_kernel, rhs_call

#: Layout of :func:`etdrk4_operators` (the order :func:`etdrk4_kernel` reads).
ETDRK4_OPERATORS = ("A", "exp(hA/2)", "h/2 phi1(hA/2)", "exp(hA)", "F1", "F2", "F3")


def etdrk4_operators(A: np.ndarray, h: float) -> np.ndarray:
    """The operators of one ETDRK4 step of size ``h`` for ``x_dot = A x + g(x)`` (Cox and
    Matthews 2002, eqs. 26-29), stacked ``(7, n, n)`` as :data:`ETDRK4_OPERATORS`:
    ``A``, ``e^{hA/2}``, ``h/2 phi_1(hA/2)``, ``e^{hA}`` and the weights
    ``F1 = h (phi_1 - 3 phi_2 + 4 phi_3)``, ``F2 = h (phi_2 - 2 phi_3)``,
    ``F3 = h (4 phi_3 - phi_2)`` at ``hA``, with ``phi_k(z) = sum_j z^j / (j + k)!``.

    One matrix exponential of the (4n, 4n) block ``[[tA, tI, 0, 0], [0, 0, tI, 0],
    [0, 0, 0, tI], 0]`` at ``t = h/2`` has the first block row ``[e^{tA}, t phi_1, t^2 phi_2,
    t^3 phi_3](tA)`` (Higham, *Functions of Matrices*, Thm. 10.40, as :func:`zoh` uses Van Loan's
    two-block case); its square is the same at ``t = h``.
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    t = 0.5 * h
    block = np.zeros((4 * n, 4 * n))
    block[:n, :n] = t * A
    for k in range(3):
        block[k * n:(k + 1) * n, (k + 1) * n:(k + 2) * n] = t * np.eye(n)
    half = scipy.linalg.expm(block)
    full = half @ half
    p1, p2, p3 = (full[:n, k * n:(k + 1) * n] / h ** (k - 1) for k in (1, 2, 3))
    return np.array([A, half[:n, :n], half[:n, n:2 * n], full[:n, :n],
                     p1 - 3 * p2 + 4 * p3, p2 - 2 * p3, 4 * p3 - p2])


def modal_etdrk4_operators(mass: np.ndarray, stiffness: np.ndarray, damping: np.ndarray,
                           h: float) -> np.ndarray:
    """:func:`etdrk4_operators` of ``A = [[0, I], [-M^-1 K, -M^-1 D]]`` (the second-order system
    ``M q'' + D q' + K q``, state ``[q, q']``), mode by mode: ``O(m^3)`` instead of the
    ``(4 * 2m)``-square exponential (17-node four-bar, 60 states: 7 ms against 14 ms).

    With the symmetric-definite eigenproblem ``K v = lambda M v`` (SciPy's ``eigh``; ``V^T M V =
    I``) every mode is ``B = [[0, 1], [-lambda, -c]]``, ``c`` the diagonal of ``V^T D V`` (all of
    ``D`` for Rayleigh damping; otherwise its off-diagonal part is dropped from ``A``, which
    only splits the equations, module notes). The ``phi_k`` of
    all modes come from one vectorized scaling-and-squaring of the 2x2 first block row of
    ``exp([[tB, tI, 0, 0], [0, 0, tI, 0], [0, 0, 0, tI], 0])`` (Higham, Thm. 10.40): a
    degree-12 Taylor series at ``t / 2^s`` (norm <= 1/4), then ``exp(Z(2t)) = exp(Z(t))^2``,
    i.e. ``E <- E^2``, ``P1 <- E P1 + P1``, ``P2 <- E P2 + t P1 + P2``,
    ``P3 <- E P3 + t^2/2 P1 + t P2 + P3``.
    """
    lam, V = scipy.linalg.eigh(stiffness, mass)
    W = V.T @ mass                                  # V^-1
    c = np.einsum("ai,ab,bi->i", V, damping, V)
    m = lam.size
    B = np.zeros((m, 2, 2))
    B[:, 0, 1] = 1.0
    B[:, 1, 0] = -lam
    B[:, 1, 1] = -c
    t = 0.5 * h
    norm = t * max(float(np.max(np.abs(lam), initial=0.0)),
                   1.0 + float(np.max(np.abs(c), initial=0.0)))
    s = math.ceil(math.log2(norm / 0.25)) if norm > 0.25 else 0
    t /= 2.0 ** s
    X = t * B
    P = np.zeros((4, m, 2, 2))                     # E, P1, P2, P3 at t, every mode
    power = np.broadcast_to(np.eye(2), (m, 2, 2)).copy()
    for j in range(13):
        for k in range(4):
            P[k] += t ** k / math.factorial(j + k) * power
        power = X @ power
    halves = None
    for step in range(s + 1):
        if step == s:
            halves = P.copy()                      # t = h/2
        E, P1, P2, P3 = P
        P = np.array([E @ E, E @ P1 + P1, E @ P2 + t * P1 + P2,
                      E @ P3 + 0.5 * t * t * P1 + t * P2 + P3])
        t *= 2.0                                   # after the last pass: t = h
    p1, p2, p3 = P[1], P[2] / h, P[3] / (h * h)    # h phi_k(hB)
    modal = [B, halves[0], halves[1], P[0], p1 - 3 * p2 + 4 * p3, p2 - 2 * p3, 4 * p3 - p2]
    ops = np.empty((7, 2 * m, 2 * m))
    for k, blocks in enumerate(modal):
        for a in range(2):
            for b in range(2):
                ops[k, a * m:(a + 1) * m, b * m:(b + 1) * m] = (V * blocks[:, a, b]) @ W
    return ops


def etdrk4_step(f, x: np.ndarray, ops: np.ndarray) -> np.ndarray:
    """One ETDRK4 step (Cox and Matthews 2002, eqs. 26-29) of ``x_dot = f(x)`` with the splitting
    ``f(x) = A x + g(x)`` of ``ops`` (:func:`etdrk4_operators`): four evaluations of ``f``."""
    A, E2, P1h, E, F1, F2, F3 = ops
    g = lambda z: f(z) - A @ z
    Nu = g(x)
    E2x = E2 @ x
    a = E2x + P1h @ Nu
    Na = g(a)
    b = E2x + P1h @ Na
    Nb = g(b)
    c = E2 @ a + P1h @ (2 * Nb - Nu)
    Nc = g(c)
    return E @ x + F1 @ Nu + 2 * F2 @ (Na + Nb) + F3 @ Nc



def scratch(n: int) -> np.ndarray:
    """The ``(9, n)`` scratch memory of :func:`etdrk4` on an ``n``-state plant."""
    return np.zeros((9, n))


@kernel(inline="always")
def table_index(angle, points):
    """Index of the angle ``2 pi j / points`` nearest ``angle`` [rad] (periodically)."""
    position = (angle % (2 * math.pi)) / (2 * math.pi) * points
    j = int(math.floor(position + 0.5))
    return j % points


@kernel(no_cpython_wrapper=True, inline="always")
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
    ``etdrk4_kernel``, as :func:`~flexmech.integrators.dopri5.dopri5` says)."""
    return etdrk4_kernel(rhs, x, t, steps, h, u, plant, ops, scratch, stats)


@kernel(no_cpython_wrapper=True, inline="always")
def etdrk4_kernel(rhs, x, t, steps, h, u, plant, ops, scratch, stats):
    """``steps`` ETDRK4 steps of size ``h`` (the step ``ops`` was made for,
    :func:`etdrk4_operators`) from time ``t``, in place on ``x``. ``rhs`` as for
    :func:`~flexmech.integrators.dopri5.dopri5` (the four-bar's ``None`` and ``SpinUpDrive``:
    :mod:`flexmech.mechanisms.fourbar.terms`); the stages are taken at ``t``, ``t + h/2``,
    ``t + h``.
    ``stats[0]`` counts RHS evaluations and ``stats[1]`` steps. Returns a status: 0, the RHS'
    own, or ``NOT_FINITE``.

    Inlined into its callers at Numba IR level, with :func:`_remainder`: as kernels of their own
    each was one more library holding the whole right-hand side (Numba emits a callee's code
    again in every library above it; 1.5-2 CPU-s each of the four-bar's cold closed loop)."""
    x, plant, ops, scratch, stats = borrowed((x, plant, ops, scratch, stats))
    A, E2, P1h, E, F1, F2, F3 = ops[0], ops[1], ops[2], ops[3], ops[4], ops[5], ops[6]
    Nu, Na, Nb, Nc = scratch[0], scratch[1], scratch[2], scratch[3]
    a, b, c, tmp, fx = scratch[4], scratch[5], scratch[6], scratch[7], scratch[8]
    n = x.size
    for k in range(steps):
        t0 = t + k * h
        # The four stages share one call of the right-hand side (as _rk4 in the NOC-LQG
        # step does): inlined, each call site is copied and typed again. Stage s evaluates
        # g at (x, a, b, c)[s], into (Nu, Na, Nb, Nc)[s].
        for s in range(4):
            if s == 1:
                _matvec_add(E2, x, a, 1.0, False)      # e^{hA/2} x, used twice
                for i in range(n):
                    b[i] = a[i]
                _matvec_add(P1h, Nu, a, 1.0, True)
            elif s == 2:
                _matvec_add(P1h, Na, b, 1.0, True)
            elif s == 3:
                _matvec_add(E2, a, c, 1.0, False)
                for i in range(n):
                    tmp[i] = 2.0 * Nb[i] - Nu[i]
                _matvec_add(P1h, tmp, c, 1.0, True)
            ts = t0 if s == 0 else (t0 + h if s == 3 else t0 + 0.5 * h)
            z = x if s == 0 else scratch[3 + s]
            status = _remainder(rhs, ts, z, u, plant, A, scratch[s], fx)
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


@kernel(no_cpython_wrapper=True, inline="always")
def advance(table, rhs, x, t, t1, u, angle, plant, rtol, atol, h, h_etd, work, etd_scratch,
            stats):
    """Integrate ``x`` in place from ``t`` to ``t1`` (``rhs``, ``u``, ``plant`` as for
    :func:`~flexmech.integrators.dopri5.dopri5`); returns ``(status, h)``.

    One of ``table`` and ``work`` is None. ``work`` (8, n) given: the adaptive DOPRI5 at
    ``rtol``/``atol`` from the step ``h`` (``h`` returns its last accepted step), in that
    scratch. ``table`` given: ETDRK4 steps of ``h_etd`` (``t1 - t`` a whole number of them)
    with the operators of the table angle nearest ``angle`` [rad], in ``etd_scratch``.

    Which one runs is decided when the caller is typed, so that a DOPRI5 run never compiles
    ETDRK4 and the reverse (B6, 36.9 -> 27.5 s of cold compilation for the NOC-LQG command):
    each integrator is guarded by ``is not None`` on its own array, and Numba drops a branch on
    ``is None`` of an argument whose type is None before typing it. For that the caller must
    hand its own arguments on (not a variable it assigned): the test then reads the
    caller's argument types. Inlined, this needs no library of its own, as the overload that
    chose before did (3.9 CPU-s of the cold NOC-LQG command, ``bench/README.md``)."""
    if table is not None:
        steps = int(round((t1 - t) / h_etd))
        ops = table[table_index(angle, table.shape[0])]
        return etdrk4_kernel(rhs, x, t, steps, h_etd, u, plant, ops, etd_scratch, stats), h
    if work is not None:
        return dopri5_kernel(rhs, x, t, t1, u, plant, rtol, atol, h, work, stats)
    return NO_INTEGRATOR, h
