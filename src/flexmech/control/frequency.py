"""Frequency-domain analysis of a state-feedback loop (Secs. 5.3, 5.5, 5.6).

With the loop broken at the plant input, the virtual plant is the loop transfer
``L(s) = k^T (sI - A)^-1 b`` (eq. 5.12); the sensitivity ``S = 1/(1 + L)`` (eq. 5.18) and its
complement ``T = L/(1 + L)`` (eq. 5.17) satisfy ``S + T = 1``. The closed-loop transfer from a
constant command, normalized to unit DC gain, ``H(s) = H_k(s) H_k(0)^-1`` (eqs. 5.30-5.32), is
what the thesis' Nyquist plots (Figs. 5.7-5.8) show.

All responses are evaluated from an eigendecomposition of A (one O(n^3) factorization, then
O(n) per frequency) when A is diagonalizable and well-conditioned, else by a solve per frequency.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def transfer_response(A: np.ndarray, B: np.ndarray, C: np.ndarray, omega: np.ndarray
                      ) -> np.ndarray:
    """``C (j omega I - A)^-1 B`` for SISO (b, c vectors), shape (len(omega),), complex."""
    A = np.asarray(A, dtype=float)
    b = np.asarray(B, dtype=float).reshape(-1)
    c = np.asarray(C, dtype=float).reshape(-1)
    s = 1j * np.asarray(omega, dtype=float)
    eigval, V = np.linalg.eig(A)
    if np.linalg.cond(V) < 1e8:
        left = c @ V
        right = np.linalg.solve(V, b)
        return (left * right) @ (1.0 / (s[None, :] - eigval[:, None]))
    n = A.shape[0]
    return np.array([c @ np.linalg.solve(si * np.eye(n) - A, b) for si in s])


@dataclass(frozen=True)
class LoopResponse:
    """Frequency responses of a state-feedback loop at ``omega`` [rad/s]."""

    omega: np.ndarray
    loop: np.ndarray          # L(j omega) = k^T (j omega I - A)^-1 b
    sensitivity: np.ndarray   # S(j omega), eq. (5.18)
    complementary: np.ndarray  # T(j omega), eq. (5.17)


def loop_response(A: np.ndarray, b: np.ndarray, k: np.ndarray, omega: np.ndarray) -> LoopResponse:
    """Loop transfer, sensitivity and complementary sensitivity (eqs. 5.12-5.18)."""
    loop = transfer_response(A, b, k, omega)
    S = 1.0 / (1.0 + loop)
    return LoopResponse(np.asarray(omega, dtype=float), loop, S, 1.0 - S)


def closed_loop_response(A: np.ndarray, b: np.ndarray, c: np.ndarray, k: np.ndarray,
                         omega: np.ndarray, *, normalize: bool = True) -> np.ndarray:
    """``H_k(j omega) = c^T (j omega I - A + b k^T)^-1 b`` (eq. 5.30), divided by ``H_k(0)``
    when ``normalize`` (eq. 5.32)."""
    b = np.asarray(b, dtype=float).reshape(-1)
    Acl = np.asarray(A, dtype=float) - np.outer(b, np.asarray(k, dtype=float).reshape(-1))
    H = transfer_response(Acl, b, c, omega)
    if normalize:
        H0 = np.asarray(c, dtype=float).reshape(-1) @ np.linalg.solve(-Acl, b)
        H = H / H0
    return H


def bands_where(omega: np.ndarray, mask: np.ndarray) -> list[tuple[float, float]]:
    """Contiguous frequency bands ``[(w_start, w_end), ...]`` where ``mask`` is true."""
    flags = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    edges = np.flatnonzero(np.diff(flags.astype(int)))
    starts, ends = edges[0::2], edges[1::2] - 1
    return [(float(omega[a]), float(omega[b])) for a, b in zip(starts, ends, strict=True)]
