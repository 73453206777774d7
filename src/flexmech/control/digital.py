"""Digital LQ regulators and Kalman filters in shift and Euler (delta) form (Secs. 6.3-6.4).

Regulator (eqs. 6.25-6.49). A continuous cost ``int (x^T Q_c x + u^T R_c u) dt`` (eq. 6.28) is
replaced by its exact discrete equivalent for a ZOH input (eqs. 6.29-6.30,
:func:`flexmech.control.sampling.discrete_cost`), which has a state-input cross term ``N``.
The cross term is removed with the fictitious input ``u_f = u + sigma x``, ``sigma = R^-1 N^T``
(eq. 6.31, Bryson and Ho 1969, Sec. 5.2)::

    x^T Q x + 2 x^T N u + u^T R u = x^T Psi x + u_f^T R u_f,   Psi = Q - N R^-1 N^T (eq. 6.33)

Correction to the thesis (eqs. 6.35-6.36 and 6.48-6.49). Substituting ``u = u_f - sigma x``
into the plant gives ``x(k+1) = (A_q - B_q sigma) x + B_q u_f``: the Riccati equation and the
fictitious gain must use ``A_q - B_q sigma`` (Euler: ``A_e - B_e sigma``), not ``A_q`` as
printed. With the printed ``A_q`` the gain is not the minimizer of eq. (6.29); the corrected
route agrees with SciPy's DARE solved with the cross term directly to ~1e-12, the printed one
does not (tests/control/test_digital.py::test_fictitious_input_matches_cross_term_dare and
::test_printed_fictitious_riccati_is_not_the_optimum). Eq. (6.49)'s last term, printed
``(.)^-1 k_e k_e^T``, is ``(1 + T A)^T S b (c + T b^T S b)^-1 b^T S (1 + T A)``.

Shift and Euler forms describe the same closed loop. Multiplying the Euler Riccati equation by T
and using ``A_q = 1 + T A_e``, ``B_q = T B_e``, ``Psi_q = T Psi_e``, ``c_q = T c_e`` gives the
shift DARE term by term, so ``S_e = S_q`` and ``k_e = k_q`` exactly; only the closed-loop matrix
is expressed differently, ``Phi_q = 1 + T Phi_e`` (checked in tests; Middleton and Goodwin
1990). The Euler form is therefore solved through SciPy's shift DARE and checked
against the Euler residual of eq. (6.49), then refined by Hewer's (Newton) iteration in Euler
variables with the Euler Lyapunov equation (6.50) turned into a continuous one by the Cayley
map; for very small T, where the DARE fails, the iteration alone carries the solution without
forming ``A_q - 1`` or ``S - Phi_q^T S Phi_q`` (which cancel catastrophically as T -> 0).

Kalman filter (eqs. 6.5-6.16): shift form ``H_q = A_q S_q C^T (R_q + C S_q C^T)^-1`` with the
DARE (6.9); Euler form with ``Q_e = Q_q/T``, ``R_e = T R_q`` and ``H_e = H_q / T`` (eq. 6.16),
which tends to ``H = S C^T R^-1`` (eqs. 6.17-6.18).

Sampling. For a controllable continuous plant, the sampled pair (A_q, B_q) loses
controllability exactly when two distinct eigenvalues satisfy ``e^{lambda_i T} = e^{lambda_j T}``
(Kalman, Ho and Narendra 1963): for a resonance ``+-j w`` this happens at ``T = k pi / w`` (the
mode aliased onto itself), at ``T = 2 k pi / w`` (onto the rigid-body mode) and at
``T = 2 k pi / (w_i +- w_j)`` (onto another resonance). All of these lie at ``T >= pi / w``,
i.e. where the sampling rate is slower than twice that resonance (Sec. 6.4.3, Franklin, Powell and
Workman 1990, Sec. 6.3). Designs at such T raise :class:`DesignError`; designs slower than twice
a resonance warn with :class:`SamplingWarning`.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from flexmech.control.lq import balanced_pair
from flexmech.control.sampling import (
    DiscreteCost,
    SampledPlant,
    _plant,
    _symmetric,
    as_matrix,
    check_sample_time,
    discrete_cost,
    euler_noise,
    measurement_noise_covariance,
    process_noise_covariance,
    zoh,
)
from flexmech.errors import DesignError, FlexmechWarning, field_error

OPERATORS = ("shift", "euler")


class SamplingWarning(FlexmechWarning):
    """The sampling interval is slower than twice an open-loop resonance (Sec. 6.4.3)."""


# ----------------------------------------------------------------------------- sampling checks
@dataclass(frozen=True)
class Alias:
    """Two eigenvalues of A that the sampler maps onto (nearly) the same point of the z-plane.

    ``mode`` and ``onto`` are the resonances [rad/s] (0 for a rigid-body / real mode); ``cycles``
    is the number k of full turns ``(lambda_i - lambda_j) T = 2 pi j k``; ``distance`` is
    ``|e^{lambda_i T} - e^{lambda_j T}|``.
    """

    mode: float
    onto: float
    cycles: int
    distance: float

    def describe(self) -> str:
        if self.mode == self.onto:
            what = f"the resonance {self.mode:.6g} rad/s ({self.mode / (2 * np.pi):.4g} Hz) " \
                   "is aliased onto its own mirror image (T = k pi / w)"
        elif self.onto == 0:
            what = f"the resonance {self.mode:.6g} rad/s ({self.mode / (2 * np.pi):.4g} Hz) " \
                   "is aliased onto the rigid-body / zero-frequency mode"
        else:
            what = f"the resonance {self.mode:.6g} rad/s ({self.mode / (2 * np.pi):.4g} Hz) " \
                   f"is aliased onto the resonance {self.onto:.6g} rad/s " \
                   f"({self.onto / (2 * np.pi):.4g} Hz)"
        return what


def resonances(A: np.ndarray) -> np.ndarray:
    """Open-loop resonances: the distinct positive imaginary parts of eig(A) [rad/s], ascending."""
    lam = np.linalg.eigvals(np.asarray(A, dtype=float))
    w = np.sort(lam.imag[lam.imag > 1e-9 * max(1.0, np.abs(lam).max())])
    if w.size == 0:
        return w
    keep = np.concatenate([[True], np.diff(w) > 1e-9 * w[1:]])
    return w[keep]


def nyquist_sample_time(A: np.ndarray) -> float:
    """``pi / w_max``: the slowest T that still samples faster than twice every resonance [s].

    ``inf`` for a plant with no resonance.
    """
    w = resonances(A)
    return float(np.pi / w[-1]) if w.size else float("inf")


def aliases(A: np.ndarray, T: float, *, tol: float = 1e-6) -> list[Alias]:
    """Pairs of distinct eigenvalues of A that sampling at T maps onto the same z (Kalman, Ho
    and Narendra 1963): ``|(lambda_i - lambda_j) T - 2 pi j k| <= tol`` for an integer k != 0.

    The distance is measured between ``log z_i`` and ``log z_j`` modulo ``2 pi j`` [rad], so it
    means the same at every T (a plain ``|z_i - z_j|`` tends to 0 for every pair as T -> 0).
    """
    T = check_sample_time(T)
    lam = np.linalg.eigvals(np.asarray(A, dtype=float))
    found: dict[tuple[float, float, int], Alias] = {}
    for i in range(lam.size):
        for j in range(lam.size):
            if i == j:
                continue
            delta = (lam[i] - lam[j]) * T
            cycles = int(round(delta.imag / (2 * np.pi)))
            if cycles == 0:
                continue
            dist = abs(delta - 2j * np.pi * cycles)
            if dist > tol:
                continue
            wi, wj = abs(lam[i].imag), abs(lam[j].imag)
            mode, onto = max(wi, wj), min(wi, wj)
            if mode - onto <= 1e-9 * mode and np.sign(lam[i].imag) == np.sign(lam[j].imag):
                onto = mode
            key = (round(mode, 6), round(onto, 6), abs(cycles))
            found.setdefault(key, Alias(mode, onto, abs(cycles), float(dist)))
    return sorted(found.values(), key=lambda a: (a.mode, a.onto))


def _aliasing_losses(A: np.ndarray, B: np.ndarray, T: float, *, tol: float
                     ) -> list[list[int]]:
    """Clusters of eigenvalues of A that sampling merges into one z and that B cannot control.

    Eigenvalues whose ``log z = lambda T`` agree modulo ``2 pi j`` within ``tol`` [rad] become
    one eigenvalue of ``A_q`` whose eigenspace is spanned by their (distinct) eigenvectors; the
    sampled pair stays controllable there iff ``W^H B`` has full row rank, W the normalized
    left eigenvectors of A of the cluster (PBH in modal form). Computed from A's own
    eigenvectors, so it is as well conditioned at T = 1e-8 s as at T = 1 s. The pair is
    balanced first (:func:`flexmech.control.lq.balanced_pair`, a diagonal similarity that
    changes no eigenvalue and no rank) so that the relative rank tolerance 1e-8 inside a
    cluster does not depend on the units of the states. Clusters that are asymptotically stable
    (|z| < 1) are ignored (stabilizability).
    """
    A, B = balanced_pair(A, B)
    lam, left = scipy.linalg.eig(A, left=True, right=False)
    left = left / np.linalg.norm(left, axis=0)
    B_unit = B / max(np.linalg.norm(B), 1e-300)
    seen: set[int] = set()
    losses = []
    for i in range(lam.size):
        if i in seen:
            continue
        cluster = [i]
        for j in range(lam.size):
            if j == i:
                continue
            delta = (lam[j] - lam[i]) * T
            cycles = round(delta.imag / (2 * np.pi))
            if cycles != 0 and abs(delta - 2j * np.pi * cycles) <= tol:
                cluster.append(j)
        seen.update(cluster)
        if len(cluster) < 2 or np.exp(lam[i].real * T) < 1 - 1e-9:
            continue
        modal = left[:, cluster].conj().T @ B_unit
        sv = np.linalg.svd(modal, compute_uv=False)
        if sv.size < len(cluster) or sv[-1] <= 1e-8 * max(sv[0], 1e-300):
            losses.append(cluster)
    return losses


def check_sampling(A: np.ndarray, B: np.ndarray, T: float, *, purpose: str = "control",
                   alias_tol: float = 1e-6) -> None:
    """Raise or warn when sampling at T breaks a design for ``x' = A x + B u``.

    Parameters
    ----------
    A : (n, n), B : (n, m)
        For an estimator pass ``A^T`` and ``C^T`` with ``purpose="estimation"``.
    T : float
        Sampling interval [s].
    purpose : {"control", "estimation"}
        Only changes the wording (stabilizability vs detectability).
    alias_tol : float
        Two modes count as aliased when ``lambda_i T`` and ``lambda_j T`` agree modulo
        ``2 pi j`` within this many radians. Closer than ~1e-6 rad the sampled design is
        numerically meaningless (gains grow like 1 / distance); farther away it exists, is
        finite, and its poor robustness shows in the bounds of Theorems 6.1-6.2.

    Raises
    ------
    DesignError
        If (A_q, B_q) is not stabilizable (estimation: not detectable) at this T; the message
        names T and the resonance that was aliased.

    Warns
    -----
    SamplingWarning
        If T > pi / w for an open-loop resonance w (sampling slower than twice it).
    """
    A, B = _plant(A, B)
    T = check_sample_time(T)
    property_name = "stabilizable" if purpose == "control" else "detectable"
    pair = "(A_q, B_q)" if purpose == "control" else "(C_q, A_q)"
    limit = nyquist_sample_time(A)
    if _aliasing_losses(A, B, T, tol=alias_tol):
        cause = "; ".join(a.describe() for a in aliases(A, T, tol=alias_tol))
        raise DesignError(
            f"sampling at T = {T:.6g} s makes {pair} not {property_name}: {cause}. "
            f"Choose T < pi / w_max = {limit:.6g} s (sampling faster than twice every "
            "open-loop resonance) or move T away from k pi / w")
    w = resonances(A)
    slow = w[T > np.pi / w]
    if slow.size:
        listed = ", ".join(f"{x:.6g} rad/s ({x / (2 * np.pi):.4g} Hz)" for x in slow)
        warnings.warn(
            f"sampling interval T = {T:.6g} s is slower than twice the open-loop resonance(s) "
            f"{listed}; the design cannot see them (Sec. 6.4.3). Use T < {limit:.6g} s",
            SamplingWarning, stacklevel=3)


# ----------------------------------------------------------------------------- Riccati solvers
def _check_weights(Q: np.ndarray, R: np.ndarray, names: tuple[str, str]) -> None:
    if np.min(np.linalg.eigvalsh(Q)) < -1e-10 * max(1.0, np.abs(Q).max()):
        raise DesignError(f"`{names[0]}` must be positive semidefinite "
                          f"(smallest eigenvalue {np.min(np.linalg.eigvalsh(Q)):.3g})")
    if np.min(np.linalg.eigvalsh(R)) <= 0:
        raise DesignError(f"`{names[1]}` must be positive definite "
                          f"(smallest eigenvalue {np.min(np.linalg.eigvalsh(R)):.3g})")


def _finite(name: str, *arrays: np.ndarray) -> None:
    for array in arrays:
        if not np.all(np.isfinite(array)):
            raise DesignError(f"the {name} produced non-finite values; the problem is too "
                              "ill-conditioned at this sampling interval")


def fictitious_input(Q: np.ndarray, N: np.ndarray, R: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """``sigma = R^-1 N^T`` (m, n) and ``Psi = Q - N sigma`` (n, n) of eqs. (6.31)-(6.33)."""
    sigma = np.linalg.solve(R, N.T)
    return sigma, _symmetric(Q - N @ sigma)


def dlqr(A_q: np.ndarray, B_q: np.ndarray, Q: np.ndarray, R: np.ndarray | float,
         N: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Discrete LQ gain in shift form through the fictitious input (eqs. 6.31-6.36, corrected).

    Minimizes ``sum x^T Q x + 2 x^T N u + u^T R u`` for ``x(k+1) = A_q x + B_q u``;
    ``u = -K x`` with ``K = K_f + sigma``, ``K_f = (R + B_q^T S B_q)^-1 B_q^T S (A_q - B_q sigma)``
    and S the stabilizing solution of the DARE for ``(A_q - B_q sigma, B_q, Psi, R)``.

    Returns
    -------
    K : (m, n) ndarray
    S : (n, n) ndarray
    """
    A_q, B_q = _plant(A_q, B_q)
    n, m = B_q.shape
    Q = _symmetric(as_matrix(Q, "Q", (n, n)))
    R = _symmetric(as_matrix(R, "R", (m, m)))
    N = np.zeros((n, m)) if N is None else np.asarray(N, dtype=float).reshape(n, m)
    sigma, Psi = fictitious_input(Q, N, R)
    _check_weights(Psi, R, ("Psi = Q - N R^-1 N^T", "R"))
    A_f = A_q - B_q @ sigma
    try:
        S = scipy.linalg.solve_discrete_are(A_f, B_q, Psi, R)
    except (np.linalg.LinAlgError, ValueError):
        # SciPy's ordered QZ can fail to reorder an ill-conditioned pencil (hub beam, 17
        # nodes, T = 1e-4 s); the doubling algorithm needs no reordering.
        try:
            S = solve_dare_doubling(A_f, B_q, Psi, R)
        except DesignError as exc:
            raise DesignError(f"the discrete LQ Riccati equation has no stabilizing solution "
                              f"({exc}); check stabilizability of (A_q, B_q) and detectability "
                              "of (Psi, A_q)") from None
    S = _symmetric(S)
    K_f = np.linalg.solve(R + B_q.T @ S @ B_q, B_q.T @ S @ A_f)
    K = K_f + sigma
    _finite("discrete LQ design", K, S)
    return K, S


