"""The drawn geometry against facts that do not come from the drawing code."""

import dataclasses

import numpy as np
import pytest

from flexmech.io.config import load_config
from flexmech.mechanisms.fourbar.geometry import from_config
from flexmech.mechanisms.fourbar.kinematics import Layout
from flexmech.mechanisms.links import LinkModel
from flexmech.viz.shapes import (
    auto_exaggeration,
    deformed_shapes,
    exaggerated,
    frame_indices,
)


def fourbar(*, chord_shortening=False, nodes=5):
    config = load_config(preset="cho1995-fourbar", overrides=[
        "crank.flexible=true", f"crank.nodes={nodes}", f"coupler.nodes={nodes}",
        f"rocker.nodes={nodes}", f"mechanism.chord_shortening={str(chord_shortening).lower()}"])
    return from_config(config)


def random_phi(mech, frames, scale, seed=1):
    rng = np.random.default_rng(seed)
    phi = scale * rng.standard_normal((frames, Layout.of(mech).num_dof))
    phi[:, 0] = np.linspace(0, 2 * np.pi, frames)
    return phi


@pytest.mark.parametrize("chord", [False, True])
def test_drawn_chain_closes_at_the_joints_and_ground_pivots(chord):
    # The loop closure puts B where the circles about A (radius a3') and O4 (radius a4')
    # meet; the coupler and rocker are drawn each from its own frame: both drawn ends must land
    # on B, the crank's tip on A, the crank and rocker roots on the ground pivots, to rounding
    # (1e-12 m on links of 0.2-0.7 m), with and without exaggeration.
    mech = fourbar(chord_shortening=chord)
    phi = random_phi(mech, 24, 0.05)
    shapes = deformed_shapes(mech, np.arange(24.0), phi)
    for drawn in (shapes, exaggerated(shapes, 80.0)):
        pts, joints = drawn.points, drawn.joints
        assert np.max(drawn.closure_gap) < 1e-12
        np.testing.assert_allclose(pts["crank"][:, 0], 0.0, atol=1e-15)
        np.testing.assert_allclose(pts["rocker"][:, 0], [[mech.ground_length, 0.0]] * 24,
                                   atol=1e-15)
        np.testing.assert_allclose(pts["crank"][:, -1], joints[:, 1], atol=1e-12)
        np.testing.assert_allclose(pts["coupler"][:, 0], joints[:, 1], atol=1e-12)
        np.testing.assert_allclose(pts["coupler"][:, -1], joints[:, 2], atol=1e-12)
    # The ERLS lengths: |A - O2| = a2', |B - A| = a3', |B - O4| = a4' (chord shortening only
    # shortens them: each <= the undeformed length, equal without shortening).
    coupler = np.linalg.norm(shapes.joints[:, 2] - shapes.joints[:, 1], axis=1)
    if chord:
        assert np.all(coupler < mech.coupler.length) and np.all(coupler > 0.99 * mech.coupler.length)
    else:
        np.testing.assert_allclose(coupler, mech.coupler.length, rtol=1e-13)


def test_central_point_load_deflection_is_the_closed_form():
    # A simply supported beam under a central load P: u''(x) = -c x (x <= L/2, c = P / 2EI)
    # and u(x) = c x (3 L^2 - 4 x^2) / 24 (Timoshenko & Gere, Mechanics of Materials, Table
    # of beam deflections). The curvature is linear between nodes (odd node count: a node at
    # midspan), so the cubic spline represents it exactly; the drawn coupler's distance from
    # its chord must be that deflection (u > 0: to the left of the chord, the link frame's
    # +y), times K when exaggerated. Tolerance: rounding (1e-15 m on 1e-4 m).
    mech = fourbar(nodes=9)
    beam = mech.beams[1]
    L, c = mech.coupler.length, 0.02
    kappa = -c * np.minimum(beam.x, L - beam.x)
    phi = np.zeros(Layout.of(mech).num_dof)
    phi[0] = 0.7
    phi[Layout.of(mech).elastic_in_phi(1)] = kappa[beam.coordinate_nodes]
    shapes = deformed_shapes(mech, np.zeros(1), phi[None], points_per_link=101)
    x = shapes.abscissae["coupler"]
    xl = np.minimum(x, L - x)
    expected = c * xl * (3 * L**2 - 4 * xl**2) / 24
    np.testing.assert_allclose(shapes.chord_offsets()["coupler"][0], expected, atol=1e-15)
    np.testing.assert_allclose(shapes.curvature["coupler"][0], -c * xl, atol=1e-14)
    np.testing.assert_allclose(exaggerated(shapes, 30).chord_offsets()["coupler"][0],
                               30 * expected, atol=1e-14)


def test_links_with_zero_curvature_lie_on_their_chords_at_any_exaggeration():
    mech = fourbar()
    phi = random_phi(mech, 6, 0.0)
    shapes = exaggerated(deformed_shapes(mech, np.arange(6.0), phi), 1000.0)
    for name, offsets in shapes.chord_offsets().items():
        assert np.max(np.abs(offsets)) < 1e-12, name   # rounding (1e-16 m) times 1000
    # The rigid chain then is the rigid four-bar: the crank tip at a2 e(theta2).
    np.testing.assert_allclose(shapes.joints[:, 1], mech.crank.length *
                               np.column_stack([np.cos(phi[:, 0]), np.sin(phi[:, 0])]),
                               atol=1e-15)


def test_local_positions_are_the_models_pointwise_kinematics():
    beam = fourbar().beams[0]
    model = LinkModel(length=beam.properties.length, beam=beam,
                      mass_per_length=beam.properties.mass_per_length, axial_shortening=True)
    q = np.random.default_rng(3).standard_normal((4, beam.num_coordinates)) * 0.1
    xs = np.linspace(0, model.length, 7)
    batch = model.local_positions(xs, q)
    for f in range(4):
        for k, x in enumerate(xs):
            expected = [x - model.shortening(x, q[f]), model.deflection(x, q[f])]
            np.testing.assert_allclose(batch[f, k], expected, rtol=0, atol=1e-15)


def test_exaggeration_and_frames_are_checked_and_sensible():
    mech = fourbar()
    shapes = deformed_shapes(mech, np.arange(3.0), random_phi(mech, 3, 0.02))
    factor = auto_exaggeration(shapes)
    drawn = exaggerated(shapes, factor)
    largest = max(np.max(np.abs(v)) for v in drawn.chord_offsets().values())
    assert 0.02 * 0.7169 < largest <= 0.05 * 0.7169 + 1e-12     # 5 % of the longest, rounded down
    assert str(factor)[0] in "125"
    with pytest.raises(ValueError, match="factor"):
        exaggerated(shapes, 0.0)
    time = np.arange(0, 1.0001, 0.005)
    frames = frame_indices(time, fps=10, speed=1.0)
    np.testing.assert_allclose(time[frames], np.arange(0, 1.0001, 0.1), atol=1e-12)
    assert frame_indices(time, fps=1000, max_frames=7).size == 7
    assert dataclasses.is_dataclass(shapes)
