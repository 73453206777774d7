"""A digital LQG compensator in Euler (delta) operator form, as run by the sampled-data loop.

Predictor form of eqs. (6.10)-(6.16) with the LQ law of eq. (6.44) acting on the deviation from a
reference state (eq. 6.22):

    u_k          = u_ff(t_k) - K (xhat_k - x_ref(t_k))
    xhat_{k+1}   = xhat_k + T (A_e xhat_k + B_e u_k + H_e (y_k - C xhat_k))

``A_e = (e^{AT} - 1)/T`` and ``B_e`` come from :func:`flexmech.control.sampling.zoh`; ``K`` and
``H_e`` from :func:`~flexmech.control.digital.digital_lqr` and
:func:`~flexmech.control.digital.digital_kalman` with ``operator="euler"``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from flexmech.control.digital import digital_kalman, digital_lqr
from flexmech.control.sampling import zoh
from flexmech.errors import DesignError, field_error
from flexmech.linear.state_space import StateSpaceModel

Reference = Callable[[float], tuple[np.ndarray, np.ndarray]]


def _zero_reference(n: int, m: int) -> Reference:
    return lambda t: (np.zeros(n), np.zeros(m))


@dataclass(frozen=True)
class EulerLQG:
    """Euler-form LQG: gains ``K`` (m, n), ``H_e`` (n, p), model ``A_e``, ``B_e``, ``C``.

    ``reference(t) -> (x_ref, u_ff)`` gives the reference state and feedforward input.
    """

    K: np.ndarray
    H_e: np.ndarray
    A_e: np.ndarray
    B_e: np.ndarray
    C: np.ndarray
    sample_time: float
    reference: Reference | None = None
    x0_estimate: np.ndarray | None = None

    def reset(self, x0: np.ndarray) -> np.ndarray:
        """The initial estimate: ``x0_estimate`` if given, else zero (the plant state is unknown)."""
        n = self.A_e.shape[0]
        return np.zeros(n) if self.x0_estimate is None else np.asarray(self.x0_estimate, float)

    def step(self, t: float, y: np.ndarray, xhat: np.ndarray):
        ref = self.reference or _zero_reference(self.A_e.shape[0], self.K.shape[0])
        x_ref, u_ff = ref(t)
        u = np.atleast_1d(u_ff) - self.K @ (xhat - x_ref)
        innovation = y - self.C @ xhat
        nxt = xhat + self.sample_time * (self.A_e @ xhat + self.B_e @ u + self.H_e @ innovation)
        return u, nxt, xhat


def euler_lqg(A: np.ndarray, B: np.ndarray, C: np.ndarray, Q: np.ndarray, R, W, V, T: float, *,
              G: np.ndarray | None = None, reference: Reference | None = None) -> EulerLQG:
    """Design the Euler-form LQG for the continuous plant (A, B, C) sampled at T.

    ``Q, R``: continuous LQ weights; ``W``: process-noise intensity (entering through ``G``,
    default ``B``); ``V``: measurement-noise intensity (p, p).
    """
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    lq = digital_lqr(A, B, Q, R, T, operator="euler")
    kf = digital_kalman(A, C, W, V, T, G=B if G is None else G, operator="euler")
    return EulerLQG(lq.K, kf.H, lq.plant.A_e, lq.plant.B_e, np.atleast_2d(C), T, reference)


def sampled_closed_loop(plant: StateSpaceModel, compensator: EulerLQG) -> np.ndarray:
    """Transition matrix of a continuous plant under ZOH with the Euler LQG, state ``[x; xhat]``.

    The plant ``x' = A x + B u``, ``y = C x`` (``plant.C`` holds the measured outputs, in the
    order of ``compensator.C``) is sampled exactly at ``T = compensator.sample_time``
    (``x_{k+1} = A_q x_k + B_q u_k``, eq. 6.5); the compensator runs :meth:`EulerLQG.step` with
    zero reference::

        [x_{k+1}   ]   [ A_q           -B_q K                           ] [x_k   ]
        [xhat_{k+1}] = [ T H_e C_p      1 + T (A_e - B_e K - H_e C_m)   ] [xhat_k]

    ``C_p`` maps the plant state to the measurements, ``C_m`` the model state. The plant may
    differ from the design model (more nodes, other damping): this is the loop whose
    eigenvalues decide stability under spillover (Balas 1978). When the plant is the design
    model, the separation principle gives
    ``eig = eig(1 + T (A_e - B_e K)) U eig(1 + T (A_e - H_e C))``.

    Returns
    -------
    (n_p + n_c, n_p + n_c) ndarray
    """
    T = compensator.sample_time
    sampled = zoh(plant.A, plant.B, T)
    C_p = np.atleast_2d(plant.C)
    if C_p.shape[0] != compensator.C.shape[0]:
        raise DesignError(field_error("plant.C", f"must have {compensator.C.shape[0]} rows, one "
                                      "per measurement of the compensator", C_p.shape,
                                      "select the measured outputs with select_outputs"))
    K, H = compensator.K, compensator.H_e
    n_c = compensator.A_e.shape[0]
    top = np.hstack([sampled.A_q, -sampled.B_q @ K])
    bottom = np.hstack([T * H @ C_p, np.eye(n_c) + T * (compensator.A_e - compensator.B_e @ K
                                                        - H @ compensator.C)])
    return np.vstack([top, bottom])


def closed_loop_spectral_radius(plant: StateSpaceModel, compensator: EulerLQG) -> float:
    """Largest ``|z|`` of :func:`sampled_closed_loop`: the loop is stable iff it is < 1."""
    return float(np.max(np.abs(np.linalg.eigvals(sampled_closed_loop(plant, compensator)))))
