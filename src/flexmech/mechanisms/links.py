"""Dynamics of one unconstrained link in its floating (ERLS) frame (Sec. 4.2, Tables 4.1-4.2).

Kinematics (eqs. 3.1-3.15, 4.9-4.10). A link has the extended coordinates
``z = [x_p, y_p, theta, q]``: the inertial position ``p`` [m] of its proximal joint (the origin
of the equivalent-rigid-link-system frame), the angle ``theta`` [rad] of the frame axis and the
nodal curvatures ``q`` [1/m] of its :class:`~flexmech.beams.CubicSplineBeam` (``q`` is empty for
a rigid link). The material point of undeformed abscissa ``x`` is at

    rho(x) = p + R(theta) r(x),      r(x) = [x - s(x, q), u(x, q)],
    u(x, q) = Phi(x) q,              s(x, q) = 1/2 q^T S(x) q,   S(x) = int_0^x Phi'^T Phi' dx,

``s`` being the axial shortening of an inextensible beam (eqs. 3.5, 4.9-4.10; ``S(L) = Upsilon``)
when ``axial_shortening`` is on, and ``s = 0`` otherwise.

Kinetic energy (eq. 4.1 with point masses). With ``E = [[0, -1], [1, 0]]`` (``dR/dtheta = R E``)

    rho_dot = J(x, z) z_dot,  J = [I_2, R E r, R B],  B(x, q) = dr/dq = [[-q^T S(x)], [Phi(x)]],

so ``T = 1/2 z_dot^T M(z) z_dot`` with ``M = int m J^T J dx + sum_j m_j J(x_j)^T J(x_j)``:

    M_pp     = m_tot I_2                       M_p,theta = R E int m r       M_pq = R int m B
    M_theta  = int m |r|^2 = int m ((x - s)^2 + u^2)
    M_theta,q = int m (E r)^T B = int m (u q^T S + (x - s) Phi)
    M_qq     = int m B^T B = int m (Phi^T Phi + S q q^T S)

(``int m`` stands for the line integral plus the point masses). Because ``rho`` depends on ``z``
alone, Lagrange's equations (4.42) reduce to ``sum m J^T rho_ddot``, i.e.
``M z_ddot + h = w`` with

    h(z, z_dot) = M_dot z_dot - dT/dz = int m J^T (J_dot z_dot),
    J_dot z_dot = R g,  g = -theta_dot^2 r + 2 theta_dot E r_dot + [-q_dot^T S q_dot, 0],
    r_dot = [-q^T S q_dot, Phi q_dot]

(centripetal, Coriolis and the shortening's own quadratic-velocity term). This equals
``(M_dot + D - Phi_4.45) q_dot`` of eqs. (4.43)-(4.45) without the damping; the elastic and
dissipative forces ``[0, 0, 0, Omega q + Lambda q_dot]`` follow from eqs. (4.2)-(4.3),
(4.20)-(4.30) and (4.35)-(4.41).

Quadrature. The integrals are sums over Gauss-Legendre points (``max(6, beam.quadrature_points)``
per spline interval) plus the two point masses, which enter as extra points of weight
``proximal_mass`` at ``x = 0`` and ``distal_mass`` at ``x = L``. On each interval ``Phi`` is cubic
and ``S`` of degree 5, so every integrand is a polynomial of degree <= 10 and the 6-point rule
is exact: the matrices are the exact integrals of the continuous expressions of Tables 4.1-4.2.
All state-independent arrays are built once, at construction; a call costs ``O(K nq^2)`` array
operations for ``K`` quadrature points.

Differences from the printed thesis (checked term by term against the derivation above and, in
``tests/mechanisms/test_links.py``, against a numerical differentiation of ``T``):

* Eq. (4.11) and the discretized column of Table 4.1 take the shortening as constant between two
  supporting points (its value at the left node, ``sum_{k<j} Upsilon_k``). This is an
  approximation that vanishes only as the nodes get denser (on the first interval it sets
  ``s = 0``). Here ``s(x)`` is integrated exactly; ``shortening_profile="nodal"`` keeps the
  printed approximation for comparison. The continuous column of Table 4.1 agrees with
  ``M`` above for ``p`` fixed: ``gamma = gamma_1 - gamma_2 + gamma_3 + gamma_4`` is ``M_theta``,
  ``gamma'_1 + gamma'_2 - gamma'_3`` (``int m (u s_dot + x u_dot - s u_dot)``) is
  ``M_theta,q q_dot`` and ``Gamma_1 + Gamma_2`` is ``M_qq``.
* Table 4.1 (the crank) has no ``p`` terms because the crank pivots on the ground; here ``p`` is
  kept so that one model serves every link (for a ground pivot those rows carry the reaction).
* Eq. (4.4) and Table 4.2 write the ``p_dot`` couplings as ``p_dot^T E r`` and
  ``[0, 1] int m Phi``, i.e. with ``p_dot`` resolved in the link frame. With ``p`` inertial, as
  here, they carry the rotation: ``M_p,theta = R E int m r``, ``M_pq = R int m B``.
  Table 4.2's ``Gamma_1`` entry prints ``C_j`` where ``Delta_j`` is meant (OCR).
* Table 4.2 has no shortening terms (the thesis keeps pinned-pinned chords rigid, end of
  Sec. 3.3.1). With ``axial_shortening=True`` a pinned-pinned link gets the same terms as the
  crank, which pulls its distal joint in by ``s(L)`` (issue 4, item 5, "chord shortening").

Symbol table
------------
| Quantity                          | Symbol     | Code name                 | Unit     |
|-----------------------------------|------------|---------------------------|----------|
| link length                       | a_i        | ``length``                | m        |
| proximal joint position           | p_i        | ``z[0:2]``                | m        |
| ERLS angle                        | theta_i    | ``z[2]``                  | rad      |
| nodal curvatures                  | u''_i, q   | ``z[3:]``                 | 1/m      |
| axial shortening at x             | s(x, t)    | ``shortening(x, q)``      | m        |
| shortening matrix                 | Upsilon_i  | ``beam.Upsilon``          | m        |
| mass / stiffness / damping        | M_i,K_i,D_i| ``mass_matrix``, ...      | SI       |
| damping model, its parameter      | c, eta, zeta | ``beam.properties``     | N s, s, -|
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from flexmech.beams.splines import CubicSplineBeam
from flexmech.errors import ConfigError, field_error, is_finite_number

#: 90-degree rotation ``E`` (eq. 3.71).
E = np.array([[0.0, -1.0], [1.0, 0.0]])

#: ``s(x)`` exact, or held at its left-node value between supporting points (eq. 4.11).
SHORTENING_PROFILES = ("exact", "nodal")


def rotation(theta: float) -> np.ndarray:
    """``R(theta)``, the (2, 2) planar rotation."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


