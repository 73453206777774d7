"""Damping models (slope-rate eq. 4.3, Kelvin-Voigt, modal) against closed forms of damped beams.

References, none of them the discretization's own output:

* Pinned-pinned Euler-Bernoulli beam, ``m u_tt + EI u_xxxx = 0``, modes ``sin(k pi x / L)``,
  ``omega_k = (k pi / L)^2 sqrt(EI / m)`` (Meirovitch, *Fundamentals of Vibrations*, Ch. 8;
  Blevins, *Formulas for Natural Frequency and Mode Shape*, Table 8-1). Every model below keeps
  these modes exactly, so mode ``k`` is the single-degree-of-freedom oscillator
  ``s^2 + 2 zeta_k omega_k s + omega_k^2 = 0`` with roots ``s = -zeta_k omega_k +- i omega_k
  sqrt(1 - zeta_k^2)``.

  - Slope-rate, ``D = 1/2 int c u_xt^2`` (eq. 4.3). Its Euler-Lagrange term is ``-c u_xxt``
    (boundary term ``c u_xt du`` vanishes at the pins), and ``sin'' = -(k pi / L)^2 sin``, so
    ``m s^2 + c (k pi / L)^2 s + EI (k pi / L)^4 = 0``: ``2 zeta_k omega_k = c (k pi / L)^2 / m``
    and ``zeta_k = c (k pi / L)^2 / (2 m (k pi / L)^2 sqrt(EI / m)) = c / (2 sqrt(m EI))``, the
    same for every mode.
  - Kelvin-Voigt, moment ``EI (u_xx + eta u_xxt)``: ``m s^2 + (1 + eta s) EI (k pi / L)^4 = 0``,
    ``zeta_k = eta omega_k / 2`` (stiffness-proportional damping; Clough & Penzien, *Dynamics of
    Structures*, Ch. 12).
  - Modal: ``zeta_k = zeta`` by definition.

* Clamped-free beam, ``beta_k L`` = 1.87510, 4.69409, 7.85476 (roots of ``cos z cosh z = -1``,
  Blevins Table 8-1). Kelvin-Voigt and modal damping keep the undamped modes, so
  ``zeta_k = eta omega_k / 2`` and ``zeta`` hold exactly again. Slope-rate damping does not: with
  ``c`` the free-end shear condition becomes ``EI u_xxx - c u_xt = 0`` and the modes couple. The
  reference is the exact complex eigenvalue of the continuous problem, written here: in Laplace
  form ``EI u'''' - c s u'' + m s^2 u = 0``, ``u = A cosh(a x) + B sinh(a x) + C cos(b x)
  + D sin(b x)`` with ``a^2, -b^2`` the roots of ``EI r^2 - c s r + m s^2 = 0``, and the four
  conditions ``u(0) = u'(0) = 0``, ``EI u''(L) = 0``, ``EI u'''(L) - c s u'(L) = 0`` make a 4x4
  determinant whose complex root near ``i omega_k`` is found by Newton's (secant) method. It is
  cross-checked (i) at ``c = 0`` against Blevins' ``beta_k L`` and (ii) against the first-order
  modal integral ``2 zeta_k omega_k = int c Y_k'^2 / int m Y_k^2`` with the exact mode shapes
  integrated by SciPy's adaptive quadrature (first-order perturbation of the undamped modes):
  they differ only by the neglected mode coupling, second order in ``c``.

Tolerances. The cubic-spline Ritz eigenvalues converge as ``O(h^4)`` (energy norm of order 2,
cubic elements: error ``O(h^(2(p - 1)))``, p = 3); the convergence test checks that order between
17 and 33 nodes (observed 4.0-4.4, or faster where the rate is superconvergent) and bounds the
33-node relative error by 2e-5, twice the largest error measured (1.1e-5: Kelvin-Voigt, mode 3,
whose decay rate ``eta omega^2 / 2`` doubles the frequency's 5.3e-6 error).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import newton

from flexmech.beams import BeamProperties, CubicSplineBeam, NormalModeBeam, modal_damping_matrix
from flexmech.errors import ConfigError

# Blevins, Table 8-1: clamped-free beta_k L.
BLEVINS_CLAMPED_FREE = np.array([1.87510407, 4.69409113, 7.85475744])
# Table 7.1 coupler (pinned-pinned) and Table 7.2 beam (clamped-free) as test beams.
COUPLER = dict(length=0.7169, mass_per_length=0.24411, flexural_rigidity=4.7925)
TABLE_7_2 = dict(length=1.0, mass_per_length=0.66130, flexural_rigidity=14.7719)
# Parameters giving ratios of a few percent, so that an error in the damping matrix shows.
PARAMETERS = {"slope-rate": dict(damping=0.05), "kelvin-voigt": dict(kelvin_voigt_time=1e-4),
              "modal": dict(modal_damping_ratio=0.02)}


def spline_eigenvalues(beam, count: int = 3) -> np.ndarray:
    """The ``count`` lowest complex eigenvalues (positive imaginary part) of the state matrix
    ``[[0, I], [-M^-1 K, -M^-1 D]]`` of ``(Gamma, Omega, Lambda)``."""
    M, K, D = beam.Gamma, beam.Omega, beam.Lambda
    n = M.shape[0]
    A = np.block([[np.zeros((n, n)), np.eye(n)],
                  [-np.linalg.solve(M, K), -np.linalg.solve(M, D)]])
    s = np.linalg.eigvals(A)
    s = s[s.imag > 0]
    return s[np.argsort(np.abs(s))][:count]


def oscillator_roots(omega: np.ndarray, zeta: np.ndarray) -> np.ndarray:
    return -zeta * omega + 1j * omega * np.sqrt(1 - zeta**2)


def pinned_pinned_reference(props: BeamProperties, count: int = 3) -> np.ndarray:
    m, EI, L = props.mass_per_length, props.flexural_rigidity, props.length
    k = np.arange(1, count + 1)
    omega = (k * math.pi / L) ** 2 * math.sqrt(EI / m)
    zeta = {"slope-rate": np.full(count, props.damping / (2 * math.sqrt(m * EI))),
            "kelvin-voigt": props.kelvin_voigt_time * omega / 2,
            "modal": np.full(count, props.modal_damping_ratio)}[props.damping_model]
    return oscillator_roots(omega, zeta)


def clamped_free_slope_rate_root(props: BeamProperties, guess: complex) -> complex:
    """Exact complex eigenvalue of the clamped-free beam with slope-rate damping (module doc)."""
    m, EI, L, c = props.mass_per_length, props.flexural_rigidity, props.length, props.damping

    def determinant(s: complex) -> complex:
        root = np.sqrt(complex(c * c * s * s - 4 * EI * m * s * s))
        a = np.sqrt((c * s + root) / (2 * EI))
        b = np.sqrt(-(c * s - root) / (2 * EI))

        def row(x: float, order: int) -> np.ndarray:
            ch, sh, co, si = np.cosh(a * x), np.sinh(a * x), np.cos(b * x), np.sin(b * x)
            hyper = [(ch, sh), (a * sh, a * ch), (a**2 * ch, a**2 * sh), (a**3 * sh, a**3 * ch)]
            trig = [(co, si), (-b * si, b * co), (-b**2 * co, -b**2 * si),
                    (b**3 * si, -b**3 * co)]
            return np.array([*hyper[order], *trig[order]])

        rows = np.array([row(0.0, 0), row(0.0, 1), row(L, 2), EI * row(L, 3) - c * s * row(L, 1)])
        # scaled so that the secant steps see an O(1) function
        return np.linalg.det(rows) / ((abs(a) ** 6 + abs(b) ** 6) * np.cosh(abs(a) * L))

    # A step of 1e-14 relative: an absolute 1e-14 is below the spacing of doubles at |s| ~ 100,
    # so the secant could only stop on two equal determinants, which SciPy reports as a failure
    # (it did on an AVX-512 machine, whose libm rounds differently).
    return complex(newton(determinant, guess, tol=1e-14 * abs(guess), maxiter=100))


def clamped_free_reference(props: BeamProperties, count: int = 3) -> np.ndarray:
    m, EI, L = props.mass_per_length, props.flexural_rigidity, props.length
    omega = BLEVINS_CLAMPED_FREE[:count] ** 2 * math.sqrt(EI / (m * L**4))
    if props.damping_model == "slope-rate":
        zeta0 = props.damping / (2 * math.sqrt(m * EI))
        return np.array([clamped_free_slope_rate_root(props, complex(-zeta0 * w, w))
                         for w in omega])
    zeta = (props.kelvin_voigt_time * omega / 2 if props.damping_model == "kelvin-voigt"
            else np.full(count, props.modal_damping_ratio))
    return oscillator_roots(omega, zeta)


def _clamped_free_mode_integral(beta_L: float, L: float, derivative: int) -> float:
    """``int_0^L Y^(d)(x)^2 dx`` of the exact clamped-free mode (Blevins Table 8-1 form)
    ``Y = cosh bx - cos bx - sigma (sinh bx - sin bx)``, by SciPy's adaptive quadrature."""
    b = beta_L / L
    sigma = (math.sinh(beta_L) - math.sin(beta_L)) / (math.cosh(beta_L) + math.cos(beta_L))

    def mode(x: float) -> float:
        if derivative == 0:
            return math.cosh(b * x) - math.cos(b * x) - sigma * (math.sinh(b * x) - math.sin(b * x))
        return b * (math.sinh(b * x) + math.sin(b * x)
                    - sigma * (math.cosh(b * x) - math.cos(b * x)))

    return quad(lambda x: mode(x) ** 2, 0, L, epsabs=0, epsrel=1e-12)[0]


