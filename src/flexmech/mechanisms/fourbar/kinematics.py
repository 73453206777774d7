"""Kinematics of the flexible four-bar with the equivalent rigid-link system (Ch. 3).

ERLS (Sec. 3.2). Each link ``i`` has a floating frame at its proximal joint ``p_i`` turned by
``theta_i``; a material point at abscissa ``x`` is at ``rho_i = p_i + R(theta_i) r_i(x)``,
``r_i(x) = [x - s_i(x), u_i(x)]`` (eqs. 3.68-3.69). For the clamped-free crank ``theta_2`` is the
root tangent; for a pinned-pinned link ``u_i(0) = u_i(a_i) = 0``, so its frame axis is the chord,
the ERLS line. The ERLS crank is the line from ``O2`` to the crank tip: length ``a2'`` and angle
``psi2 = theta2 + phi2`` (eqs. 3.13-3.15, 3.42).

Extended coordinates (eqs. 3.72-3.74): ``Z = [z2, z3, z4]``, ``z_i = [x_i, y_i, theta_i, q_i]`` with
``q_i`` the nodal curvatures ``u''_i`` (empty for a rigid link). Independent coordinates
``phi = [theta2, q2, q3, q4]`` and speeds ``v = phi_dot`` (eq. 3.76).

Holonomic constraints (eq. 3.16 written on the links' frames), eight rows:

* ``p2 - O2 = 0``; ``p3 - p2 - R(theta2) r2(a2) = 0`` (coupler starts at the crank tip ``A``);
* ``p4 - O4 = 0``; ``p3 + R(theta3) r3(a3) - p4 - R(theta4) r4(a4) = 0`` (both reach ``B``).

Their Jacobian is the ``A`` of eq. (3.77).

Corrections to the printed thesis (checked in tests/mechanisms/fourbar/test_fourbar_kinematics.py):

* eqs. (3.15) and (3.43) print ``phi = atan(u / a')``; the angle between the undeformed axis and
  the ERLS line is ``atan2(u, a - s)`` (``sin(phi) = u / a'``). Eq. (3.45), the thesis' own rate
  ``phi_dot = ((a - s) u_dot + u s_dot) / a'^2``, is the derivative of ``atan2(u, a - s)`` and
  not of the printed form; we use ``atan2(u, a - s)``.
* the rates (3.54)-(3.67) are reproduced exactly by :func:`thesis_rate_coefficients`; with chord
  shortening of coupler and rocker (issue 4, item 5) they need the extra terms of ``a3'``,
  ``a4'``, which the general loop-closure Jacobian of :mod:`.noc` contains.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np
from numba.extending import register_jitable

from flexmech.errors import ModelError
from flexmech.mechanisms.fourbar.geometry import FourBar
from flexmech.mechanisms.links import E, rotation


def unit(theta: float) -> np.ndarray:
    """``e(theta) = [cos, sin]`` (2,)."""
    return np.array([np.cos(theta), np.sin(theta)])


# ---------------------------------------------------------------------------- link ends
@dataclass(frozen=True)
class LinkEnd:
    """Position of a link's distal joint in its own frame, ``r_i(a_i, q) = [a - s, u]``.

    ``s = q^T Upsilon q / 2`` when ``shortening`` (eq. 3.9), ``u = tip @ q`` (eq. 3.10; zero for
    a pinned-pinned link) and nothing elastic for a rigid link.
    """

    length: float
    num_elastic: int
    shortening: bool
    Upsilon: np.ndarray
    tip: np.ndarray

    def r(self, q: np.ndarray) -> np.ndarray:
        """``r(a, q)`` (2,) [m]."""
        s = 0.5 * q @ self.Upsilon @ q if self.shortening else 0.0
        return np.array([self.length - s, self.tip @ q])

    def r_q(self, q: np.ndarray) -> np.ndarray:
        """``dr/dq`` (2, nq): rows ``[-(Upsilon q)^T, tip^T]`` (eqs. 3.46-3.47)."""
        top = -(self.Upsilon @ q) if self.shortening else np.zeros(self.num_elastic)
        return np.vstack([top, self.tip])

    def r_qq(self, qdot: np.ndarray) -> np.ndarray:
        """Second directional derivative ``d2r/dq2 [qdot, qdot]`` (2,)."""
        s2 = qdot @ self.Upsilon @ qdot if self.shortening else 0.0
        return np.array([-s2, 0.0])

    def r_q_rate(self, qdot: np.ndarray) -> np.ndarray:
        """``d/dt (dr/dq)`` (2, nq) for coordinates moving at ``qdot``."""
        top = -(self.Upsilon @ qdot) if self.shortening else np.zeros(self.num_elastic)
        return np.vstack([top, np.zeros(self.num_elastic)])


@lru_cache(maxsize=64)
def link_ends(fourbar: FourBar) -> tuple[LinkEnd, LinkEnd, LinkEnd]:
    """The :class:`LinkEnd` of crank, coupler and rocker (precomputed spline integrals)."""
    ends = []
    for spec, beam, shortening in zip(fourbar.links, fourbar.beams, fourbar.shortening,
                                      strict=True):
        if beam is None:
            ends.append(LinkEnd(spec.length, 0, False, np.zeros((0, 0)), np.zeros(0)))
            continue
        tip = beam.shape(spec.length) if beam.boundary == "clamped-free" \
            else np.zeros(beam.num_coordinates)     # pinned-pinned: u(a) = 0 exactly
        ends.append(LinkEnd(spec.length, beam.num_coordinates, shortening, beam.Upsilon, tip))
    return tuple(ends)  # type: ignore[return-value]


# ---------------------------------------------------------------------------- layout
@dataclass(frozen=True)
class Layout:
    """Index map of the extended coordinates ``Z`` (eq. 3.74) and independent ones ``phi``."""

    num_elastic: tuple[int, int, int]

    @staticmethod
    def of(fourbar: FourBar) -> Layout:
        return _layout_of(fourbar)

    @cached_property
    def offsets(self) -> tuple[int, int, int]:
        n2, n3, _ = self.num_elastic
        return (0, 3 + n2, 6 + n2 + n3)

    @cached_property
    def size(self) -> int:
        """``N = 9 + sum nq`` extended coordinates."""
        return 9 + sum(self.num_elastic)

    @cached_property
    def num_dof(self) -> int:
        """``r = 1 + sum nq`` (eq. 3.78)."""
        return 1 + sum(self.num_elastic)

    def block(self, link: int) -> slice:
        """Slice of ``z_link`` in ``Z`` (link 0 = crank, 1 = coupler, 2 = rocker)."""
        start = self.offsets[link]
        return slice(start, start + 3 + self.num_elastic[link])

    def position(self, link: int) -> slice:
        return slice(self.offsets[link], self.offsets[link] + 2)

    def angle(self, link: int) -> int:
        return self.offsets[link] + 2

    def elastic(self, link: int) -> slice:
        start = self.offsets[link] + 3
        return slice(start, start + self.num_elastic[link])

    def elastic_in_phi(self, link: int) -> slice:
        """Slice of ``q_link`` in ``phi = [theta2, q2, q3, q4]``."""
        start = 1 + sum(self.num_elastic[:link])
        return slice(start, start + self.num_elastic[link])

    def split(self, phi: np.ndarray) -> tuple[float, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """``phi -> (theta2, (q2, q3, q4))``."""
        phi = np.asarray(phi, dtype=float)
        return float(phi[0]), tuple(phi[self.elastic_in_phi(i)] for i in range(3))  # type: ignore

    @cached_property
    def independent(self) -> np.ndarray:
        """Indices in ``Z`` of ``phi``'s entries."""
        idx = [self.angle(0)]
        for link in range(3):
            idx += list(range(self.elastic(link).start, self.elastic(link).stop))
        return np.array(idx, dtype=int)


