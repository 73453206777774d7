"""The natural orthogonal complement of the flexible four-bar (eqs. 3.70-3.80) and its rate.

``Z_dot = N(phi) v`` (eq. 3.75) with ``v = [theta2_dot, q2_dot, q3_dot, q4_dot]`` (eq. 3.76).
``N`` is built row block by row block from the velocity constraints, not from a null space of
``A``, so that ``A N = 0`` (eq. 3.80) is a genuine check (tests/mechanisms/fourbar/test_fourbar_noc.py):

* ``p2_dot = 0``, ``p4_dot = 0`` (ground pivots), identity rows for ``theta2`` and every ``q_i``;
* ``p3_dot = theta2_dot E R2 r2 + R2 r2_q q2_dot`` (the crank tip velocity, eq. 3.70 at
  ``x = a2``);
* ``[theta3_dot, theta4_dot]`` from the time derivative of the loop closure
  ``A + R3 r3 = O4 + R4 r4`` (eqs. 3.35-3.67 in the thesis' scalar form):
  ``J [theta3_dot, theta4_dot] = -G v``, ``J = [E R3 r3, -E R4 r4]``,
  ``G = [E R2 r2, R2 r2_q, R3 r3_q, -R4 r4_q]``. ``det J = a3' a4' sin(theta3 - theta4)``: the
  rigid ``det J`` of eq. (7.1) perturbed by the deformation.

``N_dot`` follows by differentiating each block: ``J N_theta + G = 0`` gives
``N_theta_dot = -J^-1 (J_dot N_theta + G_dot)``.
"""

from __future__ import annotations

import numpy as np

from flexmech.errors import ModelError
from flexmech.mechanisms.fourbar.geometry import FourBar
from flexmech.mechanisms.fourbar.kinematics import (
    Configuration,
    E,
    Layout,
    link_ends,
    rotation,
)


def _blocks(fourbar: FourBar, config: Configuration):
    layout = Layout.of(fourbar)
    ends = link_ends(fourbar)
    R = [rotation(t) for t in config.theta]
    r = [ends[i].r(config.q[i]) for i in range(3)]
    r_q = [ends[i].r_q(config.q[i]) for i in range(3)]
    return layout, ends, R, r, r_q


def _loop_jacobian(R, r, config: Configuration) -> np.ndarray:
    J = np.column_stack([E @ R[1] @ r[1], -E @ R[2] @ r[2]])
    det = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
    scale = np.linalg.norm(r[1]) * np.linalg.norm(r[2])
    if abs(det) < 1e-12 * scale:
        raise ModelError(
            f"singular configuration at theta2 = {config.theta[0]:.6g} rad: coupler and rocker "
            f"are collinear (det J = {det:.3g}, eq. 7.2); the crank cannot drive the loop here")
    return J


def _G(layout: Layout, R, r, r_q) -> np.ndarray:
    """Loop-velocity coefficients of ``v`` (2, r): ``d/dt (A + R3 r3 - R4 r4)`` with
    ``theta3_dot = theta4_dot = 0``."""
    G = np.zeros((2, layout.num_dof))
    G[:, 0] = E @ R[0] @ r[0]
    G[:, layout.elastic_in_phi(0)] = R[0] @ r_q[0]
    G[:, layout.elastic_in_phi(1)] = R[1] @ r_q[1]
    G[:, layout.elastic_in_phi(2)] = -R[2] @ r_q[2]
    return G


def noc(fourbar: FourBar, config: Configuration) -> np.ndarray:
    """``N(phi)`` (N, r): the natural orthogonal complement of eq. (3.75).

    Raises
    ------
    ModelError
        At a configuration where ``det J = 0`` (coupler and rocker collinear).
    """
    layout, ends, R, r, r_q = _blocks(fourbar, config)
    N = np.zeros((layout.size, layout.num_dof))
    N[layout.independent, np.arange(layout.num_dof)] = 1.0
    # Crank tip = origin of the coupler frame (eq. 3.70 at x = a2).
    N[layout.position(1), 0] = E @ R[0] @ r[0]
    N[layout.position(1), layout.elastic_in_phi(0)] = R[0] @ r_q[0]
    J = _loop_jacobian(R, r, config)
    Ntheta = -np.linalg.solve(J, _G(layout, R, r, r_q))
    N[layout.angle(1)] = Ntheta[0]
    N[layout.angle(2)] = Ntheta[1]
    return N


def noc_rate(fourbar: FourBar, config: Configuration, v: np.ndarray,
             N: np.ndarray | None = None) -> np.ndarray:
    """``N_dot(phi, v)`` (N, r), the time derivative of ``N`` along ``phi_dot = v`` (eq. 4.57).

    Parameters
    ----------
    v : (r,) array
        Independent speeds ``[theta2_dot, q2_dot, q3_dot, q4_dot]``.
    N : (N, r) array, optional
        ``noc(fourbar, config)`` if already computed.
    """
    layout, ends, R, r, r_q = _blocks(fourbar, config)
    v = np.asarray(v, dtype=float)
    if N is None:
        N = noc(fourbar, config)
    Zdot = N @ v
    w = [Zdot[layout.angle(i)] for i in range(3)]
    qd = [Zdot[layout.elastic(i)] for i in range(3)]
    r_q_rate = [ends[i].r_q_rate(qd[i]) for i in range(3)]
    # d/dt (R r) and d/dt (R r_q) for each link's distal end.
    Rr_dot = [w[i] * E @ R[i] @ r[i] + R[i] @ (r_q[i] @ qd[i]) for i in range(3)]
    Rrq_dot = [w[i] * E @ R[i] @ r_q[i] + R[i] @ r_q_rate[i] for i in range(3)]
    Ndot = np.zeros_like(N)
    Ndot[layout.position(1), 0] = E @ Rr_dot[0]
    Ndot[layout.position(1), layout.elastic_in_phi(0)] = Rrq_dot[0]
    J = _loop_jacobian(R, r, config)
    J_dot = np.column_stack([E @ Rr_dot[1], -E @ Rr_dot[2]])
    G_dot = np.zeros((2, layout.num_dof))
    G_dot[:, 0] = E @ Rr_dot[0]
    G_dot[:, layout.elastic_in_phi(0)] = Rrq_dot[0]
    G_dot[:, layout.elastic_in_phi(1)] = Rrq_dot[1]
    G_dot[:, layout.elastic_in_phi(2)] = -Rrq_dot[2]
    Ntheta = np.vstack([N[layout.angle(1)], N[layout.angle(2)]])
    Ntheta_dot = -np.linalg.solve(J, J_dot @ Ntheta + G_dot)
    Ndot[layout.angle(1)] = Ntheta_dot[0]
    Ndot[layout.angle(2)] = Ntheta_dot[1]
    return Ndot