REFERENCES = {"pinned-pinned": (COUPLER, pinned_pinned_reference),
              "clamped-free": (TABLE_7_2, clamped_free_reference)}


@pytest.mark.parametrize("boundary", ["pinned-pinned", "clamped-free"])
@pytest.mark.parametrize("model", list(PARAMETERS))
def test_spline_decay_rates_converge_to_the_closed_forms(boundary, model):
    beam_data, reference = REFERENCES[boundary]
    props = BeamProperties(**beam_data, damping_model=model, **PARAMETERS[model])
    exact = reference(props)
    errors = {}
    for nodes in (17, 33):
        s = spline_eigenvalues(CubicSplineBeam(props, boundary, nodes))
        errors[nodes] = (np.abs(s.real / exact.real - 1), np.abs(s.imag / exact.imag - 1))
    for part in (0, 1):   # decay rate -zeta omega, damped frequency
        coarse, fine = errors[17][part], errors[33][part]
        assert np.all(fine <= 2e-5), (part, fine)
        order = np.log2(coarse / np.maximum(fine, 1e-300)) / np.log2(32 / 16)
        assert np.all(order >= 3.8), (part, order)


def test_clamped_free_slope_rate_reference_is_checked_independently():
    # (i) At c = 0 the determinant's roots are Blevins' beta L (to his 9 digits).
    undamped = BeamProperties(**TABLE_7_2)
    scale = undamped.frequency_scale
    for beta_L in BLEVINS_CLAMPED_FREE:
        root = clamped_free_slope_rate_root(undamped, complex(0.0, 1.001 * beta_L**2 * scale))
        assert abs(root.real) <= 1e-12 * abs(root)
        assert math.sqrt(root.imag / scale) == pytest.approx(beta_L, rel=1e-8)
    # (ii) First-order modal integral with the exact mode shapes: 2 zeta_k omega_k =
    # c int Y'^2 / (m int Y^2). The Table 7.2 value c = 0.0095 N s (zeta ~ 0.2 %): the coupling
    # the integral neglects is second order in c, measured 1.3e-6 relative.
    props = BeamProperties(**TABLE_7_2, damping=0.0095)
    exact = clamped_free_reference(props)
    m, c, L = props.mass_per_length, props.damping, props.length
    for k, beta_L in enumerate(BLEVINS_CLAMPED_FREE):
        first_order_decay = c * _clamped_free_mode_integral(beta_L, L, 1) / (
            2 * m * _clamped_free_mode_integral(beta_L, L, 0))
        assert first_order_decay == pytest.approx(-exact[k].real, rel=5e-6)
    # (iii) A second discretization, 24 normal modes, converges to the same roots (measured
    # 1.4e-9 on the decay rate and 1.1e-9 on the frequency of mode 3: the modal series of the
    # damping converges algebraically, not exponentially): 1e-8.
    s = spline_eigenvalues(NormalModeBeam(props, "clamped-free", 24))
    np.testing.assert_allclose(s.real, exact.real, rtol=1e-8)
    np.testing.assert_allclose(s.imag, exact.imag, rtol=1e-8)


