"""Robustness bounds of LQ state feedback against nonlinear perturbations.

Theorem 5.1 (Patel, Toda and Sridhar 1977; proof in Appendix A): with ``V = x^T S x`` and the
closed loop ``x' = A_c x + g(x)``, ``V' = -x^T D x + 2 g^T S x`` where ``A_c^T S + S A_c = -D``,
``D = Q + S B R^-1 B^T S`` (eqs. A.5-A.6). ``V' < 0`` whenever
``||g|| / ||x|| < zeta = sigma_min(D) / (2 sigma_max(S))`` (eq. 5.26).

Note on eq. (5.26): the printed middle expression ``1 / (2 ||D||_s ||S||_s)`` is a typo; the
Lyapunov argument (A.9)-(A.14) gives ``sigma_min(D) / (2 sigma_max(S))``, the right-hand form of
the same equation, and that is what is implemented. tests/control/test_robustness.py checks it
against the exact destabilizing gain of a scalar plant (where the bound is tight) and against
random perturbations below it; the printed middle form fails the scalar check by 50 times.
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


# ----------------------------------------------------------------------------------------------
# Theorems 6.1 (shift operator) and 6.2 (Euler operator), Sec. 6.4 and Appendices B-C.
#
# Derivation (V = x^T S x, S = S_q = S_e, r = ||g|| / ||x||):
#   shift, x(k+1) = Phi_q x + g:
#     Delta V = -x^T D_q x + 2 g^T S Phi_q x + g^T S g                                  (B.3)
#             <= (-d + 2 p r + s r^2) ||x||^2,  d = sigma_min(D_q), s = sigma_max(S),
#                                               p = ||S Phi_q||_2 <= s ||Phi_q||_2
#     so Delta V < 0 whenever  r < zeta_q = (-p + sqrt(p^2 + s d)) / s.
#   Euler, eps x = Phi_e x + g, eps V = (V(k+1) - V(k)) / T:
#     eps V = -x^T D_e x + 2 g^T S (1 + T Phi_e) x + T g^T S g                           (C.3)
#     so eps V < 0 whenever  r < zeta_e = (-p + sqrt(p^2 + T s d_e)) / (T s).
#
# Which kappa is right. The thesis bounds p by s, i.e. assumes ||Phi_q||_2 <= 1 ("the spectral
# norm equals the largest eigenvalue", Appendix B below B.7). With p = s the two results become
#     zeta_q = -1 + sqrt(1 + kappa_q),           kappa_q = sigma_min(D_q) / sigma_max(S_q)
#     zeta_e = (-1 + sqrt(1 + T kappa_e)) / T,   kappa_e = sigma_min(D_e) / sigma_max(S_e)
# i.e. kappa WITHOUT the factor 2: eq. (C.11) is right, eqs. (6.41), (6.52) and (B.11) (with
# 1/2) are wrong (and the middle expression "1 / (2 ||D|| ||S||)" of 6.41/6.52 is the same typo
# as in eq. 5.26). Dividing the quadratic s r^2 + 2 s r - d < 0 by s gives r^2 + 2 r - kappa < 0,
# whose positive root is -1 + sqrt(1 + kappa) with kappa = d / s. The factor also decides the
# limit (6.53)-(6.56): zeta_e -> kappa_e / 2 = sigma_min(D) / (2 sigma_max(S)) = zeta of
# Theorem 5.1 only with kappa = d / s; with the printed 1/2 the limit would be zeta / 2.
# Checked numerically in tests/control/test_digital_robustness.py (zeta_e(1e-6) / zeta = 1 to
# < 1e-3 with kappa = d/s for the Table 5.1 model). Two further typos in Appendix C / eq. 6.50:
# the Lyapunov equation reads Phi_e^T S_e + S_e Phi_e + T Phi_e^T S_e Phi_e = -D_e (printed
# "S_e Phi_e^T"), and the last term of (C.2) is T (eps x)^T S_e (eps x) (S_e missing).
#
# The thesis' reason for p <= s ("||Phi_q||_s < 1 because the eigenvalues of Phi_q lie in the
# unit disc", below B.7) is false: a Schur-stable matrix can have spectral norm > 1 (the Table 5.1
# design at T = 1e-3 s has ||Phi_q||_2 > 1, see the tests). The conclusion p <= s still holds:
# D_q >= 0 means Phi_q^T S Phi_q <= S, i.e. ||S^1/2 Phi_q S^-1/2||_2 <= 1, hence
# ||S Phi_q|| = ||S^1/2 (S^1/2 Phi_q S^-1/2) S^1/2|| <= ||S||. So the thesis-form bound is a
# valid sufficient condition; form="tight" keeps p = ||S Phi_q||_2 and is never smaller. As
# T -> 0, Phi_q -> 1 and the two coincide. Both are checked against a brute-force worst case of
# Delta V in tests/control/test_digital_robustness.py.
#
# How zeta_q, zeta_e and zeta relate. S_e = S_q and D_e = D_q / T exactly (the Euler Riccati and
# Lyapunov equations are the shift ones divided by T, see control/digital.py), and a perturbation
# g_e of the Euler form is g_q / T in the shift form. Hence, in both forms,
#     zeta_e(T) = zeta_q(T) / T                 (the same statement about the same closed loop)
#     zeta_e(T) -> zeta  (Theorem 5.1),  zeta_q(T) = T zeta_e(T) -> 0  as T -> 0.
# zeta_q falls with the sampling rate only because the shift form measures the per-step
# perturbation, which shrinks with T; zeta_e measures the rate of perturbation like zeta.
# ----------------------------------------------------------------------------------------------
ZETA_FORMS = ("thesis", "tight")


def _discrete_bound_terms(design) -> tuple[float, float, float, float]:
    """``(s, d_q, p, T)`` of a flexmech.control.digital.DigitalLQResult (either operator)."""
    T = float(design.T)
    S = 0.5 * (design.S + design.S.T)
    D_q = design.D if design.operator == "shift" else T * design.D
    s = float(np.linalg.svd(S, compute_uv=False)[0])
    d = float(np.linalg.svd(0.5 * (D_q + D_q.T), compute_uv=False)[-1])
    p = float(np.linalg.svd(S @ design.Phi_q, compute_uv=False)[0])
    return s, d, p, T


def _check_form(form: str) -> None:
    if form not in ZETA_FORMS:
        from flexmech.errors import DesignError, field_error

        raise DesignError(field_error("form", f"must be one of {ZETA_FORMS}", form))


def shift_zeta(design, *, form: str = "thesis") -> float:
    """zeta_q of Theorem 6.1 (eq. 6.40, kappa corrected to sigma_min(D_q) / sigma_max(S_q)).

    ``form="thesis"``: ``-1 + sqrt(1 + kappa)`` (the cross term bounded by ``sigma_max(S_q)``);
    ``form="tight"``: ``(-p + sqrt(p^2 + s d)) / s`` with ``p = ||S_q Phi_q||_2 <= s``.
    Evaluated in the cancellation-free form ``d / (p + sqrt(p^2 + s d))``.
    """
    _check_form(form)
    s, d, p, _ = _discrete_bound_terms(design)
    p = s if form == "thesis" else p
    return float(d / (p + np.sqrt(p * p + s * d)))


def euler_zeta(design, *, form: str = "thesis") -> float:
    """zeta_e of Theorem 6.2 (eq. 6.51, kappa corrected to sigma_min(D_e) / sigma_max(S_e)).

    ``form="thesis"``: ``(-1 + sqrt(1 + T kappa)) / T``; ``form="tight"``:
    ``(-p + sqrt(p^2 + T s d_e)) / (T s)`` with ``p = ||S (1 + T Phi_e)||_2``. Equals
    ``shift_zeta(design, form=form) / T``; tends to zeta of Theorem 5.1 as ``T -> 0``.
    """
    _check_form(form)
    s, d, p, T = _discrete_bound_terms(design)
    d_e = d / T
    p = s if form == "thesis" else p
    return float(d_e / (p + np.sqrt(p * p + T * s * d_e)))