def solve_dare_doubling(A_q: np.ndarray, B_q: np.ndarray, Q: np.ndarray, R: np.ndarray, *,
                        max_iterations: int = 40) -> np.ndarray:
    """Stabilizing solution of ``S = Q + A^T S A - A^T S B (R + B^T S B)^-1 B^T S A`` by the
    structure-preserving doubling algorithm (SDA; the doubling of Anderson 1978 in the
    form analysed by Lin and Xu 2006, SIAM J. Matrix Anal. Appl. 28)::

        A_0 = A_q,  G_0 = B_q R^-1 B_q^T,  H_0 = Q,  W_k = 1 + G_k H_k
        A_{k+1} = A_k W_k^-1 A_k
        G_{k+1} = G_k + A_k W_k^-1 G_k A_k^T
        H_{k+1} = H_k + A_k^T H_k W_k^-1 A_k        ->  S

    Step k accounts for ``2^k`` steps of the Riccati difference equation, so it converges
    quadratically at the rate ``rho(Phi_q)^(2^k)`` (Phi_q the closed loop) even when ``rho`` is
    0.99997 (T = 1e-5 s on the hub beam: 20 steps), where the ordered QZ behind SciPy's DARE
    can fail to reorder the pencil. ``W_k`` is invertible for PSD ``G_k, H_k``.

    ``max_iterations = 40`` doublings are ``2^40 = 1.1e12`` Riccati steps: enough for any
    closed loop with ``rho <= 1 - 4e-11`` to decay below eps, and few enough that the rounding
    drift of a unit-modulus mode (about eps per step, ``2^40 eps = 2e-4``) cannot fake a decay,
    as it does after ~55 doublings of an unreachable rotation.

    Raises
    ------
    DesignError
        If the iteration does not settle within ``max_iterations`` doublings (rho(Phi_q) = 1:
        the pair is not stabilizable or an unweighted mode lies on the unit circle).
    """
    n = A_q.shape[0]
    eye = np.eye(n)
    A_k = np.array(A_q, dtype=float)
    G_k = _symmetric(B_q @ np.linalg.solve(R, B_q.T))
    H_k = _symmetric(np.array(Q, dtype=float))
    for _ in range(max_iterations):
        W = eye + G_k @ H_k
        A_W = np.linalg.solve(W.T, A_k.T).T                      # A_k W_k^-1
        H_next = _symmetric(H_k + A_k.T @ H_k @ np.linalg.solve(W, A_k))
        G_k = _symmetric(G_k + A_W @ G_k @ A_k.T)
        A_k = A_W @ A_k
        change = np.abs(H_next - H_k).max()
        H_k = H_next
        if not np.all(np.isfinite(H_k)):
            break
        # A_k and H_{k+1} - H_k are O(rho^(2^k)): done when both are at rounding level. A_k
        # must vanish too: for an unreachable mode on the unit circle with no weight H stops
        # changing while A_k does not decay (H is then not the stabilizing solution).
        eps = np.finfo(float).eps
        if (change <= 4 * eps * np.abs(H_k).max()
                and np.abs(A_k).max() <= eps * max(np.abs(A_q).max(), 1.0)):
            return H_k
    raise DesignError("the doubling iteration for the discrete Riccati equation did not "
                      f"settle in {max_iterations} steps; the sampled plant is not stabilizable "
                      "or (Q, A_q) has an unweighted mode on the unit circle")