def test_pinned_pinned_slope_rate_ratio_is_the_same_for_every_mode():
    # zeta = c / (2 sqrt(m EI)), independent of k: the Table 7.1 coupler with c = 0.05 N s.
    props = BeamProperties(**COUPLER, damping=0.05)
    s = spline_eigenvalues(CubicSplineBeam(props, "pinned-pinned", 33), count=4)
    zeta = -s.real / np.abs(s)
    expected = 0.05 / (2 * math.sqrt(COUPLER["mass_per_length"] * COUPLER["flexural_rigidity"]))
    # |s| is the spline's frequency, whose O(h^4) error is 1.7e-5 at mode 4 for h = L/32
    np.testing.assert_allclose(zeta, expected, rtol=5e-5)


@pytest.mark.parametrize("boundary", ["pinned-pinned", "clamped-free"])
def test_kelvin_voigt_and_modal_ratios_are_exact_on_the_discrete_modes(boundary):
    # Both models are built so that the discrete undamped modes stay the modes: for every
    # discrete mode zeta_k = eta omega_k^h / 2 (Kelvin-Voigt) or zeta (modal) to rounding,
    # at any node count, with omega_k^h the spline's own undamped frequency.
    beam_data = REFERENCES[boundary][0]
    for model, expected in (("kelvin-voigt", lambda w: 1e-4 * w / 2),
                            ("modal", lambda w: np.full_like(w, 0.02))):
        props = BeamProperties(**beam_data, damping_model=model, **PARAMETERS[model])
        beam = CubicSplineBeam(props, boundary, 7)
        s = spline_eigenvalues(beam, count=beam.num_coordinates)
        omega = np.abs(s)                 # |s| = omega_k for a viscous mode
        np.testing.assert_allclose(omega, beam.frequencies(), rtol=1e-10)
        np.testing.assert_allclose(-s.real / omega, expected(omega), rtol=1e-9)