@lru_cache(maxsize=64)
def _layout_of(fourbar: FourBar) -> Layout:
    return Layout(fourbar.num_elastic)


# ---------------------------------------------------------------------------- ERLS crank
@dataclass(frozen=True)
class EquivalentCrank:
    """The ERLS crank (eqs. 3.9-3.15, 3.42)."""

    shortening: float    #: ``s(a2)`` [m] (eq. 3.9)
    deflection: float    #: ``u(a2)`` [m] (eq. 3.10)
    length: float        #: ``a2'`` [m] (eqs. 3.13-3.14)
    angle_offset: float  #: ``phi2`` [rad] (corrected eq. 3.15)


def equivalent_crank(fourbar: FourBar, q2: np.ndarray) -> EquivalentCrank:
    """Axial shortening, tip deflection, ``a2'`` and ``phi2`` of the crank (eqs. 3.9-3.15).

    ``a2' = sqrt((a2 - s)^2 + u^2)`` (eq. 3.13), which expands to eq. (3.14);
    ``phi2 = atan2(u, a2 - s)`` (the thesis prints ``atan(u / a2')``, see the module notes).
    """
    end = link_ends(fourbar)[0]
    q2 = np.asarray(q2, dtype=float)
    r = end.r(q2)
    return EquivalentCrank(shortening=end.length - r[0], deflection=r[1],
                           length=float(np.hypot(r[0], r[1])),
                           angle_offset=float(np.arctan2(r[1], r[0])))


