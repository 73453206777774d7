"""Normal-mode discretization of a uniform beam (Sec. 2.3).

``u(x, t) = sum_r Y_r(x) q_r(t)`` with mass-normalized eigenfunctions, ``m int Y_r^2 dx = 1``
(eq. 2.24), so that the modal mass matrix is the identity and the stiffness matrix is
``diag(omega_r^2)`` (eqs. 2.28-2.29).

* pinned-pinned: ``Y_r = C_r sin(beta_r x)``, ``beta_r L = r pi`` (eqs. 2.23-2.27);
* clamped-free: roots of ``cos(beta L) cosh(beta L) = -1`` (eq. 2.32) and the eigenfunction of
  eq. (2.30), written here in the equivalent standard form
  ``cosh bx - cos bx - sigma (sinh bx - sin bx)``, ``sigma = (sinh bL - sin bL)/(cosh bL + cos bL)``,
  evaluated without the cancellation of ``cosh - sigma sinh`` at high order.

Sign convention: every mode has positive curvature at ``x = 0`` (clamped-free) or positive slope
at ``x = 0`` (pinned-pinned), so a gain on ``q_r`` has a reproducible sign.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from flexmech.beams.properties import BeamProperties, check_boundary
from flexmech.errors import ConfigError, field_error
from flexmech.limits import MAX_MODES


def eigenvalues(boundary: str, count: int) -> np.ndarray:
    """Dimensionless eigenvalues ``beta_r L`` for r = 1..count (eqs. 2.26, 2.32)."""
    from scipy.optimize import brentq  # lazy: SciPy's optimize costs ~0.4 s to import

    check_boundary(boundary)
    r = np.arange(1, count + 1)
    if boundary == "pinned-pinned":
        return r * math.pi
    # cos z cosh z + 1 = 0; divided by cosh z to stay bounded: cos z + sech z = 0, with
    # sech z = 2 e^-z / (1 + e^-2z) (1 / cosh z overflows beyond z ~ 710, the 226th root).
    f = lambda z: math.cos(z) + 2.0 * math.exp(-z) / (1.0 + math.exp(-2.0 * z))
    roots = []
    for k in r:
        guess = (2 * k - 1) * math.pi / 2
        lo, hi = (1.0, 2.5) if k == 1 else (guess - 0.3, guess + 0.3)
        roots.append(brentq(f, lo, hi, xtol=1e-15))
    return np.array(roots)


def check_modes(modes: object) -> int:
    """The number of modes must be an integer >= 1."""
    if not isinstance(modes, (int, np.integer)) or isinstance(modes, bool) or modes < 1:
        raise ConfigError(field_error("modes", "must be an integer >= 1", modes))
    if modes > MAX_MODES:
        raise ConfigError(field_error("modes", f"must be at most {MAX_MODES} (flexmech.limits)",
                                      modes, "use fewer modes"))
    return int(modes)


@dataclass(frozen=True)
class NormalModeBeam:
    """A uniform beam discretized by its first ``modes`` normal modes.

    Parameters
    ----------
    properties : BeamProperties
    boundary : {"clamped-free", "pinned-pinned"}
    modes : int
        Number of modes kept (>= 1).
    """

    properties: BeamProperties
    boundary: str = "clamped-free"
    modes: int = 4

    def __post_init__(self) -> None:
        check_boundary(self.boundary)
        check_modes(self.modes)

    @property
    def num_coordinates(self) -> int:
        return int(self.modes)

    @cached_property
    def beta_L(self) -> np.ndarray:
        """Dimensionless eigenvalues ``beta_r L``."""
        return eigenvalues(self.boundary, self.modes)

    def frequencies(self) -> np.ndarray:
        """Natural frequencies ``omega_r = (beta_r L)^2 sqrt(EI/(m L^4))`` [rad/s] (eq. 2.27)."""
        return self.beta_L**2 * self.properties.frequency_scale

    @cached_property
    def _normalization(self) -> np.ndarray:
        # Both standard forms integrate to L over [0, L]; mass-normalize per eq. (2.24).
        return np.full(self.modes, 1.0 / math.sqrt(self.properties.mass))

    def shape(self, x: float | np.ndarray, derivative: int = 0) -> np.ndarray:
        """Mode shapes ``Y_r^(d)(x)``, shape (..., modes) [m per coordinate for d = 0]."""
        L = self.properties.length
        xa = np.asarray(x, dtype=float)[..., None]
        b = self.beta_L / L
        z = b * xa
        if self.boundary == "pinned-pinned":
            # sqrt(2) sin(beta x): int_0^L (sqrt 2 sin)^2 = L.
            parts = (np.sin, np.cos, lambda v: -np.sin(v), lambda v: -np.cos(v))
            y = math.sqrt(2.0) * parts[derivative](z)
        else:
            bl = self.beta_L
            # sigma = (sinh bl - sin bl) / (cosh bl + cos bl) and 1 - sigma, both divided
            # through by cosh bl = e^bl (1 + e^-2bl) / 2 so that no term overflows (cosh and
            # sinh of beta_L overflow beyond the 226th mode; e^-bl only underflows to 0):
            e = np.exp(-bl)
            denominator = 1.0 + e * e + 2.0 * np.cos(bl) * e
            sigma = (1.0 - e * e - 2.0 * np.sin(bl) * e) / denominator
            # cosh z - sigma sinh z = ((1 - sigma) e^z + (1 + sigma) e^-z) / 2, with
            # (1 - sigma) e^z = 2 (e^-bl + cos bl + sin bl) e^(z - bl) / denominator
            grow = 2.0 * (e + np.cos(bl) + np.sin(bl)) * np.exp(z - bl) / denominator
            decay = (1 + sigma) * np.exp(-z)
            # derivatives of (cosh - sigma sinh) alternate between the two forms
            if derivative % 2 == 0:
                hyper = (grow + decay) / 2          # cosh - sigma sinh
            else:
                hyper = (grow - decay) / 2          # sinh - sigma cosh
            trig = {0: -np.cos(z) + sigma * np.sin(z), 1: np.sin(z) + sigma * np.cos(z),
                    2: np.cos(z) - sigma * np.sin(z), 3: -np.sin(z) - sigma * np.cos(z)}
            y = hyper + trig[derivative]
        return y * b**derivative * self._normalization

    @cached_property
    def _quadrature(self) -> tuple[np.ndarray, np.ndarray]:
        # Gauss-Legendre on sub-intervals fine enough for the highest mode's wavelength.
        pieces = max(8, 4 * self.modes)
        g, w = np.polynomial.legendre.leggauss(12)
        edges = np.linspace(0.0, self.properties.length, pieces + 1)
        a, b = edges[:-1, None], edges[1:, None]
        return ((a + b) / 2 + (b - a) / 2 * g).ravel(), ((b - a) / 2 * w).ravel()

    def integrate_vector(self, derivative: int, weight=None) -> np.ndarray:
        """``int_0^L w(x) Y^(d)(x) dx``, shape (modes,)."""
        points, weights = self._quadrature
        wx = weights if weight is None else weights * weight(points)
        return wx @ self.shape(points, derivative)

    def integrate(self, left: int, right: int, weight=None) -> np.ndarray:
        """``int_0^L w(x) Y^(left)^T Y^(right) dx``, shape (modes, modes)."""
        points, weights = self._quadrature
        wx = weights if weight is None else weights * weight(points)
        return (self.shape(points, left) * wx[:, None]).T @ self.shape(points, right)

    @property
    def Gamma(self) -> np.ndarray:
        """Modal mass matrix: the identity by eq. (2.28)."""
        return np.eye(self.modes)

    @property
    def Omega(self) -> np.ndarray:
        """Modal stiffness ``diag(omega_r^2)`` (eqs. 2.29, 4.85)."""
        return np.diag(self.frequencies() ** 2)

    @cached_property
    def Lambda(self) -> np.ndarray:
        """Damping matrix of ``properties.damping_model`` in modal coordinates, (modes, modes).

        * ``"slope-rate"``: ``int c Y'^T Y' dx`` from ``D = 1/2 int c u_xt^2`` (eq. 4.3), full
          for clamped-free modes, diagonal for pinned-pinned ones;
        * ``"kelvin-voigt"``: ``eta diag(omega_r^2)``;
        * ``"modal"``: ``diag(2 zeta omega_r)`` (the modes are mass-normalized, ``Gamma = I``).
        """
        props = self.properties
        if props.damping_model == "kelvin-voigt":
            return props.kelvin_voigt_time * self.Omega
        if props.damping_model == "modal":
            return np.diag(2.0 * props.modal_damping_ratio * self.frequencies())
        return self.integrate(1, 1, props.damping_at)
