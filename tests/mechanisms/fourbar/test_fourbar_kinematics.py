"""ERLS kinematics and loop closure (Ch. 3, eqs. 3.9-3.34, 3.54-3.67, 3.77)."""

from __future__ import annotations

import numpy as np
import pytest
from fourbar_cases import A1, A2, A3, A4, random_phi, table_7_1
from hypothesis import given, settings
from hypothesis import strategies as st

from flexmech.errors import ModelError
from flexmech.mechanisms.fourbar import kinematics as K
from flexmech.mechanisms.fourbar.dynamics import link_models


def circle_intersections(c1, r1, c2, r2):
    """Both intersections of two circles (elementary geometry, independent of eqs. 3.17-3.34)."""
    d = np.linalg.norm(c2 - c1)
    a = (r1**2 - r2**2 + d**2) / (2 * d)
    h = np.sqrt(r1**2 - a**2)
    e = (c2 - c1) / d
    mid = c1 + a * e
    n = np.array([-e[1], e[0]])
    return mid + h * n, mid - h * n


def test_loop_closes_to_rounding_and_matches_circle_intersection(variant):
    rng = np.random.default_rng(1)
    layout = K.Layout.of(variant)
    links = link_models(variant)
    for _ in range(20):
        config = K.configuration(variant, random_phi(variant, rng))
        residual = K.constraint_residual(variant, config.Z)
        # 8 rows of metre-sized terms: a few ulps of 1 m.
        assert np.max(np.abs(residual)) < 2e-15
        O2, A, B, O4 = config.joints
        # Distal joints from the link models of links.py (their own r(a, q) code).
        Z = config.Z
        assert np.allclose(links[0].distal_joint(Z[layout.block(0)]), A, atol=1e-15)
        assert np.allclose(links[1].distal_joint(Z[layout.block(1)]), B, atol=1e-15)
        assert np.allclose(links[2].distal_joint(Z[layout.block(2)]), B, atol=1e-15)
        # B is one of the two intersections of the circles about A (a3') and O4 (a4').
        a1, a2p, a3p, a4p = config.erls_lengths
        candidates = circle_intersections(A, a3p, O4, a4p)
        assert min(np.linalg.norm(c - B) for c in candidates) < 1e-14


def test_branch_selects_a_mirror_assembly():
    # For Table 7.1, K = -1 keeps B above the ground line at every crank angle, K = +1 below.
    for branch, sign in ((-1, 1.0), (1, -1.0)):
        f = table_7_1(branch=branch, flexible=False)
        for theta2 in np.linspace(0, 2 * np.pi, 37):
            B = K.configuration(f, np.array([theta2])).joints[2]
            assert sign * B[1] > 0.1


def test_printed_branch_pairing_mixes_the_assemblies():
    """Eqs. (3.30)-(3.31) as printed use the same K; that pairs theta4 of one assembly with
    theta3 of the other. Reference: the loop residual of the printed pairing."""
    lengths = np.array([A1, A2, A3, A4])
    for psi2 in (0.0, 1.0, 2.5, 4.0):
        theta3, theta4 = K.joint_angles(lengths, psi2, 1)
        closed = A2 * K.unit(psi2) + A3 * K.unit(theta3) - A1 * K.unit(0) - A4 * K.unit(theta4)
        assert np.linalg.norm(closed) < 1e-15
        # The printed pairing: theta3 from eq. (3.31) with +K, i.e. our -branch's theta3.
        theta3_printed, _ = K.joint_angles(lengths, psi2, -1)
        wrong = A2 * K.unit(psi2) + A3 * K.unit(theta3_printed) - A1 * K.unit(0) \
            - A4 * K.unit(theta4)
        assert np.linalg.norm(wrong) > 1.0


def test_equivalent_crank_matches_eq_3_14():
    f = table_7_1(crank_flexible=True)
    beam = f.beams[0]
    rng = np.random.default_rng(2)
    q = 0.3 * rng.standard_normal(beam.num_coordinates)
    erls = K.equivalent_crank(f, q)
    Ups, Theta = beam.Upsilon, beam.Theta
    # Eq. (3.14): a2'^2 = a2^2 - q^T [a2 Upsilon - 1/4 Upsilon q q^T Upsilon - Theta] q.
    a2p_314 = np.sqrt(A2**2 - q @ (A2 * Ups - 0.25 * np.outer(Ups @ q, Ups @ q) - Theta) @ q)
    assert erls.length == pytest.approx(a2p_314, rel=1e-14)
    # sin(phi2) = u / a2' and the tip is at a2' e(phi2) in the crank frame.
    assert np.sin(erls.angle_offset) == pytest.approx(erls.deflection / erls.length, rel=1e-13)
    assert erls.shortening == pytest.approx(0.5 * q @ Ups @ q, rel=1e-14)