def test_normal_mode_damping_matrices():
    # Mass-normalized modes: Kelvin-Voigt eta diag(omega^2), modal diag(2 zeta omega); slope-rate
    # pinned-pinned diag(c (k pi / L)^2 / m) (the integral of cos^2, module doc).
    k = np.arange(1, 5)
    kv = NormalModeBeam(BeamProperties(**COUPLER, damping_model="kelvin-voigt",
                                       kelvin_voigt_time=1e-4), "pinned-pinned", 4)
    np.testing.assert_allclose(kv.Lambda, 1e-4 * np.diag(kv.frequencies() ** 2), rtol=1e-14)
    modal = NormalModeBeam(BeamProperties(**TABLE_7_2, damping_model="modal",
                                          modal_damping_ratio=0.02), "clamped-free", 4)
    np.testing.assert_allclose(modal.Lambda, np.diag(0.04 * modal.frequencies()), rtol=1e-14)
    slope = NormalModeBeam(BeamProperties(**COUPLER, damping=0.05), "pinned-pinned", 4)
    expected = 0.05 * (k * math.pi / COUPLER["length"]) ** 2 / COUPLER["mass_per_length"]
    np.testing.assert_allclose(slope.Lambda, np.diag(expected), rtol=1e-12, atol=1e-12)


