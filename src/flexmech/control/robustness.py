"""Robustness bounds of LQ state feedback against nonlinear perturbations.

Theorem 5.1 (Patel, Toda and Sridhar 1977; proof in Appendix A): with ``V = x^T S x`` and the
closed loop ``x' = A_c x + g(x)``, ``V' = -x^T D x + 2 g^T S x`` where ``A_c^T S + S A_c = -D``,
``D = Q + S B R^-1 B^T S`` (eqs. A.5-A.6). ``V' < 0`` whenever
``||g|| / ||x|| < zeta = sigma_min(D) / (2 sigma_max(S))`` (eq. 5.26).

Note on eq. (5.26): the printed middle expression ``1 / (2 ||D||_s ||S||_s)`` is a typo; the
Lyapunov argument (A.9)-(A.14) gives ``sigma_min(D) / (2 sigma_max(S))``, the right-hand form of
the same equation, and that is what is implemented (checked against a direct numerical
minimization in tests/control/test_robustness.py).
"""

from __future__ import annotations

import numpy as np

from flexmech.control.lq import LQResult


def lyapunov_bound(S: np.ndarray, D: np.ndarray) -> float:
    """``sigma_min(D) / (2 sigma_max(S))`` for symmetric S > 0 and D > 0."""
    s_max = np.linalg.svd(S, compute_uv=False)[0]
    d_min = np.linalg.svd(D, compute_uv=False)[-1]
    return float(d_min / (2.0 * s_max))


def continuous_zeta(design: LQResult, B: np.ndarray) -> float:
    """zeta of Theorem 5.1 for a continuous LQ design (eq. 5.26)."""
    S, R = design.S, design.R
    B = np.asarray(B, dtype=float).reshape(S.shape[0], -1)
    D = design.Q + S @ B @ np.linalg.solve(R, B.T @ S)
    return lyapunov_bound(S, 0.5 * (D + D.T))