def _euler_lyapunov(Phi: np.ndarray, W: np.ndarray, T: float) -> np.ndarray:
    """Solve ``Phi^T S + S Phi + T Phi^T S Phi = -W`` (eq. 6.50 form) for S.

    With ``M = 1 + (T/2) Phi`` and ``Y = Phi M^-1`` (the Cayley map of ``1 + T Phi``) the
    equation is ``M^T (Y^T S + S Y) M = -W``, a continuous Lyapunov equation that stays well
    conditioned as ``T -> 0`` (where the discrete form ``Phi_q^T S Phi_q - S = -T W`` does not).
    """
    n = Phi.shape[0]
    M = np.eye(n) + 0.5 * T * Phi
    Y = np.linalg.solve(M.T, Phi.T).T
    W_y = np.linalg.solve(M.T, np.linalg.solve(M.T, W.T).T)  # M^-T W M^-1 (W symmetric)
    S = scipy.linalg.solve_continuous_lyapunov(Y.T, -_symmetric(W_y))
    return _symmetric(S)


def _euler_stable(Phi: np.ndarray, T: float) -> bool:
    return bool(np.max(np.abs(1 + T * np.linalg.eigvals(Phi))) < 1)


def _euler_riccati_terms(S: np.ndarray, A: np.ndarray, B: np.ndarray, Q: np.ndarray,
                         R: np.ndarray, T: float) -> list[np.ndarray]:
    n = A.shape[0]
    G = B.T @ S @ (np.eye(n) + T * A)
    return [Q, S @ A, A.T @ S, T * A.T @ S @ A, -G.T @ np.linalg.solve(R + T * B.T @ S @ B, G)]


