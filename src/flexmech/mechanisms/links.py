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

Compiled terms (end of this module). The same ``M`` and ``h + f`` as scalar Numba kernels
(:func:`_link_terms`) over the links' arrays laid out once by :func:`link_tables`, which every
compiled mechanism (:mod:`flexmech.mechanisms.fourbar.compiled`) assembles: a change of a
link's terms is made here, in both forms, and ``tests/mechanisms/fourbar/test_compiled.py``
holds the two to 1e-12. Not the same code: the kernels sum the shortening by polynomials of
each spline interval (:func:`_link_quadrature`) and a link that does not shorten by its
constant moments (:func:`_link_moments`), which the array form above does not need.

* **Shortening in ``O(K nq)`` a link, plus one rank-4 update a spline interval.** On interval
  ``e`` the slope is ``Phi'(x_e + t) = alpha_e + beta_e t + gamma_e t^2`` (the spline's own
  coefficients), so with ``g = Phi' q = a + b t + c t^2`` the shortening matrix of eq. (4.10) at
  a point of the interval applies as ``S(x) q = S(x_e) q + alpha_e F0(t) + beta_e F1(t) +
  gamma_e F2(t)``, ``F_j(t) = int_0^t s^j g ds``, and ``q^T S(x) q = q^T S(x_e) q + int_0^t g^2
  ds``: polynomials in ``t`` whose coefficients are computed once an interval. Every ``S(x_k)
  q`` of the interval lies in the span of ``V_e = [S(x_e) q, alpha_e, beta_e, gamma_e]``, so the
  quadrature's ``sum_k w_k (S_k q)(S_k q)^T`` is ``V_e G_e V_e^T`` with ``G_e (4, 4)``. This
  replaces the ``3 K nq^2`` of applying each ``(nq, nq)`` matrix ``S(x_k)`` (17 nodes: ``K =
  97``), and :func:`link_tables` checks the polynomials against ``S(x_k)`` of the array form.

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
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from flexmech._kernels import kernel, table_view
from flexmech.beams.splines import CubicSplineBeam
from flexmech.errors import ConfigError, ModelError, field_error, is_finite_number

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
    (:meth:`CubicSplineBeam.shortening_matrices`). ``nodal``: the thesis' eq. (4.11),
    ``S(x_k) = S(x_r)`` at the node ``x_r`` on the left of ``x_k``."""
    if nodal:
        xs = beam.x[beam.interval_of(np.asarray(xs, dtype=float))]
    return beam.shortening_matrices(xs)


def _sym(matrix: np.ndarray) -> np.ndarray:
    return 0.5 * (matrix + matrix.T)


# ============================================================================ compiled terms
#: Columns of a link's row of the integer and float tables (:attr:`LinkTables.ints`,
#: :attr:`LinkTables.floats`): its curvatures ``nq``, integration points ``K``, whether it
#: shortens (eq. 4.10), intervals ``E`` of its shortening polynomials (0: none); its length
#: ``a`` [m], mass ``sum w`` [kg], ``m1 = sum w x`` [kg m], ``m2 = sum w x^2`` [kg m^2].
NQ, POINTS, SHORTENS, INTERVALS = range(4)
LENGTH, MASS, FIRST_MOMENT, SECOND_MOMENT = range(4)

#: The link tables, by their row of a compiled mechanism's layout (stacked over the links,
#: zero-padded; :func:`link_tables` fills them): integration points ``x (L, K)`` [m] and mass
#: weights ``w (L, K)`` [kg], shape functions ``Phi (L, K, nq)`` at the points, the shortening
#: polynomials of :func:`_shortening_polynomials` (``slopes (L, E, 3, nq)``, ``t_powers (L, K,
#: 5)``, ``h_powers (L, E, 5)``), ``Gamma = sum w Phi^T Phi (L, nq, nq)``, ``int_Phi = sum w
#: Phi (L, nq)``, stiffness ``Omega`` and damping ``Lambda (L, nq, nq)`` (eqs. 4.25, 4.30,
#: 4.40, 4.41; zero damping without it), ``x_Phi = sum w x Phi (L, nq)``.
(T_X, T_W, T_PHI, T_SLOPES, T_T_POWERS, T_H_POWERS, T_GAMMA, T_INT_PHI, T_OMEGA, T_LAMBDA,
 T_X_PHI) = range(11)

#: The scratch of the link terms, by its row of the layout: ``M_i``, ``h_i + f_i``, and the
#: shortening quadrature's (eq. 4.10; :attr:`LinkTables.scratch` sizes them).
(W_M_LINK, W_H_LINK, W_PRIMITIVES, W_SLOPE_COEF, W_S_Q, W_S_FORMS, W_G_E, W_Z_E,
 W_U_E) = range(11, 20)

#: Rows of a layout that the link terms name (a mechanism's own rows follow).
LINK_ROWS = W_U_E + 1

#: ``_wN(ws, meta, j)``: the ``N``-D view of row ``j`` of ``ws`` laid out by ``meta`` (a compiled
#: mechanism's ``memory`` and ``layout``).
_w1, _w2, _w3, _w4 = (table_view(ndim) for ndim in (1, 2, 3, 4))


@dataclass(frozen=True)
class LinkTables:
    """The links of a mechanism as the compiled link terms read them (:func:`link_tables`).

    ``tables``: layout row (``T_...``) -> array stacked over the links; ``scratch``: layout row
    (``W_...``) -> shape; ``ints``, ``floats`` (L, 4): the columns ``NQ ...`` and ``LENGTH
    ...``; ``interval`` (L, K): the spline interval of each integration point; ``nq_max``:
    the padded number of curvatures.
    """

    tables: dict[int, np.ndarray]
    scratch: dict[int, tuple[int, ...]]
    ints: np.ndarray
    floats: np.ndarray
    interval: np.ndarray
    nq_max: int


def link_tables(links: Sequence[LinkModel], *, damping: bool = True) -> LinkTables:
    """Lay out the arrays of ``links`` for :func:`_link_terms`, once per model; ``damping``:
    fill ``Lambda`` (else zeros)."""
    L = len(links)
    nq = [link.num_elastic for link in links]
    quads = [link._quad for link in links]
    K = [q.x.size for q in quads]
    nq_max, K_max = max(max(nq), 1), max(K)
    short = [bool(link.axial_shortening) for link in links]
    polynomials = [_shortening_polynomials(link.beam, quad) if short[i] and nq[i] else None
                   for i, (link, quad) in enumerate(zip(links, quads, strict=True))]
    E = [0 if poly is None else poly[0].shape[0] for poly in polynomials]
    E_max = max(max(E), 1)
    t = {T_X: np.zeros((L, K_max)), T_W: np.zeros((L, K_max)),
         T_PHI: np.zeros((L, K_max, nq_max)),
         # Always present (empty intervals when no link shortens): one type of data for every
         # model, so a closed loop compiles its kernels once for the plant and the controller.
         T_SLOPES: np.zeros((L, E_max, 3, nq_max)), T_T_POWERS: np.zeros((L, K_max, 5)),
         T_H_POWERS: np.zeros((L, E_max, 5)),
         T_GAMMA: np.zeros((L, nq_max, nq_max)), T_INT_PHI: np.zeros((L, nq_max)),
         T_OMEGA: np.zeros((L, nq_max, nq_max)), T_LAMBDA: np.zeros((L, nq_max, nq_max)),
         T_X_PHI: np.zeros((L, nq_max))}
    interval = np.zeros((L, K_max), dtype=np.int64)
    for i, (link, quad) in enumerate(zip(links, quads, strict=True)):
        n, k = nq[i], K[i]
        t[T_X][i, :k] = quad.x
        t[T_W][i, :k] = quad.w
        t[T_PHI][i, :k, :n] = quad.Phi
        if polynomials[i] is not None:
            (t[T_SLOPES][i, :E[i], :, :n], t[T_T_POWERS][i, :k], t[T_H_POWERS][i, :E[i]],
             interval[i, :k]) = polynomials[i]
        t[T_GAMMA][i, :n, :n] = quad.Gamma
        t[T_INT_PHI][i, :n] = quad.int_Phi
        t[T_OMEGA][i, :n, :n] = link.stiffness
        if damping:
            t[T_LAMBDA][i, :n, :n] = link.damping
        t[T_X_PHI][i, :n] = (quad.w * quad.x) @ quad.Phi
    nz = 3 + nq_max
    scratch = {
        W_M_LINK: (nz, nz),             # M_i
        W_H_LINK: (nz,),                # h_i + f_i
        W_PRIMITIVES: (4,),             # [1, F0, F1, F2]
        W_SLOPE_COEF: (E_max, 6),       # Phi' q, Phi' q_dot coefficients an interval
        W_S_Q: (E_max, nq_max),         # S(x_e) q
        W_S_FORMS: (E_max, 3),          # q^T S q, q_dot^T S q, q_dot^T S q_dot at x_e
        W_G_E: (E_max, 4, 4),           # Gram matrices sum w y y^T
        W_Z_E: (E_max, 3, 4),           # weighted sums of y
        W_U_E: (nq_max, 4),             # V_e G_e
    }
    ints = np.array([[nq[i], K[i], int(short[i]), E[i]] for i in range(L)],
                    dtype=np.int64).reshape(L, 4)
    floats = np.array([[float(link.length), float(q.mass), float(q.w @ q.x),
                        float(q.w @ q.x ** 2)] for link, q in zip(links, quads, strict=True)]
                      ).reshape(L, 4)
    return LinkTables(tables=t, scratch=scratch, ints=ints, floats=floats, interval=interval,
                      nq_max=nq_max)


def _shortening_polynomials(beam, quad) -> tuple[np.ndarray, ...]:
    """The shortening matrices ``S(x_k)`` of a link's integration points as polynomials of the
    spline's slope (module notes, "Compiled terms"): ``slopes (E, 3, nq)`` = ``alpha, beta,
    gamma`` of ``Phi'`` on
    each of the ``E`` intervals, and for each point its interval ``e_k`` and the powers
    ``t^1..t^5`` of its offset ``t_k`` into it (``t_powers (K, 5)``; ``h_powers (E, 5)`` for whole
    intervals), such that ``S(x_k) = S(x_e) + int_0^t Phi'^T Phi' ds``.

    Each point's ``(e_k, t_k)`` is the interval holding ``x_k`` and the offset into it (the exact
    profile of eq. 4.10, and the distal joint mass at ``x = L``), or that interval's left node
    (the thesis' nodal profile, eq. 4.11); the one whose matrix equals the plain path's
    ``quad.S[k]`` to round-off is kept, and a point that matches neither is an error.
    """
    D = beam.Delta                       # Phi on interval e: (xi^3, xi^2, xi, 1) @ D[e]
    slopes = np.stack([D[:, 2], 2.0 * D[:, 1], 3.0 * D[:, 0]], axis=1)
    h = np.diff(beam.x)

    def powers(t: float) -> np.ndarray:
        return t ** np.arange(1, 6)

    def partial(e: int, t: float) -> np.ndarray:
        """int_0^t Phi'^T Phi' ds on interval e: sum over (j, l) of the t^(j+l+1) moments."""
        p = powers(t)
        out = np.zeros((slopes.shape[2],) * 2)
        for j in range(3):
            for m in range(3):
                out += np.outer(slopes[e, j], slopes[e, m]) * p[j + m] / (j + m + 1)
        return out

    prefix = [np.zeros((slopes.shape[2],) * 2)]
    for e in range(h.size - 1):
        prefix.append(prefix[-1] + partial(e, h[e]))
    scale = max(float(np.max(np.abs(quad.S))), 1e-300)
    K = quad.x.size
    t_powers, interval = np.zeros((K, 5)), np.zeros(K, dtype=np.int64)
    for k, x in enumerate(quad.x):
        e = int(beam.interval_of(float(x)))
        for t in (float(x) - beam.x[e], 0.0):
            if np.max(np.abs(prefix[e] + partial(e, t) - quad.S[k])) <= 1e-10 * scale:
                t_powers[k], interval[k] = powers(t), e
                break
        else:
            raise ModelError(f"the shortening matrix at x = {x:.6g} m is not the spline's "
                             "integral of Phi'^T Phi' (eq. 4.10); this is a bug, please report it")
    return slopes, t_powers, np.array([powers(t) for t in h]), interval


@kernel(no_cpython_wrapper=True, inline="always")
def _link_terms(i, c, s, omega, q, qd, off, data, Mi, hi):
    """Per-link ``M_i (3+nq, 3+nq)`` and ``h_i + f_i`` (eqs. 4.15-4.45), as
    :meth:`LinkModel.inertia_terms` plus :meth:`LinkModel.elastic_forces`; ``c, s``: cosine
    and sine of the link's frame angle (its rotation ``R_i``, from :func:`_kinematics`)."""
    n = data.link_ints[i, NQ]
    mass = data.link_floats[i, MASS]
    ws, meta = data.memory, data.layout
    Gamma, int_Phi = _w3(ws, meta, T_GAMMA), _w2(ws, meta, T_INT_PHI)
    Omega, Lambda = _w3(ws, meta, T_OMEGA), _w3(ws, meta, T_LAMBDA)
    nz = 3 + n
    for a in range(nz):
        hi[a] = 0.0
        for b in range(nz):
            Mi[a, b] = 0.0
    if data.link_ints[i, SHORTENS] == 1 and data.link_ints[i, INTERVALS] > 0:  # its quadrature
        sum_wu, sum_wxs, m22, sg1, sg2, h2 = _link_quadrature(i, n, omega, q, qd, off, data,
                                                              Mi, hi)
    else:
        sum_wu, sum_wxs, m22, sg1, sg2, h2 = _link_moments(i, n, omega, q, qd, off, data,
                                                           Mi, hi)
    Mi[0, 0] = mass
    Mi[1, 1] = mass
    Mi[0, 2] = c * (-sum_wu) - s * sum_wxs
    Mi[1, 2] = s * (-sum_wu) + c * sum_wxs
    Mi[2, 2] = m22
    for a in range(n):
        top = Mi[0, 3 + a]                     # -(w @ Sq)_a, zero without shortening
        Mi[0, 3 + a] = c * top - s * int_Phi[i, a]
        Mi[1, 3 + a] = s * top + c * int_Phi[i, a]
        for b in range(n):
            Mi[3 + a, 3 + b] += Gamma[i, a, b]
    for a in range(3):
        for b in range(a + 1, nz):
            Mi[b, a] = Mi[a, b]
    for a in range(n):
        for b in range(a + 1, n):
            avg = 0.5 * (Mi[3 + a, 3 + b] + Mi[3 + b, 3 + a])
            Mi[3 + a, 3 + b] = avg
            Mi[3 + b, 3 + a] = avg
    hi[0] = c * sg1 - s * sg2
    hi[1] = s * sg1 + c * sg2
    hi[2] = h2
    for a in range(n):
        acc = 0.0
        for b in range(n):
            acc += Omega[i, a, b] * q[off + b] + Lambda[i, a, b] * qd[off + b]
        hi[3 + a] += acc


@kernel(no_cpython_wrapper=True)
def _product_integral(a, b, c, d, e, f, p):
    """``int_0^t (a + b s + c s^2)(d + e s + f s^2) ds`` from ``p = [t, t^2, .., t^5]``."""
    return (a * d * p[0] + (a * e + b * d) * p[1] / 2.0 + (a * f + b * e + c * d) * p[2] / 3.0
            + (b * f + c * e) * p[3] / 4.0 + c * f * p[4] / 5.0)


@kernel(no_cpython_wrapper=True)
def _primitives(a, b, c, p, y):
    """``y = [1, F0, F1, F2]`` with ``F_j = int_0^t s^j (a + b s + c s^2) ds``."""
    y[0] = 1.0
    y[1] = a * p[0] + b * p[1] / 2.0 + c * p[2] / 3.0
    y[2] = a * p[1] / 2.0 + b * p[2] / 3.0 + c * p[3] / 4.0
    y[3] = a * p[2] / 3.0 + b * p[3] / 4.0 + c * p[4] / 5.0


@kernel(no_cpython_wrapper=True)
def _link_quadrature(i, n, omega, q, qd, off, data, Mi, hi):
    """The state-dependent sums of :func:`_link_terms` for a link that shortens (``s = q^T S(x)
    q / 2``, which needs the link's quadrature): fills ``Mi[2, 3:]``, ``hi[3:]``, ``Mi[0, 3:]``
    (unrotated) and the ``S q`` part of ``Mi[3:, 3:]``; returns ``(sum w u, sum w x_s,
    sum w (x_s^2 + u^2), sum w g1, sum w g2, sum w (g2 x_s - g1 u))``.

    ``S(x_k) q`` by the slope polynomials of the point's spline interval (module notes, from
    :func:`_shortening_polynomials`), which makes every sum over the points ``O(1)`` or ``O(nq)``
    a point; the ``(S_k q)(S_k q)^T`` of ``M_qq`` is summed as ``V_e G_e V_e^T`` an interval."""
    ws, meta = data.memory, data.layout
    X, W, Phi = _w2(ws, meta, T_X), _w2(ws, meta, T_W), _w3(ws, meta, T_PHI)
    slopes, t_powers = _w4(ws, meta, T_SLOPES), _w3(ws, meta, T_T_POWERS)
    h_powers, interval = _w3(ws, meta, T_H_POWERS), data.interval
    Kp, E = data.link_ints[i, POINTS], data.link_ints[i, INTERVALS]
    coef, Pq, Ps = _w2(ws, meta, W_SLOPE_COEF), _w2(ws, meta, W_S_Q), _w2(ws, meta, W_S_FORMS)
    G = _w3(ws, meta, W_G_E)
    Z = _w3(ws, meta, W_Z_E)
    U = _w2(ws, meta, W_U_E)
    y = _w1(ws, meta, W_PRIMITIVES)
    # Each interval: g = Phi' q = a + b t + c t^2 and gd = Phi' q_dot (coef), the prefixes
    # S(x_e) q (Pq) and q^T S(x_e) q, q_dot^T S(x_e) q, q_dot^T S(x_e) q_dot (Ps).
    for a in range(n):
        Pq[0, a] = 0.0
    Ps[0, 0] = 0.0
    Ps[0, 1] = 0.0
    Ps[0, 2] = 0.0
    for e in range(E):
        for j in range(6):
            coef[e, j] = 0.0
        for a in range(n):
            qa, qda = q[off + a], qd[off + a]
            for j in range(3):
                coef[e, j] += slopes[i, e, j, a] * qa
                coef[e, 3 + j] += slopes[i, e, j, a] * qda
        for j in range(4):
            for m in range(4):
                G[e, j, m] = 0.0
            for m in range(3):
                Z[e, m, j] = 0.0
        if e + 1 < E:
            ga, gb, gc, da, db, dc = (coef[e, 0], coef[e, 1], coef[e, 2], coef[e, 3],
                                      coef[e, 4], coef[e, 5])
            p = h_powers[i, e]
            _primitives(ga, gb, gc, p, y)
            for a in range(n):
                Pq[e + 1, a] = (Pq[e, a] + slopes[i, e, 0, a] * y[1] + slopes[i, e, 1, a] * y[2]
                                + slopes[i, e, 2, a] * y[3])
            Ps[e + 1, 0] = Ps[e, 0] + _product_integral(ga, gb, gc, ga, gb, gc, p)
            Ps[e + 1, 1] = Ps[e, 1] + _product_integral(ga, gb, gc, da, db, dc, p)
            Ps[e + 1, 2] = Ps[e, 2] + _product_integral(da, db, dc, da, db, dc, p)
    sum_wu = 0.0
    sum_wxs = 0.0
    m22 = 0.0
    sg1 = 0.0
    sg2 = 0.0
    h2 = 0.0
    om2 = omega * omega
    for k in range(Kp):
        w = W[i, k]
        e = interval[i, k]
        p = t_powers[i, k]
        ga, gb, gc, da, db, dc = (coef[e, 0], coef[e, 1], coef[e, 2], coef[e, 3], coef[e, 4],
                                  coef[e, 5])
        _primitives(ga, gb, gc, p, y)                          # S_k q = V_e y
        sq = Ps[e, 0] + _product_integral(ga, gb, gc, ga, gb, gc, p)      # q^T S_k q
        sdot = Ps[e, 1] + _product_integral(ga, gb, gc, da, db, dc, p)    # q_dot^T S_k q
        sqd = Ps[e, 2] + _product_integral(da, db, dc, da, db, dc, p)     # q_dot^T S_k q_dot
        u = 0.0
        ud = 0.0
        for a in range(n):
            u += Phi[i, k, a] * q[off + a]
            ud += Phi[i, k, a] * qd[off + a]
        xs = X[i, k] - 0.5 * sq
        g1 = -om2 * xs - 2.0 * omega * ud - sqd
        g2 = -om2 * u - 2.0 * omega * sdot
        wxs, wu = w * xs, w * u
        sum_wu += wu
        sum_wxs += wxs
        m22 += wxs * xs + wu * u
        wg1, wg2 = w * g1, w * g2
        sg1 += wg1
        sg2 += wg2
        h2 += wg2 * xs - wg1 * u
        for a in range(n):
            Mi[2, 3 + a] += wxs * Phi[i, k, a]
            hi[3 + a] += wg2 * Phi[i, k, a]
        # The S_k q parts: Mi[2, 3:] += wu S_k q, hi[3:] -= wg1 S_k q, Mi[0, 3:] -= w S_k q
        # (first row of int m B, rotated by the caller), M_qq += w (S_k q)(S_k q)^T.
        for j in range(4):
            Z[e, 0, j] += wu * y[j]
            Z[e, 1, j] -= wg1 * y[j]
            Z[e, 2, j] -= w * y[j]
            for m in range(4):
                G[e, j, m] += w * y[j] * y[m]
    for e in range(E):                         # V_e = [S(x_e) q, alpha_e, beta_e, gamma_e]
        for a in range(n):
            v0, v1, v2, v3 = Pq[e, a], slopes[i, e, 0, a], slopes[i, e, 1, a], slopes[i, e, 2, a]
            Mi[2, 3 + a] += Z[e, 0, 0] * v0 + Z[e, 0, 1] * v1 + Z[e, 0, 2] * v2 + Z[e, 0, 3] * v3
            hi[3 + a] += Z[e, 1, 0] * v0 + Z[e, 1, 1] * v1 + Z[e, 1, 2] * v2 + Z[e, 1, 3] * v3
            Mi[0, 3 + a] += Z[e, 2, 0] * v0 + Z[e, 2, 1] * v1 + Z[e, 2, 2] * v2 + Z[e, 2, 3] * v3
            for m in range(4):
                U[a, m] = v0 * G[e, 0, m] + v1 * G[e, 1, m] + v2 * G[e, 2, m] + v3 * G[e, 3, m]
        for a in range(n):
            for b in range(a, n):
                acc = (U[a, 0] * Pq[e, b] + U[a, 1] * slopes[i, e, 0, b]
                       + U[a, 2] * slopes[i, e, 1, b] + U[a, 3] * slopes[i, e, 2, b])
                Mi[3 + a, 3 + b] += acc
                if b != a:
                    Mi[3 + b, 3 + a] += acc
    return sum_wu, sum_wxs, m22, sg1, sg2, h2


@kernel(no_cpython_wrapper=True, forceinline=True)
def _link_moments(i, n, omega, q, qd, off, data, Mi, hi):
    """:func:`_link_quadrature` for a link that does not shorten, from its constant moments
    ``m1 = sum w x``, ``m2 = sum w x^2``, ``x_Phi = sum w x Phi``, ``int_Phi = sum w Phi`` and
    ``Gamma = sum w Phi^T Phi``: with ``u = Phi q`` the sums of ``g1 = -w^2 x - 2 w u_dot`` and
    ``g2 = -w^2 u`` are ``sum w g1 = -w^2 m1 - 2 w int_Phi q_dot``,
    ``sum w g2 = -w^2 int_Phi q``, ``sum w (g2 x - g1 u) = 2 w q_dot^T Gamma q`` (the ``w^2``
    terms cancel), ``sum w g2 Phi = -w^2 Gamma q`` and ``sum w (x^2 + u^2) = m2 + q^T Gamma q``:
    ``O(nq^2)`` instead of ``O(K nq)`` (the same numbers to round-off)."""
    ws, meta = data.memory, data.layout
    Gamma, int_Phi = _w3(ws, meta, T_GAMMA), _w2(ws, meta, T_INT_PHI)
    x_Phi = _w2(ws, meta, T_X_PHI)
    m1, m2 = data.link_floats[i, FIRST_MOMENT], data.link_floats[i, SECOND_MOMENT]
    om2 = omega * omega
    sum_wu = 0.0
    sum_wud = 0.0
    qGq = 0.0
    qdGq = 0.0
    for a in range(n):
        Gq = 0.0
        for b in range(n):
            Gq += Gamma[i, a, b] * q[off + b]
        sum_wu += int_Phi[i, a] * q[off + a]
        sum_wud += int_Phi[i, a] * qd[off + a]
        qGq += q[off + a] * Gq
        qdGq += qd[off + a] * Gq
        Mi[2, 3 + a] = x_Phi[i, a]
        hi[3 + a] = -om2 * Gq
    return (sum_wu, m1, m2 + qGq, -om2 * m1 - 2.0 * omega * sum_wud, -om2 * sum_wu,
            2.0 * omega * qdGq)
