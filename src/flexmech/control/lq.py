"""Continuous-time LQ regulator, Kalman filter and LQG compensator (Secs. 5.2-5.5).

The regulator minimizes ``J = int (x^T Q x + u^T R u) dt`` (eq. 5.9) with ``u = v - K x``
(eq. 5.8); ``K = R^-1 B^T S`` where ``S`` solves the algebraic Riccati equation (5.25). The
Riccati equations are solved by SciPy; controllability/detectability are checked first so that a
design that cannot exist fails with a message instead of a solver traceback.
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


def uncontrollable_modes(A: np.ndarray, B: np.ndarray, *, stable_ok: bool = True,
                         tol: float = 1e-10) -> np.ndarray:
    """Eigenvalues of A that the input cannot reach (PBH eigenvector test).

    For each eigenvalue the left null space ``W`` of ``A - lambda I`` (its left eigenvectors) is
    taken from an SVD; the mode is unreachable when ``W^H B / ||B||`` loses rank (smallest
    singular value below ``tol``). Testing the unit eigenvectors rather than the rank of
    ``[A - lambda I, B]`` keeps the test independent of the scale of A: the hub-beam's 900 rad/s
    mode is reached through a coupling of 1e-6 relative, which a rank tolerance relative to
    ``||A|| ~ 1e6`` would call zero. With ``stable_ok`` modes with Re(lambda) < 0 are skipped
    (stabilizability).
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    B_unit = B / max(np.linalg.norm(B, 2), np.finfo(float).tiny)
    scale = max(np.linalg.norm(A, 2), np.finfo(float).tiny)
    bad: list[complex] = []
    for lam in np.linalg.eigvals(A):
        if stable_ok and lam.real < -1e-9 * max(1.0, abs(lam)):
            continue
        if any(abs(lam - other) <= 1e-9 * scale for other in bad):
            continue
        U, s, _ = np.linalg.svd(A - lam * np.eye(n))
        multiplicity = max(1, int(np.sum(s <= 1e-9 * scale)))
        W = U[:, n - multiplicity:]
        reach = np.linalg.svd(W.conj().T @ B_unit, compute_uv=False)
        if reach.size < multiplicity or reach.min() <= tol:
            bad.append(lam)
    return np.array(bad)


def lqr(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray | float, *,
        N: np.ndarray | None = None) -> LQResult:
    """Continuous LQ regulator (eqs. 5.24-5.25), optional cross weight ``2 x^T N u``.

    Parameters
    ----------
    A : (n, n), B : (n, m), Q : (n, n) PSD, R : (m, m) PD or scalar, N : (n, m), optional.

    Raises
    ------
    DesignError
        If (A, B) is not stabilizable, Q is not PSD, R not PD, or the Riccati solver fails.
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
    bad = uncontrollable_modes(A, B)
    if bad.size:
        raise DesignError(f"the plant is not stabilizable: modes {np.round(bad, 6).tolist()} "
                          "cannot be moved by the input; change the model or the actuator")
    try:
        S = scipy.linalg.solve_continuous_are(A, B, Q, R, s=N)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignError(f"the LQ Riccati equation has no stabilizing solution ({exc}); "
                          "check that (Q, A) is detectable") from None
    S = 0.5 * (S + S.T)
    NT = np.zeros((m, n)) if N is None else np.asarray(N, dtype=float).T
    K = np.linalg.solve(R, B.T @ S + NT)
    poles = np.linalg.eigvals(A - B @ K)
    if np.max(poles.real) >= 0:
        raise DesignError("the LQ design does not stabilize the plant (closed-loop pole with "
                          f"real part {np.max(poles.real):.3g}); check that (Q, A) is detectable")
    return LQResult(K=K, S=S, poles=poles, Q=Q, R=R)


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
    bad = uncontrollable_modes(A.T, C.T)
    if bad.size:
        raise DesignError(f"the plant is not detectable from the measurements: modes "
                          f"{np.round(bad, 6).tolist()} are invisible; add a sensor")
    try:
        P = scipy.linalg.solve_continuous_are(A.T, C.T, G @ W @ G.T, V)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignError(f"the Kalman Riccati equation has no stabilizing solution ({exc}); "
                          "check that the process noise reaches every unstable mode") from None
    P = 0.5 * (P + P.T)
    L = P @ C.T @ np.linalg.inv(V)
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
