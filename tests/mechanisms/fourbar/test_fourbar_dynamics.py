"""Decoupled and coupled equations of motion (eqs. 4.46-4.67): invariants and limits."""

from __future__ import annotations

import numpy as np
import pytest
from fourbar_cases import random_phi, table_7_1

from flexmech.mechanisms.fourbar import kinematics as K
from flexmech.mechanisms.fourbar.dynamics import CrankTrajectory, FourBarModel
from flexmech.mechanisms.fourbar.noc import noc
from flexmech.mechanisms.fourbar.rigid import RigidFourBar
from flexmech.mechanisms.spinning_beam import SpinUpProfile
from flexmech.simulation.open_loop import simulate


def test_generalized_mass_is_symmetric_positive_definite(variant):
    model = FourBarModel(variant)
    rng = np.random.default_rng(30)
    for _ in range(5):
        phi = random_phi(variant, rng)
        v = rng.standard_normal(variant.num_dof)
        terms = model.coupled(phi, v)
        M, _, _ = model.decoupled(terms.config.Z, terms.N @ v)
        assert np.allclose(M, M.T, atol=1e-15)
        assert np.all(np.linalg.eigvalsh(terms.mass) > 0)


@pytest.mark.parametrize("chord", [False, True])
def test_power_balance(chord):
    """d(T + V)/dt = tau theta2_dot - q_dot^T Lambda q_dot along the coupled equations (4.61)
    at random states, with d/dt(1/2 v^T M'' v) = v^T M'' v_dot + 1/2 v^T M''_dot v: every
    velocity term of eq. (4.61) (N_dot and the links' h) must be right for this to hold.
    M''_dot is a central difference of M''(phi) along phi_dot = v (h = 1e-6, error ~1e-10
    relative); v_dot itself is not differentiated (it is large for stiff modes)."""
    f = table_7_1(crank_flexible=True, chord_shortening=chord, nodes=(5, 4, 6), damping=0.02)
    model = FourBarModel(f)
    rng = np.random.default_rng(31)
    h = 1e-6
    for _ in range(4):
        phi = random_phi(f, rng, 0.5)
        v = np.concatenate([[rng.uniform(-8, 8)], 2 * rng.standard_normal(f.num_dof - 1)])
        torque = rng.uniform(-2, 2)
        vdot = model.accelerations(phi, v, torque)
        mass = model.coupled(phi, v).mass
        mass_dot = (model.coupled(phi + h * v, v).mass - model.coupled(phi - h * v, v).mass) / (
            2 * h)
        q, qdot = phi[1:], v[1:]
        dEdt = v @ mass @ vdot + 0.5 * v @ mass_dot @ v + q @ model.elastic_stiffness @ qdot
        power = torque * v[0] - qdot @ model.elastic_damping @ qdot
        scale = abs(v @ mass @ vdot) + abs(q @ model.elastic_stiffness @ qdot)
        assert abs(dEdt - power) < 1e-8 * scale


def _free_vibration(duration: float, chord: bool):
    # Rigid crank (as in the preset): a flexible 0.23 m crank adds modes above 2000 rad/s that
    # an explicit integrator must resolve; the power-balance test covers the flexible crank.
    f = table_7_1(nodes=(3, 3, 3), chord_shortening=chord)
    model = FourBarModel(f)
    # Deformed start (curvatures 0.3 1/m, tip deflections of ~5 mm) with the crank turning.
    phi0 = np.concatenate([[0.5], 0.3 * np.ones(model.num_elastic)])
    v0 = np.concatenate([[6.0], np.zeros(model.num_elastic)])
    energy0 = sum(model.energy(phi0, v0))
    times = np.linspace(0, duration, 51)
    res = simulate(model, drive="torque", duration=duration, initial_phi=phi0, initial_v=v0,
                   torque=lambda t, x: 0.0, output_times=times, rtol=1e-9, atol=1e-11)
    energy = np.array([sum(model.energy(p, v)) for p, v in zip(res.phi, res.v, strict=True)])
    return res, np.max(np.abs(energy / energy0 - 1))


@pytest.mark.parametrize("chord", [False, True])
def test_energy_is_conserved_without_damping_and_torque(chord):
    """Undamped, unforced, from a deformed state: energy drift < 1e-6 relative over 1 s
    (rtol 1e-9 gives ~1e-10 drift); loop closure at rounding throughout."""
    res, drift = _free_vibration(1.0, chord)
    assert drift < 1e-6
    assert res.loop_residual.max() < 1e-14
    assert res.phi[-1, 0] > 0.5 + 2.0    # the crank kept turning


