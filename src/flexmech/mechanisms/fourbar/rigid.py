"""The rigid four-bar: kinematics, inverse and forward dynamics, singularities (Sec. 7.5.1).

The rigid linkage is the ERLS with every link undeformed. Its one coordinate is ``theta2``;
``theta3``, ``theta4`` follow from the loop closure (eqs. 3.17-3.34 with ``a_i' = a_i``).

Velocity coefficients (``theta_i_dot = K_i theta2_dot``) from ``h theta2_dot + J theta_dot = 0``
(eq. 7.1), ``theta = [theta3, theta4]``, ``h = a2 E e2``, ``J = [a3 E e3, -a4 E e4]``:

    K3 = a2 sin(theta4 - theta2) / (a3 sin(theta3 - theta4))
    K4 = a2 sin(theta3 - theta2) / (a4 sin(theta3 - theta4))

and acceleration coefficients ``L_i = dK_i/dtheta2`` from the second derivative of the loop
(projected on ``e4`` and ``e3``). ``det J = a3 a4 sin(theta3 - theta4)`` (eq. 7.2).

Inverse dynamics by the power balance (every link a rigid body of mass ``m_i`` with centre of
mass ``G_i`` and central inertia ``J_i``, joint masses included): ``tau theta2_dot =
sum (m_i a_Gi . v_Gi + J_i alpha_i omega_i)``, i.e.

    tau = I(theta2) theta2_ddot + 1/2 I'(theta2) theta2_dot^2,
    I = sum m_i |k_Gi|^2 + J_i K_i^2,    1/2 I' = sum m_i k_Gi . l_Gi + J_i K_i L_i,

``k_Gi = dG_i/dtheta2`` and ``l_Gi = dk_Gi/dtheta2``. The tests check it against a separate
Lagrange-multiplier formulation in centre-of-mass coordinates.

Singularities (Sec. 7.5.1). The toggle ("dead point") configurations of a crank-rocker are those
where crank and coupler are collinear; there the rocker reverses (``K4 = 0``). We call
*type A* the extended toggle (``B`` at distance ``a2 + a3`` from ``O2``) and *type B* the folded
one (``a3 - a2``). Figs. 7.12-7.13, which fix the thesis' labels, are missing from the text, so
this assignment is our reading. ``det J = 0`` (coupler and rocker collinear) never occurs in a
crank-rocker's full turn; :func:`jacobian_singularities` finds it for other linkages.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexmech.errors import ModelError
from flexmech.mechanisms.fourbar.geometry import FourBar
from flexmech.mechanisms.fourbar.kinematics import E, joint_angles, unit


@dataclass(frozen=True)
class RigidBody:
    """Mass properties of one rigid link: mass [kg], centre-of-mass offset along the link from
    its proximal joint [m], central moment of inertia [kg m^2]."""

    mass: float
    center: float
    inertia: float


def rigid_body(length: float, mass_per_length: float, proximal_mass: float,
               distal_mass: float) -> RigidBody:
    """A uniform rod ``m a`` plus point masses at ``x = 0`` and ``x = a``."""
    rod = mass_per_length * length
    mass = rod + proximal_mass + distal_mass
    center = (rod * length / 2 + distal_mass * length) / mass
    about_proximal = rod * length**2 / 3 + distal_mass * length**2
    return RigidBody(mass, center, about_proximal - mass * center**2)


@dataclass(frozen=True)
class RigidFourBar:
    """The rigid four-bar with the lengths, masses and branch of a :class:`FourBar`."""

    lengths: tuple[float, float, float, float]
    bodies: tuple[RigidBody, RigidBody, RigidBody]
    branch: int = 1

    @staticmethod
    def from_fourbar(fourbar: FourBar) -> RigidFourBar:
        bodies = tuple(rigid_body(s.length, s.mass_per_length, s.proximal_mass, s.distal_mass)
                       for s in fourbar.links)
        return RigidFourBar(tuple(float(a) for a in fourbar.lengths), bodies,  # type: ignore
                            fourbar.branch)

    # ------------------------------------------------------------------ kinematics
    def angles(self, theta2: float) -> tuple[float, float]:
        """``(theta3, theta4)`` [rad] (eqs. 3.17-3.34 with ``a_i' = a_i``)."""
        return joint_angles(np.array(self.lengths), theta2, self.branch, theta2)

    def coefficients(self, theta2: float) -> tuple[float, float, float, float, float, float]:
        """``(theta3, theta4, K3, K4, L3, L4)`` at ``theta2``: velocity and acceleration
        coefficients of the coupler and rocker (module docstring)."""
        a1, a2, a3, a4 = self.lengths
        t3, t4 = self.angles(theta2)
        d = math.sin(t3 - t4)
        if abs(d) < 1e-12:
            raise ModelError(f"det J = 0 at theta2 = {theta2:.6g} rad (eq. 7.2): coupler and "
                             "rocker collinear")
        K3 = a2 * math.sin(t4 - theta2) / (a3 * d)
        K4 = a2 * math.sin(t3 - theta2) / (a4 * d)
        # d2/dtheta2^2 of a2 e2 + a3 e3 - a4 e4 = 0, dotted with e4 and with e3.
        L3 = (a2 * math.cos(theta2 - t4) + a3 * K3**2 * math.cos(t3 - t4) - a4 * K4**2) / (
            -a3 * d)
        L4 = (-a2 * math.cos(theta2 - t3) - a3 * K3**2 + a4 * K4**2 * math.cos(t3 - t4)) / (
            a4 * d)
        return t3, t4, K3, K4, L3, L4

    def inertia_terms(self, theta2: float) -> tuple[float, float]:
        """``(I, I'/2)``: generalized inertia [kg m^2] and half its derivative."""
        a1, a2, a3, a4 = self.lengths
        t3, t4, K3, K4, L3, L4 = self.coefficients(theta2)
        e2, e3, e4 = unit(theta2), unit(t3), unit(t4)
        b2, b3, b4 = self.bodies
        # Centre-of-mass velocity (k) and acceleration (l) coefficients.
        k2, l2 = b2.center * E @ e2, -b2.center * e2
        k3 = a2 * E @ e2 + b3.center * K3 * E @ e3
        l3 = -a2 * e2 + b3.center * (L3 * E @ e3 - K3**2 * e3)
        k4 = b4.center * K4 * E @ e4
        l4 = b4.center * (L4 * E @ e4 - K4**2 * e4)
        inertia = (b2.mass * k2 @ k2 + b2.inertia + b3.mass * k3 @ k3 + b3.inertia * K3**2
                   + b4.mass * k4 @ k4 + b4.inertia * K4**2)
        half_slope = (b2.mass * k2 @ l2 + b3.mass * k3 @ l3 + b3.inertia * K3 * L3
                      + b4.mass * k4 @ l4 + b4.inertia * K4 * L4)
        return float(inertia), float(half_slope)

    def inverse_dynamics(self, theta2: float, rate: float, acceleration: float) -> float:
        """Crank torque [N m] for the motion ``(theta2, theta2_dot, theta2_ddot)``."""
        inertia, half_slope = self.inertia_terms(theta2)
        return inertia * acceleration + half_slope * rate * rate

    def dynamics(self, t: float, x: np.ndarray, u: float, params: object = None) -> np.ndarray:
        """``x_dot`` for ``x = [theta2, theta2_dot]`` under crank torque ``u`` [N m]."""
        inertia, half_slope = self.inertia_terms(float(x[0]))
        return np.array([x[1], (u - half_slope * x[1] ** 2) / inertia])

    def kinetic_energy(self, theta2: float, rate: float) -> float:
        """``T = 1/2 I(theta2) theta2_dot^2`` [J]."""
        return 0.5 * self.inertia_terms(theta2)[0] * rate * rate

    # ------------------------------------------------------------------ singularities
    def toggle_angles(self) -> list[dict]:
        """Crank angles of the toggle configurations, crank and coupler collinear.

        Returns
        -------
        list of dict
            ``{"type": "A" | "B", "crank_angle_rad": float in [0, 2 pi),
            "rocker_angle_rad": float}`` for the configurations on this assembly branch,
            sorted by crank angle. Type A: extended (``|O2 B| = a2 + a3``); type B: folded
            (``|O2 B| = a3 - a2``).
        """
        a1, a2, a3, a4 = self.lengths
        found = []
        for kind, reach, flip in (("A", a2 + a3, False), ("B", abs(a3 - a2), a3 > a2)):
            if reach <= 0:
                continue
            cos_b = (a1**2 + reach**2 - a4**2) / (2 * a1 * reach)
            if abs(cos_b) > 1:
                continue
            for beta in (math.acos(cos_b), -math.acos(cos_b)):
                # B lies at `reach` from O2 in direction beta. Extended: the crank points along
                # beta. Folded: B = (a2 - a3) e(theta2), so the crank points along beta, or
                # opposite when the coupler is the longer link.
                theta2 = (beta + (math.pi if flip else 0.0)) % (2 * math.pi)
                try:
                    t3, t4 = self.angles(theta2)
                except ModelError:
                    continue
                B = a2 * unit(theta2) + a3 * unit(t3)
                # Keep the toggles of this assembly branch only.
                if np.linalg.norm(B - reach * unit(beta)) < 1e-9 * max(self.lengths):
                    found.append({"type": kind, "crank_angle_rad": theta2,
                                  "rocker_angle_rad": t4 % (2 * math.pi)})
        return sorted(found, key=lambda d: d["crank_angle_rad"])

    def jacobian_singularities(self, samples: int = 3600) -> list[float]:
        """Crank angles in ``[0, 2 pi)`` where ``det J = a3 a4 sin(theta3 - theta4)`` vanishes
        on this branch (eq. 7.2), found by bracketing on ``samples`` angles and Brent's method.

        Includes the limits of a crank's range (where the loop just closes, ``B^2 = AC``), at
        which coupler and rocker are collinear too. Empty for a crank-rocker.
        """
        grid = np.linspace(0.0, 2 * math.pi, samples + 1)
        values = []
        for t in grid:
            try:
                t3, t4 = self.angles(float(t))
                values.append(math.sin(t3 - t4))
            except ModelError:
                values.append(math.nan)
        import scipy.optimize  # lazy: ~0.4 s to import, only this search needs it

        values = np.array(values)
        roots: list[float] = []

        def f(t: float) -> float:
            t3, t4 = self.angles(t)
            return math.sin(t3 - t4)

        for k in range(samples):
            y0, y1 = values[k], values[k + 1]
            if np.isfinite(y0) and np.isfinite(y1) and y0 * y1 < 0:
                roots.append(float(scipy.optimize.brentq(f, grid[k], grid[k + 1], xtol=1e-14)))
            elif np.isfinite(y0) != np.isfinite(y1):
                # Edge of the closable range: bisect on closability.
                lo, hi = (grid[k], grid[k + 1]) if np.isfinite(y0) else (grid[k + 1], grid[k])
                for _ in range(60):
                    mid = 0.5 * (lo + hi)
                    try:
                        self.angles(mid)
                        lo = mid
                    except ModelError:
                        hi = mid
                roots.append(float(lo))
        return sorted(r % (2 * math.pi) for r in roots)


def singularities_summary(fourbar: FourBar) -> dict:
    """Toggle and ``det J = 0`` crank angles of a mechanism's rigid counterpart (Sec. 7.5.1)."""
    rigid = RigidFourBar.from_fourbar(fourbar)
    toggles = rigid.toggle_angles()
    return {
        "grashof_class": fourbar.grashof_class,
        "branch": fourbar.branch,
        "toggle_crank_angles_rad": [t["crank_angle_rad"] for t in toggles],
        "toggles": toggles,
        "det_j_zero_crank_angles_rad": rigid.jacobian_singularities(),
    }