@dataclass(frozen=True)
class _Quadrature:
    """State-independent arrays at the K integration points (line quadrature + point masses)."""

    x: np.ndarray          # (K,) abscissae [m]
    w: np.ndarray          # (K,) mass weights [kg]
    Phi: np.ndarray        # (K, nq) shape functions
    S: np.ndarray          # (K, nq, nq) shortening matrices S(x_k) (zeros without shortening)
    mass: float            # sum w
    Gamma: np.ndarray      # (nq, nq) sum w Phi^T Phi
    int_Phi: np.ndarray    # (nq,) sum w Phi
    int_S: np.ndarray      # (nq, nq) sum w S


@dataclass(frozen=True)
class LinkModel:
    """Per-link kinetic and potential energy and Rayleigh dissipation (Sec. 4.2).

    Parameters
    ----------
    length : float
        ``a_i`` [m].
    beam : CubicSplineBeam or None
        Spline discretization of the flexible link (its ``properties.length`` must equal
        ``length``); ``None`` for a rigid link.
    mass_per_length : float
        [kg/m]. Used for a rigid link; for a flexible link it must equal
        ``beam.properties.mass_per_length`` (the beam's ``mass_at`` is what is integrated).
    axial_shortening : bool
        Include the shortening ``s(x, q)`` of eq. (4.10) in the kinematics and the energy.
    shortening_profile : {"exact", "nodal"}
        ``"exact"``: ``s(x)`` integrated exactly. ``"nodal"``: the thesis' approximation
        (eq. 4.11, Table 4.1) holding ``s`` at its left-node value on each interval, kept to
        reproduce the printed model. The distal joint is a node, so both give the same
        kinematics at ``x = L``; they differ in the kinetic energy and at interior points.
    proximal_mass, distal_mass : float
        Point masses [kg] at ``x = 0`` and at the distal joint (``x = length``, deformed position).

    Notes
    -----
    The model holds parameters only; the state ``(z, z_dot)`` is passed to every method.
    """

    length: float
    beam: CubicSplineBeam | None
    mass_per_length: float
    axial_shortening: bool = False
    proximal_mass: float = 0.0
    distal_mass: float = 0.0
    shortening_profile: str = "exact"
    _quad: _Quadrature = field(init=False, repr=False, compare=False)
    _Omega: np.ndarray = field(init=False, repr=False, compare=False)
    _Lambda: np.ndarray = field(init=False, repr=False, compare=False)
    _tip_Phi: np.ndarray = field(init=False, repr=False, compare=False)
    _tip_S: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        self._validate()
        object.__setattr__(self, "axial_shortening", bool(self.axial_shortening))
        nq = self.num_elastic
        beam = self.beam
        if beam is None:
            # Rigid link: r = [x, 0]; two Gauss points integrate 1, x, x^2 exactly.
            g, gw = np.polynomial.legendre.leggauss(2)
            xs = self.length / 2 * (g + 1)
            ws = self.length / 2 * gw * self.mass_per_length
            Phi_line = np.zeros((xs.size, 0))
            S_line = np.zeros((xs.size, 0, 0))
            Omega = Lambda = np.zeros((0, 0))
            tip_Phi, tip_S = np.zeros(0), np.zeros((0, 0))
        else:
            order = max(6, beam.quadrature_points)
            g, gw = np.polynomial.legendre.leggauss(order)
            a, b = beam.x[:-1, None], beam.x[1:, None]
            xs = ((a + b) / 2 + (b - a) / 2 * g).ravel()
            ws = ((b - a) / 2 * gw).ravel() * beam.properties.mass_at(xs)
            Phi_line = beam.shape(xs)
            if self.axial_shortening:
                S_line = _cumulative_shortening(beam, xs,
                                                nodal=self.shortening_profile == "nodal")
                tip_S = beam.Upsilon
            else:
                S_line = np.zeros((xs.size, nq, nq))
                tip_S = np.zeros((nq, nq))
            Omega = beam.Omega
            tip_Phi = beam.shape(self.length)
        # Point masses are two more quadrature points: rho(0) = p, rho(L) = distal joint.
        x = np.concatenate([xs, [0.0, self.length]])
        w = np.concatenate([ws, [self.proximal_mass, self.distal_mass]])
        Phi = np.vstack([Phi_line, np.zeros((1, nq)), tip_Phi[None, :]])
        S = np.concatenate([S_line, np.zeros((1, nq, nq)), tip_S[None]], axis=0)
        keep = w > 0
        x, w, Phi, S = x[keep], w[keep], Phi[keep], S[keep]
        quad = _Quadrature(
            x=x, w=w, Phi=Phi, S=S, mass=float(w.sum()),
            Gamma=_sym((Phi * w[:, None]).T @ Phi), int_Phi=w @ Phi,
            int_S=_sym(np.einsum("k,kij->ij", w, S)),
        )
        if beam is not None:
            # Modal damping is defined on the modes of this link with its joint masses (its own
            # free-vibration problem in the floating frame); the other models ignore the mass.
            Lambda = beam.damping_matrix(mass=quad.Gamma)
        object.__setattr__(self, "_quad", quad)
        object.__setattr__(self, "_Omega", Omega)
        object.__setattr__(self, "_Lambda", Lambda)
        object.__setattr__(self, "_tip_Phi", tip_Phi)
        object.__setattr__(self, "_tip_S", tip_S)

    def _validate(self) -> None:
        problems = []
        if not is_finite_number(self.length) or self.length <= 0:
            problems.append(field_error("length", "must be a positive finite number", self.length))
        if not is_finite_number(self.mass_per_length) or self.mass_per_length <= 0:
            problems.append(field_error("mass_per_length", "must be a positive finite number",
                                        self.mass_per_length))
        for name in ("proximal_mass", "distal_mass"):
            value = getattr(self, name)
            if not is_finite_number(value) or value < 0:
                problems.append(field_error(name, "must be a non-negative finite number", value))
        if self.beam is not None:
            if not isinstance(self.beam, CubicSplineBeam):
                problems.append(field_error("beam", "must be a CubicSplineBeam or None",
                                            type(self.beam).__name__))
            else:
                props = self.beam.properties
                if is_finite_number(self.length) and not math.isclose(props.length, self.length,
                                                             rel_tol=1e-12):
                    problems.append(field_error(
                        "length", f"must equal the beam's length {props.length}", self.length,
                        "build the CubicSplineBeam from the same BeamProperties"))
                if is_finite_number(self.mass_per_length) and not math.isclose(
                        props.mass_per_length, self.mass_per_length, rel_tol=1e-12):
                    problems.append(field_error(
                        "mass_per_length",
                        f"must equal the beam's mass_per_length {props.mass_per_length}",
                        self.mass_per_length, "pass beam.properties.mass_per_length"))
        if self.shortening_profile not in SHORTENING_PROFILES:
            problems.append(field_error("shortening_profile",
                                        f"must be one of {SHORTENING_PROFILES}",
                                        self.shortening_profile))
        if self.beam is None and self.axial_shortening:
            problems.append(field_error("axial_shortening", "needs a flexible link (beam given)",
                                        True, "set axial_shortening=False for a rigid link"))
        if problems:
            raise ConfigError(problems)

    # ------------------------------------------------------------------ sizes
    @property
    def num_elastic(self) -> int:
        """``nq``, the number of curvature coordinates (0 for a rigid link)."""
        return 0 if self.beam is None else self.beam.num_coordinates

    @property
    def num_coordinates(self) -> int:
        """``3 + nq``: ``[x_p, y_p, theta, q]``."""
        return 3 + self.num_elastic

    @property
    def mass(self) -> float:
        """Total mass of the link with its point masses [kg]."""
        return self._quad.mass

    @property
    def stiffness(self) -> np.ndarray:
        """``Omega`` (eqs. 4.25, 4.40), (nq, nq) [N m^3 per (1/m)^2 = N m^3]."""
        return self._Omega

    @property
    def damping(self) -> np.ndarray:
        """``Lambda`` (eqs. 4.30, 4.41) of the beam's ``damping_model``, (nq, nq) [N m^3 s].

        Slope-rate (eq. 4.3) and Kelvin-Voigt are the beam's own matrices
        (:meth:`CubicSplineBeam.damping_matrix`); modal damping puts its ratio on the modes of
        ``(stiffness, M_qq)`` with ``M_qq = Gamma`` plus this link's joint masses, i.e. the
        link's free vibration with its boundary conditions in its floating frame.
        """
        return self._Lambda

    # ------------------------------------------------------------------ kinematics
    def _split(self, z: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
        z = np.asarray(z, dtype=float)
        if z.shape != (self.num_coordinates,):
            raise ValueError(f"`z` must have shape ({self.num_coordinates},) "
                             f"(got {z.shape}); z = [x_p, y_p, theta, q]")
        return z[:2], float(z[2]), z[3:]

    def shortening(self, x: float, q: np.ndarray) -> float:
        """Axial shortening ``s(x, q) = 1/2 q^T S(x) q`` (eq. 4.10) [m]; 0 when off."""
        if not self.axial_shortening:
            return 0.0
        q = np.asarray(q, dtype=float)
        return 0.5 * float(q @ self._shortening_matrix_at(x) @ q)

    def _shortening_matrix_at(self, x: float) -> np.ndarray:
        """``S(x)`` of eq. (4.10), (nq, nq); ``Upsilon`` at the distal joint."""
        if x >= self.length:
            return self._tip_S
        return _cumulative_shortening(self.beam, np.array([float(x)]),
                                      nodal=self.shortening_profile == "nodal")[0]

    def deflection(self, x: float, q: np.ndarray) -> float:
        """Transverse deflection ``u(x, q) = Phi(x) q`` in the link frame [m]."""
        if self.beam is None:
            return 0.0
        return float(self.beam.shape(float(x)) @ np.asarray(q, dtype=float))

    def local_position(self, x: float, q: np.ndarray) -> np.ndarray:
        """``r(x) = [x - s(x, q), u(x, q)]`` in the link frame, (2,) [m]."""
        return self.local_positions(np.array([float(x)]), q)[0]

    def local_positions(self, xs: np.ndarray, q: np.ndarray) -> np.ndarray:
        """:meth:`local_position` at many abscissae and many states at once.

        Parameters
        ----------
        xs : (P,) array
            Abscissae in ``[0, length]`` [m].
        q : (..., nq) array
            Curvature coordinates [1/m], any leading (e.g. time) dimensions.

        Returns
        -------
        (..., P, 2) array
            ``r(x_k) = [x_k - s(x_k, q), Phi(x_k) q]`` [m] (eqs. 3.68-3.69, 4.10), the same
            ``Phi`` and ``S(x)`` as :meth:`shortening` and :meth:`deflection`.
        """
        xs = np.asarray(xs, dtype=float)
        q = np.asarray(q, dtype=float)
        lead = q.shape[:-1]
        if self.beam is None:
            along = np.broadcast_to(xs, (*lead, xs.size))
            return np.stack([along, np.zeros_like(along)], axis=-1)
        u = q @ self.beam.shape(xs).T                                   # (..., P)
        if self.axial_shortening:
            S = np.stack([self._shortening_matrix_at(x) for x in xs])   # (P, nq, nq)
            s = 0.5 * np.einsum("...i,kij,...j->...k", q, S, q)
        else:
            s = np.zeros_like(u)
        return np.stack([xs - s, u], axis=-1)

    def point_position(self, x: float, z: np.ndarray) -> np.ndarray:
        """Inertial position ``rho(x) = p + R(theta) r(x)`` of the point at ``x``, (2,) [m]."""
        p, theta, q = self._split(z)
        return p + rotation(theta) @ self.local_position(x, q)

    def distal_joint(self, z: np.ndarray) -> np.ndarray:
        """Inertial position of the distal joint, ``point_position(length, z)``, (2,) [m]."""
        p, theta, q = self._split(z)
        r = np.array([self.length - 0.5 * q @ self._tip_S @ q, self._tip_Phi @ q])
        return p + rotation(theta) @ r

    def distal_jacobian(self, z: np.ndarray) -> np.ndarray:
        """``d rho(L) / dz``, (2, nz): distal joint velocity ``= distal_jacobian(z) @ z_dot``."""
        p, theta, q = self._split(z)
        R = rotation(theta)
        r = np.array([self.length - 0.5 * q @ self._tip_S @ q, self._tip_Phi @ q])
        B = np.vstack([-(self._tip_S @ q), self._tip_Phi])
        return np.hstack([np.eye(2), (R @ E @ r)[:, None], R @ B])

    def distal_bias_acceleration(self, z: np.ndarray, zdot: np.ndarray) -> np.ndarray:
        """``J_dot(L) z_dot``, (2,) [m/s^2]: distal joint acceleration at ``z_ddot = 0``."""
        p, theta, q = self._split(z)
        zdot = np.asarray(zdot, dtype=float)
        omega, qdot = zdot[2], zdot[3:]
        Sq = self._tip_S @ q
        r = np.array([self.length - 0.5 * q @ Sq, self._tip_Phi @ q])
        rdot = np.array([-(Sq @ qdot), self._tip_Phi @ qdot])
        g = -omega**2 * r + 2 * omega * (E @ rdot) + np.array([-(qdot @ self._tip_S @ qdot), 0.0])
        return rotation(theta) @ g

    # ------------------------------------------------------------------ dynamics
    def _state_arrays(self, q: np.ndarray):  # used by angular_momentum
        Q = self._quad
        Sq = Q.S @ q                       # (K, nq): S(x_k) q
        s = 0.5 * (Sq @ q)                 # (K,)
        u = Q.Phi @ q                      # (K,)
        return Sq, s, u

    def mass_matrix(self, z: np.ndarray) -> np.ndarray:
        """``M(z)`` with ``T = 1/2 z_dot^T M z_dot`` (eqs. 4.15-4.16, 4.33-4.34), (nz, nz).

        Symmetric positive definite; units mix kg, kg m, kg m^2 by block.
        """
        return self._inertia(z, None)[0]

    def velocity_forces(self, z: np.ndarray, zdot: np.ndarray) -> np.ndarray:
        """``h = M_dot z_dot - dT/dz = int m J^T (J_dot z_dot)`` (eqs. 4.43-4.45), (nz,).

        Centrifugal, Coriolis and gyroscopic terms, including those of the shortening
        (``-q_dot^T S q_dot`` and ``-2 theta_dot s_dot``), which carry the centrifugal stiffening.
        """
        return self._inertia(z, zdot, mass=False)[1]

    def inertia_terms(self, z: np.ndarray, zdot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(mass_matrix(z), velocity_forces(z, zdot))`` sharing one pass over the points."""
        return self._inertia(z, zdot)

    def _inertia(self, z: np.ndarray, zdot: np.ndarray | None,
                 mass: bool = True) -> tuple[np.ndarray | None, np.ndarray | None]:
        p, theta, q = self._split(z)
        Q = self._quad
        w = Q.w
        shortening = self.axial_shortening
        if shortening:
            Sq = Q.S @ q                   # (K, nq): S(x_k) q
            xs = Q.x - 0.5 * (Sq @ q)      # (K,): x - s(x)
        else:
            Sq, xs = None, Q.x
        u = Q.Phi @ q                      # (K,)
        R = rotation(theta)
        nz = self.num_coordinates
        M = h = None
        if mass:
            M = np.empty((nz, nz))
            M[:2, :2] = Q.mass * np.eye(2)
            wxs, wu = w * xs, w * u
            M[:2, 2] = R @ np.array([-wu.sum(), wxs.sum()])           # R E int m r
            M[2, 2] = wxs @ xs + wu @ u                               # int m |r|^2
            M[2, 3:] = wxs @ Q.Phi                                    # int m (E r)^T B
            M[3:, 3:] = Q.Gamma                                       # int m B^T B
            if shortening:
                M[:2, 3:] = R @ np.vstack([-(w @ Sq), Q.int_Phi])     # R int m B
                M[2, 3:] += wu @ Sq
                SwS = (Sq * w[:, None]).T @ Sq
                M[3:, 3:] += 0.5 * (SwS + SwS.T)   # exactly symmetric, not just to rounding
            else:
                M[:2, 3:] = R[:, 1:] * Q.int_Phi
            M[2:, :2] = M[:2, 2:].T
            M[3:, 2] = M[2, 3:]
        if zdot is not None:
            zdot = np.asarray(zdot, dtype=float)
            omega, qdot = float(zdot[2]), zdot[3:]
            udot = Q.Phi @ qdot
            # g = J_dot z_dot in the link frame:
            # -omega^2 r + 2 omega E r_dot + [-qdot^T S qdot, 0], r_dot = [-sdot, udot].
            g1 = -omega**2 * xs - 2 * omega * udot
            g2 = -omega**2 * u
            if shortening:
                sdot = Sq @ qdot
                g1 = g1 - (Q.S @ qdot) @ qdot
                g2 = g2 - 2 * omega * sdot
            wg1, wg2 = w * g1, w * g2
            h = np.empty(nz)
            h[:2] = R @ np.array([wg1.sum(), wg2.sum()])
            h[2] = wg2 @ xs - wg1 @ u                                 # (E r)^T g
            h[3:] = wg2 @ Q.Phi                                       # B^T g
            if shortening:
                h[3:] -= wg1 @ Sq
        return M, h

    def elastic_forces(self, z: np.ndarray, zdot: np.ndarray) -> np.ndarray:
        """``[0, 0, 0, Omega q + Lambda q_dot]`` = dV/dz + dD/dz_dot (eqs. 4.23-4.30), (nz,)."""
        p, theta, q = self._split(z)
        qdot = np.asarray(zdot, dtype=float)[3:]
        f = np.zeros(self.num_coordinates)
        f[3:] = self._Omega @ q + self._Lambda @ qdot
        return f

    def kinetic_energy(self, z: np.ndarray, zdot: np.ndarray) -> float:
        """``T = 1/2 z_dot^T M z_dot`` (eq. 4.1 plus point masses) [J]."""
        zdot = np.asarray(zdot, dtype=float)
        return 0.5 * float(zdot @ self.mass_matrix(z) @ zdot)

    def potential_energy(self, z: np.ndarray) -> float:
        """``V = 1/2 q^T Omega q`` (eqs. 4.2, 4.21, 4.35) [J]."""
        q = self._split(z)[2]
        return 0.5 * float(q @ self._Omega @ q)

    def dissipation(self, zdot: np.ndarray) -> float:
        """Rayleigh function ``D = 1/2 q_dot^T Lambda q_dot`` (eqs. 4.3, 4.26-4.28) [W]."""
        qdot = np.asarray(zdot, dtype=float)[3:]
        return 0.5 * float(qdot @ self._Lambda @ qdot)

    def linear_momentum(self, z: np.ndarray, zdot: np.ndarray) -> np.ndarray:
        """``int m rho_dot`` = first two rows of ``M z_dot``, (2,) [kg m/s]."""
        return self.mass_matrix(z)[:2] @ np.asarray(zdot, dtype=float)

    def angular_momentum(self, z: np.ndarray, zdot: np.ndarray) -> float:
        """``int m rho x rho_dot`` about the inertial origin [kg m^2/s]."""
        p, theta, q = self._split(z)
        zdot = np.asarray(zdot, dtype=float)
        pdot, omega, qdot = zdot[:2], float(zdot[2]), zdot[3:]
        Q = self._quad
        Sq, s, u = self._state_arrays(q)
        R = rotation(theta)
        r = np.stack([Q.x - s, u], axis=1)                   # (K, 2)
        rdot = np.stack([-(Sq @ qdot), Q.Phi @ qdot], axis=1)
        rho = p + r @ R.T
        rhodot = pdot + (omega * (r @ E.T) + rdot) @ R.T
        return float(Q.w @ (rho[:, 0] * rhodot[:, 1] - rho[:, 1] * rhodot[:, 0]))

    def accelerations(self, z: np.ndarray, zdot: np.ndarray,
                      w: np.ndarray | None = None) -> np.ndarray:
        """``z_ddot`` of the free link: ``M z_ddot = w - h - f_elastic`` (eq. 4.43), (nz,)."""
        rhs = -self.velocity_forces(z, zdot) - self.elastic_forces(z, zdot)
        if w is not None:
            rhs = rhs + np.asarray(w, dtype=float)
        return np.linalg.solve(self.mass_matrix(z), rhs)


def _cumulative_shortening(beam: CubicSplineBeam, xs: np.ndarray,
                           nodal: bool = False) -> np.ndarray:
    """``S(x_k) = int_0^{x_k} Phi'^T Phi' dx`` at every point, (K, nq, nq)
    (:meth:`CubicSplineBeam.shortening_matrix`). ``nodal``: the thesis' eq. (4.11),
    ``S(x_k) = S(x_r)`` at the node ``x_r`` on the left of ``x_k``."""
    if nodal:
        xs = beam.x[np.array([int(beam.interval_of(float(x))) for x in xs])]
    return np.stack([beam.shortening_matrix(float(x)) for x in xs])


def _sym(matrix: np.ndarray) -> np.ndarray:
    return 0.5 * (matrix + matrix.T)