# ---------------------------------------------------------------------------- loop closure
@register_jitable
def erls_joint_angles(a1: float, a2: float, a3: float, a4: float, psi2: float, branch: int
                      ) -> tuple[float, float, float, float]:
    """Coupler and rocker angles of the ERLS (eqs. 3.17-3.34) and the discriminants of their
    equations: ``(theta3, theta4, disc3, disc4)``, an angle ``nan`` where its ``B^2 - AC < 0``
    (the loop cannot close). Scalars and ``math`` only, and ``register_jitable``: a plain
    function here, and compiled into the kernels of :mod:`flexmech.mechanisms.fourbar.compiled`
    from this very source.

    Eq. (3.31) as printed uses the same K as eq. (3.30); that pairs theta4 of one assembly with
    theta3 of its mirror image (loop residual ~1.3 m for Table 7.1, checked in
    test_fourbar_kinematics.py::test_printed_branch_pairing_mixes_the_assemblies). The same
    assembly needs -K in eq. (3.31).
    """
    c, s = math.cos(psi2), math.sin(psi2)
    k1 = (a1 * a1 + a2 * a2 - a3 * a3 + a4 * a4) / (2 * a2 * a4)    # eq. (3.19)
    k2 = a1 / a2                                                    # eq. (3.20)
    k3 = a1 / a4                                                    # eq. (3.21)
    k1p = (a1 * a1 + a2 * a2 + a3 * a3 - a4 * a4) / (2 * a2 * a3)   # eq. (3.22)
    k2p = a1 / a2                                                   # eq. (3.23)
    k3p = a1 / a3                                                   # eq. (3.24)
    theta4, disc4 = _half_angle(k1 - k2 + (1 - k3) * c, -s, k1 + k2 - (1 + k3) * c,
                                branch)                              # eqs. (3.27)-(3.30)
    theta3, disc3 = _half_angle(k1p + k2p - (k3p + 1) * c, s, k1p - k2p - (k3p - 1) * c,
                                -branch)                             # eqs. (3.31)-(3.34)
    return theta3, theta4, disc3, disc4


