"""Tests of ZOH discretization, Euler-operator forms and Van Loan integrals (Sec. 6.3).

References: closed-form ZOH of the double integrator and the harmonic oscillator
(Franklin, Powell and Workman 1990, Sec. 4.3), direct quadrature of the defining integrals with
scipy.integrate.quad_vec, and the defining property of the discrete-equivalent cost (it equals
the continuous integral for a held input).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from flexmech.beams import BeamProperties
from flexmech.control.sampling import (
    discrete_cost,
    euler_noise,
    measurement_noise_covariance,
    process_noise_covariance,
    zoh,
)
from flexmech.errors import DesignError
from flexmech.mechanisms.rotating_beam import RotatingBeam


@pytest.fixture(scope="module")
def table51():
    """Spline rotating beam of Table 5.1 (5 nodes, I_h = 2.0927e-4 kg m^2)."""
    return RotatingBeam(BeamProperties(1.0, 0.6697, 14.8535), 2.0927e-4).state_space()


def test_double_integrator_closed_form():
    # x'' = u: A_q = [[1, T], [0, 1]], B_q = [T^2/2, T]; A_e = (A_q - 1)/T = A exactly,
    # B_e = [T/2, 1]. Tolerance: a few ulps of the entries.
    T = 0.01
    s = zoh([[0, 1], [0, 0]], [0, 1], T)
    np.testing.assert_allclose(s.A_q, [[1, T], [0, 1]], rtol=0, atol=1e-15)
    np.testing.assert_allclose(s.B_q.ravel(), [T**2 / 2, T], rtol=1e-14)
    np.testing.assert_allclose(s.A_e, [[0, 1], [0, 0]], rtol=0, atol=1e-15)
    np.testing.assert_allclose(s.B_e.ravel(), [T / 2, 1], rtol=1e-14)


def _oscillator_euler(w: float, T: float) -> np.ndarray:
    # (e^{AT} - 1)/T for A = [[0, 1], [-w^2, 0]] in closed form, written without cancellation:
    # cos(wT) - 1 = -2 sin^2(wT/2).
    c1 = -2 * np.sin(w * T / 2) ** 2 / T
    s = np.sin(w * T)
    return np.array([[c1, s / (w * T)], [-w * s / T, c1]])


@pytest.mark.parametrize("T", [1e-3, 1e-6, 1e-8])
def test_euler_matrix_accurate_for_tiny_T(T):
    # A_e against the cancellation-free closed form, entry by entry. At T = 1e-8 the naive
    # (expm(AT) - 1)/T loses ~8 digits in the diagonal entry -w^2 T / 2 (relative error ~1e-6);
    # the integral form keeps it to ~1e-14. Tolerance 1e-12 relative per entry.
    w = 900.0  # the highest resonance of the Table 5.1 spline model [rad/s]
    A = np.array([[0, 1], [-w**2, 0]])
    exact = _oscillator_euler(w, T)
    ours = zoh(A, [0, 1], T).A_e
    assert np.max(np.abs(ours - exact) / np.abs(exact)) < 1e-12
    if T == 1e-8:
        naive = (scipy.linalg.expm(A * T) - np.eye(2)) / T
        assert np.max(np.abs(naive - exact) / np.abs(exact)) > 1e-8


def test_euler_matrix_of_beam_model_at_1e_8(table51):
    # Reference: Taylor series A_e = A (1 + A T/2 + (A T)^2/6 + ...), converged to rounding
    # because ||A T|| ~ 1e-3 at T = 1e-8 s; B_e likewise. Tolerance 1e-12 relative.
    A, B = table51.A, table51.B
    T = 1e-8
    E = np.eye(A.shape[0])
    term = np.eye(A.shape[0])
    for k in range(1, 12):
        term = term @ (A * T) / (k + 1)
        E = E + term
    s = zoh(A, B, T)
    np.testing.assert_allclose(s.A_e, A @ E, rtol=0, atol=1e-12 * np.abs(A).max())
    np.testing.assert_allclose(s.B_e, E @ B, rtol=0, atol=1e-12 * np.abs(B).max())
    np.testing.assert_allclose(s.B_q, T * E @ B, rtol=0, atol=1e-12 * T * np.abs(B).max())


def _random_plant(seed: int, n: int = 3, m: int = 2):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n))
    B = rng.normal(size=(n, m))
    L = rng.normal(size=(n, n))
    return A, B, L @ L.T + 0.1 * np.eye(n), np.diag(rng.uniform(0.5, 2.0, m))


def test_discrete_cost_equals_quadrature_of_eq_6_30():
    # Reference: eq. (6.30) integrated numerically with quad_vec (epsabs 1e-13).
    A, B, Q, R = _random_plant(1)
    T = 0.3
    n, m = B.shape
    F = np.block([[A, B], [np.zeros((m, n + m))]])
    W = scipy.linalg.block_diag(Q, R)
    integral, _ = scipy.integrate.quad_vec(
        lambda t: scipy.linalg.expm(F.T * t) @ W @ scipy.linalg.expm(F * t), 0, T,
        epsabs=1e-13, epsrel=1e-12)
    cost = discrete_cost(A, B, Q, R, T)
    np.testing.assert_allclose(cost.joint, integral, rtol=1e-10, atol=1e-12)
    np.testing.assert_array_equal(cost.joint, cost.joint.T)  # symmetrized


def test_discrete_cost_is_the_continuous_cost_of_a_held_input():
    # Defining property (eqs. 6.28-6.29): for u held on [0, T], int x^T Q x + u^T R u dt
    # = [x0; u]^T W_d [x0; u]. The trajectory is integrated with solve_ivp (rtol 1e-11).
    A, B, Q, R = _random_plant(2)
    T = 0.25
    x0, u = np.array([1.0, -0.5, 2.0]), np.array([0.3, -1.2])

    def rhs(t, z):
        x = z[:3]
        return np.concatenate([A @ x + B @ u, [x @ Q @ x + u @ R @ u]])

    sol = scipy.integrate.solve_ivp(rhs, (0, T), np.concatenate([x0, [0]]), rtol=1e-11,
                                    atol=1e-13)
    xu = np.concatenate([x0, u])
    assert discrete_cost(A, B, Q, R, T).joint @ xu @ xu == pytest.approx(sol.y[-1, -1],
                                                                          rel=1e-8)


def test_discrete_cost_scales_with_T_as_T_goes_to_zero():
    # Q_d / T -> Q, R_d / T -> R, N_d / T -> 0 (first-order terms of the integrand).
    A, B, Q, R = _random_plant(3)
    for T in (1e-4, 1e-6):
        c = discrete_cost(A, B, Q, R, T)
        assert np.abs(c.Q / T - Q).max() < 10 * T * np.abs(Q).max() * np.abs(A).max()
        assert np.abs(c.R / T - R).max() < 10 * T * np.abs(B).max() ** 2 * np.abs(Q).max()
        assert np.abs(c.N / T).max() < 10 * T * np.abs(Q).max() * np.abs(B).max()


def test_process_noise_covariance_matches_quadrature_and_limit():
    # Reference: int_0^T e^{A t} G W G^T e^{A^T t} dt by quad_vec; Q_e = Q_q / T -> G W G^T
    # (eq. 6.21) with an O(T) error.
    A, _, W, _ = _random_plant(4)
    G = np.array([[1.0, 0.0], [0.5, 1.0], [0.0, 2.0]])
    W2 = np.diag([3.0, 0.7])
    T = 0.2
    integral, _ = scipy.integrate.quad_vec(
        lambda t: scipy.linalg.expm(A * t) @ G @ W2 @ G.T @ scipy.linalg.expm(A.T * t), 0, T,
        epsabs=1e-13, epsrel=1e-12)
    np.testing.assert_allclose(process_noise_covariance(A, G, W2, T), integral, rtol=1e-10,
                               atol=1e-13)
    errors = []
    for T in (1e-3, 1e-4, 1e-5):
        Q_q = process_noise_covariance(A, G, W2, T)
        Q_e, R_e = euler_noise(Q_q, measurement_noise_covariance(np.eye(2), T), T)
        np.testing.assert_allclose(R_e, np.eye(2), rtol=1e-15)  # eq. 6.20 with equality
        errors.append(np.abs(Q_e - G @ W2 @ G.T).max())
    rates = np.log10(np.array(errors[:-1]) / np.array(errors[1:]))
    np.testing.assert_allclose(rates, 1.0, atol=0.05)  # first order in T


@pytest.mark.parametrize("T", [0.0, -1e-3, float("nan"), float("inf"), "fast"])
def test_invalid_sample_time_is_named(T):
    with pytest.raises(DesignError, match="`sample_time`"):
        zoh([[0.0]], [1.0], T)


def test_shape_mismatch_is_named():
    with pytest.raises(DesignError, match="`B` must have 2 rows"):
        zoh(np.eye(2), np.ones(3), 0.1)
