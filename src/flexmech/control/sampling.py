"""Sampled-data models: zero-order hold, the discrete equivalent of a continuous cost, and the
Euler (delta) operator form (Sec. 6.3, eqs. 6.5-6.15 and 6.28-6.30).

Shift form (ZOH, eq. 6.5)::

    x(k+1) = A_q x(k) + B_q u(k),    A_q = e^{A T},  B_q = (int_0^T e^{A eta} d eta) B

Euler form, with the operator ``epsilon = (z - 1) / T`` (eq. 6.4)::

    epsilon x(k) = A_e x(k) + B_e u(k),   A_e = (A_q - 1) / T,  B_e = B_q / T   (eqs. 6.11-6.12)

``A_q - 1`` is never formed by subtraction: ``e^{A T} - 1 = A int_0^T e^{A eta} d eta`` exactly, so
``A_e = A E(T)`` and ``B_e = E(T) B`` with ``E(T) = (1/T) int_0^T e^{A eta} d eta = int_0^1
e^{A T s} ds``, the upper-right block of ``expm([[A T, 1], [0, 0]])``. ``E(T) -> 1`` as ``T -> 0``
and carries full relative precision, so ``A_e -> A`` and ``B_e -> B`` to rounding even at
``T = 1e-8 s``, where ``(e^{AT} - 1)/T`` would keep only about 8 of 16 digits.

Symbol table
------------
| Quantity                          | Symbol            | Code name          | Unit           |
|-----------------------------------|-------------------|--------------------|----------------|
| sampling interval                 | T                 | ``T``              | s              |
| shift-form matrices               | A_q, B_q          | ``A_q, B_q``       | -, (unit of B) s |
| Euler-form matrices               | A_e, B_e          | ``A_e, B_e``       | 1/s, unit of B |
| discrete cost weights (eq. 6.30)  | Q_11, q_12, c_q   | ``Q, N, R``        | (cost) s       |
| process noise covariance          | Q_q               | ``Q_q``            | -              |
| measurement noise covariance      | R_q               | ``R_q``            | -              |
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from flexmech.errors import DesignError, field_error


def _symmetric(matrix: np.ndarray) -> np.ndarray:
    return 0.5 * (matrix + matrix.T)


def check_sample_time(T: float) -> float:
    """Validate a sampling interval [s]: finite and > 0. Returns it as float."""
    try:
        value = float(T)
    except (TypeError, ValueError):
        raise DesignError(field_error("sample_time", "must be a number of seconds", T)) from None
    if not np.isfinite(value) or value <= 0:
        raise DesignError(field_error("sample_time", "must be a finite positive number of seconds",
                                      T, "e.g. 1e-3"))
    return value


def _plant(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    A = np.asarray(A, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise DesignError(field_error("A", "must be a square matrix", np.shape(A)))
    B = np.asarray(B, dtype=float)
    if B.ndim == 1:
        B = B.reshape(-1, 1)
    if B.shape[0] != A.shape[0]:
        raise DesignError(field_error("B", f"must have {A.shape[0]} rows like A", B.shape))
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
        raise DesignError("`A` and `B` must be finite (got non-finite entries)")
    return A, B


@dataclass(frozen=True)
class SampledPlant:
    """A plant ``x' = A x + B u`` held by a ZOH with interval ``T``, in shift and Euler form.

    Attributes
    ----------
    T : float
        Sampling interval [s].
    A_q : (n, n) ndarray
        ``e^{A T}`` (eq. 6.5).
    B_q : (n, m) ndarray
        ``int_0^T e^{A eta} d eta B`` (eq. 6.5).
    A_e : (n, n) ndarray
        ``(A_q - 1)/T`` computed as ``A E(T)`` (eq. 6.11).
    B_e : (n, m) ndarray
        ``B_q / T`` computed as ``E(T) B`` (eq. 6.12).
    """

    T: float
    A_q: np.ndarray
    B_q: np.ndarray
    A_e: np.ndarray
    B_e: np.ndarray


def as_matrix(value: np.ndarray | float, name: str, shape: tuple[int, int]) -> np.ndarray:
    """``value`` as a finite ``shape`` matrix; a scalar stands for that multiple of the identity."""
    array = np.atleast_2d(np.asarray(value, dtype=float))
    if array.shape == (1, 1) and shape != (1, 1):
        array = array[0, 0] * np.eye(shape[0])
    if array.shape != shape:
        raise DesignError(f"`{name}` must have shape {shape} (got {array.shape})")
    if not np.all(np.isfinite(array)):
        raise DesignError(f"`{name}` must be finite (got non-finite entries)")
    return array


def zoh(A: np.ndarray, B: np.ndarray, T: float) -> SampledPlant:
    """Zero-order-hold discretization in shift and Euler form (eqs. 6.5, 6.11-6.12).

    One matrix exponential of the (2n, 2n) block ``[[A T, 1], [0, 0]]`` gives ``e^{AT}`` and
    ``E(T) = (1/T) int_0^T e^{A eta} d eta`` (Van Loan 1978, Thm. 1); then ``A_e = A E``,
    ``B_e = E B``, ``B_q = T B_e``. ``A_q = e^{AT}`` is taken from the same exponential.

    Parameters
    ----------
    A : (n, n) array_like
    B : (n, m) or (n,) array_like
    T : float
        Sampling interval [s], > 0.
    """
    A, B = _plant(A, B)
    T = check_sample_time(T)
    n = A.shape[0]
    block = np.zeros((2 * n, 2 * n))
    block[:n, :n] = A * T
    block[:n, n:] = np.eye(n)
    F = scipy.linalg.expm(block)
    A_q, E = F[:n, :n], F[:n, n:]
    A_e = A @ E
    B_e = E @ B
    return SampledPlant(T=T, A_q=A_q, B_q=T * B_e, A_e=A_e, B_e=B_e)


@dataclass(frozen=True)
class DiscreteCost:
    """Discrete equivalent of ``int_0^T (x^T Q_c x + u^T R_c u) dt`` over one ZOH interval.

    ``sum_k [x; u]^T [[Q, N], [N^T, R]] [x; u]`` equals the continuous cost exactly for
    piecewise-constant ``u`` (eqs. 6.29-6.30). ``Q`` (n, n), ``N`` (n, m), ``R`` (m, m), all
    carrying a factor of ``T`` (they are the shift-form weights ``Q_11, q_12, c_q``).
    """

    T: float
    Q: np.ndarray
    N: np.ndarray
    R: np.ndarray

    @property
    def joint(self) -> np.ndarray:
        """The (n+m, n+m) weight ``[[Q, N], [N^T, R]]`` of eq. (6.29)."""
        return np.block([[self.Q, self.N], [self.N.T, self.R]])


def discrete_cost(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray | float,
                  T: float) -> DiscreteCost:
    """Van Loan's method for the discrete equivalent of a continuous quadratic cost (eq. 6.30).

    With ``F = [[A, B], [0, 0]]`` (state and held input) and ``W = blockdiag(Q_c, R_c)``,
    eq. (6.30) is ``int_0^T e^{F^T tau} W e^{F tau} d tau``; Van Loan (1978, Thm. 1) gives it as
    ``G_22^T G_12`` from ``expm([[-F^T, W], [0, F]] T) = [[G_11, G_12], [0, G_22]]``.
    The result is symmetrized before any Riccati solver sees it. The printed integrand of
    eq. (6.30) writes ``A_q, b_q`` for the transition ``e^{A tau}, int_0^tau e^{A s} ds b`` at
    the running time ``tau`` (not at T); that is what is integrated here.

    Parameters
    ----------
    A : (n, n), B : (n, m), Q : (n, n) PSD state weight, R : (m, m) PD or scalar input weight,
    T : float, sampling interval [s].
    """
    A, B = _plant(A, B)
    T = check_sample_time(T)
    n, m = B.shape
    Q = as_matrix(Q, "Q", (n, n))
    R = as_matrix(R, "R", (m, m))
    size = n + m
    F = np.zeros((size, size))
    F[:n, :n], F[:n, n:] = A, B
    W = scipy.linalg.block_diag(_symmetric(Q), _symmetric(R))
    block = np.zeros((2 * size, 2 * size))
    block[:size, :size] = -F.T
    block[:size, size:] = W
    block[size:, size:] = F
    G = scipy.linalg.expm(block * T)
    joint = _symmetric(G[size:, size:].T @ G[:size, size:])
    return DiscreteCost(T=T, Q=joint[:n, :n], N=joint[:n, n:], R=joint[n:, n:])


def process_noise_covariance(A: np.ndarray, G: np.ndarray | None, W: np.ndarray,
                             T: float) -> np.ndarray:
    """``Q_q = int_0^T e^{A tau} G W G^T e^{A^T tau} d tau`` (Van Loan 1978, Thm. 1).

    The covariance of the sampled process noise for ``x' = A x + G w`` with white ``w`` of
    intensity ``W`` (eq. 6.6); ``expm([[-A, G W G^T], [0, A^T]] T) = [[., F_12], [0, F_22]]`` and
    ``Q_q = F_22^T F_12``. ``G`` defaults to the identity. Returned symmetrized, shape (n, n).
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    G = np.eye(n) if G is None else np.asarray(G, dtype=float).reshape(n, -1)
    W = as_matrix(W, "W", (G.shape[1], G.shape[1]))
    T = check_sample_time(T)
    block = np.zeros((2 * n, 2 * n))
    block[:n, :n] = -A
    block[:n, n:] = G @ _symmetric(W) @ G.T
    block[n:, n:] = A.T
    F = scipy.linalg.expm(block * T)
    return _symmetric(F[n:, n:].T @ F[:n, n:])


def measurement_noise_covariance(V: np.ndarray | float, T: float) -> np.ndarray:
    """``R_q = V / T``: covariance of a sample of continuous white noise of intensity V
    averaged over the interval (the MATLAB ``kalmd`` convention), so ``R_e = T R_q = V``
    (eq. 6.15) and ``R_e -> R`` (eq. 6.20) holds with equality."""
    T = check_sample_time(T)
    return np.atleast_2d(np.asarray(V, dtype=float)) / T


def euler_noise(Q_q: np.ndarray, R_q: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Euler-form covariances ``Q_e = Q_q / T``, ``R_e = T R_q`` (eqs. 6.14-6.15)."""
    T = check_sample_time(T)
    return np.asarray(Q_q, dtype=float) / T, T * np.asarray(R_q, dtype=float)