@pytest.mark.slow
def test_energy_is_conserved_over_ten_seconds():
    """The issue's 10 s case (about 16 s of CPU)."""
    res, drift = _free_vibration(10.0, False)
    assert drift < 1e-6
    assert res.loop_residual.max() < 1e-14


def test_prescribed_torque_is_the_torque_that_produces_the_motion():
    f = table_7_1(crank_flexible=True, nodes=(4, 5, 5), damping=0.01)
    model = FourBarModel(f)
    rng = np.random.default_rng(32)
    for _ in range(3):
        phi = random_phi(f, rng, 0.4)
        v = rng.standard_normal(f.num_dof)
        acc = rng.uniform(-30, 30)
        qddot, torque = model.prescribed_accelerations((phi[0], v[0], acc), phi[1:], v[1:])
        vdot = model.accelerations(phi, v, torque)
        # Two different solves of M'' (condition number ~1e7 with the stiff 4-node crank):
        # agreement to cond * eps, with a factor 100 of margin.
        tol = 100 * np.linalg.cond(model.coupled(phi, v).mass) * np.finfo(float).eps
        assert vdot[0] == pytest.approx(acc, rel=tol, abs=tol)
        assert np.allclose(vdot[1:], qddot, rtol=tol, atol=tol * np.max(np.abs(qddot)))


def test_stiff_links_approach_the_rigid_model_as_one_over_EI():
    """Prescribed spin-up of the crank: the driving torque of the flexible model differs from
    the rigid inverse dynamics by an amount proportional to 1/EI (the quasi-static deflection).
    Reference: rigid.py (itself checked against Lagrange multipliers). The slope fitted on
    EI x 10, 100, 1000 is -0.95 (the next term of the expansion in 1/EI bends it slightly);
    it must be -1 within 0.1. Integration error (rtol 1e-7) is < 1e-3 of the smallest
    difference."""
    crank = CrankTrajectory(SpinUpProfile(8.0, 0.25))
    times = np.linspace(0.0, 0.25, 26)
    diffs = []
    scales = (10.0, 100.0, 1000.0)
    for scale in scales:
        f = table_7_1(nodes=(3, 3, 3), ei_scale=scale)
        model = FourBarModel(f)
        rigid = RigidFourBar.from_fourbar(f)
        res = simulate(model, drive="prescribed", duration=0.25, crank=crank,
                       output_times=times, rtol=1e-7, atol=1e-9)
        tau_rigid = np.array([rigid.inverse_dynamics(*crank(t)) for t in times])
        diffs.append(np.max(np.abs(res.torque - tau_rigid)))
    slope = np.polyfit(np.log(scales), np.log(diffs), 1)[0]
    assert slope == pytest.approx(-1.0, abs=0.1)


@pytest.mark.slow
def test_midspan_curvatures_converge_with_nodes():
    """Prescribed crank spin-up to 8 rad/s in 0.2 s (Table 7.1 mechanism, rigid crank): the
    largest midspan curvature of coupler and rocker over the run for 3, 5, 9 and 17 nodes per
    link. Successive differences fall by 6.7 and then 3.5 (observed order 1.8, approaching the
    h^2 of the piecewise-linear curvature of the spline); the test asks for monotone decrease,
    an order > 1.5 on the finest pair and a Richardson error estimate of the 17-node value
    below 0.5 %. Integration at rtol 1e-6 is far below the smallest difference (~1e-3)."""
    crank = CrankTrajectory(SpinUpProfile(8.0, 0.2))
    times = np.linspace(0.0, 0.2, 41)
    peaks = []
    for nodes in (3, 5, 9, 17):
        f = table_7_1(nodes=(3, nodes, nodes))
        model = FourBarModel(f)
        res = simulate(model, drive="prescribed", duration=0.2, crank=crank, output_times=times,
                       rtol=1e-6, atol=1e-8, method="Radau" if nodes > 9 else "DOP853")
        coupler, rocker = model.nodal_curvatures(res.phi)
        mid = (nodes - 1) // 2
        peaks.append([np.max(np.abs(coupler[:, mid])), np.max(np.abs(rocker[:, mid]))])
    peaks = np.array(peaks)
    diffs = np.abs(np.diff(peaks, axis=0))             # (3, 2)
    assert np.all(diffs[1:] < diffs[:-1])
    order = np.log2(diffs[-2] / diffs[-1])
    assert np.all(order > 1.5)
    richardson = diffs[-1] / (2**order - 1)
    assert np.all(richardson < 5e-3 * peaks[-1])