def euler_riccati_residual(S: np.ndarray, A: np.ndarray, B: np.ndarray, Q: np.ndarray,
                           R: np.ndarray, T: float) -> np.ndarray:
    """Left side of the Euler Riccati equation (6.49, corrected last term)::

        Q + S A + A^T S + T A^T S A - (1 + T A)^T S B (R + T B^T S B)^-1 B^T S (1 + T A)
    """
    return sum(_euler_riccati_terms(S, A, B, Q, R, T))


def euler_riccati_relative_residual(S: np.ndarray, A: np.ndarray, B: np.ndarray, Q: np.ndarray,
                                    R: np.ndarray, T: float) -> float:
    """``max|residual| / sum_i max|term_i|`` over the five terms of eq. (6.49).

    The residual is measured against the size of the terms that cancel in it (the normwise
    scaling of a backward error), so that rounding alone leaves a small multiple of eps times
    the conditioning. Measuring it against ``|Q|`` and ``|K^T R K|`` only, as before, reported
    6.4e-6 for the 9-node hub beam at T = 20 ms, whose DARE solution has 5e-14 here.
    """
    terms = _euler_riccati_terms(S, A, B, Q, R, T)
    scale = max(sum(np.abs(term).max() for term in terms), np.finfo(float).tiny)
    return float(np.abs(sum(terms)).max() / scale)


