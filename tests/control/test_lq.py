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


# ------------------------------------------------------------------ stiff models: scale-free tests
def _hub_beam(nodes):
    from dataclasses import replace

    from flexmech.io.config import load_config
    from flexmech.mechanisms.rotating_beam import from_config

    return replace(from_config(load_config(preset="cho1995-rotating-beam")), nodes=nodes)


def _care_relative_residual(A, B, Q, R, S):
    # A^T S + S A - S B R^-1 B^T S + Q against the size of its terms (backward-error scaling).
    terms = [A.T @ S, S @ A, -S @ B @ np.linalg.solve(R, B.T @ S), Q]
    return np.abs(sum(terms)).max() / sum(np.abs(t).max() for t in terms)


@pytest.mark.parametrize("nodes", [21, 33])
def test_hub_beam_lqr_and_kalman_with_many_nodes(nodes):
    # Every mode of the hub-driven beam is reachable (the torque excites each through the
    # coupling of eq. 4.93) and seen from the tip angle; the old PBH test with a tolerance
    # relative to ||A|| (2e9 at 33 nodes) called all of them unreachable at 21 nodes.
    from flexmech.control.design import weights
    from flexmech.control.lq import uncontrollable_modes

    ss = _hub_beam(nodes).state_space()
    Q = weights(ss.num_states // 2, 100.0, 0.1)
    design = lqr(ss.A, ss.B, Q, 1.0)
    # Residual of the CARE at the level a backward-stable Schur solver leaves (measured 3e-11
    # at 21 nodes, 1.3e-10 at 33 nodes); 1e-8 would flag a solution wrong in the 8th digit.
    assert _care_relative_residual(ss.A, ss.B, Q, np.eye(1), design.S) < 1e-8
    assert design.poles.real.max() < 0
    assert uncontrollable_modes(ss.A, ss.B, stable_ok=False).size == 0
    C = ss.select_outputs(["tip_angle"]).C
    est = kalman(ss.A, C, [[1e-4]], 1e-8, G=ss.B)
    assert est.poles.real.max() < 0
    assert uncontrollable_modes(ss.A.T, C.T, stable_ok=False).size == 0


def test_pbh_is_independent_of_state_units():
    # A diagonal change of state units (x -> D x, factors 1e-4..1e4) changes neither the
    # eigenvalues nor controllability; the test must give the same answer on both.
    from flexmech.control.lq import uncontrollable_modes

    ss = _hub_beam(21).state_space()
    D = np.diag(10.0 ** np.random.default_rng(0).uniform(-4, 4, ss.num_states))
    A_s, B_s = D @ ss.A @ np.linalg.inv(D), D @ ss.B
    assert uncontrollable_modes(A_s, B_s, stable_ok=False).size == 0
    # ... and an unreachable oscillator stays unreachable in either unit system.
    n = ss.num_states
    A = scipy_block_diag(ss.A, [[0.0, 1.0], [-500.0**2, 0.0]])
    B = np.vstack([ss.B, [[0.0], [0.0]]])
    for scale in (np.eye(n + 2), scipy_block_diag(D, np.diag([1e3, 1e-3]))):
        bad = uncontrollable_modes(scale @ A @ np.linalg.inv(scale), scale @ B)
        np.testing.assert_allclose(np.sort(bad.imag), [-500.0, 500.0], rtol=1e-9)


def scipy_block_diag(*blocks):
    import scipy.linalg

    return scipy.linalg.block_diag(*blocks)


def test_unstabilizable_stiff_plants_are_refused():
    # The Riccati solver decides; it must still refuse plants that cannot be stabilized:
    # (1) the 21-node hub beam with an undriven 500 rad/s oscillator appended,
    # (2) two identical hub beams on one torque (every difference mode is unreachable),
    # (3) an unstable mode the input cannot reach.
    ss = _hub_beam(21).state_space()
    n = ss.num_states
    A = scipy_block_diag(ss.A, [[0.0, 1.0], [-500.0**2, 0.0]])
    B = np.vstack([ss.B, [[0.0], [0.0]]])
    with pytest.raises(DesignError, match=r"not stabilizable: modes \[.*500j"):
        lqr(A, B, np.eye(n + 2), 1.0)
    with pytest.raises(DesignError, match=r"not stabilizable: modes .*\(\d+ in all\)"):
        lqr(scipy_block_diag(ss.A, ss.A), np.vstack([ss.B, ss.B]), np.eye(2 * n), 1.0)
    A = scipy_block_diag(ss.A, [[0.3]])
    with pytest.raises(DesignError, match=r"not stabilizable: modes \[0\.3"):
        lqr(A, np.vstack([ss.B, [[0.0]]]), np.eye(n + 1), 1.0)
    with pytest.raises(DesignError, match=r"not detectable from the measurements: modes \[.*500j"):
        C = np.hstack([ss.select_outputs(["tip_angle"]).C, [[0.0, 0.0]]])
        kalman(scipy_block_diag(ss.A, [[0.0, 1.0], [-500.0**2, 0.0]]), C, np.eye(n + 2), 1e-8)