@register_jitable
def _half_angle(A: float, B: float, C: float, K: int) -> tuple[float, float]:
    """``(2 atan((-B + K sqrt(B^2 - AC)) / A), B^2 - AC)`` (eqs. 3.30-3.31), the angle ``nan``
    if the discriminant is negative beyond rounding; ``atan2`` keeps ``A = 0`` (the joint at
    +-pi) finite."""
    disc = B * B - A * C
    scale = max(abs(A), abs(B), abs(C), 1.0)
    if disc < -1e-12 * scale * scale:
        return math.nan, disc
    return 2.0 * math.atan2(-B + K * math.sqrt(max(disc, 0.0)), A), disc


def joint_angles(lengths: np.ndarray, psi2: float, branch: int,
                 theta2: float | None = None) -> tuple[float, float]:
    """Coupler and rocker angles ``(theta3, theta4)`` [rad] of the ERLS (eqs. 3.17-3.34),
    :func:`erls_joint_angles` with the failure as an error.

    Parameters
    ----------
    lengths : (4,) array
        ERLS lengths ``[a1, a2', a3', a4']`` [m] (``a3' = a3``, ``a4' = a4`` in the thesis).
    psi2 : float
        ERLS crank angle [rad] (eq. 3.42).
    branch : {+1, -1}
        ``K`` of eqs. (3.30)-(3.31).
    theta2 : float, optional
        Only for the error message.

    Raises
    ------
    ModelError
        When ``B^2 - AC < 0``: the loop cannot close at this crank angle.
    """
    a1, a2, a3, a4 = (float(v) for v in lengths)
    theta3, theta4, disc3, disc4 = erls_joint_angles(a1, a2, a3, a4, float(psi2), int(branch))
    where = psi2 if theta2 is None else theta2
    for angle, disc, what in ((theta4, disc4, "output (rocker)"), (theta3, disc3, "coupler")):
        if math.isnan(angle):
            raise ModelError(f"the loop cannot close at crank angle theta2 = {where:.6g} rad: "
                             f"B^2 - AC = {disc:.3g} < 0 in the {what} equation (eqs. "
                             "3.25-3.31); the crank cannot reach this angle with these link "
                             "lengths")
    return theta3, theta4


@dataclass(frozen=True)
class Configuration:
    """The configuration of the flexible four-bar for given independent coordinates.

    Attributes
    ----------
    phi : (r,) array
        ``[theta2, q2, q3, q4]``.
    theta : (3,) array
        Frame angles ``[theta2, theta3, theta4]`` [rad].
    q : tuple of arrays
        Curvatures ``(q2, q3, q4)`` [1/m].
    psi2 : float
        ERLS crank angle [rad].
    erls_lengths : (4,) array
        ``[a1, a2', a3', a4']`` [m].
    joints : (4, 2) array
        Positions of ``O2, A, B, O4`` [m].
    Z : (N,) array
        Extended coordinates (eqs. 3.72, 3.74).
    """

    phi: np.ndarray
    theta: np.ndarray
    q: tuple[np.ndarray, np.ndarray, np.ndarray]
    psi2: float
    erls_lengths: np.ndarray
    joints: np.ndarray
    Z: np.ndarray