def test_joint_reactions_balance_the_rigid_crank():
    """A rigid crank at constant speed: the joint forces on it (O2 and A, Newton's third law
    at A) sum to its mass times the centre-of-mass acceleration (d'Alembert, independent of the
    multipliers' bookkeeping)."""
    f = table_7_1()
    model = FourBarModel(f)
    theta2, rate = 0.8, 5.0
    phi = np.concatenate([[theta2], np.zeros(model.num_elastic)])
    v = np.concatenate([[rate], np.zeros(model.num_elastic)])
    _, torque = model.prescribed_accelerations((theta2, rate, 0.0), phi[1:], v[1:])
    forces = model.joint_reactions(phi, v, torque)
    crank = f.crank
    m = crank.mass_per_length * crank.length + crank.distal_mass
    c = (crank.mass_per_length * crank.length**2 / 2 + crank.distal_mass * crank.length) / m
    a_G = -c * rate**2 * K.unit(theta2)
    # Force on the crank: at O2 (+row 0) and the reaction of the coupler at A (-row 1).
    assert np.allclose(forces[0] - forces[1], m * a_G, rtol=1e-10, atol=1e-12)


def test_chord_shortening_adds_the_geometric_stiffness_of_the_axial_load():
    """Issue 4 item 5. Linearized about q = 0 at a crank speed of 8 rad/s, the chord variant's
    elastic stiffness exceeds the thesis variant's, for the rocker, by the geometric stiffness
    int N(x) Phi'^T Phi' dx of its axial force N(x) = P_B + m w4^2 (a4^2 - x^2) / 2 (tension
    positive): the joint load P_B (from the Lagrange multipliers) and the centrifugal load of a
    link turning about its fixed pivot O4. Fitting the difference on the two parts must give
    coefficients 1 within 2 % (observed 0.992 and 1.007; the rest is the axial inertia of the
    elastic accelerations, which this textbook N(x) leaves out)."""
    theta2, rate = 2.0, 8.0
    jacobians = {}
    for chord in (False, True):
        model = FourBarModel(table_7_1(nodes=(3, 7, 6), chord_shortening=chord))
        zero = np.zeros(model.num_elastic)
        qddot, _ = model.prescribed_accelerations((theta2, rate, 0.0), zero, zero)
        vdot = np.concatenate([[0.0], qddot])
        v = np.concatenate([[rate], zero])

        def force(q, model=model, vdot=vdot, v=v):
            terms = model.coupled(np.concatenate([[theta2], q]), v)
            return (terms.rhs - terms.mass @ vdot)[1:]

        h = 1e-6
        jacobians[chord] = np.column_stack([(force(h * e) - force(-h * e)) / (2 * h)
                                            for e in np.eye(model.num_elastic)])
    stiffening = -(jacobians[True] - jacobians[False])
    f = model.fourbar
    layout = K.Layout.of(f)
    phi = np.concatenate([[theta2], np.zeros(model.num_elastic)])
    v = np.concatenate([[rate], np.zeros(model.num_elastic)])
    _, torque = model.prescribed_accelerations((theta2, rate, 0.0), phi[1:], v[1:])
    config = K.configuration(f, phi)
    load = -model.joint_reactions(phi, v, torque)[2] @ K.unit(config.theta[2])  # on rocker
    omega4 = (noc(f, config) @ v)[layout.angle(2)]
    beam, spec = f.beams[2], f.rocker
    end = load * beam.Upsilon
    centrifugal = beam.integrate(1, 1, weight=lambda x: spec.mass_per_length * omega4**2
                                 * (spec.length**2 - x**2) / 2)
    block = slice(layout.elastic_in_phi(2).start - 1, layout.elastic_in_phi(2).stop - 1)
    basis = np.column_stack([end.ravel(), centrifugal.ravel()])
    coefficients = np.linalg.lstsq(basis, stiffening[block, block].ravel(), rcond=None)[0]
    assert np.allclose(coefficients, [1.0, 1.0], atol=0.02)
    # The thesis variant has no such coupling: a' = a keeps the rocker's chord rigid.
    assert np.abs(load) > 0.1
