"""Natural orthogonal complement (eqs. 3.75-3.80, 4.57-4.60)."""

from __future__ import annotations

import numpy as np
from fourbar_cases import random_phi, table_7_1
from hypothesis import given, settings
from hypothesis import strategies as st

from flexmech.mechanisms.fourbar import kinematics as K
from flexmech.mechanisms.fourbar.dynamics import FourBarModel
from flexmech.mechanisms.fourbar.noc import noc, noc_rate


def test_A_N_vanishes_and_N_has_full_rank(variant):
    """Eq. (3.80) at random configurations; N is built from the velocity constraints, not from
    the null space of A, so this is a check of both. Bound: rounding of O(1) entries."""
    rng = np.random.default_rng(10)
    for _ in range(10):
        config = K.configuration(variant, random_phi(variant, rng))
        A = K.constraint_jacobian(variant, config.Z)
        N = noc(variant, config)
        assert N.shape == (K.Layout.of(variant).size, variant.num_dof)
        assert np.max(np.abs(A @ N)) < 1e-15
        assert np.linalg.matrix_rank(N) == variant.num_dof
        # r = N - rank(A) (eq. 3.78): 8 independent constraints.
        assert np.linalg.matrix_rank(A) == 8


def test_N_dot_matches_finite_differences(variant):
    """N_dot of eq. (4.57) against a central difference of N along phi_dot = v
    (truncation ~ h^2 |N'''| ~ 1e-10)."""
    rng = np.random.default_rng(11)
    phi = random_phi(variant, rng)
    v = rng.standard_normal(variant.num_dof)
    h = 1e-6
    fd = (noc(variant, K.configuration(variant, phi + h * v))
          - noc(variant, K.configuration(variant, phi - h * v))) / (2 * h)
    exact = noc_rate(variant, K.configuration(variant, phi), v)
    assert np.max(np.abs(exact - fd)) < 1e-7 * max(1.0, np.max(np.abs(exact)))


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**16), chord=st.booleans(), branch=st.sampled_from([1, -1]),
       curvature=st.floats(0.0, 1.0), torque=st.floats(-5, 5))
def test_constraint_forces_do_no_work(seed, chord, branch, curvature, torque):
    """N^T w^C = 0 (eq. 4.60) with the constraint forces of an independent solution of the
    decoupled equations (4.46) by Lagrange multipliers, at random states; the accelerations of
    the two formulations agree. Tolerances: rounding in the solves of O(1)-conditioned systems,
    scaled by the force size."""
    f = table_7_1(crank_flexible=True, chord_shortening=chord, branch=branch, nodes=(4, 5, 3),
                  damping=0.01)
    model = FourBarModel(f)
    rng = np.random.default_rng(seed)
    phi = random_phi(f, rng, curvature)
    v = np.concatenate([[rng.uniform(-10, 10)], rng.standard_normal(f.num_dof - 1)])
    config = K.configuration(f, phi)
    N = noc(f, config)
    Zddot, wC = model.lagrange_accelerations(config.Z, N @ v, torque)
    scale = max(1.0, np.max(np.abs(wC)))
    assert np.max(np.abs(N.T @ wC)) < 1e-11 * scale
    vdot = model.accelerations(phi, v, torque)
    Zddot_noc = N @ vdot + noc_rate(f, config, v, N) @ v
    assert np.allclose(Zddot_noc, Zddot, rtol=1e-9, atol=1e-9 * np.max(np.abs(Zddot)))
    # The NOC model's own constraint forces are the same forces.
    assert np.allclose(model.constraint_forces(phi, v, vdot, torque), wC,
                       atol=1e-9 * scale)
