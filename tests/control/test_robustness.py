"""Theorem 5.1 bound: the Lyapunov identity behind it and its guarantee, checked directly."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flexmech.beams import BeamProperties
from flexmech.control.design import lq_design
from flexmech.mechanisms.rotating_beam import RotatingBeam

DESIGN = lq_design(RotatingBeam(BeamProperties(1.0, 0.6697, 14.8535), 2.0927e-4).state_space())


def test_lyapunov_identity():
    # eqs. (A.5)-(A.6): A_c^T S + S A_c = -D with D = Q + S b b^T S / r
    plant, lq = DESIGN.plant, DESIGN.lq
    Ac = plant.A - plant.B @ lq.K
    D = lq.Q + lq.S @ plant.B @ plant.B.T @ lq.S / lq.R[0, 0]
    residual = Ac.T @ lq.S + lq.S @ Ac + D
    assert np.abs(residual).max() < 1e-9 * np.abs(D).max()
    zeta = np.linalg.svd(D, compute_uv=False)[-1] / (2 * np.linalg.svd(lq.S, compute_uv=False)[0])
    assert DESIGN.zeta == pytest.approx(zeta, rel=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(0.0, 0.99))
def test_perturbations_below_zeta_keep_the_loop_stable(seed, fraction):
    # Theorem 5.1 with g(x) = Delta x: ||Delta||_2 < zeta guarantees A_c + Delta is Hurwitz and
    # V = x^T S x decreases (-(D) + S Delta + Delta^T S negative definite).
    plant, lq = DESIGN.plant, DESIGN.lq
    Ac = plant.A - plant.B @ lq.K
    Delta = np.random.default_rng(seed).normal(size=Ac.shape)
    Delta *= fraction * DESIGN.zeta / np.linalg.norm(Delta, 2)
    D = lq.Q + lq.S @ plant.B @ plant.B.T @ lq.S / lq.R[0, 0]
    Vdot = -D + lq.S @ Delta + Delta.T @ lq.S
    assert np.linalg.eigvalsh(0.5 * (Vdot + Vdot.T)).max() < 0
    assert np.linalg.eigvals(Ac + Delta).real.max() < 0


def test_zeta_is_exact_for_a_scalar_plant():
    """Independent reference for the reading of eq. (5.26): for ``x' = a x + b u`` the worst
    perturbation is ``g = gamma x``, which destabilizes the loop exactly when
    ``gamma >= -(a - b k)``, so the bound must equal ``-(a - b k) = sqrt(a^2 + b^2 q / r)``
    (the Riccati root, in closed form). The printed middle form ``1 / (2 ||D|| ||S||)`` gives
    0.101 here instead of 4.95, so this test tells the two readings apart."""
    from flexmech.control.lq import lqr
    from flexmech.control.robustness import continuous_zeta

    a, b, q, r = 0.7, 2.0, 3.0, 0.5
    design = lqr(np.array([[a]]), np.array([[b]]), np.array([[q]]), np.array([[r]]))
    exact = np.sqrt(a * a + b * b * q / r)
    assert continuous_zeta(design, np.array([[b]])) == pytest.approx(exact, rel=1e-12)
    assert -(a - b * float(design.K[0, 0])) == pytest.approx(exact, rel=1e-12)