# Accepting a solution: SciPy's DARE mapped to Euler form leaves relative residuals of 2e-15 to
# 6e-11 on the hub beams (9-33 nodes, T = 1e-5 - 0.05 s, tests/control/test_digital.py); 1e-8
# is far above that rounding level and still fixes S to about 8 digits.
EULER_RESIDUAL_TOL = 1e-8


def solve_euler_are(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, T: float, *,
                    max_iterations: int = 60) -> tuple[np.ndarray, np.ndarray]:
    """Stabilizing solution of the Euler-form Riccati equation (6.49) and its gain (6.48).

    ``eps x = A x + B u``, cost ``T sum (x^T Q x + u^T R u)``; returns ``(K, S)`` with
    ``K = (R + T B^T S B)^-1 B^T S (1 + T A)`` and ``u = -K x``.

    Method. T times eq. (6.49) is, term by term, the shift-form DARE for
    ``(A_q, B_q, Q_q, R_q) = (1 + T A, T B, T Q, T R)``::

        T [Q + S A + A^T S + T A^T S A] = Q_q + A_q^T S A_q - S
        T (1 + T A)^T S B (R + T B^T S B)^-1 B^T S (1 + T A)
            = A_q^T S B_q (R_q + B_q^T S B_q)^-1 B_q^T S A_q

    so ``S_e = S_q`` and ``K_e = (R + T B^T S B)^-1 B^T S (1 + T A) = K_q`` exactly (Middleton
    and Goodwin 1990, *Digital Control and Estimation: A Unified Approach*: the delta and
    shift Riccati equations have one solution). The equation is therefore solved
    wherever a shift DARE solver succeeds: SciPy's (Schur method on the symplectic pencil) and
    the doubling algorithm :func:`solve_dare_doubling`, the better of the two, then refined by
    Hewer's (Newton) iteration in Euler variables, each step solving eq. (6.50)
    ``Phi^T S + S Phi + T Phi^T S Phi = -(Q + K^T R K)``, keeping the iterate with the smallest
    :func:`euler_riccati_relative_residual`. When both fail the iteration starts from the
    continuous LQ gain, which
    stabilizes the Euler loop for small T; Newton converges from any stabilizing gain (Hewer
    1971).

    Raises
    ------
    DesignError
        If no stabilizing gain is found, or the best solution's relative residual exceeds
        :data:`EULER_RESIDUAL_TOL` (the message gives T and the residual).
    """
    A, B = _plant(A, B)
    T = check_sample_time(T)
    n, m = B.shape
    Q, R = _symmetric(np.asarray(Q, dtype=float)), _symmetric(np.atleast_2d(R).astype(float))
    _check_weights(Q, R, ("Q", "R"))
    eye = np.eye(n)

    def gain(S: np.ndarray) -> np.ndarray:
        return np.linalg.solve(R + T * B.T @ S @ B, B.T @ S @ (eye + T * A))

    def residual(S: np.ndarray) -> float:
        return euler_riccati_relative_residual(S, A, B, Q, R, T)

    best: tuple[float, np.ndarray] | None = None
    shift_solvers = (lambda: scipy.linalg.solve_discrete_are(eye + T * A, T * B, T * Q, T * R),
                     lambda: solve_dare_doubling(eye + T * A, T * B, T * Q, T * R))
    for solve in shift_solvers:
        try:
            S_q = _symmetric(solve())
        except (np.linalg.LinAlgError, ValueError):   # DesignError is a ValueError
            continue
        if np.all(np.isfinite(S_q)) and _euler_stable(A - B @ gain(S_q), T):
            value = residual(S_q)
            if best is None or value < best[0]:
                best = (value, S_q)
    if best is None:
        try:
            S_c = scipy.linalg.solve_continuous_are(A, B, Q, R)
        except (np.linalg.LinAlgError, ValueError):
            S_c = None
        if S_c is None or not _euler_stable(A - B @ np.linalg.solve(R, B.T @ S_c), T):
            raise DesignError(f"no stabilizing gain found for the Euler-form design at T = "
                              f"{T:.6g} s; the sampled plant is not stabilizable or (Q, A) is "
                              "not detectable")
        K = np.linalg.solve(R, B.T @ S_c)
        S = _euler_lyapunov(A - B @ K, Q + K.T @ R @ K, T)
        best = (residual(S), S)
    S = best[1]
    stalled = 0
    for _ in range(max_iterations):
        if best[0] < 1e-15:
            break
        K = gain(S)
        if not _euler_stable(A - B @ K, T):
            break
        S = _euler_lyapunov(A - B @ K, Q + K.T @ R @ K, T)
        if not np.all(np.isfinite(S)):
            break
        value = residual(S)
        if value < best[0]:
            best, stalled = (value, S), 0
        else:
            # Newton converges quadratically, then the residual wanders at rounding level:
            # three steps without a new best end the refinement.
            stalled += 1
            if stalled == 3:
                break
    value, S = best
    K = gain(S)
    _finite("Euler LQ design", K, S)
    if value > EULER_RESIDUAL_TOL:
        raise DesignError(f"the Euler Riccati equation did not converge at T = {T:.6g} s "
                          f"(relative residual {value:.2g} > {EULER_RESIDUAL_TOL:g})")
    return K, S


