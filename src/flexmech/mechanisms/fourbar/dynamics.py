"""Equations of motion of the flexible four-bar with the NOC (Sec. 4.2, eqs. 4.42-4.67).

Decoupled equations (eqs. 4.46-4.50). Each link is a free body with the per-link model of
:mod:`flexmech.mechanisms.links` (Tables 4.1-4.2, all rigid-elastic couplings kept):
``M_i(z_i) z_i_ddot + h_i(z_i, z_i_dot) + f_i = w_i`` with ``h_i = M_i_dot z_i_dot - dT_i/dz_i``
(the ``C_i q_dot`` of eqs. 4.43-4.45 without damping) and ``f_i = [0, 0, 0, Omega_i q_i +
Lambda_i q_i_dot]``. Stacked: ``M Z_ddot + h + f = w^E + w^C``, ``M = diag(M2, M3, M4)``.

Coupled equations (eqs. 4.57-4.65). With ``Z_dot = N v`` and ``N^T w^C = 0`` (eq. 4.60)

    M'' v_dot = tau - N^T (M N_dot v + h + f),      M'' = N^T M N,      tau = N^T w^E,

which is eq. (4.61) with ``C'' v + K'' phi = N^T (M N_dot v + h + f)``. Written this way the
velocity-dependent terms are exactly those of the link model (eq. 4.64's ``N^T M N_dot`` plus
``N^T h``), with no symmetric-matrix factorization of the quadratic terms. The only applied force
is the crank torque on ``theta2`` (gravity is absent, Sec. 4.2: the linkage moves in the
horizontal plane), so ``tau = [torque, 0, ...]``.

Two drives:

* torque-driven: state ``x = [phi, v]``, input ``u`` = crank torque [N m];
* motion-prescribed: ``theta2(t)`` given; the state is the elastic part ``x = [q, q_dot]`` and
  the first row of the coupled equations returns the driving torque (the thesis' inverse problem
  of Sec. 7.5.1 for the flexible model).

Chord shortening (issue 4, item 5). ``FourBar.chord_shortening = True`` gives the coupler and
rocker the axial shortening ``s_i(x) = 1/2 q^T S_i(x) q`` in both the loop closure
(``a_i' = a_i - s_i(a_i)``) and their kinetic energy, as the thesis does for the crank. The joint
reactions then do work through the chord shortening, and an axial load ``P`` adds the geometric
stiffness ``-P Upsilon`` (compression softens, tension stiffens) to the bending equations;
with ``a_i' = a_i`` (the thesis, ``False``) that coupling is absent. The difference matters
when the axial joint loads are a sizeable fraction of the Euler load ``pi^2 EI / a^2`` of a link
(about 92 N for the Table 7.1 coupler, 100 N for the rocker): the first bending frequency of a
pinned-pinned link under axial load P shifts by the factor ``sqrt(1 + P / P_Euler)``.
test_fourbar_dynamics.py checks that the chord variant adds exactly this geometric stiffness
for the rocker (joint load and centrifugal load, coefficients 1 within 1 %).

Measured on the Table 7.1 preset (rigid crank, 5 nodes, undamped, prescribed spin-up over 1 s,
max |midspan curvature| for 1 s <= t <= 3 s):

* 2.4166 rad/s (the experiment's speed, Sec. 7.5.3): joint loads of a few newtons; thesis
  variant 0.0128 / 0.0121 1/m (coupler / rocker), chord shortening 0.0136 / 0.0115 1/m: the
  variants differ by 5-6 %.
* 8 rad/s: the thesis variant's joint loads reach 59 N compression / 77 N tension in the coupler
  and 78 N compression in the rocker (9 nodes), 0.6-0.8 of the Euler loads. With chord shortening
  that periodic compression pumps the bending: the midspan curvature grows from 0.55 1/m in the
  first second at speed to 3.6 1/m after two (thesis variant: steady near 0.3 1/m). The linkage
  is then dynamically unstable without damping, and only the chord variant can show it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from flexmech.errors import ConfigError, ModelError, field_error
from flexmech.mechanisms.fourbar.geometry import FourBar
from flexmech.mechanisms.fourbar.kinematics import (
    Configuration,
    Layout,
    configuration,
    constraint_bias,
    constraint_jacobian,
)
from flexmech.mechanisms.fourbar.noc import noc, noc_rate
from flexmech.mechanisms.links import LinkModel
from flexmech.mechanisms.planar import PlanarMechanism, fourbar_mechanism

#: Crank motion at one instant: (theta2 [rad], theta2_dot [rad/s], theta2_ddot [rad/s^2]).
CrankMotion = tuple[float, float, float]


def link_models(fourbar: FourBar) -> tuple[LinkModel, LinkModel, LinkModel]:
    """The per-link models of crank, coupler and rocker (eqs. 4.1-4.45)."""
    models = []
    for spec, beam, shortening in zip(fourbar.links, fourbar.beams, fourbar.shortening,
                                      strict=True):
        models.append(LinkModel(length=spec.length, beam=beam,
                                mass_per_length=spec.mass_per_length,
                                axial_shortening=shortening, proximal_mass=spec.proximal_mass,
                                distal_mass=spec.distal_mass))
    return tuple(models)  # type: ignore[return-value]


@dataclass(frozen=True)
class CoupledTerms:
    """The coupled equations at one state: ``mass @ v_dot = torque_vector + rhs`` (eq. 4.61).

    Attributes
    ----------
    mass : (r, r) array
        ``M'' = N^T M N`` (eq. 4.63), symmetric positive definite.
    rhs : (r,) array
        ``-N^T (M N_dot v + h + f)`` (eqs. 4.64-4.65 moved to the right).
    config : Configuration
    N, Ndot : (N, r) arrays
    """

    mass: np.ndarray
    rhs: np.ndarray
    config: Configuration
    N: np.ndarray
    Ndot: np.ndarray


@dataclass(frozen=True)
class FourBarModel:
    """Dynamics of the flexible four-bar (parameters only; states are passed in).

    Parameters
    ----------
    fourbar : FourBar
        The mechanism description (validated).
    include_damping : bool
        Keep the structural damping ``Lambda_i`` (eqs. 4.26-4.30, 4.41).
    """

    fourbar: FourBar
    include_damping: bool = True
    links: tuple[LinkModel, LinkModel, LinkModel] = field(init=False, repr=False,
                                                          compare=False)
    layout: Layout = field(init=False, repr=False, compare=False)
    #: The four-bar as a planar mechanism (links, joints, ground points, actuated joint), from
    #: which the compiled equations are built (:mod:`flexmech.mechanisms.planar`).
    mechanism: PlanarMechanism = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.fourbar, FourBar):
            raise ConfigError(field_error("fourbar", "must be a FourBar", self.fourbar))
        object.__setattr__(self, "links", link_models(self.fourbar))
        object.__setattr__(self, "layout", Layout.of(self.fourbar))
        object.__setattr__(self, "mechanism", fourbar_mechanism(self.fourbar, self.links))

    # ------------------------------------------------------------------ sizes
    @property
    def num_dof(self) -> int:
        """``r = 1 + sum nq_i``."""
        return self.layout.num_dof

    @property
    def num_elastic(self) -> int:
        return self.layout.num_dof - 1

    # ------------------------------------------------------------------ decoupled (4.46-4.50)
    def decoupled(self, Z: np.ndarray, Zdot: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(M, h, f)`` of the decoupled equations ``M Z_ddot + h + f = w`` (eqs. 4.46-4.50).

        Returns
        -------
        M : (N, N) array
            Block-diagonal ``diag(M2, M3, M4)`` (eq. 4.47).
        h : (N,) array
            Stacked velocity forces ``M_i_dot z_i_dot - dT_i/dz_i``.
        f : (N,) array
            Stacked elastic and damping forces ``[0, 0, 0, Omega q + Lambda q_dot]``.
        """
        size = self.layout.size
        M = np.zeros((size, size))
        h = np.zeros(size)
        f = np.zeros(size)
        for i, link in enumerate(self.links):
            block = self.layout.block(i)
            z, zd = Z[block], Zdot[block]
            Mi, hi = link.inertia_terms(z, zd)
            M[block, block] = Mi
            h[block] = hi
            fi = link.elastic_forces(z, zd if self.include_damping else np.zeros_like(zd))
            f[block] = fi
        return M, h, f

    def applied_force(self, torque: float) -> np.ndarray:
        """``w^E`` (N,): the crank torque on ``theta2``."""
        w = np.zeros(self.layout.size)
        w[self.layout.angle(0)] = torque
        return w

    # ------------------------------------------------------------------ coupled (4.56-4.65)
    def coupled(self, phi: np.ndarray, v: np.ndarray) -> CoupledTerms:
        """``M''`` and the right-hand side of eq. (4.61) at ``(phi, v)``."""
        config = configuration(self.fourbar, phi)
        N = noc(self.fourbar, config)
        Ndot = noc_rate(self.fourbar, config, v, N)
        v = np.asarray(v, dtype=float)
        Zdot = N @ v
        M, h, f = self.decoupled(config.Z, Zdot)
        MN = M @ N
        mass = N.T @ MN
        mass = 0.5 * (mass + mass.T)
        rhs = -(N.T @ (M @ (Ndot @ v) + h + f))
        return CoupledTerms(mass, rhs, config, N, Ndot)

    def accelerations(self, phi: np.ndarray, v: np.ndarray, torque: float) -> np.ndarray:
        """``v_dot`` under a crank torque [N m] (eq. 4.61 solved), (r,)."""
        terms = self.coupled(phi, v)
        rhs = terms.rhs.copy()
        rhs[0] += torque
        return scipy.linalg.solve(terms.mass, rhs, assume_a="pos")

    def prescribed_accelerations(self, crank: CrankMotion, q: np.ndarray, qdot: np.ndarray
                                 ) -> tuple[np.ndarray, float]:
        """Elastic accelerations and the driving torque for a prescribed crank motion.

        Parameters
        ----------
        crank : (theta2, theta2_dot, theta2_ddot)
            [rad, rad/s, rad/s^2].
        q, qdot : (r - 1,) arrays
            Curvatures ``[q2, q3, q4]`` [1/m] and their rates [1/(m s)].

        Returns
        -------
        qddot : (r - 1,) array
        torque : float
            The crank torque [N m] that produces ``theta2_ddot``.
        """
        theta2, rate, acc = (float(c) for c in crank)
        phi = np.concatenate([[theta2], q])
        v = np.concatenate([[rate], qdot])
        terms = self.coupled(phi, v)
        Mee = terms.mass[1:, 1:]
        rhs_e = terms.rhs[1:] - terms.mass[1:, 0] * acc
        qddot = scipy.linalg.solve(Mee, rhs_e, assume_a="pos") if rhs_e.size else rhs_e
        torque = float(terms.mass[0, 0] * acc + terms.mass[0, 1:] @ qddot - terms.rhs[0])
        return qddot, torque

    @property
    def elastic_stiffness(self) -> np.ndarray:
        """``diag(Omega2, Omega3, Omega4)`` (r-1, r-1): ``K''`` of eqs. (4.65)-(4.66) without
        its zero ``theta2`` row (the NOC's rows for ``q`` are the identity)."""
        return scipy.linalg.block_diag(*[link.stiffness for link in self.links])

    @property
    def elastic_damping(self) -> np.ndarray:
        """``diag(Lambda2, Lambda3, Lambda4)`` (r-1, r-1), zero without damping."""
        if not self.include_damping:
            return np.zeros((self.num_elastic, self.num_elastic))
        return scipy.linalg.block_diag(*[link.damping for link in self.links])

    def stiff_terms(self, phi: np.ndarray, v: np.ndarray, *, prescribed: bool,
                    mass: np.ndarray | None = None
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(M'', K'', D'')`` of the stiff linear part ``M'' v_dot + D'' v + K'' phi`` of
        eq. (4.67) at ``phi``: the elastic stiffness and damping, zero on the crank angle
        (``prescribed``: the elastic coordinates alone). ``mass``: ``M''(phi)`` if the caller
        has it (e.g. from the compiled kernels), else computed here."""
        if mass is None:
            mass = self.coupled(phi, v).mass
        K = self.elastic_stiffness
        D = self.elastic_damping
        if prescribed:
            return mass[1:, 1:], K, D
        return (mass, scipy.linalg.block_diag(np.zeros((1, 1)), K),
                scipy.linalg.block_diag(np.zeros((1, 1)), D))

    def linearized_jacobian(self, phi: np.ndarray, v: np.ndarray, *,
                            prescribed: bool) -> np.ndarray:
        """The stiff part of the state Jacobian, ``[[0, I], [-M''^-1 K'', -M''^-1 D'']]``
        (the ``Phi`` of eq. 4.67 with ``C''`` reduced to the damping, :meth:`stiff_terms`), for
        implicit integrators and the splitting of the exponential one.

        It drops the velocity-dependent and geometric terms; Newton iterations of an implicit
        method converge with it because the elastic stiffness dominates. ``prescribed`` gives
        the (2(r-1))-square Jacobian of the elastic state ``[q, q_dot]``, else the (2r)-square
        one of ``[phi, v]``.
        """
        mass, K, D = self.stiff_terms(phi, v, prescribed=prescribed)
        n = mass.shape[0]
        lower = -np.linalg.solve(mass, np.hstack([K, D]))
        return np.block([[np.zeros((n, n)), np.eye(n)], [lower]])

    # ------------------------------------------------------------------ integrator RHS
    def torque_dynamics(self, t: float, x: np.ndarray, u: float,
                        params: object = None) -> np.ndarray:
        """``x_dot`` for ``x = [phi, v]`` under crank torque ``u`` [N m] (eq. 4.67)."""
        r = self.num_dof
        return np.concatenate([x[r:], self.accelerations(x[:r], x[r:], float(u))])

    def prescribed_dynamics(self, t: float, x: np.ndarray, u: CrankMotion,
                            params: object = None) -> np.ndarray:
        """``x_dot`` for the elastic state ``x = [q, q_dot]`` with the crank motion ``u``."""
        ne = self.num_elastic
        qddot, _ = self.prescribed_accelerations(u, x[:ne], x[ne:])
        return np.concatenate([x[ne:], qddot])

    def prescribed_torque(self, t: float, x: np.ndarray, u: CrankMotion,
                          params: object = None) -> float:
        """The crank torque [N m] that drives the prescribed motion ``u`` at state ``x``."""
        ne = self.num_elastic
        return self.prescribed_accelerations(u, x[:ne], x[ne:])[1]

    def quasi_static_deflection(self, angle: float, speed: float, *, tolerance: float = 1e-10,
                                max_iterations: int = 20) -> np.ndarray:
        """``q_s`` (n_e,): the elastic coordinates in equilibrium with the crank turning at a
        constant ``speed`` [rad/s] through ``angle`` [rad]: the prescribed-motion accelerations
        of eq. (4.67) vanish, ``q_ddot(q_s, q_dot = 0) = 0``. Solved by Newton's method with
        the stiff Jacobian ``-M''^-1 K''`` of :meth:`stiff_terms` (the elastic stiffness
        dominates: the iteration contracts by the ratio of the inertial to the elastic
        stiffness, ~1e-3 for the Table 7.1 links), to ``tolerance`` times the first residual.

        It is the deflection no controller that holds the speed can remove: the bending the
        links' own inertia loads impose. At the Table 7.1 speeds the forcing harmonics of a
        turn lie far below the first bending mode, so the forced response exceeds it by a few %
        at most (measured 2-3 % in midspan RMS against a damped prescribed-crank run).
        """
        ne = self.num_elastic
        motion = (float(angle), float(speed), 0.0)
        phi = np.zeros(ne + 1)
        phi[0] = angle
        mass, stiffness, _ = self.stiff_terms(phi, np.zeros(ne + 1), prescribed=True)
        q, zero = np.zeros(ne), np.zeros(ne)
        first = None
        for _ in range(max_iterations):
            residual = self.prescribed_accelerations(motion, q, zero)[0]
            size = float(np.max(np.abs(residual)))
            first = size if first is None else first
            if size <= tolerance * first or size == 0.0:
                return q
            q = q + np.linalg.solve(stiffness, mass @ residual)
        raise ModelError(f"the quasi-static deflection at crank angle {angle:.4g} rad and "
                         f"speed {speed:g} rad/s did not converge ({max_iterations} Newton "
                         f"steps, residual {size:.3g} of {first:.3g})")

    # ------------------------------------------------------------------ invariants
    def energy(self, phi: np.ndarray, v: np.ndarray) -> tuple[float, float]:
        """``(T, V)``: kinetic and strain energy [J] (eqs. 4.1-4.2)."""
        config = configuration(self.fourbar, phi)
        Zdot = noc(self.fourbar, config) @ np.asarray(v, dtype=float)
        T = V = 0.0
        for i, link in enumerate(self.links):
            block = self.layout.block(i)
            T += link.kinetic_energy(config.Z[block], Zdot[block])
            V += link.potential_energy(config.Z[block])
        return T, V

    def constraint_forces(self, phi: np.ndarray, v: np.ndarray, vdot: np.ndarray,
                          torque: float) -> np.ndarray:
        """``w^C = M Z_ddot + h + f - w^E`` (N,) from the decoupled equations (eq. 4.46)."""
        terms = self.coupled(phi, v)
        Zddot = terms.N @ vdot + terms.Ndot @ v
        M, h, f = self.decoupled(terms.config.Z, terms.N @ v)
        return M @ Zddot + h + f - self.applied_force(torque)

    def lagrange_accelerations(self, Z: np.ndarray, Zdot: np.ndarray, torque: float
                               ) -> tuple[np.ndarray, np.ndarray]:
        """Decoupled equations with Lagrange multipliers: ``(Z_ddot, w^C)``.

        Solves ``[[M, A^T], [A, 0]] [Z_ddot, -lambda] = [w^E - h - f, -A_dot Z_dot]`` with the
        constraint Jacobian ``A`` of eq. (3.77); ``w^C = A^T lambda``. An alternative to the NOC
        (eqs. 4.58-4.61) used to check it, and the source of the joint reactions.
        """
        Zddot, A, lam = self._multipliers(Z, Zdot, torque)
        return Zddot, A.T @ lam

    def _multipliers(self, Z: np.ndarray, Zdot: np.ndarray, torque: float
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(Z_ddot, A, lambda)`` of the Lagrange-multiplier form (see
        :meth:`lagrange_accelerations`)."""
        M, h, f = self.decoupled(Z, Zdot)
        A = constraint_jacobian(self.fourbar, Z)
        bias = constraint_bias(self.fourbar, Z, Zdot)
        n, m = M.shape[0], A.shape[0]
        K = np.block([[M, A.T], [A, np.zeros((m, m))]])
        sol = np.linalg.solve(K, np.concatenate([self.applied_force(torque) - h - f, -bias]))
        return sol[:n], A, -sol[n:]

    def joint_reactions(self, phi: np.ndarray, v: np.ndarray, torque: float) -> np.ndarray:
        """Forces [N] on the links at the joints, (4, 2): rows ``O2, A, B, O4``.

        Row ``A`` is the force of the crank on the coupler, row ``B`` that of the rocker on the
        coupler (inertial frame). The axial load of a pinned-pinned link is the component along
        its chord.
        """
        config = configuration(self.fourbar, phi)
        N = noc(self.fourbar, config)
        _, _, lam = self._multipliers(config.Z, N @ np.asarray(v, dtype=float), torque)
        # Rows of A: 0-1 O2 on crank, 2-3 A (on coupler p3 +, crank -), 4-5 O4 on rocker,
        # 6-7 B (on coupler +, rocker -). lambda_k is the force on the link with the + sign.
        return np.array([lam[0:2], lam[2:4], lam[6:8], lam[4:6]])

    def nodal_curvatures(self, phi: np.ndarray) -> list[np.ndarray]:
        """Curvatures [1/m] at every node (ends included) of each flexible link.

        Parameters
        ----------
        phi : (..., r) array
            Independent coordinates.

        Returns
        -------
        list of (..., n_i) arrays, one per flexible link in the order crank, coupler, rocker.
        """
        phi = np.asarray(phi, dtype=float)
        return [phi[..., self.layout.elastic_in_phi(i)] @ beam.nodal_curvature.T
                for i, beam in enumerate(self.fourbar.beams) if beam is not None]


# ----------------------------------------------------------------- prescribed crank motion
@dataclass(frozen=True)
class CrankTrajectory:
    """A prescribed crank angle: ``theta2(t) = initial_angle + profile(t)``.

    ``profile`` returns ``(angle, rate, acceleration)`` (e.g.
    :class:`flexmech.mechanisms.spinning_beam.SpinUpProfile`).
    """

    profile: Callable[[float], tuple[float, float, float]]
    initial_angle: float = 0.0

    def __call__(self, t: float) -> CrankMotion:
        angle, rate, acc = self.profile(t)
        return (self.initial_angle + angle, rate, acc)