def test_constraint_jacobian_and_bias_match_finite_differences(variant):
    """A = dPhi/dZ (eq. 3.77) and A_dot Z_dot against central differences (error ~ h^2 ~ 1e-10,
    rounding ~ 1e-16 / h ~ 1e-10)."""
    rng = np.random.default_rng(3)
    config = K.configuration(variant, random_phi(variant, rng))
    Z = config.Z
    A = K.constraint_jacobian(variant, Z)
    h = 1e-6
    fd = np.column_stack([(K.constraint_residual(variant, Z + h * e)
                           - K.constraint_residual(variant, Z - h * e)) / (2 * h)
                          for e in np.eye(Z.size)])
    assert np.max(np.abs(A - fd)) < 1e-8
    Zdot = rng.standard_normal(Z.size)
    Adot_fd = (K.constraint_jacobian(variant, Z + h * Zdot)
               - K.constraint_jacobian(variant, Z - h * Zdot)) / (2 * h)
    assert np.allclose(K.constraint_bias(variant, Z, Zdot), Adot_fd @ Zdot, atol=1e-7)


def test_thesis_rate_coefficients_equal_the_noc_rows():
    """Eqs. (3.54)-(3.67) as printed (with K pairing and phi2 corrected) give the same joint
    rates as the general loop-closure Jacobian of the NOC."""
    from flexmech.mechanisms.fourbar.noc import noc

    rng = np.random.default_rng(4)
    f = table_7_1(crank_flexible=True, nodes=(6, 4, 5))
    layout = K.Layout.of(f)
    for _ in range(5):
        config = K.configuration(f, random_phi(f, rng, 0.4))
        N = noc(f, config)
        rates = K.thesis_rate_coefficients(f, config)
        crank = layout.elastic_in_phi(0)
        assert N[layout.angle(2), 0] == pytest.approx(rates.M1, rel=1e-12)
        assert N[layout.angle(1), 0] == pytest.approx(rates.M2, rel=1e-12)
        scale = np.max(np.abs(rates.m1))
        assert np.allclose(N[layout.angle(2), crank], rates.m1, rtol=0, atol=1e-12 * scale)
        assert np.allclose(N[layout.angle(1), crank], rates.m2, rtol=0, atol=1e-12 * scale)
        # The thesis' rocker and coupler rows do not depend on their own curvatures (a' = a).
        assert np.all(N[layout.angle(2), layout.elastic_in_phi(1)] == 0)


def test_thesis_rates_refuse_chord_shortening():
    f = table_7_1(crank_flexible=True, chord_shortening=True)
    config = K.configuration(f, np.zeros(f.num_dof))
    with pytest.raises(ModelError, match=r"assume a3' = a3"):
        K.thesis_rate_coefficients(f, config)


def test_unreachable_crank_angle_is_reported():
    # A double rocker (full_rotation off) cannot reach every crank angle.
    import dataclasses

    from flexmech.mechanisms.fourbar.geometry import LinkSpec

    f = dataclasses.replace(table_7_1(flexible=False), full_rotation=False,
                            crank=LinkSpec(0.6, 0.2), coupler=LinkSpec(0.9, 0.2),
                            rocker=LinkSpec(0.6, 0.2))
    with pytest.raises(ModelError, match=r"cannot close at crank angle theta2 = 0 rad"):
        K.configuration(f, np.array([0.0]))  # |A O4| = 0.2 < a3 - a4 = 0.3


@settings(max_examples=40, deadline=None)
@given(theta2=st.floats(0, 2 * np.pi), scale=st.floats(0, 1.0),
       seed=st.integers(0, 2**16), chord=st.booleans())
def test_loop_closure_property(theta2, scale, seed, chord):
    f = table_7_1(crank_flexible=True, chord_shortening=chord, nodes=(4, 5, 3))
    rng = np.random.default_rng(seed)
    phi = np.concatenate([[theta2], scale * rng.standard_normal(f.num_dof - 1)])
    config = K.configuration(f, phi)
    assert np.max(np.abs(K.constraint_residual(f, config.Z))) < 2e-15
