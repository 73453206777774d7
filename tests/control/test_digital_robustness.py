"""Tests of the robustness bounds of Theorems 6.1 (shift) and 6.2 (Euler), Sec. 6.4.

References: the Theorem 5.1 bound (lead's continuous_zeta) as the T -> 0 limit; a scalar plant
whose exact stability margin against ||g|| <= r |x| is 1 - |Phi_q| (hand derivation); a
brute-force worst case of Delta V over the unit circle for a 2-state design; the identities
zeta_e = zeta_q / T, S_e = S_q derived in control/robustness.py.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from flexmech.beams import BeamProperties
from flexmech.control.digital import SamplingWarning, digital_lqr
from flexmech.control.lq import lqr
from flexmech.control.robustness import continuous_zeta, euler_zeta, shift_zeta
from flexmech.errors import DesignError
from flexmech.mechanisms.rotating_beam import RotatingBeam


def q_weights(v: float) -> np.ndarray:
    """Eq. (5.36) with p = 100 and velocity weight v (n = 5 coordinates)."""
    return np.diag([100.0] * 5 + [v] * 5)


@pytest.fixture(scope="module")
def table51():
    """Spline rotating beam of Table 5.1 (5 nodes, I_h = 2.0927e-4 kg m^2)."""
    return RotatingBeam(BeamProperties(1.0, 0.6697, 14.8535), 2.0927e-4).state_space()


@pytest.fixture(scope="module")
def zeta51(table51):
    return continuous_zeta(lqr(table51.A, table51.B, q_weights(0.1), 1.0), table51.B)


def test_euler_bound_tends_to_theorem_5_1(table51, zeta51):
    # Must-show of issue 3: zeta_e(1e-6 s) within 1 % of zeta (Theorem 5.1); observed ~2e-4,
    # an O(T |pole_max|) error with the fastest closed-loop pole at -1.4e4 rad/s.
    design = digital_lqr(table51.A, table51.B, q_weights(0.1), 1.0, 1e-6, operator="euler")
    assert euler_zeta(design) / zeta51 == pytest.approx(1.0, rel=1e-2)
    assert euler_zeta(design, form="tight") / zeta51 == pytest.approx(1.0, rel=1e-2)
    # With the printed kappa of eq. (6.52) (factor 1/2) the limit would be zeta / 2:
    s = np.linalg.svd(design.S, compute_uv=False)[0]
    d = np.linalg.svd(design.D, compute_uv=False)[-1]
    kappa_printed = d / (2 * s)
    printed = (-1 + np.sqrt(1 + design.T * kappa_printed)) / design.T
    assert printed / zeta51 == pytest.approx(0.5, rel=1e-2)


def test_euler_bound_rises_and_shift_bound_falls_with_sampling_rate(table51, zeta51):
    # Sec. 6.4.3 trends below the admissible limit pi / w_max = 3.5e-3 s:
    # zeta_e rises toward zeta as T falls, zeta_q = T zeta_e falls.
    Ts = np.logspace(-4, -6, 5)
    designs = [digital_lqr(table51.A, table51.B, q_weights(0.1), 1.0, T) for T in Ts]
    ze = np.array([euler_zeta(d) for d in designs])
    zq = np.array([shift_zeta(d) for d in designs])
    assert np.all(np.diff(ze) > 0) and ze[-1] < zeta51 * (1 + 1e-3)
    assert np.all(np.diff(zq) < 0)
    assert zq[-1] < 1e-5 * zeta51  # the shift bound is orders of magnitude below zeta


@pytest.mark.parametrize("T", [1e-5, 1e-3, 3e-3])
@pytest.mark.parametrize("form", ["thesis", "tight"])
def test_zeta_e_is_zeta_q_over_T(table51, T, form):
    # Derived identity (control/robustness.py): zeta_e = zeta_q / T in both forms and for
    # designs computed in either operator (S_e = S_q, D_e = D_q / T). Tolerance 1e-6: the two
    # designs come from different Riccati solvers.
    shift = digital_lqr(table51.A, table51.B, q_weights(0.1), 1.0, T, operator="shift")
    euler = digital_lqr(table51.A, table51.B, q_weights(0.1), 1.0, T, operator="euler")
    assert euler_zeta(euler, form=form) == pytest.approx(shift_zeta(shift, form=form) / T,
                                                        rel=1e-6)
    assert euler_zeta(shift, form=form) == pytest.approx(euler_zeta(euler, form=form), rel=1e-6)


@pytest.mark.parametrize("a, T", [(-1.0, 0.5), (2.0, 0.1), (0.0, 1.0)])
def test_scalar_plant_tight_bound_is_exact(a, T):
    # x' = a x + u: x(k+1) = Phi x + g with |g| <= r |x| is stable for every such g iff
    # r < 1 - |Phi| (g = sign(Phi) r x is the worst case). The tight form reproduces it to
    # rounding; the thesis form -1 + sqrt(2 - Phi^2) is smaller (conservative).
    design = digital_lqr([[a]], [[1.0]], [[1.0]], 1.0, T, operator="shift")
    phi = abs(design.Phi[0, 0])
    assert shift_zeta(design, form="tight") == pytest.approx(1 - phi, rel=1e-12)
    assert shift_zeta(design, form="thesis") == pytest.approx(-1 + np.sqrt(2 - phi**2),
                                                              rel=1e-12)
    assert shift_zeta(design, form="thesis") <= shift_zeta(design, form="tight")


def _worst_case_ratio(S, D, Phi, points=1500):
    # sup r such that max_{|x|=1, |g|=r} -x^T D x + 2 g^T S Phi x + g^T S g < 0, on an angle
    # grid (2 states); the max over |g| <= r is on |g| = r (convex in g). Bisection in r.
    angles = np.linspace(0, 2 * np.pi, points, endpoint=False)
    U = np.vstack([np.cos(angles), np.sin(angles)])
    xDx = np.einsum("ij,ik,kj->j", U, D, U)
    cross = U.T @ S @ Phi @ U  # [g-direction, x-direction]
    gSg = np.einsum("ij,ik,kj->j", U, S, U)
    lo, hi = 0.0, 10.0
    for _ in range(60):
        r = 0.5 * (lo + hi)
        worst = np.max(-xDx[None, :] + 2 * r * cross + r * r * gSg[:, None])
        lo, hi = (r, hi) if worst < 0 else (lo, r)
    return lo


def test_bounds_are_below_brute_force_worst_case():
    # A non-normal 2-state plant (||Phi_q||_2 > 1 although Phi_q is Schur stable); both forms
    # must be <= the brute-force margin (grid error ~ (2 pi / 1500)^2 relative -> 1e-4 slack).
    A = np.array([[0.0, 8.0], [-0.5, -0.1]])
    B = np.array([[0.0], [1.0]])
    design = digital_lqr(A, B, np.diag([1.0, 0.1]), 0.5, 0.4, operator="shift")
    assert np.linalg.norm(design.Phi, 2) > 1 > np.max(np.abs(design.poles))
    exact = _worst_case_ratio(design.S, design.D, design.Phi)
    thesis, tight = shift_zeta(design), shift_zeta(design, form="tight")
    assert thesis <= tight <= exact * (1 + 1e-4)


def test_table51_closed_loop_has_spectral_norm_above_one(table51):
    # Appendix B claims ||Phi_q||_s < 1 from stability; false here, yet p = ||S Phi_q|| <= ||S||
    # holds as derived (so the thesis-form bound is still valid).
    d = digital_lqr(table51.A, table51.B, q_weights(0.1), 1.0, 1e-3, operator="shift")
    assert np.linalg.norm(d.Phi, 2) > 1 > np.max(np.abs(d.poles))
    assert np.linalg.norm(d.S @ d.Phi, 2) <= np.linalg.norm(d.S, 2) * (1 + 1e-12)


def test_bound_grows_with_velocity_weight(table51):
    # Sec. 6.4.3 / Fig. 6.2: zeta grows with v (continuous, and Euler at fast sampling).
    vs = [0.1, 0.5, 1.0]
    zc = [continuous_zeta(lqr(table51.A, table51.B, q_weights(v), 1.0), table51.B) for v in vs]
    ze = [euler_zeta(digital_lqr(table51.A, table51.B, q_weights(v), 1.0, 1e-6)) for v in vs]
    assert np.all(np.diff(zc) > 0) and np.all(np.diff(ze) > 0)


def test_unknown_form_named(table51):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SamplingWarning)
        d = digital_lqr(table51.A, table51.B, q_weights(0.1), 1.0, 1e-3)
    with pytest.raises(DesignError, match="`form` must be one of"):
        euler_zeta(d, form="printed")
