"""Material and geometric properties of a beam (Sec. 2.2, Table 5.1).

The types are written for piecewise-uniform beams to follow: the discretizations never read
``mass_per_length`` directly but call :meth:`BeamProperties.mass_at` and friends at quadrature
points, so a subclass with position-dependent properties plugs in without touching them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexmech.beams.damping import damping_problems
from flexmech.errors import ConfigError, field_error, is_finite_number

BOUNDARY_CONDITIONS = ("clamped-free", "pinned-pinned")

#: Range of ``length``, ``mass_per_length`` and ``flexural_rigidity`` in SI units. The spline
#: matrices scale as ``m L^5`` and ``EI L`` and the eigenvalues as ``EI / (m L^4)``, squared in
#: the factorizations: within these bounds every intermediate stays inside 1e+-200, far from
#: the float64 range (1e+-308); a micro-cantilever (EI ~ 1e-12 N m^2, L ~ 1e-4 m) and a
#: bridge girder (EI ~ 1e12 N m^2) lie inside.
MIN_MAGNITUDE = 1e-15
MAX_MAGNITUDE = 1e15


@dataclass(frozen=True)
class BeamProperties:
    """A uniform Euler-Bernoulli beam.

    Parameters
    ----------
    length : float
        Undeformed length ``L`` [m].
    mass_per_length : float
        ``m`` [kg/m].
    flexural_rigidity : float
        ``EI`` [N m^2].
    damping : float, optional
        Slope-rate damping coefficient ``c`` of the Rayleigh function
        ``D = 1/2 int c u_xt^2 dx`` (eq. 4.3) [N s], >= 0; read when
        ``damping_model == "slope-rate"``. Zero by default.
    damping_model : {"slope-rate", "kelvin-voigt", "modal"}, optional
        Which structural damping the discretizations build (:mod:`flexmech.beams.damping`).
        ``"slope-rate"`` (the thesis' eq. 4.3) by default.
    kelvin_voigt_time : float, optional
        Kelvin-Voigt retardation time ``eta`` of ``sigma = E (eps + eta eps_dot)`` [s], >= 0:
        ``D = 1/2 int eta EI u_xxt^2 dx``, ``zeta_k = eta omega_k / 2``. Read when
        ``damping_model == "kelvin-voigt"``.
    modal_damping_ratio : float, optional
        ``zeta`` [-], ``0 <= zeta < 1``, on every mode of the discretized beam alone. Read when
        ``damping_model == "modal"``.

    Notes
    -----
    The parameter of a model that is not selected must be zero (no field is silently ignored);
    see :func:`flexmech.beams.damping.damping_problems` for the rules.
    """

    length: float
    mass_per_length: float
    flexural_rigidity: float
    damping: float = 0.0
    damping_model: str = "slope-rate"
    kelvin_voigt_time: float = 0.0
    modal_damping_ratio: float = 0.0

    def __post_init__(self) -> None:
        problems = []
        for name in ("length", "mass_per_length", "flexural_rigidity"):
            value = getattr(self, name)
            if not is_finite_number(value) or value <= 0:
                problems.append(field_error(name, "must be a positive finite number", value))
            elif not MIN_MAGNITUDE <= value <= MAX_MAGNITUDE:
                problems.append(field_error(name, f"must lie between {MIN_MAGNITUDE:g} and "
                                            f"{MAX_MAGNITUDE:g} (SI units)", value,
                                            "check the units"))
        problems += damping_problems(self.damping_model, self.damping, self.kelvin_voigt_time,
                                     self.modal_damping_ratio)
        if problems:
            raise ConfigError(problems)

    # Position-dependent accessors: uniform here, overridable for piecewise beams.
    def mass_at(self, x: np.ndarray) -> np.ndarray:
        """Mass per length m(x) [kg/m] at positions ``x`` [m]."""
        return np.full_like(np.asarray(x, dtype=float), self.mass_per_length)

    def rigidity_at(self, x: np.ndarray) -> np.ndarray:
        """Flexural rigidity EI(x) [N m^2] at positions ``x`` [m]."""
        return np.full_like(np.asarray(x, dtype=float), self.flexural_rigidity)

    def damping_at(self, x: np.ndarray) -> np.ndarray:
        """Slope-rate damping coefficient c(x) of eq. (4.3) [N s] at positions ``x`` [m]."""
        return np.full_like(np.asarray(x, dtype=float), self.damping)

    @property
    def mass(self) -> float:
        """Total mass m L [kg]."""
        return self.mass_per_length * self.length

    @property
    def inertia_about_root(self) -> float:
        """Moment of inertia of the rigid beam about its root, m L^3 / 3 [kg m^2] (I_b, eq. 4.75)."""
        return self.mass_per_length * self.length**3 / 3.0

    @property
    def frequency_scale(self) -> float:
        """sqrt(EI / (m L^4)) [rad/s]: omega_r = (beta_r L)^2 times this (eq. 2.27)."""
        return math.sqrt(self.flexural_rigidity / (self.mass_per_length * self.length**4))


def check_boundary(boundary: str) -> str:
    if boundary not in BOUNDARY_CONDITIONS:
        raise ConfigError(field_error("boundary", f"must be one of {BOUNDARY_CONDITIONS}",
                                      boundary))
    return boundary