# ----------------------------------------------------------------------------- regulators
@dataclass(frozen=True)
class DigitalLQResult:
    """A sampled LQ state feedback ``u(k) = -K x(k)`` equivalent to a continuous cost.

    Attributes
    ----------
    operator : {"shift", "euler"}
    T : float
        Sampling interval [s].
    K : (m, n) ndarray
        The gain ``k_q`` (eq. 6.34) or ``k_e`` (eq. 6.44); the two are equal.
    K_f, sigma : (m, n) ndarray
        Fictitious gain (eqs. 6.35/6.48) and input shift (eq. 6.31), ``K = K_f + sigma``.
    S : (n, n) ndarray
        Riccati solution ``S_q`` (6.36) or ``S_e`` (6.49); equal to each other.
    Psi, R_f : ndarray
        Cross-term-free weights ``Psi_q, c_q`` or ``Psi_e = Psi_q/T, c_e = c_q/T`` (6.46-6.47).
    Phi : (n, n) ndarray
        Closed loop ``Phi_q = A_q - B_q K`` (6.38) or ``Phi_e = A_e - B_e K`` (6.43).
    D : (n, n) ndarray
        Lyapunov matrix of Theorem 6.1 (``D_q``, eq. 6.39) or 6.2 (``D_e``, eq. 6.50),
        evaluated as ``[1; -K]^T W [1; -K]`` with the joint weight W of the form (equal to the
        Lyapunov definitions at the Riccati solution, but with no cancellation as T -> 0).
    poles : (n,) ndarray
        Eigenvalues of ``Phi`` (z-plane for shift, epsilon-plane for Euler).
    plant : SampledPlant
    cost : DiscreteCost
        Shift-form discrete cost (eq. 6.30).
    """

    operator: str
    T: float
    K: np.ndarray
    K_f: np.ndarray
    sigma: np.ndarray
    S: np.ndarray
    Psi: np.ndarray
    R_f: np.ndarray
    Phi: np.ndarray
    D: np.ndarray
    poles: np.ndarray
    plant: SampledPlant
    cost: DiscreteCost

    @property
    def gain(self) -> np.ndarray:
        """The gain as a flat vector for single-input designs (the thesis' ``k``)."""
        return self.K.ravel() if self.K.shape[0] == 1 else self.K

    @property
    def Phi_q(self) -> np.ndarray:
        """Shift-form closed loop (``1 + T Phi_e`` for Euler designs)."""
        if self.operator == "shift":
            return self.Phi
        return np.eye(self.Phi.shape[0]) + self.T * self.Phi


def check_operator(operator: str) -> str:
    if operator not in OPERATORS:
        raise DesignError(field_error("operator", f"must be one of {OPERATORS}", operator))
    return operator


def digital_lqr(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray | float, T: float,
                *, operator: str = "euler", check: bool = True) -> DigitalLQResult:
    """Sampled LQ regulator for ``x' = A x + B u`` under ZOH, equivalent to the continuous cost
    ``int (x^T Q x + u^T R u) dt`` (eqs. 6.28-6.49).

    Parameters
    ----------
    A : (n, n), B : (n, m), Q : (n, n) PSD, R : (m, m) PD or scalar
        Continuous plant and weights (eq. 6.28; the thesis' ``Q_c``, ``q_c``).
    T : float
        Sampling interval [s].
    operator : {"shift", "euler"}
        ``"shift"`` solves the DARE (6.36) with SciPy; ``"euler"`` solves eq. (6.49) in Euler
        variables (:func:`solve_euler_are`), accurate down to very small T.
    check : bool
        Run :func:`check_sampling` first (raises on lost stabilizability, warns below Nyquist).

    Raises
    ------
    DesignError
        Sampling destroys stabilizability, weights are invalid, or the Riccati solve fails.
    """
    operator = check_operator(operator)
    A, B = _plant(A, B)
    T = check_sample_time(T)
    n, m = B.shape
    R = as_matrix(R, "R", (m, m))
    if check:
        check_sampling(A, B, T)
    plant = zoh(A, B, T)
    cost = discrete_cost(A, B, Q, R, T)
    sigma, Psi_q = fictitious_input(cost.Q, cost.N, cost.R)
    if operator == "shift":
        try:
            K, S = dlqr(plant.A_q, plant.B_q, cost.Q, cost.R, cost.N)
        except DesignError:
            # SciPy's DARE fails for very small T (the pencil's eigenvalues crowd onto z = 1);
            # the Euler Riccati equation has the same solution (S_q = S_e, k_q = k_e) and
            # stays well conditioned, so solve that one instead.
            K_f, S = solve_euler_are(plant.A_e - plant.B_e @ sigma, plant.B_e, Psi_q / T,
                                     cost.R / T, T)
            K = K_f + sigma
        K_f = K - sigma
        Psi, R_f = Psi_q, cost.R
        Phi = plant.A_q - plant.B_q @ K
        scale = 1.0
    else:
        Psi, R_f = Psi_q / T, cost.R / T
        A_f = plant.A_e - plant.B_e @ sigma
        K_f, S = solve_euler_are(A_f, plant.B_e, Psi, R_f, T)
        K = K_f + sigma
        Phi = plant.A_e - plant.B_e @ K
        scale = T
    Ik = np.vstack([np.eye(n), -K])
    D = _symmetric(Ik.T @ cost.joint @ Ik) / scale
    _finite("digital LQ design", K, S, D)
    return DigitalLQResult(operator=operator, T=T, K=K, K_f=K_f, sigma=sigma, S=S, Psi=Psi,
                           R_f=R_f, Phi=Phi, D=D, poles=np.linalg.eigvals(Phi), plant=plant,
                           cost=cost)


