"""Rigid four-bar reference: kinematics, inverse/forward dynamics, singularities (Sec. 7.5.1).

The independent reference is a Lagrange-multiplier formulation written here, in centre-of-mass
coordinates ``X = [G2, phi2, G3, phi3, G4, phi4]`` with the four pin constraints; it shares no
code with flexmech beyond numpy.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.integrate
from fourbar_cases import A1, A2, A3, A4, JOINT, table_7_1

from flexmech.mechanisms.fourbar.dynamics import FourBarModel
from flexmech.mechanisms.fourbar.geometry import FourBar, LinkSpec
from flexmech.mechanisms.fourbar.rigid import RigidFourBar, singularities_summary
from flexmech.simulation.open_loop import simulate

E = np.array([[0.0, -1.0], [1.0, 0.0]])


def e(t):
    return np.array([np.cos(t), np.sin(t)])


class LagrangeFourBar:
    """Rigid four-bar by Lagrange multipliers (Haug, Computer-Aided Kinematics and Dynamics,
    Ch. 6): M X_ddot + C^T lambda = Q, C X_ddot = gamma."""

    def __init__(self, fourbar: FourBar):
        self.a = [fourbar.ground_length] + [s.length for s in fourbar.links]
        self.branch_sign = None
        self.body = []
        for s in fourbar.links:
            rod = s.mass_per_length * s.length
            m = rod + s.proximal_mass + s.distal_mass
            c = (rod * s.length / 2 + s.distal_mass * s.length) / m
            # Central inertia: rod about its own centre, point masses, parallel axis theorem.
            J = (rod * s.length**2 / 12 + rod * (s.length / 2 - c) ** 2
                 + s.proximal_mass * c**2 + s.distal_mass * (s.length - c) ** 2)
            self.body.append((m, c, J))
        self.M = np.diag([v for (m, c, J) in self.body for v in (m, m, J)])
        self.fourbar = fourbar

    def positions(self, theta2):
        """Assembly by circle intersection, the branch chosen as in flexmech (B above the
        ground line for K = -1, below for K = +1 -- checked in test_fourbar_kinematics)."""
        a1, a2, a3, a4 = self.a
        A = a2 * e(theta2)
        O4 = np.array([a1, 0.0])
        d = np.linalg.norm(O4 - A)
        u = (O4 - A) / d
        along = (a3**2 - a4**2 + d**2) / (2 * d)
        h = np.sqrt(a3**2 - along**2)
        n = np.array([-u[1], u[0]])
        candidates = [A + along * u + h * n, A + along * u - h * n]
        B = max(candidates, key=lambda p: -self.fourbar.branch * p[1])
        t3 = np.arctan2(*(B - A)[::-1])
        t4 = np.arctan2(*(B - O4)[::-1])
        return t3, t4

    def state(self, theta2, rate):
        a1, a2, a3, a4 = self.a
        t3, t4 = self.positions(theta2)
        # Rates from the loop closure a2 E e2 w2 + a3 E e3 w3 - a4 E e4 w4 = 0.
        J = np.column_stack([a3 * E @ e(t3), -a4 * E @ e(t4)])
        w3, w4 = np.linalg.solve(J, -a2 * E @ e(theta2) * rate)
        (m2, c2, _), (m3, c3, _), (m4, c4, _) = self.body
        X = np.concatenate([c2 * e(theta2), [theta2], a2 * e(theta2) + c3 * e(t3), [t3],
                            np.array([a1, 0]) + c4 * e(t4), [t4]])
        Xd = np.concatenate([c2 * E @ e(theta2) * rate, [rate],
                             a2 * E @ e(theta2) * rate + c3 * E @ e(t3) * w3, [w3],
                             c4 * E @ e(t4) * w4, [w4]])
        return X, Xd

    def accelerations(self, X, Xd, torque):
        a1, a2, a3, a4 = self.a
        (_, c2, _), (_, c3, _), (_, c4, _) = self.body
        p2, p3, p4 = X[2], X[5], X[8]
        w2, w3, w4 = Xd[2], Xd[5], Xd[8]
        C = np.zeros((8, 9))
        gamma = np.zeros(8)
        I2 = np.eye(2)
        # O2: G2 - c2 e(p2) = 0
        C[0:2, 0:2] = I2
        C[0:2, 2] = -c2 * E @ e(p2)
        gamma[0:2] = -c2 * w2**2 * e(p2)
        # A: G2 + (a2 - c2) e(p2) - G3 + c3 e(p3) = 0
        C[2:4, 0:2] = I2
        C[2:4, 2] = (a2 - c2) * E @ e(p2)
        C[2:4, 3:5] = -I2
        C[2:4, 5] = c3 * E @ e(p3)
        gamma[2:4] = (a2 - c2) * w2**2 * e(p2) + c3 * w3**2 * e(p3)
        # B: G3 + (a3 - c3) e(p3) - G4 - (a4 - c4) e(p4) = 0
        C[4:6, 3:5] = I2
        C[4:6, 5] = (a3 - c3) * E @ e(p3)
        C[4:6, 6:8] = -I2
        C[4:6, 8] = -(a4 - c4) * E @ e(p4)
        gamma[4:6] = (a3 - c3) * w3**2 * e(p3) - (a4 - c4) * w4**2 * e(p4)
        # O4: G4 - c4 e(p4) - O4 = 0
        C[6:8, 6:8] = I2
        C[6:8, 8] = -c4 * E @ e(p4)
        gamma[6:8] = -c4 * w4**2 * e(p4)
        Q = np.zeros(9)
        Q[2] = torque
        K = np.block([[self.M, C.T], [C, np.zeros((8, 8))]])
        return np.linalg.solve(K, np.concatenate([Q, gamma]))[:9]

    def crank_acceleration(self, theta2, rate, torque):
        X, Xd = self.state(theta2, rate)
        return self.accelerations(X, Xd, torque)[2]

    def torque_for(self, theta2, rate, acceleration):
        # theta2_ddot is affine in the torque: recover it from two solves.
        b0 = self.crank_acceleration(theta2, rate, 0.0)
        b1 = self.crank_acceleration(theta2, rate, 1.0)
        return (acceleration - b0) / (b1 - b0)


@pytest.fixture(params=[-1, 1])
def rigid_table(request):
    return table_7_1(flexible=False, branch=request.param)


def test_velocity_and_acceleration_coefficients_match_finite_differences(rigid_table):
    rigid = RigidFourBar.from_fourbar(rigid_table)
    h = 1e-6
    for theta2 in np.linspace(0.1, 6.2, 9):
        c = rigid.coefficients(theta2)
        plus, minus = rigid.coefficients(theta2 + h), rigid.coefficients(theta2 - h)
        fd = [(plus[i] - minus[i]) / (2 * h) for i in range(4)]
        assert np.allclose(fd, c[2:6], atol=1e-8)


def test_inverse_and_forward_dynamics_equal_lagrange_multipliers(rigid_table):
    """Torque for a motion and acceleration under a torque: rigid.py, the flexible model with
    all links rigid (NOC), and the Lagrange formulation above agree to 1e-8 relative (the
    bound asked for; observed ~1e-14, rounding)."""
    ref = LagrangeFourBar(rigid_table)
    rigid = RigidFourBar.from_fourbar(rigid_table)
    model = FourBarModel(rigid_table)
    rng = np.random.default_rng(20)
    for theta2 in np.linspace(0.0, 2 * np.pi, 13):
        rate, acc = rng.uniform(-10, 10), rng.uniform(-50, 50)
        tau_ref = ref.torque_for(theta2, rate, acc)
        tau_rigid = rigid.inverse_dynamics(theta2, rate, acc)
        _, tau_noc = model.prescribed_accelerations((theta2, rate, acc), np.zeros(0), np.zeros(0))
        assert tau_rigid == pytest.approx(tau_ref, rel=1e-8, abs=1e-12)
        assert tau_noc == pytest.approx(tau_ref, rel=1e-8, abs=1e-12)
        torque = rng.uniform(-1, 1)
        acc_ref = ref.crank_acceleration(theta2, rate, torque)
        acc_rigid = rigid.dynamics(0.0, np.array([theta2, rate]), torque)[1]
        acc_noc = model.accelerations(np.array([theta2]), np.array([rate]), torque)[0]
        assert acc_rigid == pytest.approx(acc_ref, rel=1e-8)
        assert acc_noc == pytest.approx(acc_ref, rel=1e-8)


def test_motion_under_a_torque_equals_lagrange_multipliers():
    """theta2(t) over 0.8 s (more than half a turn) under a varying torque, integrated at
    rtol 1e-12 for both models:
    agreement 1e-8 relative (integration error ~1e-11)."""
    f = table_7_1(flexible=False)
    ref = LagrangeFourBar(f)
    model = FourBarModel(f)

    def torque(t, x=None):
        return 0.05 * np.sin(3 * t) + 0.02

    times = np.linspace(0, 0.8, 9)
    res = simulate(model, drive="torque", duration=0.8, initial_v=np.array([4.0]),
                   torque=torque, output_times=times, rtol=1e-12, atol=1e-12)
    sol = scipy.integrate.solve_ivp(
        lambda t, x: [x[1], ref.crank_acceleration(x[0], x[1], torque(t))], (0, 0.8),
        [0.0, 4.0], method="DOP853", t_eval=times, rtol=1e-12, atol=1e-12)
    assert np.allclose(res.phi[:, 0], sol.y[0], rtol=1e-8, atol=1e-9)
    assert np.allclose(res.v[:, 0], sol.y[1], rtol=1e-8, atol=1e-8)
    assert res.loop_residual.max() < 1e-14


def test_toggle_angles_are_the_rocker_extremes(rigid_table):
    """Types A and B: crank and coupler collinear, where the rocker reverses (K4 = 0).
    Reference: the extremes of theta4 on a 20000-point scan of the crank angle, refined to
    the scan step."""
    rigid = RigidFourBar.from_fourbar(rigid_table)
    toggles = rigid.toggle_angles()
    assert sorted(t["type"] for t in toggles) == ["A", "B"]
    grid = np.linspace(0, 2 * np.pi, 20001)
    theta4 = np.unwrap([rigid.angles(t)[1] for t in grid])
    extremes = sorted([grid[np.argmax(theta4)], grid[np.argmin(theta4)]])
    found = sorted(t["crank_angle_rad"] for t in toggles)
    assert np.allclose(found, extremes, atol=2 * (grid[1] - grid[0]))
    for t in toggles:
        theta3, theta4 = rigid.angles(t["crank_angle_rad"])
        # Collinear crank and coupler: sin(theta3 - theta2) = 0, with the expected sense.
        d = np.cos(theta3 - t["crank_angle_rad"])
        assert d == pytest.approx(1.0 if t["type"] == "A" else -1.0, abs=1e-12)
        assert abs(rigid.coefficients(t["crank_angle_rad"])[3]) < 1e-12


def test_toggle_angles_closed_form_for_table_7_1():
    """Type A: |O2 B| = a2 + a3, law of cosines in triangle O2 O4 B; branch K = -1 (B above)
    takes the positive angle."""
    summary = singularities_summary(table_7_1())
    beta_A = np.arccos((A1**2 + (A2 + A3) ** 2 - A4**2) / (2 * A1 * (A2 + A3)))
    beta_B = np.arccos((A1**2 + (A3 - A2) ** 2 - A4**2) / (2 * A1 * (A3 - A2)))
    expected = sorted([beta_A, (beta_B + np.pi) % (2 * np.pi)])
    assert np.allclose(summary["toggle_crank_angles_rad"], expected, atol=1e-12)
    assert summary["det_j_zero_crank_angles_rad"] == []   # a crank-rocker never has det J = 0
    assert summary["grashof_class"] == "crank-rocker"


def test_det_j_zeros_of_a_triple_rocker():
    """A non-Grashof linkage: the crank's range ends where coupler and rocker are collinear
    (det J = 0, eq. 7.2), at |A O4| = a3 + a4 or |a3 - a4|. Reference: law of cosines."""
    f = FourBar(1.0, LinkSpec(0.8, 0.2), LinkSpec(0.5, 0.2), LinkSpec(0.6, 0.2),
                full_rotation=False, branch=-1)
    rigid = RigidFourBar.from_fourbar(f)
    roots = rigid.jacobian_singularities()
    # |A O4| = a3 + a4 = 1.1: cos theta2 = (a1^2 + a2^2 - 1.1^2) / (2 a1 a2).
    c = (1.0 + 0.64 - 1.21) / 1.6
    expected = sorted([np.arccos(c), 2 * np.pi - np.arccos(c)])
    assert np.allclose(roots, expected, atol=1e-9)


def test_joint_masses_enter_the_inertia():
    """Moving the coupler's joint mass from B to A changes the rigid inertia by the known
    amount m_j (|v_B|^2 - |v_A|^2) / theta2_dot^2 (independent check of the mass bookkeeping)."""
    f = table_7_1(flexible=False)
    import dataclasses

    g = dataclasses.replace(f, coupler=dataclasses.replace(f.coupler, distal_mass=0.0,
                                                           proximal_mass=JOINT))
    rf, rg = RigidFourBar.from_fourbar(f), RigidFourBar.from_fourbar(g)
    theta2 = 0.7
    t3, t4, K3, K4, _, _ = rf.coefficients(theta2)
    vA = A2 * E @ e(theta2)
    vB = A4 * K4 * E @ e(t4)
    diff = rf.inertia_terms(theta2)[0] - rg.inertia_terms(theta2)[0]
    assert diff == pytest.approx(JOINT * (vB @ vB - vA @ vA), rel=1e-12)
