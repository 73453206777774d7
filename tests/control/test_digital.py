"""Tests of the sampled LQ regulator and Kalman filter in shift and Euler form (Secs. 6.3-6.4).

Reference values and where they come from:

* dlqr case A = [[0.9, 0.2], [0, 0.8]], B = [0, 2]^T, Q = 4 I, R = 3 -> K = [0.2146, 0.3964]
  (issue 3 cross-check list, MATLAB ``dlqr`` convention); reproduced here also with
  python-control's ``dlqr`` as a second implementation.
* kalmd-style filter: A = [[1, 2], [3, 4]], G = diag(6, 7), C = I, Q = diag(5, 4),
  R = diag(2, 3), T = 0.002 s -> M = [[0.0214, 0.0049], [0.0074, 0.0263]],
  P = [[21.9116, 7.7515], [7.7515, 40.5364]] (MATLAB-compatible test suite of the Nelson project,
  modules/control_system/tests/test_lqed.m, as quoted in issue 3; 4 printed decimals).
* lqrd-style: the fictitious-input route against SciPy's DARE with the cross term ``s=N``.
* The sampled closed loop's continuous cost, integrated by quadrature, equals x0^T S x0.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

import control
from flexmech.beams import BeamProperties
from flexmech.control.digital import (
    SamplingWarning,
    aliases,
    check_sampling,
    digital_kalman,
    digital_lqr,
    dlqr,
    euler_riccati_residual,
    nyquist_sample_time,
    resonances,
    sampling_guidance,
    solve_euler_are,
)
from flexmech.control.lq import kalman, lqr
from flexmech.control.sampling import zoh
from flexmech.errors import DesignError
from flexmech.mechanisms.rotating_beam import RotatingBeam

Q51 = np.diag([100.0] * 5 + [0.1] * 5)  # eq. (5.36) with p = 100, v = 0.1


@pytest.fixture(scope="module")
def table51():
    """Spline rotating beam of Table 5.1 (5 nodes, I_h = 2.0927e-4 kg m^2)."""
    return RotatingBeam(BeamProperties(1.0, 0.6697, 14.8535), 2.0927e-4).state_space()


def test_dlqr_reference_case():
    # Reference: issue 3 (MATLAB dlqr) K = [0.2146, 0.3964], 4 decimals -> tolerance 5e-5;
    # python-control's dlqr (SLICOT/SciPy) as an independent implementation to 1e-10.
    A = np.array([[0.9, 0.2], [0.0, 0.8]])
    B = np.array([[0.0], [2.0]])
    K, S = dlqr(A, B, 4 * np.eye(2), 3.0)
    np.testing.assert_allclose(K.ravel(), [0.2146, 0.3964], atol=5e-5)
    K_ref, S_ref, _ = control.dlqr(A, B, 4 * np.eye(2), 3.0)
    np.testing.assert_allclose(K, K_ref, rtol=1e-10)
    np.testing.assert_allclose(S, S_ref, rtol=1e-10)


def test_kalmd_reference_case():
    # Reference: Nelson test_lqed.m (4 printed decimals -> tolerance 5e-5 absolute).
    A = np.array([[1.0, 2.0], [3.0, 4.0]])
    args = (A, np.eye(2), np.diag([5.0, 4.0]), np.diag([2.0, 3.0]), 0.002)
    shift = digital_kalman(*args, G=np.diag([6.0, 7.0]), operator="shift")
    np.testing.assert_allclose(shift.M, [[0.0214, 0.0049], [0.0074, 0.0263]], atol=5e-5)
    np.testing.assert_allclose(shift.P, [[21.9116, 7.7515], [7.7515, 40.5364]], atol=5e-5)
    # Euler form (eqs. 6.14-6.16): same covariance, H_e = H_q / T.
    euler = digital_kalman(*args, G=np.diag([6.0, 7.0]), operator="euler")
    np.testing.assert_allclose(euler.P, shift.P, rtol=1e-10)
    np.testing.assert_allclose(euler.H * 0.002, shift.H, rtol=1e-9, atol=1e-14)


def _lqrd_case():
    rng = np.random.default_rng(7)
    A = rng.normal(size=(4, 4))
    B = rng.normal(size=(4, 2))
    L = rng.normal(size=(4, 4))
    return A, B, L @ L.T + np.eye(4), np.diag([1.0, 0.3])


@pytest.mark.parametrize("T", [0.01, 0.1, 0.5])
def test_fictitious_input_matches_cross_term_dare(T):
    # Reference: SciPy solve_discrete_are with the cross term s = N directly,
    # K = (R + B^T S B)^-1 (B^T S A + N^T); agreement to 1e-9 relative (two DARE solves).
    A, B, Q, R = _lqrd_case()
    design = digital_lqr(A, B, Q, R, T, operator="shift", check=False)
    p, c = design.plant, design.cost
    S = scipy.linalg.solve_discrete_are(p.A_q, p.B_q, c.Q, c.R, s=c.N)
    K = np.linalg.solve(c.R + p.B_q.T @ S @ p.B_q, p.B_q.T @ S @ p.A_q + c.N.T)
    np.testing.assert_allclose(design.S, S, rtol=1e-9, atol=1e-12 * np.abs(S).max())
    np.testing.assert_allclose(design.K, K, rtol=1e-9, atol=1e-12 * np.abs(K).max())
    # python-control's dlqr with N as a third opinion.
    K_pc, _, _ = control.dlqr(p.A_q, p.B_q, c.Q, c.R, c.N)
    np.testing.assert_allclose(design.K, K_pc, rtol=1e-8, atol=1e-12 * np.abs(K).max())


def test_printed_fictitious_riccati_is_not_the_optimum():
    # Eqs. (6.35)-(6.36) as printed keep A_q instead of A_q - B_q sigma. That gain gives a
    # larger discrete cost than the corrected one (cost of a gain: x0^T P x0 with P from the
    # closed-loop Lyapunov equation of the full weight W).
    A, B, Q, R = _lqrd_case()
    T = 0.1
    design = digital_lqr(A, B, Q, R, T, operator="shift", check=False)
    p, c = design.plant, design.cost
    S_printed = scipy.linalg.solve_discrete_are(p.A_q, p.B_q, design.Psi, c.R)
    K_printed = np.linalg.solve(c.R + p.B_q.T @ S_printed @ p.B_q,
                                p.B_q.T @ S_printed @ p.A_q) + design.sigma

    def cost_matrix(K):
        Phi = p.A_q - p.B_q @ K
        Ik = np.vstack([np.eye(4), -K])
        return scipy.linalg.solve_discrete_lyapunov(Phi.T, Ik.T @ c.joint @ Ik)

    assert np.abs(K_printed - design.K).max() > 1e-3 * np.abs(design.K).max()
    gap = np.linalg.eigvalsh(cost_matrix(K_printed) - cost_matrix(design.K))
    assert gap.min() > -1e-9 * np.abs(design.S).max() and gap.max() > 1e-6


def test_sampled_closed_loop_cost_is_x0_S_x0():
    # The discrete-equivalent design must give the continuous cost int x^T Q x + u^T R u dt of
    # the ZOH closed loop = x0^T S x0. Reference: exact interval propagation plus quadrature
    # of the cost over each interval (quad_vec), summed over 400 steps (the tail is < 1e-12).
    A = np.array([[0.0, 1.0], [-4.0, -0.2]])
    B = np.array([[0.0], [1.0]])
    Q, R, T = np.diag([3.0, 0.5]), np.array([[0.2]]), 0.15
    design = digital_lqr(A, B, Q, R, T, operator="euler")
    x0 = np.array([1.0, -0.4])
    total, x = 0.0, x0
    for _ in range(400):
        u = -design.K @ x
        F = np.block([[A, B], [np.zeros((1, 3))]])
        z0 = np.concatenate([x, u])

        def integrand(t, z0=z0, F=F):
            z = scipy.linalg.expm(F * t) @ z0
            return z[:2] @ Q @ z[:2] + z[2:] @ R @ z[2:]

        total += scipy.integrate.quad(integrand, 0, T, epsabs=1e-14, epsrel=1e-12)[0]
        x = design.plant.A_q @ x + design.plant.B_q @ u
    assert total == pytest.approx(x0 @ design.S @ x0, rel=1e-9)


def test_shift_and_euler_are_the_same_closed_loop(table51):
    # Derived in control/digital.py: S_e = S_q, k_e = k_q, Phi_q = 1 + T Phi_e. At T = 1e-3 the
    # shift DARE is well conditioned; tolerance 1e-7 relative (DARE vs Newton-Lyapunov).
    T = 1e-3
    shift = digital_lqr(table51.A, table51.B, Q51, 1.0, T, operator="shift")
    euler = digital_lqr(table51.A, table51.B, Q51, 1.0, T, operator="euler")
    np.testing.assert_allclose(euler.K, shift.K, rtol=1e-7, atol=1e-9 * np.abs(shift.K).max())
    np.testing.assert_allclose(euler.S, shift.S, rtol=1e-7, atol=1e-9 * np.abs(shift.S).max())
    np.testing.assert_allclose(np.eye(10) + T * euler.Phi, shift.Phi, atol=1e-9)
    np.testing.assert_allclose(euler.D * T, shift.D, rtol=1e-7, atol=1e-9 * np.abs(shift.D).max())
    np.testing.assert_allclose(euler.Psi * T, shift.Psi, rtol=1e-12, atol=1e-16)


def test_lyapunov_definitions_of_D(table51):
    # D computed from the cost, [1; -K]^T W [1; -K], equals the definitions (6.39) and (6.50)
    # at the Riccati solution. Tolerance: cancellation in S - Phi^T S Phi at T = 1e-3,
    # ~ eps ||S|| / (T sigma_min(D_e)) ~ 1e-8 relative.
    T = 1e-3
    shift = digital_lqr(table51.A, table51.B, Q51, 1.0, T, operator="shift")
    D_q = shift.S - shift.Phi.T @ shift.S @ shift.Phi
    np.testing.assert_allclose(shift.D, D_q, atol=1e-8 * np.abs(shift.D).max())
    euler = digital_lqr(table51.A, table51.B, Q51, 1.0, T, operator="euler")
    P, S = euler.Phi, euler.S
    D_e = -(P.T @ S + S @ P + T * P.T @ S @ P)
    np.testing.assert_allclose(euler.D, D_e, atol=1e-8 * np.abs(euler.D).max())


@pytest.mark.parametrize("T", [1e-7, 1e-4, 1e-2])
def test_euler_riccati_residual_small(table51, T):
    # Eq. (6.49) residual of the returned solution, relative to ||Psi_e|| + ||K^T R K||.
    d = digital_lqr(table51.A, table51.B, Q51, 1.0, T, operator="euler", check=False)
    A_f = d.plant.A_e - d.plant.B_e @ d.sigma
    res = euler_riccati_residual(d.S, A_f, d.plant.B_e, d.Psi, d.R_f, T)
    scale = np.abs(d.Psi).max() + np.abs(d.K_f.T @ d.R_f @ d.K_f).max()
    assert np.abs(res).max() < 1e-8 * scale


def test_euler_lq_gain_converges_to_continuous(table51):
    # Eqs. (6.17)-(6.21): k_e -> k as T -> 0 with an O(T) error (slope 1 on a log-log plot).
    # The error constant is set by the fastest closed-loop pole (-1.4e4 rad/s), so the
    # asymptotic range is T << 1e-4 s.
    K_c = lqr(table51.A, table51.B, Q51, 1.0).K
    Ts = np.array([1e-6, 1e-7, 1e-8])
    errors = [np.abs(digital_lqr(table51.A, table51.B, Q51, 1.0, T).K - K_c).max()
              / np.abs(K_c).max() for T in Ts]
    assert errors[0] < 1e-2
    assert errors[0] > errors[1] > errors[2]
    np.testing.assert_allclose(np.diff(np.log10(errors)), -1.0, atol=0.05)


def test_euler_kalman_gain_converges_to_continuous(table51):
    # H_e -> H = S C^T R^-1 (eqs. 6.17-6.18), first order in T. Measurements: the five
    # position coordinates (hub angle and nodal curvatures); process noise on the torque
    # channel, W = 1; V = 1e-4 I.
    A, G = table51.A, table51.B
    C = np.hstack([np.eye(5), np.zeros((5, 5))])
    W, V = np.array([[1.0]]), 1e-4 * np.eye(5)
    H = kalman(A, C, W, V, G=G).L
    Ts = np.array([1e-5, 1e-6, 1e-7])
    errors = [np.abs(digital_kalman(A, C, W, V, T, G=G).H - H).max() / np.abs(H).max()
              for T in Ts]
    assert errors[0] > errors[1] > errors[2]
    assert errors[-1] < 1e-3
    np.testing.assert_allclose(np.diff(np.log10(errors)), -1.0, atol=0.1)


def test_solve_euler_are_small_T_matches_continuous_are():
    # At T -> 0 the Euler ARE becomes the continuous ARE (Middleton and Goodwin 1990):
    # |S_e - S| = O(T). Double integrator, Q = I, R = 1.
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    S_c = scipy.linalg.solve_continuous_are(A, B, np.eye(2), np.eye(1))
    K, S = solve_euler_are(A, B, np.eye(2), np.eye(1), 1e-9)
    np.testing.assert_allclose(S, S_c, rtol=1e-7)


# ------------------------------------------------------------------------- sampling checks
def test_resonances_and_nyquist_limit(table51):
    # Elastic frequencies of hub + beam (the lead's RotatingBeam.frequencies, an independent
    # generalized eigenproblem) are the imaginary parts of eig(A).
    w = resonances(table51.A)
    beam = RotatingBeam(BeamProperties(1.0, 0.6697, 14.8535), 2.0927e-4)
    np.testing.assert_allclose(w, beam.frequencies(), rtol=1e-8)
    assert nyquist_sample_time(table51.A) == pytest.approx(np.pi / w[-1])


def _oscillators():
    # Two undamped modes, 3 and 5 rad/s, both driven by the one input; controllable.
    A = scipy.linalg.block_diag([[0, 1], [-9, 0]], [[0, 1], [-25, 0]])
    B = np.array([[0.0], [1.0], [0.0], [1.0]])
    return A, B


@pytest.mark.parametrize("T, pattern", [
    (np.pi / 5, r"T = 0\.628319 s .* resonance 5 rad/s .* own mirror image"),
    (2 * np.pi / 8, r"T = 0\.785398 s .* resonance 5 rad/s .* onto the resonance 3 rad/s"),
])
def test_pathological_sampling_raises_named_error(T, pattern):
    # Kalman-Ho-Narendra: e^{j5T} = e^{-j5T} at T = pi/5; e^{j5T} = e^{-j3T} at T = 2 pi/8.
    A, B = _oscillators()
    with pytest.raises(DesignError, match=pattern):
        digital_lqr(A, B, np.eye(4), 1.0, T)
    with pytest.raises(DesignError, match=r"not detectable"):
        digital_kalman(A, B.T, np.eye(4), 1.0, T)


def test_rigid_body_alias_named():
    # Rigid-body mode (double 0) plus a 4 rad/s mode: e^{j4T} = 1 at T = 2 pi / 4.
    A = scipy.linalg.block_diag([[0, 1], [0, 0]], [[0, 1], [-16, 0]])
    B = np.array([[0.0], [1.0], [0.0], [1.0]])
    found = aliases(A, np.pi / 2)
    assert any(a.onto == 0 and a.mode == pytest.approx(4) for a in found)
    with pytest.raises(DesignError, match="rigid-body"):
        digital_lqr(A, B, np.eye(4), 1.0, np.pi / 2)


def test_slow_sampling_warns_and_never_returns_nan(table51):
    # Between Nyquist and the pathological points the design exists: a SamplingWarning names
    # the resonances; close to a pathological T the gain is large but finite, or the design
    # raises DesignError; it is never NaN.
    w = resonances(table51.A)
    with pytest.warns(SamplingWarning, match=r"T = 0\.005 s .*899\.762 rad/s"):
        d = digital_lqr(table51.A, table51.B, Q51, 1.0, 5e-3)
    assert np.all(np.isfinite(d.K))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SamplingWarning)
        for factor in (1 - 1e-3, 1 - 1e-7, 1.0, 1 + 1e-9):
            for operator in ("shift", "euler"):
                try:
                    d = digital_lqr(table51.A, table51.B, Q51, 1.0, factor * np.pi / w[-1],
                                    operator=operator)
                except DesignError as exc:
                    assert "aliased" in str(exc) or "stabiliz" in str(exc)
                else:
                    assert np.all(np.isfinite(d.K)) and np.all(np.isfinite(d.S))


def test_fast_sampling_does_not_warn(table51):
    with warnings.catch_warnings():
        warnings.simplefilter("error", SamplingWarning)
        check_sampling(table51.A, table51.B, 1e-3)


def test_invalid_operator_named(table51):
    with pytest.raises(DesignError, match="`operator` must be one of"):
        digital_lqr(table51.A, table51.B, Q51, 1.0, 1e-3, operator="tustin")


def test_sampling_guidance(table51):
    # The recommendation satisfies its own definition: zeta_e(T_rec) = target zeta (bisection
    # to < 1e-6 in log T), T_rec below the admissible limit pi / w_max, zeta_shift = T zeta_e.
    g = sampling_guidance(table51.A, table51.B, Q51, 1.0, target=0.5)
    assert g.max_sample_time == pytest.approx(np.pi / 899.762, rel=1e-5)
    assert 0 < g.recommended_sample_time < g.max_sample_time
    assert g.limited_by == "bound"
    assert g.zeta_euler / g.zeta_continuous == pytest.approx(0.5, rel=1e-4)
    assert g.zeta_shift == pytest.approx(g.recommended_sample_time * g.zeta_euler, rel=1e-12)
    with pytest.raises(DesignError, match="`target` must lie"):
        sampling_guidance(table51.A, table51.B, Q51, 1.0, target=1.5)
    with pytest.raises(DesignError, match="singular"):
        sampling_guidance(table51.A, table51.B, np.diag([100.0] * 5 + [0.0] * 5), 1.0)


def test_shift_kalman_small_T_falls_back_to_euler_solution(table51):
    # At T = 1e-6 s SciPy's DARE cannot reorder the shift pencil (eigenvalues crowd at z = 1);
    # the shift filter then uses S_q = S_e from the Euler equation. Check eq. (6.16),
    # H_q = T H_e, and that the shift P satisfies the DARE (6.9) to rounding relative to Q_q.
    A, C, G = table51.A, table51.output("tip_angle")[None, :], table51.B
    args = (A, C, [[1e-4]], [[1e-8]], 1e-6)
    shift = digital_kalman(*args, G=G, operator="shift")
    euler = digital_kalman(*args, G=G, operator="euler")
    np.testing.assert_allclose(shift.H, 1e-6 * euler.H, rtol=1e-9, atol=1e-15)
    A_q = zoh(A, G, 1e-6).A_q
    P, Q_q, R_q = shift.P, euler.Q_d * 1e-6, euler.R_d / 1e-6
    residual = Q_q + A_q @ P @ A_q.T - A_q @ P @ C.T @ np.linalg.solve(
        R_q + C @ P @ C.T, C @ P @ A_q.T) - P
    assert np.abs(residual).max() < 1e-6 * np.abs(Q_q).max()


# ------------------------------------------- Euler form through the shift DARE (stiff models)
def _dare_relative_residual(S, A, B, Q, R):
    # A^T S A - S - A^T S B (R + B^T S B)^-1 B^T S A + Q against the size of its terms.
    G = B.T @ S @ A
    terms = [A.T @ S @ A, -S, -G.T @ np.linalg.solve(R + B.T @ S @ B, G), Q]
    return np.abs(sum(terms)).max() / sum(np.abs(t).max() for t in terms)


def test_doubling_solves_the_scalar_dare_in_closed_form():
    # x+ = a x + b u, cost q x^2 + r u^2: S is the positive root of
    # b^2 S^2 + (r - q b^2 - a^2 r) S - q r = 0 (the DARE multiplied by r + b^2 S).
    from flexmech.control.digital import solve_dare_doubling

    a, b, q, r = 1.3, 0.4, 2.0, 0.7
    p = r - q * b**2 - a**2 * r
    S = (-p + np.sqrt(p**2 + 4 * b**2 * q * r)) / (2 * b**2)
    got = solve_dare_doubling(np.array([[a]]), np.array([[b]]), np.array([[q]]), np.array([[r]]))
    assert got[0, 0] == pytest.approx(S, rel=1e-13)


def test_doubling_reproduces_the_dlqr_reference_case():
    # Same case as test_dlqr_reference_case (MATLAB dlqr: K = [0.2146, 0.3964]); SciPy's DARE
    # as the second implementation to rounding.
    from flexmech.control.digital import solve_dare_doubling

    A, B = np.array([[0.9, 0.2], [0.0, 0.8]]), np.array([[0.0], [2.0]])
    Q, R = 4 * np.eye(2), np.array([[3.0]])
    S = solve_dare_doubling(A, B, Q, R)
    np.testing.assert_allclose(S, scipy.linalg.solve_discrete_are(A, B, Q, R), rtol=1e-12)
    K = np.linalg.solve(R + B.T @ S @ B, B.T @ S @ A)
    np.testing.assert_allclose(K.ravel(), [0.2146, 0.3964], atol=5e-5)


def test_doubling_refuses_an_unstabilizable_pair():
    from flexmech.control.digital import solve_dare_doubling
    from flexmech.errors import DesignError

    # an undamped oscillator (|z| = 1) the input cannot reach, with no weight on it
    c, s = np.cos(0.3), np.sin(0.3)
    A = scipy.linalg.block_diag([[c, s], [-s, c]], [[0.5]])
    with pytest.raises(DesignError, match="not stabilizable"):
        solve_dare_doubling(A, np.array([[0.0], [0.0], [1.0]]), np.diag([0.0, 0.0, 1.0]),
                            np.eye(1))


def _hub_beam(nodes):
    from dataclasses import replace

    from flexmech.io.config import load_config
    from flexmech.mechanisms.rotating_beam import from_config

    return replace(from_config(load_config(preset="cho1995-rotating-beam")), nodes=nodes)


@pytest.mark.parametrize("nodes", [21, 33])
@pytest.mark.parametrize("T", [0.002, 0.02, 0.05])
def test_euler_and_shift_designs_of_stiff_hub_beams(nodes, T):
    # The Euler Riccati equation (6.49) times T is the shift DARE of (A_q, B_q, Psi_q, c_q)
    # term by term (Middleton and Goodwin 1990), so each form's solution must solve
    # the other form's equation. Both residuals are measured against the size of their terms;
    # measured <= 5e-11 (LQ) and <= 9e-10 (Kalman) on these models; 1e-8 would flag a solution
    # wrong in its 8th digit.
    from flexmech.control.design import weights
    from flexmech.control.digital import euler_riccati_relative_residual

    ss = _hub_beam(nodes).state_space()
    Q = weights(ss.num_states // 2, 100.0, 0.1)
    C = ss.select_outputs(["tip_angle"]).C
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SamplingWarning)   # T > pi / w for the high modes
        euler = digital_lqr(ss.A, ss.B, Q, 1.0, T, operator="euler")
        shift = digital_lqr(ss.A, ss.B, Q, 1.0, T, operator="shift")
        kal_e = digital_kalman(ss.A, C, [[1e-4]], 1e-8, T, G=ss.B, operator="euler")
        kal_s = digital_kalman(ss.A, C, [[1e-4]], 1e-8, T, G=ss.B, operator="shift")
    plant = euler.plant
    A_f = plant.A_e - plant.B_e @ euler.sigma
    A_qf = plant.A_q - plant.B_q @ shift.sigma
    assert euler_riccati_relative_residual(shift.S, A_f, plant.B_e, euler.Psi, euler.R_f,
                                           T) < 1e-8
    assert _dare_relative_residual(euler.S, A_qf, plant.B_q, shift.Psi, shift.R_f) < 1e-8
    assert _dare_relative_residual(kal_e.P, plant.A_q.T, C.T, kal_s.Q_d, kal_s.R_d) < 1e-8
    # k_e = k_q (eq. 6.44 vs 6.34). These Riccati equations are ill conditioned: solutions with
    # residuals of 1e-12 differ by up to 1e-6 in the gain (33 nodes, T = 20 ms, measured), so
    # the gains are compared at 1e-5; the well-conditioned models below are checked at 1e-10.
    np.testing.assert_allclose(euler.K, shift.K, rtol=1e-5, atol=1e-5 * np.abs(shift.K).max())
    assert np.max(np.abs(euler.Phi_q - shift.Phi)) < 1e-5 * np.abs(shift.Phi).max() + 1e-2
    assert np.max(np.abs(1 + T * euler.poles)) < 1
    assert np.max(np.abs(kal_e.poles * T + 1)) < 1


@pytest.mark.parametrize("nodes", [5, 9])
@pytest.mark.parametrize("T", [0.002, 0.02, 0.05])
def test_euler_gain_equals_shift_gain(nodes, T):
    # k_e = k_q and S_e = S_q exactly (module docstring; Middleton and Goodwin 1990);
    # H_e = H_q / T (eq. 6.16). On these well-conditioned models the two solvers agree to
    # 3e-12 (gain) and 6e-9 (filter gain, measured): tolerances 1e-10 and 1e-7.
    from flexmech.control.design import weights

    ss = _hub_beam(nodes).state_space()
    Q = weights(ss.num_states // 2, 100.0, 0.1)
    C = ss.select_outputs(["tip_angle"]).C
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SamplingWarning)
        euler = digital_lqr(ss.A, ss.B, Q, 1.0, T, operator="euler")
        shift = digital_lqr(ss.A, ss.B, Q, 1.0, T, operator="shift")
        kal_e = digital_kalman(ss.A, C, [[1e-4]], 1e-8, T, G=ss.B, operator="euler")
        kal_s = digital_kalman(ss.A, C, [[1e-4]], 1e-8, T, G=ss.B, operator="shift")
    np.testing.assert_allclose(euler.K, shift.K, rtol=1e-10)
    np.testing.assert_allclose(euler.S, shift.S, rtol=1e-9, atol=1e-10 * np.abs(shift.S).max())
    np.testing.assert_allclose(kal_e.H * T, kal_s.H, rtol=1e-7, atol=1e-7 * np.abs(kal_s.H).max())


# ------------------------------------------------- sampled loop of a plant and the Euler LQG
def _experiment_lqg():
    from flexmech.io.config import load_config
    from flexmech.studies.ch7_rotating_beam import CHOSEN, EXPERIMENT, design_compensator

    return design_compensator(load_config(preset=EXPERIMENT), CHOSEN)


def test_sampled_closed_loop_on_the_design_model_separates():
    # Separation principle in sampled Euler form: with plant = design model the loop's
    # eigenvalues are eig(1 + T (A_e - B_e K)) U eig(1 + T (A_e - H_e C)). The 20 expected
    # eigenvalues are at least 2e-3 apart; each is matched within 1e-10 (measured 9e-15: the
    # rounding level eps ||M|| ~ 3e-13 of the 20 x 20 loop matrix, times a margin).
    from flexmech.control.compensator import closed_loop_spectral_radius, sampled_closed_loop

    _, design, lqg = _experiment_lqg()
    T, n = lqg.sample_time, design.num_states
    expected = np.concatenate([np.linalg.eigvals(np.eye(n) + T * (lqg.A_e - lqg.B_e @ lqg.K)),
                               np.linalg.eigvals(np.eye(n) + T * (lqg.A_e - lqg.H_e @ lqg.C))])
    got = np.linalg.eigvals(sampled_closed_loop(design, lqg))
    assert got.size == expected.size == 2 * n
    assert max(np.min(np.abs(got - e)) for e in expected) < 1e-10
    assert max(np.min(np.abs(expected - g)) for g in got) < 1e-10
    assert closed_loop_spectral_radius(design, lqg) == pytest.approx(np.abs(expected).max(),
                                                                     rel=1e-12)


def test_sampled_closed_loop_scalar_closed_form():
    # x' = a x + b u, y = x; K, H_e scalars: M = [[e^{aT}, -b_q K], [T H, 1 + T (a_e - b_e K - H)]]
    # with b_q = b (e^{aT} - 1)/a, a_e = (e^{aT} - 1)/T, b_e = b_q / T; eigenvalues by the
    # quadratic formula.
    from flexmech.control.compensator import EulerLQG, sampled_closed_loop
    from flexmech.linear.state_space import StateSpaceModel

    a, b, T, K, H = 0.8, 2.0, 0.05, 1.5, 4.0
    e = np.exp(a * T)
    b_q, a_e = b * (e - 1) / a, (e - 1) / T
    lqg = EulerLQG(np.array([[K]]), np.array([[H]]), np.array([[a_e]]), np.array([[b_q / T]]),
                   np.array([[1.0]]), T)
    plant = StateSpaceModel(np.array([[a]]), np.array([[b]]), np.array([[1.0]]),
                            np.zeros((1, 1)), ("x",), ("u",), ("y",))
    M = sampled_closed_loop(plant, lqg)
    m11, m12, m21, m22 = e, -b_q * K, T * H, 1 + T * (a_e - b_q / T * K - H)
    np.testing.assert_allclose(M, [[m11, m12], [m21, m22]], rtol=1e-13)
    trace, det = m11 + m22, m11 * m22 - m12 * m21
    roots = (trace + np.array([1, -1]) * np.sqrt(complex(trace**2 - 4 * det))) / 2
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(M)), np.sort_complex(roots),
                               rtol=1e-12)


def test_sampled_closed_loop_matches_the_running_compensator():
    # The matrix must describe what EulerLQG.step does in the sampled-data loop: run the loop
    # (exact ZOH plant, noise-free sensors, zero reference) from x0 and compare with M^k x0.
    from flexmech.control.compensator import sampled_closed_loop
    from flexmech.io.config import load_config
    from flexmech.simulation.sampled_data import run_sampled_loop
    from flexmech.simulation.sensors import linear_sensor
    from flexmech.studies.ch7_rotating_beam import (
        CHOSEN,
        EXPERIMENT,
        beam_model,
        measurements,
        zoh_advance,
    )

    _, _, lqg = _experiment_lqg()
    plant = beam_model(load_config(preset=EXPERIMENT), 9, CHOSEN.gauge_position).state_space()
    measured = plant.select_outputs(measurements(CHOSEN))
    sensors = [linear_sensor(name, measured.output(name)) for name in measured.output_names]
    x0 = np.zeros(plant.num_states)
    x0[1], x0[plant.num_states // 2] = 0.05, 0.3      # a bent beam, a spinning hub
    result = run_sampled_loop(zoh_advance(plant, lqg.sample_time), x0, lqg, sensors,
                              sample_time=lqg.sample_time, duration=50 * lqg.sample_time)
    M = sampled_closed_loop(measured, lqg)
    z = np.concatenate([x0, np.zeros(lqg.A_e.shape[0])])
    z = np.linalg.matrix_power(M, 50) @ z
    # 50 products of a matrix of norm ~1e3: rounding ~1e-13 relative to the state
    np.testing.assert_allclose(result.states[-1], z[:plant.num_states], rtol=1e-9,
                               atol=1e-9 * np.abs(z).max())


def test_sampled_closed_loop_rejects_wrong_measurements():
    from flexmech.control.compensator import sampled_closed_loop
    from flexmech.errors import DesignError

    model, design, lqg = _experiment_lqg()
    with pytest.raises(DesignError, match=r"`plant.C` must have 2 rows.*select_outputs"):
        sampled_closed_loop(model.state_space(), lqg)