# ----------------------------------------------------------------------------- Kalman filters
@dataclass(frozen=True)
class DigitalKalmanResult:
    """Steady-state sampled Kalman filter (eqs. 6.5-6.16).

    Attributes
    ----------
    operator : {"shift", "euler"}
    T : float
    H : (n, p) ndarray
        Predictor gain ``H_q`` (eq. 6.8) or ``H_e = H_q / T`` (eq. 6.16).
    M : (n, p) ndarray
        Innovation (measurement-update) gain ``S C^T (C S C^T + R_q)^-1`` (MATLAB ``kalmd``'s M).
    P : (n, n) ndarray
        A-priori error covariance ``S_q`` (eq. 6.9) = ``S_e``.
    Q_d, R_d : ndarray
        Noise covariances of the form: ``Q_q, R_q`` (6.6-6.7) or ``Q_e, R_e`` (6.14-6.15).
    poles : ndarray
        Eigenvalues of ``A_q - H_q C`` (shift) or ``A_e - H_e C`` (Euler).
    """

    operator: str
    T: float
    H: np.ndarray
    M: np.ndarray
    P: np.ndarray
    Q_d: np.ndarray
    R_d: np.ndarray
    poles: np.ndarray


def digital_kalman(A: np.ndarray, C: np.ndarray, W: np.ndarray, V: np.ndarray | float, T: float,
                   *, G: np.ndarray | None = None, operator: str = "euler",
                   check: bool = True) -> DigitalKalmanResult:
    """Sampled steady-state Kalman filter for ``x' = A x + G w``, ``y = C x + v``.

    The process noise of intensity W is sampled exactly (Van Loan, ``Q_q``), the measurement
    noise of intensity V is averaged over the interval (``R_q = V / T``), as in MATLAB ``kalmd``.
    Shift form: DARE (6.9) and ``H_q`` (6.8). Euler form: ``Q_e = Q_q / T``, ``R_e = T R_q``
    (6.14-6.15) and the Euler Riccati equation, the dual of (6.49), solved in Euler variables;
    ``H_e = (1 + T A_e) S C^T (R_e + T C S C^T)^-1 = H_q / T`` (6.16).

    Raises
    ------
    DesignError
        If sampling destroys detectability of (C, A_q) (message names T and the resonance), or
        the plant is not detectable at all.
    """
    operator = check_operator(operator)
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    C = np.atleast_2d(np.asarray(C, dtype=float))
    if C.shape[1] != n:
        raise DesignError(field_error("C", f"must have {n} columns like A", C.shape))
    p = C.shape[0]
    T = check_sample_time(T)
    V = as_matrix(V, "V", (p, p))
    if check:
        check_sampling(A.T, C.T, T, purpose="estimation")
    plant = zoh(A, np.zeros((n, 1)), T)
    Q_q = process_noise_covariance(A, G, W, T)
    R_q = _symmetric(measurement_noise_covariance(V, T))
    if operator == "shift":
        try:
            P = _symmetric(scipy.linalg.solve_discrete_are(plant.A_q.T, C.T, Q_q, R_q))
            if not np.all(np.isfinite(P)):
                raise ValueError("non-finite solution")
        except (np.linalg.LinAlgError, ValueError):
            # Same fallback as the regulator: S_q = S_e, solved in Euler variables.
            Q_e, R_e = euler_noise(Q_q, R_q, T)
            P = solve_euler_are(plant.A_e.T, C.T, _symmetric(Q_e), _symmetric(R_e), T)[1]
        M = np.linalg.solve(C @ P @ C.T + R_q, C @ P).T
        H = plant.A_q @ M
        Q_d, R_d, A_d = Q_q, R_q, plant.A_q
    else:
        Q_e, R_e = euler_noise(Q_q, R_q, T)
        K_dual, P = solve_euler_are(plant.A_e.T, C.T, _symmetric(Q_e), _symmetric(R_e), T)
        H = K_dual.T
        M = np.linalg.solve(C @ P @ C.T + R_q, C @ P).T
        Q_d, R_d, A_d = Q_e, R_e, plant.A_e
    _finite("digital Kalman design", H, P)
    return DigitalKalmanResult(operator=operator, T=T, H=H, M=M, P=P, Q_d=Q_d, R_d=R_d,
                               poles=np.linalg.eigvals(A_d - H @ C))


# ----------------------------------------------------------------------------- sampling guidance
@dataclass(frozen=True)
class SamplingGuidance:
    """Evidence for choosing the sampling interval of a sampled LQ design (Sec. 6.4.3).

    Attributes
    ----------
    resonances : (r,) ndarray
        Open-loop resonances [rad/s].
    max_sample_time : float
        ``pi / w_max`` [s]: the admissible range is ``0 < T < max_sample_time`` (sampling
        faster than twice every open-loop resonance, the condition of Sec. 6.4.3).
    recommended_sample_time : float
        The largest T [s] below which the Euler bound stays within ``target`` of the
        continuous one: ``zeta_e(T') >= target * zeta`` for every scanned ``T' <= T``.
    zeta_continuous : float
        zeta of Theorem 5.1 for the continuous design.
    zeta_euler, zeta_shift : float
        Theorems 6.2 and 6.1 at the recommended T (``zeta_shift = T zeta_euler``).
    target : float
        Requested ratio ``zeta_e / zeta``.
    limited_by : str
        ``"bound"`` if the target decided T, ``"nyquist"`` if the target holds up to the
        admissible limit (then T is just below ``max_sample_time``).
    """

    resonances: np.ndarray
    max_sample_time: float
    recommended_sample_time: float
    zeta_continuous: float
    zeta_euler: float
    zeta_shift: float
    target: float
    limited_by: str