def configuration(fourbar: FourBar, phi: np.ndarray) -> Configuration:
    """Solve the loop closure for ``phi = [theta2, q2, q3, q4]`` (eqs. 3.13-3.34, 3.72).

    Raises
    ------
    ModelError
        When the loop cannot close at this crank angle.
    """
    layout = Layout.of(fourbar)
    phi = np.asarray(phi, dtype=float)
    if phi.shape != (layout.num_dof,):
        raise ModelError(f"`phi` must have shape ({layout.num_dof},) = [theta2, q2, q3, q4] "
                         f"(got {phi.shape})")
    theta2, q = layout.split(phi)
    ends = link_ends(fourbar)
    crank_tip = rotation(theta2) @ ends[0].r(q[0])
    a2p = float(np.hypot(*crank_tip))
    psi2 = float(np.arctan2(crank_tip[1], crank_tip[0]))
    # Unwrap psi2 next to theta2 so that psi2 = theta2 + phi2 (eq. 3.42) holds literally.
    psi2 = theta2 + float(np.angle(np.exp(1j * (psi2 - theta2))))
    a3p = ends[1].r(q[1])[0]
    a4p = ends[2].r(q[2])[0]
    a1 = fourbar.ground_length
    lengths = np.array([a1, a2p, a3p, a4p])
    theta3, theta4 = joint_angles(lengths, psi2, fourbar.branch, theta2)
    O4 = np.array([a1, 0.0])
    B = O4 + a4p * unit(theta4)
    joints = np.array([[0.0, 0.0], crank_tip, B, O4])
    Z = np.zeros(layout.size)
    thetas = (theta2, theta3, theta4)
    origins = (joints[0], joints[1], joints[3])
    for link in range(3):
        Z[layout.position(link)] = origins[link]
        Z[layout.angle(link)] = thetas[link]
        Z[layout.elastic(link)] = q[link]
    return Configuration(phi=phi, theta=np.array(thetas), q=q, psi2=psi2, erls_lengths=lengths,
                         joints=joints, Z=Z)


# ---------------------------------------------------------------------------- constraints
def _unpack(layout: Layout, Z: np.ndarray):
    return [(Z[layout.position(i)], Z[layout.angle(i)], Z[layout.elastic(i)]) for i in range(3)]


def constraint_residual(fourbar: FourBar, Z: np.ndarray) -> np.ndarray:
    """The eight holonomic constraints ``Phi(Z)`` [m] (module docstring); zero when closed."""
    layout = Layout.of(fourbar)
    ends = link_ends(fourbar)
    (p2, t2, q2), (p3, t3, q3), (p4, t4, q4) = _unpack(layout, np.asarray(Z, dtype=float))
    O4 = np.array([fourbar.ground_length, 0.0])
    return np.concatenate([
        p2,
        p3 - p2 - rotation(t2) @ ends[0].r(q2),
        p4 - O4,
        p3 + rotation(t3) @ ends[1].r(q3) - p4 - rotation(t4) @ ends[2].r(q4),
    ])


def constraint_jacobian(fourbar: FourBar, Z: np.ndarray) -> np.ndarray:
    """``A = dPhi/dZ`` (8, N): the velocity constraints ``A Z_dot = 0`` of eq. (3.77)."""
    layout = Layout.of(fourbar)
    ends = link_ends(fourbar)
    parts = _unpack(layout, np.asarray(Z, dtype=float))
    A = np.zeros((8, layout.size))
    I2 = np.eye(2)
    A[0:2, layout.position(0)] = I2
    A[2:4, layout.position(1)] = I2
    A[2:4, layout.position(0)] = -I2
    _, t2, q2 = parts[0]
    R2 = rotation(t2)
    A[2:4, layout.angle(0)] = -E @ R2 @ ends[0].r(q2)
    A[2:4, layout.elastic(0)] = -R2 @ ends[0].r_q(q2)
    A[4:6, layout.position(2)] = I2
    A[6:8, layout.position(1)] = I2
    A[6:8, layout.position(2)] = -I2
    for link, sign in ((1, 1.0), (2, -1.0)):
        _, t, q = parts[link]
        R = rotation(t)
        A[6:8, layout.angle(link)] = sign * E @ R @ ends[link].r(q)
        A[6:8, layout.elastic(link)] = sign * R @ ends[link].r_q(q)
    return A


