"""Continuous-time LQ regulator, Kalman filter and LQG compensator (Secs. 5.2-5.5).

The regulator minimizes ``J = int (x^T Q x + u^T R u) dt`` (eq. 5.9) with ``u = v - K x``
(eq. 5.8); ``K = R^-1 B^T S`` where ``S`` solves the algebraic Riccati equation (5.25). The
Riccati equations are solved by SciPy, which also decides whether a design exists; when it
does not, a scale-free PBH test names the modes the input cannot move (or the sensors cannot see)
so that the failure reads as a message instead of a solver traceback.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from flexmech.control.sampling import as_matrix
from flexmech.errors import DesignError


@dataclass(frozen=True)
class LQResult:
    """An LQ design. ``K`` (m, n) gain, ``S`` (n, n) Riccati solution, ``poles`` of A - B K."""

    K: np.ndarray
    S: np.ndarray
    poles: np.ndarray
    Q: np.ndarray
    R: np.ndarray

    @property
    def gain(self) -> np.ndarray:
        """The gain as a flat vector for single-input designs (the thesis' ``k``)."""
        return self.K.ravel() if self.K.shape[0] == 1 else self.K


@dataclass(frozen=True)
class KalmanResult:
    """A steady-state Kalman-Bucy filter: ``L`` (n, p) gain, ``P`` error covariance."""

    L: np.ndarray
    P: np.ndarray
    poles: np.ndarray


def balanced_pair(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A diagonal similarity ``(D^-1 A D, D^-1 B E)`` that balances ``[[A, B], [0, 0]]``.

    Controllability, the eigenvalues and the PBH ranks are unchanged by a diagonal state and input
    scaling; the balanced matrix has rows and columns of comparable norm (Parlett and Reinsch
    1969, ``scipy.linalg.matrix_balance``; the scaling of MATLAB's ``ssbal`` / SLICOT TB01ID),
    so a rank tolerance on it no longer depends on the units of the states. For the hub-beam
    spline models the balancing brings ``||A||_2`` from 2e9 to 7e4 (33 nodes).
    """
    n, m = B.shape
    stacked = np.block([[A, B], [np.zeros((m, n + m))]])
    balanced, _ = scipy.linalg.matrix_balance(stacked, permute=False, separate=True)
    return balanced[:n, :n], balanced[:n, n:]


def uncontrollable_modes(A: np.ndarray, B: np.ndarray, *, stable_ok: bool = True
                         ) -> np.ndarray:
    """Eigenvalues of A that the input cannot reach (PBH eigenvector test, scale-free).

    The pair is first balanced (:func:`balanced_pair`), which changes no eigenvalue and no PBH
    rank. Eigenvalues are grouped into clusters of equal value (relative distance 1e-8, about
    sqrt(eps): the spread of a defective double eigenvalue such as the rigid-body mode after
    rounding); for each cluster the unit left eigenvectors ``W`` from ``scipy.linalg.eig`` are
    reduced to an orthonormal basis of their span, and the mode is unreachable when ``W^H B``
    has fewer singular values above the threshold than the basis has columns. A cluster of g
    independent eigenvectors needs g independent input directions, so two equal oscillators on
    one input are caught.

    Threshold: the rounding error of the computed ``W^H B`` itself. A computed unit
    eigenvector is off by about ``eps ||A_b|| / gap`` (gap: distance to the nearest other
    eigenvalue; Golub and Van Loan, Sec. 7.2.4), so ``W^H B`` is known to
    ``n eps ||A_b|| ||B_b|| / gap``; anything below that cannot be told from zero. No fixed
    tolerance works on these models: the 33-node hub beam's highest modes are seen from the
    tip angle through ``|w^H c| / ||c|| = 1.1e-10`` (alternating curvatures nearly cancel in
    the tip slope), 140 times their threshold of 7.7e-13, while an unreachable mode gives 0 to
    rounding. The rank of ``[A - lambda I, B]`` relative to ``||A||`` is no alternative: it is
    1e-11 for that beam's reachable modes before balancing.

    With ``stable_ok`` modes with Re(lambda) < 0 are skipped (stabilizability). This is a
    diagnosis: :func:`lqr` lets the Riccati solver decide whether a design exists and calls
    this only to name the modes when it does not.
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    B = np.asarray(B, dtype=float).reshape(n, -1)
    A_b, B_b = balanced_pair(A, B)
    B_norm = max(np.linalg.norm(B_b, 2), np.finfo(float).tiny)
    lam, left = scipy.linalg.eig(A_b, left=True, right=False)
    left = left / np.linalg.norm(left, axis=0)
    scale = max(np.linalg.norm(A_b, 2), np.finfo(float).tiny)
    seen = np.zeros(n, dtype=bool)
    bad: list[complex] = []
    for i in range(n):
        if seen[i]:
            continue
        near = np.abs(lam - lam[i]) <= 1e-8 * max(abs(lam[i]), 1e-8 * scale)
        cluster = np.flatnonzero(near & ~seen)
        seen[cluster] = True
        mean = complex(np.mean(lam[cluster]))
        if stable_ok and mean.real < -1e-9 * max(1.0, abs(mean)):
            continue
        others = np.abs(lam[~near] - mean)
        gap = others.min() if others.size else scale
        threshold = n * np.finfo(float).eps * scale / max(gap, np.finfo(float).tiny) * B_norm
        U, s, _ = np.linalg.svd(left[:, cluster], full_matrices=False)
        basis = U[:, s > 1e-8 * s[0]]
        reach = np.linalg.svd(basis.conj().T @ B_b, compute_uv=False)
        if np.sum(reach > threshold) < basis.shape[1]:
            bad.append(mean)
    return np.array(bad)


def _listed(modes: np.ndarray, at_most: int = 6) -> str:
    """Eigenvalues for a one-line message: the first ``at_most`` (by |lambda|) and the count."""
    ordered = np.round(modes[np.argsort(np.abs(modes), kind="stable")], 6)
    text = str([float(z.real) + 0.0 if z.imag == 0 else complex(z.real + 0.0, z.imag)
                for z in ordered[:at_most]])
    return text if modes.size <= at_most else f"{text[:-1]}, ...] ({modes.size} in all)"


def _stability_margin(A_closed: np.ndarray) -> float:
    """The rounding level of the real parts of eig(A_closed): ``100 n eps ||bal(A_closed)||_F``.

    LAPACK's eigensolver balances first and is backward stable on the balanced matrix, so the
    eigenvalues it returns are those of ``bal(A) + E`` with ``||E|| ~ n eps ||bal(A)||``
    (Golub and Van Loan, Secs. 7.5.7 and 7.5); the factor 100 leaves room for eigenvector
    conditioning. A closed-loop pole whose real part is not below ``-margin`` cannot be told
    from the imaginary axis (e.g. an unreachable undamped mode). The balanced norm matters: the
    33-node hub beam's Kalman filter has a pole at -2.3e-4 + 47442j, below ``n eps ||A||_F``
    (7e-3 unbalanced) but far above ``n eps ||bal(A)||_F`` (4e-9).
    """
    n = A_closed.shape[0]
    balanced = scipy.linalg.matrix_balance(A_closed, permute=False)[0]
    return 100.0 * n * np.finfo(float).eps * np.linalg.norm(balanced)


def lqr(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray | float, *,
        N: np.ndarray | None = None) -> LQResult:
    """Continuous LQ regulator (eqs. 5.24-5.25), optional cross weight ``2 x^T N u``.

    The Riccati solver decides whether a design exists: the ARE has a stabilizing solution iff
    (A, B) is stabilizable and (Q, A) has no unobservable mode on the imaginary axis (Kucera
    1972; Lancaster and Rodman 1995, *Algebraic Riccati Equations*). A solution is accepted
    when it is finite and every pole of ``A - B K`` lies left of the rounding level
    (:func:`_stability_margin`). Only
    when that fails is the PBH test run, to name the modes the input cannot move. A test up
    front with a rank tolerance would depend on the units of the states (it called every mode
    of the 21-node hub beam unreachable).

    Parameters
    ----------
    A : (n, n), B : (n, m), Q : (n, n) PSD, R : (m, m) PD or scalar, N : (n, m), optional.

    Raises
    ------
    DesignError
        If (A, B) is not stabilizable (the message lists the modes), Q is not PSD, R not PD, or
        the Riccati equation has no stabilizing solution.
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    B = np.asarray(B, dtype=float).reshape(n, -1)
    m = B.shape[1]
    Q = as_matrix(Q, "Q", (n, n))
    R = as_matrix(R, "R", (m, m))
    Q = 0.5 * (Q + Q.T)
    R = 0.5 * (R + R.T)
    if np.min(np.linalg.eigvalsh(Q)) < -1e-10 * max(1.0, np.abs(Q).max()):
        raise DesignError("`Q` must be positive semidefinite (it has a negative eigenvalue)")
    if np.min(np.linalg.eigvalsh(R)) <= 0:
        raise DesignError(f"`R` must be positive definite (smallest eigenvalue "
                          f"{np.min(np.linalg.eigvalsh(R)):.3g})")
    NT = np.zeros((m, n)) if N is None else np.asarray(N, dtype=float).T
    reason = ""
    try:
        S = scipy.linalg.solve_continuous_are(A, B, Q, R, s=N)
    except (np.linalg.LinAlgError, ValueError) as exc:
        S, reason = None, str(exc)
    if S is not None:
        S = 0.5 * (S + S.T)
        K = np.linalg.solve(R, B.T @ S + NT)
        if np.all(np.isfinite(K)):
            poles = np.linalg.eigvals(A - B @ K)
            if np.max(poles.real) < -_stability_margin(A - B @ K):
                return LQResult(K=K, S=S, poles=poles, Q=Q, R=R)
            reason = f"closed-loop pole with real part {np.max(poles.real):.3g}"
        else:
            reason = "non-finite solution"
    bad = uncontrollable_modes(A, B)
    if bad.size:
        raise DesignError(f"the plant is not stabilizable: modes {_listed(bad)} "
                          "cannot be moved by the input; change the model or the actuator")
    raise DesignError(f"the LQ Riccati equation has no stabilizing solution ({reason}); "
                      "check that (Q, A) is detectable (Q must weight every marginal mode)")


def kalman(A: np.ndarray, C: np.ndarray, W: np.ndarray, V: np.ndarray | float, *,
           G: np.ndarray | None = None) -> KalmanResult:
    """Steady-state Kalman-Bucy filter for ``x' = A x + G w``, ``y = C x + v``.

    ``W`` process-noise and ``V`` measurement-noise intensities; ``G`` defaults to the identity.
    The gain is ``L = P C^T V^-1`` with ``P`` from the dual Riccati equation.

    Raises
    ------
    DesignError
        If (A, C) is not detectable (the message lists the unobservable modes).
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    C = np.atleast_2d(np.asarray(C, dtype=float))
    p = C.shape[0]
    G = np.eye(n) if G is None else np.asarray(G, dtype=float).reshape(n, -1)
    W = as_matrix(W, "W", (G.shape[1], G.shape[1]))
    V = as_matrix(V, "V", (p, p))
    reason = ""
    try:
        P = scipy.linalg.solve_continuous_are(A.T, C.T, G @ W @ G.T, V)
    except (np.linalg.LinAlgError, ValueError) as exc:
        P, reason = None, str(exc)
    if P is not None:
        P = 0.5 * (P + P.T)
        L = P @ C.T @ np.linalg.inv(V)
        if np.all(np.isfinite(L)):
            poles = np.linalg.eigvals(A - L @ C)
            if np.max(poles.real) < -_stability_margin(A - L @ C):
                return KalmanResult(L=L, P=P, poles=poles)
            reason = f"estimator pole with real part {np.max(poles.real):.3g}"
        else:
            reason = "non-finite solution"
    # Same rule as lqr: the dual Riccati equation decides, the PBH test names the modes.
    bad = uncontrollable_modes(A.T, C.T)
    if bad.size:
        raise DesignError(f"the plant is not detectable from the measurements: modes "
                          f"{_listed(bad)} are invisible; add a sensor")
    raise DesignError(f"the Kalman Riccati equation has no stabilizing solution ({reason}); "
                      "check that the process noise reaches every marginal mode")
    return KalmanResult(L=L, P=P, poles=np.linalg.eigvals(A - L @ C))


@dataclass(frozen=True)
class LQGCompensator:
    """Observer-based compensator ``xhat' = A xhat + B u + L (y - C xhat)``, ``u = -K xhat``.

    ``state_space()`` returns (Ac, Bc, Cc, Dc) from y to u.
    """

    regulator: LQResult
    estimator: KalmanResult
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray

    def state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        K, L = self.regulator.K, self.estimator.L
        Ac = self.A - self.B @ K - L @ self.C
        return Ac, L, -K, np.zeros((K.shape[0], self.C.shape[0]))


def lqg(A, B, C, Q, R, W, V, *, G=None) -> LQGCompensator:
    """LQ regulator plus Kalman filter (separation principle, Fig. 5.1)."""
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    C = np.atleast_2d(np.asarray(C, dtype=float))
    return LQGCompensator(lqr(A, B, Q, R), kalman(A, C, W, V, G=G), A, B, C)


def tracking_gain(A: np.ndarray, B: np.ndarray, C: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Feedforward for a constant set point: ``r_d = H_k(0)^-1 y_d`` (eqs. 5.28-5.31).

    ``H_k(0) = C (-A + B K)^-1 B``; raises DesignError when it is singular (eq. 5.31 needs
    ``H_k(0) != 0``).
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    C = np.atleast_2d(np.asarray(C, dtype=float))
    H0 = C @ np.linalg.solve(-A + B @ np.atleast_2d(K), B)
    if np.linalg.matrix_rank(H0) < min(H0.shape):
        raise DesignError("the closed loop has zero DC gain from command to output "
                          "(H_k(0) singular, eq. 5.31): this output cannot track a set point")
    return np.linalg.pinv(H0)
