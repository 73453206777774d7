"""Continuous LQ, Kalman and LQG against closed forms and python-control."""

import numpy as np
import pytest

import control as ct
from flexmech.control.lq import kalman, lqg, lqr, tracking_gain
from flexmech.errors import DesignError


def test_scalar_lqr_closed_form():
    # x' = a x + b u, J = int q x^2 + r u^2: S = r (a + sqrt(a^2 + b^2 q / r)) / b^2 (ARE root)
    a, b, q, r = 0.7, 2.0, 3.0, 0.5
    design = lqr([[a]], [[b]], [[q]], r)
    S = r * (a + np.sqrt(a**2 + b**2 * q / r)) / b**2
    assert design.S[0, 0] == pytest.approx(S, rel=1e-12)
    assert design.K[0, 0] == pytest.approx(b * S / r, rel=1e-12)


def test_double_integrator_closed_form():
    # x'' = u, Q = diag(q1, q2), r: K = [sqrt(q1/r), sqrt(q2/r + 2 sqrt(q1/r))] (Anderson & Moore)
    q1, q2, r = 100.0, 0.1, 1.0
    design = lqr([[0, 1], [0, 0]], [[0], [1]], np.diag([q1, q2]), r)
    np.testing.assert_allclose(design.gain, [np.sqrt(q1 / r), np.sqrt(q2 / r + 2 * np.sqrt(q1 / r))],
                               rtol=1e-12)


def test_lqr_matches_python_control():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(5, 5))
    B = rng.normal(size=(5, 2))
    Q = np.eye(5)
    R = np.diag([1.0, 2.0])
    K, S, _ = ct.lqr(A, B, Q, R)
    design = lqr(A, B, Q, R)
    np.testing.assert_allclose(design.K, K, rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(design.S, S, rtol=1e-9, atol=1e-10)


def test_kalman_scalar_closed_form_and_python_control():
    # x' = a x + w, y = x + v: P = V (a + sqrt(a^2 + W / V)), L = P / V
    a, W, V = -0.3, 2.0, 0.1
    est = kalman([[a]], [[1.0]], [[W]], V)
    P = V * (a + np.sqrt(a**2 + W / V))
    assert est.P[0, 0] == pytest.approx(P, rel=1e-12)
    A = np.array([[0, 1], [-4, -0.2]])
    C = np.array([[1.0, 0.0]])
    L, P2, _ = ct.lqe(A, np.eye(2), C, np.diag([0.1, 1.0]), [[0.01]])
    np.testing.assert_allclose(kalman(A, C, np.diag([0.1, 1.0]), 0.01).L, L, rtol=1e-9)


def test_uncontrollable_plant_is_refused():
    A = np.diag([1.0, -1.0])
    with pytest.raises(DesignError, match=r"not stabilizable: modes \[\(?1"):
        lqr(A, [[0.0], [1.0]], np.eye(2), 1.0)
    # a stable uncontrollable mode is fine (stabilizable)
    lqr(np.diag([-1.0, 1.0]), [[0.0], [1.0]], np.eye(2), 1.0)


def test_undetectable_cost_and_bad_weights():
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    with pytest.raises(DesignError, match="does not stabilize|no stabilizing solution"):
        lqr(A, [[0], [1]], np.zeros((2, 2)), 1.0)
    with pytest.raises(DesignError, match="`R` must be positive definite"):
        lqr(A, [[0], [1]], np.eye(2), 0.0)
    with pytest.raises(DesignError, match="`Q` must be positive semidefinite"):
        lqr(A, [[0], [1]], -np.eye(2), 1.0)
    with pytest.raises(DesignError, match="not detectable from the measurements"):
        kalman(A, [[0.0, 1.0]], np.eye(2), 1.0)


def test_lqg_and_tracking():
    A = np.array([[0, 1], [-1, -0.1]])
    B = np.array([[0], [1.0]])
    C = np.array([[1.0, 0.0]])
    comp = lqg(A, B, C, np.eye(2), 1.0, np.eye(2), 0.1)
    Ac, Bc, Cc, Dc = comp.state_space()
    # closed loop poles = regulator poles U estimator poles (separation principle)
    Acl = np.block([[A, B @ Cc], [Bc @ C, Ac]])
    expected = np.concatenate([comp.regulator.poles, comp.estimator.poles])
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(Acl)), np.sort_complex(expected),
                               rtol=1e-9)
    # eqs. (5.28)-(5.31): with r_d = H_k(0)^-1 y_d the steady output equals y_d
    K = comp.regulator.K
    N = tracking_gain(A, B, C, K)
    x_ss = np.linalg.solve(-(A - B @ K), B @ N @ [[2.5]])
    assert (C @ x_ss)[0, 0] == pytest.approx(2.5)


def test_pbh_handles_repeated_modes_and_weak_coupling():
    from flexmech.control.lq import uncontrollable_modes

    # two identical oscillators driven by one input: the difference mode (+-2j) is unreachable,
    # although each eigenvector alone has a non-zero input component.
    A = np.zeros((4, 4))
    A[0, 2] = A[1, 3] = 1
    A[2, 0] = A[3, 1] = -4
    B = np.array([[0], [0], [1], [1.0]])
    np.testing.assert_allclose(np.sort(uncontrollable_modes(A, B).imag), [-2, 2])
    # a weakly but truly coupled fast mode (coupling 1e-6, frequency 1e3) is reachable
    A = np.array([[0, 1, 0, 0], [0, 0, 0, 0], [0, 0, 0, 1], [0, 0, -1e6, 0]])
    B = np.array([[0], [1], [0], [1e-6]])
    assert uncontrollable_modes(A, B).size == 0