def constraint_bias(fourbar: FourBar, Z: np.ndarray, Zdot: np.ndarray) -> np.ndarray:
    """``A_dot Z_dot`` (8,) [m/s^2]: the velocity-quadratic part of ``d2 Phi/dt2``.

    With it the constraints at acceleration level read ``A Z_ddot = -A_dot Z_dot``. For a term
    ``R(theta) r(q)`` the part is ``R (-theta_dot^2 r + 2 theta_dot E r_q q_dot + r_qq[q_dot,
    q_dot])``.
    """
    layout = Layout.of(fourbar)
    ends = link_ends(fourbar)
    parts = _unpack(layout, np.asarray(Z, dtype=float))
    rates = _unpack(layout, np.asarray(Zdot, dtype=float))

    def term(link: int) -> np.ndarray:
        _, t, q = parts[link]
        _, w, qd = rates[link]
        end = ends[link]
        return rotation(t) @ (-w * w * end.r(q) + 2 * w * E @ (end.r_q(q) @ qd) + end.r_qq(qd))

    return np.concatenate([np.zeros(2), -term(0), np.zeros(2), term(1) - term(2)])


# ---------------------------------------------------------------------------- thesis rates
@dataclass(frozen=True)
class ThesisRates:
    """Coefficients of eqs. (3.54) and (3.65): ``theta4_dot = M1 theta2_dot + m1 . q2_dot``,
    ``theta3_dot = M2 theta2_dot + m2 . q2_dot``."""

    M1: float
    m1: np.ndarray
    M2: float
    m2: np.ndarray
    zeta: np.ndarray   #: eq. (3.41)
    eta: np.ndarray    #: eq. (3.49)


def thesis_rate_coefficients(fourbar: FourBar, config: Configuration) -> ThesisRates:
    """Joint-rate coefficients exactly as printed in eqs. (3.37)-(3.67).

    Valid for the thesis variant (``chord_shortening=False``: only ``a2'`` varies). With a rigid
    crank ``zeta``, ``eta``, ``m1`` and ``m2`` are empty.
    """
    if any(fourbar.shortening[1:]):
        raise ModelError("eqs. (3.54)-(3.67) assume a3' = a3 and a4' = a4; "
                         "use the NOC of flexmech.mechanisms.fourbar.noc with chord shortening")
    end = link_ends(fourbar)[0]
    a1, a2p, a3, a4 = config.erls_lengths
    a2 = fourbar.crank.length
    q2 = config.q[0]
    Ups, Theta = end.Upsilon, np.outer(end.tip, end.tip)
    if not end.shortening:
        Ups = np.zeros_like(Theta)
    theta3, theta4 = config.theta[1], config.theta[2]
    psi2 = config.psi2
    k2 = a1 / a2p
    k3, k3p = a1 / a4, a1 / a3
    t1 = ((a1**2 + a4**2) - (a2p**2 + a3**2)) / (2 * a4 * a2p**3)        # eq. (3.39)
    t2 = a1 / a2p**3                                                     # eq. (3.40)
    t3 = ((a1**2 + a3**2) - (a2p**2 + a4**2)) / (2 * a3 * a2p**3)        # eq. (3.60)
    Uq = Ups @ q2
    zeta = ((a2 * Ups - Theta) - 0.5 * np.outer(Uq, Uq)) @ q2             # eq. (3.41)
    eps = end.tip
    eta = ((a2 - 0.5 * q2 @ Uq) * eps + Uq * (q2 @ eps)) / a2p**2         # eq. (3.49)
    N1 = k2 * np.sin(theta4) - np.sin(theta4 - psi2)                     # eq. (3.50)
    N2 = k3 * np.sin(psi2) - np.sin(theta4 - psi2)                       # eq. (3.51)
    N1p = -k2 * np.sin(theta3) - np.sin(psi2 - theta3)                   # eq. (3.61)
    N2p = k3p * np.sin(psi2) - np.sin(psi2 - theta3)                     # eq. (3.62)
    M1 = N2 / N1                                                         # eq. (3.55)
    m1 = ((t1 + t2 * np.cos(theta4)) * zeta + N2 * eta) / N1             # eq. (3.56)
    M2 = N2p / N1p                                                       # eq. (3.66)
    m2 = ((t3 - t2 * np.cos(theta3)) * zeta + N2p * eta) / N1p           # eq. (3.67)
    return ThesisRates(float(M1), m1, float(M2), m2, zeta, eta)