@dataclass(frozen=True)
class FoldedMode:
    """A resonance above the Nyquist frequency ``1 / (2 T)``: the sampler sees it at
    ``alias_hz = |f - k / T|`` (k the nearest integer to ``f T``), inside ``[0, 1 / (2 T)]``."""

    mode: int                 # 1-based, ascending frequency
    frequency_hz: float
    alias_hz: float


@dataclass(frozen=True)
class SampleTimeConsequence:
    """What sampling a design at ``T`` gives (Sec. 6.4.3; Theorem 6.2).

    Attributes
    ----------
    sample_time : float
        T [s].
    nyquist_hz : float
        ``1 / (2 T)``.
    folded : tuple of FoldedMode
        The resonances above the Nyquist frequency: the controller cannot tell them from the
        slower alias and cannot damp them.
    admissible : bool
        No resonance folds (``T < pi / w_max``).
    zeta_e_over_zeta : float or None
        The Euler bound of Theorem 6.2 at T over the continuous bound of Theorem 5.1; None where
        no Euler LQ design exists at that T.
    """

    sample_time: float
    nyquist_hz: float
    folded: tuple[FoldedMode, ...]
    admissible: bool
    zeta_e_over_zeta: float | None


def folded_modes(A: np.ndarray, T: float) -> tuple[FoldedMode, ...]:
    """The resonances of ``A`` (:func:`resonances`) above ``1 / (2 T)`` and where they fold."""
    T = check_sample_time(T)
    out = []
    for i, w in enumerate(resonances(A), 1):
        f = float(w) / (2 * np.pi)
        if f * T > 0.5:
            out.append(FoldedMode(i, f, abs(f - round(f * T) / T)))
    return tuple(out)


def sample_time_consequence(A: np.ndarray, B: np.ndarray, Q: np.ndarray,
                            R: np.ndarray | float, T: float) -> SampleTimeConsequence:
    """The consequence of sampling the LQ design ``(A, B, Q, R)`` at ``T`` (a T slower than the
    recommendation of :func:`sampling_guidance`): the modes that fold above the Nyquist
    frequency and the Euler bound zeta_e / zeta (Theorems 6.2 and 5.1) at T."""
    from flexmech.control.lq import lqr
    from flexmech.control.robustness import continuous_zeta, euler_zeta

    A, B = _plant(A, B)
    T = check_sample_time(T)
    folded = folded_modes(A, T)
    zeta = continuous_zeta(lqr(A, B, Q, R), B)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SamplingWarning)
            ratio = float(euler_zeta(digital_lqr(A, B, Q, R, T, operator="euler")) / zeta)
    except DesignError:
        ratio = None
    return SampleTimeConsequence(T, 0.5 / T, folded, not folded, ratio)


def sampling_guidance(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray | float, *,
                      target: float = 0.9, decades: float = 5.0, points: int = 41,
                      ) -> SamplingGuidance:
    """Admissible range of T and a recommended T for the LQ design ``(A, B, Q, R)``.

    The Euler bound of Theorem 6.2 is scanned on a log grid of ``points`` intervals spanning
    ``decades`` below the admissible limit ``pi / w_max`` (just below it, never at it); the
    recommendation is the largest T up to which ``zeta_e >= target * zeta`` (Theorem 5.1)
    holds on the whole grid, refined by bisection in log T between the last passing and first
    failing grid points.

    Raises
    ------
    DesignError
        If ``target`` is not in (0, 1), the continuous bound is zero (e.g. a velocity weight of
        0 makes ``D`` singular), or the target fails already at the smallest scanned T.
    """
    from flexmech.control.lq import lqr
    from flexmech.control.robustness import continuous_zeta, euler_zeta

    if not 0 < target < 1:
        raise DesignError(field_error("target", "must lie strictly between 0 and 1", target,
                                      "e.g. 0.9 for an Euler bound within 10 % of zeta"))
    A, B = _plant(A, B)
    continuous = lqr(A, B, Q, R)
    zeta = continuous_zeta(continuous, B)
    if not zeta > 1e-12 * max(1.0, float(np.abs(continuous.S).max())):
        raise DesignError(f"the continuous bound zeta of Theorem 5.1 is {zeta:.3g}: D = Q + S B "
                          "R^-1 B^T S is singular (a zero weight on some states); give every "
                          "state a positive weight to compare sampling intervals")
    w = resonances(A)
    limit = nyquist_sample_time(A)
    top = limit * (1 - 1e-3) if np.isfinite(limit) else \
        np.pi / float(np.abs(continuous.poles).max())
    grid = np.logspace(np.log10(top) - decades, np.log10(top), int(points))

    def ratio(T: float) -> tuple[float, DigitalLQResult | None]:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", SamplingWarning)
                design = digital_lqr(A, B, Q, R, T, operator="euler")
        except DesignError:
            return -np.inf, None
        return euler_zeta(design) / zeta, design

    passing, failing = None, None
    for T in grid:
        if ratio(T)[0] >= target:
            passing = T
        else:
            failing = T
            break
    if passing is None:
        raise DesignError(f"the Euler bound stays below {target:g} zeta down to T = {grid[0]:.3g} "
                          "s; lower `target` or increase `decades`")
    limited_by = "nyquist"
    if failing is not None:
        limited_by = "bound"
        lo, hi = np.log10(passing), np.log10(failing)
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            if ratio(10 ** mid)[0] >= target:
                lo = mid
            else:
                hi = mid
        passing = 10 ** lo
    value, design = ratio(passing)
    return SamplingGuidance(resonances=w, max_sample_time=limit,
                            recommended_sample_time=float(passing), zeta_continuous=zeta,
                            zeta_euler=float(value * zeta),
                            zeta_shift=float(passing * value * zeta),
                            target=float(target), limited_by=limited_by)
