"""Material and geometric properties of a beam (Sec. 2.2, Table 5.1).

The types are written for piecewise-uniform beams to follow: the discretizations never read
``mass_per_length`` directly but call :meth:`BeamProperties.mass_at` and friends at quadrature
points, so a subclass with position-dependent properties plugs in without touching them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexmech.errors import ConfigError, field_error, is_finite_number

BOUNDARY_CONDITIONS = ("clamped-free", "pinned-pinned")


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
        Structural damping coefficient ``c`` of the Rayleigh function
        ``D = 1/2 int c u_xt^2 dx`` (eq. 4.3) [N s]. Zero by default.
    """

    length: float
    mass_per_length: float
    flexural_rigidity: float
    damping: float = 0.0

    def __post_init__(self) -> None:
        problems = []
        for name in ("length", "mass_per_length", "flexural_rigidity"):
            value = getattr(self, name)
            if not is_finite_number(value) or value <= 0:
                problems.append(field_error(name, "must be a positive finite number", value))
        if not is_finite_number(self.damping) or self.damping < 0:
            problems.append(field_error("damping", "must be a non-negative finite number",
                                        self.damping))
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
        """Structural damping coefficient c(x) [N s] at positions ``x`` [m]."""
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