def test_modal_damping_matrix_leaves_rigid_modes_undamped():
    # Three masses on two springs (free-free): one rigid mode. Phi^T Lambda Phi = diag(2 zeta w).
    M = np.diag([1.0, 2.0, 3.0])
    K = np.array([[2.0, -2.0, 0.0], [-2.0, 5.0, -3.0], [0.0, -3.0, 3.0]])
    Lambda = modal_damping_matrix(M, K, 0.1)
    np.testing.assert_allclose(Lambda, Lambda.T, atol=1e-15)
    np.testing.assert_allclose(Lambda @ np.ones(3), 0.0, atol=1e-13)   # the rigid translation
    import scipy.linalg
    eig, Phi = scipy.linalg.eigh(K, M)
    omega = np.sqrt(np.clip(eig, 0, None))
    omega[0] = 0.0
    np.testing.assert_allclose(Phi.T @ Lambda @ Phi, np.diag(0.2 * omega), atol=1e-13)
    assert not np.any(modal_damping_matrix(M, K, 0.0))


def test_default_is_the_thesis_slope_rate():
    props = BeamProperties(**COUPLER, damping=0.05)
    assert props.damping_model == "slope-rate"
    beam = CubicSplineBeam(props, "pinned-pinned", 6)
    # the same integral int c Phi'^T Phi' (eq. 4.3) as before the other models existed, bit for bit
    np.testing.assert_array_equal(beam.Lambda, 0.5 * (beam.integrate(1, 1, props.damping_at)
                                                      + beam.integrate(1, 1, props.damping_at).T))
    np.testing.assert_allclose(beam.Lambda, 0.05 * beam.Upsilon, rtol=1e-14)


def test_bad_damping_fields_are_all_reported():
    with pytest.raises(ConfigError) as info:
        BeamProperties(**COUPLER, damping=-1.0, damping_model="rayleigh",
                       kelvin_voigt_time=float("nan"), modal_damping_ratio=1.0)
    text = str(info.value)
    assert len(info.value.problems) == 4
    assert "`damping_model` must be one of ('slope-rate', 'kelvin-voigt', 'modal') " \
        "(got 'rayleigh')" in text
    assert "`damping` must be a non-negative finite number [N s] (got -1.0)" in text
    assert "`kelvin_voigt_time` must be a non-negative finite number [s] (got nan)" in text
    assert "`modal_damping_ratio` must be a fraction in [0, 1) (got 1.0); 0.5 % damping is " \
        "0.005" in text


def test_parameter_of_an_unselected_model_is_refused():
    with pytest.raises(ConfigError, match=r"`damping` is read only with damping_model = "
                       r"'slope-rate', not 'kelvin-voigt' \(got 0.0095\); set damping_model = "
                       r"'slope-rate', or damping = 0"):
        BeamProperties(**TABLE_7_2, damping=0.0095, damping_model="kelvin-voigt",
                       kelvin_voigt_time=1e-4)
    with pytest.raises(ConfigError, match=r"`modal_damping_ratio` is read only with "
                       r"damping_model = 'modal', not 'slope-rate' \(got 0.005\)"):
        BeamProperties(**TABLE_7_2, modal_damping_ratio=0.005)
    with pytest.raises(ConfigError, match=r"`modal_damping_ratio` must be a fraction in \[0, 1\) "
                       r"\(got -0.1\)"):
        BeamProperties(**TABLE_7_2, damping_model="modal", modal_damping_ratio=-0.1)
