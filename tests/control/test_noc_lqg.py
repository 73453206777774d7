"""The NOC-LQG controller of Fig. 6.1 (Secs. 6.2-6.3).

References: the rigid four-bar's inverse dynamics by the power balance
(:class:`~flexmech.mechanisms.fourbar.rigid.RigidFourBar`, itself checked against a
Lagrange-multiplier formulation) for the NOC-filtered feedforward; the generalized symmetric
eigenproblem ``K'' x = w^2 M'' x`` (scipy.linalg.eigh) for the design model; SciPy's shift-form
DARE against the Euler Riccati iteration (``S_e = S_q``, ``H_e = H_q / T``, eq. 6.16); the
discrete-time stability criterion (spectral radius < 1) for the frozen LQG loops, and the
separation principle (the loop on its own design model has the eigenvalues of the LQ loop and of
the estimator) for the frozen loop on another plant.
"""

import dataclasses
import math
import warnings

import numpy as np
import pytest
import scipy.linalg

from flexmech.control.compensator import sampled_closed_loop
from flexmech.control.digital import SamplingWarning, digital_kalman, digital_lqr, resonances
from flexmech.control.noc_lqg import (
    NocLqgOptions,
    bryson_weights,
    design_noc_lqg,
    linear_model,
    process_noise_input,
    table_points,
)
from flexmech.control.noc_robustness import (
    frozen_compensator,
    frozen_plant,
    frozen_spectral_radii,
)
from flexmech.errors import ConfigError, DesignError
from flexmech.experiments.fourbar_loop import LINK_NAMES, curvature_row, curvature_row_at
from flexmech.io.config import load_config, plant_config
from flexmech.mechanisms.fourbar.dynamics import FourBarModel
from flexmech.mechanisms.fourbar.geometry import from_config
from flexmech.mechanisms.fourbar.rigid import RigidFourBar
from flexmech.simulation.trajectories import CrankSpeedReference

T = 0.005


def _model(nodes):
    config = load_config(preset="cho1995-fourbar",
                         overrides=[f"coupler.nodes={nodes}", f"rocker.nodes={nodes}"])
    return FourBarModel(from_config(config))


@pytest.fixture(scope="module")
def model3():
    return _model(3)


def _outputs(model, nodes):
    n = 2 * model.num_dof
    mid = (nodes - 1) // 2
    C = np.array([np.eye(n)[0], curvature_row(model, "coupler", mid),
                  curvature_row(model, "rocker", mid)])
    return C, np.array([2 * math.pi / 4096 / math.sqrt(12), 2e-4, 2e-4])


def _design(model, nodes, **options):
    C, std = _outputs(model, nodes)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SamplingWarning)
        return design_noc_lqg(model, CrankSpeedReference(2.4166), C, std, sample_time=T,
                              options=NocLqgOptions(**options))


def test_noc_filtered_reference_forces_are_the_rigid_inverse_dynamics(model3):
    # p^T N_r^T w_r, w_r the decoupled forces of the rigid motion: the constraint forces drop
    # out (eq. 4.60) and what remains is the torque of the rigid four-bar (power balance).
    controller = _design(model3, 3, schedule_points=1)
    rigid = RigidFourBar.from_fourbar(model3.fourbar)
    r = model3.num_dof
    for angle, rate, acc in [(0.0, 2.4166, 0.0), (1.3, -1.0, 4.0), (4.9, 5.0, -2.0),
                             (6.2, 2.4166, 0.5)]:
        x_ref = np.zeros(2 * r)
        x_ref[0], x_ref[r] = angle, rate
        _, torque, _ = controller.reference_terms(x_ref, acc)
        expected = rigid.inverse_dynamics(angle, rate, acc)
        assert torque == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_design_model_resonances_solve_the_projected_eigenproblem(model3):
    # M'' phi_dd + K'' phi = 0 with K'' = diag(0, Omega) (eq. 6.1 projected by the NOC).
    for angle in (0.0, 2.0, 5.5):
        A, B = linear_model(model3, angle)
        phi = np.zeros(model3.num_dof)
        phi[0] = angle
        mass = model3.coupled(phi, np.zeros_like(phi)).mass
        stiffness = scipy.linalg.block_diag([[0.0]], model3.elastic_stiffness)
        squared = scipy.linalg.eigh(stiffness, mass, eigvals_only=True)
        expected = np.sqrt(np.sort(squared[squared > 1e-9 * squared.max()]))
        assert resonances(A) == pytest.approx(expected, rel=1e-9)
        # B = [0; M''^-1 p]: the unit torque's accelerations.
        assert B[model3.num_dof:] == pytest.approx(np.linalg.solve(mass, np.eye(len(phi))[0]))


def test_shift_dare_and_euler_riccati_give_the_same_gains(model3):
    A, B = linear_model(model3, 1.0)
    Q, R = bryson_weights(model3, NocLqgOptions())
    shift = digital_lqr(A, B[:, None], Q, R, T, operator="shift", check=False)
    euler = digital_lqr(A, B[:, None], Q, R, T, operator="euler", check=False)
    assert shift.K == pytest.approx(euler.K, rel=1e-7)
    C, std = _outputs(model3, 3)
    V = np.diag(std**2) * T
    kf_q = digital_kalman(A, C, np.eye(1) * 1e-6, V, T, G=B[:, None], operator="shift",
                          check=False)
    kf_e = digital_kalman(A, C, np.eye(1) * 1e-6, V, T, G=B[:, None], operator="euler",
                          check=False)
    assert kf_q.H / T == pytest.approx(kf_e.H, rel=1e-6)           # eq. 6.16


def test_schedule_interpolates_periodically(model3):
    controller = _design(model3, 3, schedule_points=4)
    grid = controller.angles
    K1 = controller.schedule(grid[1])[3]
    assert K1 == pytest.approx(controller.K[1])
    assert controller.schedule(grid[1] + 2 * math.pi)[3] == pytest.approx(K1)
    halfway = controller.schedule(0.5 * (grid[3] + 2 * math.pi))[3]   # between the last and 0
    assert halfway == pytest.approx(0.5 * (controller.K[3] + controller.K[0]))


def test_frozen_loops_are_stable_at_every_scheduling_angle():
    # 5 nodes at 200 Hz: below twice the 130-143 Hz third modes, yet each frozen design
    # (predictor-form LQG with the Euler gains, eq. 6.10 and 6.22) has spectral radius < 1.
    model = _model(5)
    controller = _design(model, 5, schedule_points=6)
    C = controller.C
    n = controller.num_states
    for s in range(controller.angles.size):
        Aq = np.eye(n) + T * controller.A_e[s]
        Bq = T * controller.E_e[s] @ controller.B[s][:, None]
        K = controller.K[s][None, :]
        H = T * controller.H[s]
        loop = np.block([[Aq, -Bq @ K], [H @ C, Aq - Bq @ K - H @ C]])
        assert np.max(np.abs(np.linalg.eigvals(loop))) < 1.0


def test_slow_sampling_warns_and_aliasing_is_refused(model3):
    C, std = _outputs(model3, 3)
    reference = CrankSpeedReference(2.4166)
    w = resonances(linear_model(model3, 0.0)[0])
    with pytest.warns(SamplingWarning, match="slower than twice the highest resonance"):
        design_noc_lqg(model3, reference, C, std, sample_time=0.05,
                       options=NocLqgOptions(schedule_points=1))
    with pytest.raises(DesignError, match="scheduling crank angle.*aliased"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SamplingWarning)
            design_noc_lqg(model3, reference, C, std, sample_time=math.pi / w[0],
                           options=NocLqgOptions(schedule_points=1))


def test_options_report_every_problem():
    with pytest.raises(ConfigError) as info:
        NocLqgOptions(max_torque=-1.0, estimator="oracle", schedule_points=0,
                      reference_deflection="static")
    text = str(info.value)
    assert "controller.max_torque" in text and "controller.estimator" in text
    assert "controller.schedule_points" in text and "controller.reference_deflection" in text


def test_quasi_static_reference_is_the_quasi_static_deflection(model3):
    """The elastic reference state of ``reference_deflection = "quasi-static"`` against
    :meth:`FourBarModel.quasi_static_deflection` (a Newton solve, checked here by its defining
    residual: the prescribed-motion accelerations of eq. 4.67 vanish).

    Tolerances: the scheduling angles are among the table's (``table_points``), where the table
    is the solve itself and the trigonometric interpolant reproduces its samples to round-off
    (FFT and inverse of 72 values: 1e-12).
    ``q_r_dot`` against the central difference of ``quasi_static_deflection`` (step 1e-4 rad:
    truncation ~1e-8 relative) times the speed: the derivative of the interpolant of the 72
    table samples differs by 1.5e-6 of the largest rate over the turn (measured; 36 samples
    gave 6.5e-3), so 1e-4. The speed^2 scaling against the solve at 1.45 and 3.38 rad/s: measured 0.07 % / 0.11 %
    of the largest deflection (the geometric and kinematic nonlinearity of the load), so 0.5 %."""
    W = 2.4166
    controller = _design(model3, 3, reference_deflection="quasi-static")
    zero = _design(model3, 3, schedule_points=4)
    r = model3.num_dof
    assert controller.deflection_speed == W
    assert controller.deflection_table.shape == (72, r - 1)
    assert [table_points(S) for S in (1, 12, 36, 50, 144)] == [72, 72, 72, 100, 144]
    h = 1e-4
    rates = np.array([(model3.quasi_static_deflection(a + h, W)
                       - model3.quasi_static_deflection(a - h, W)) / (2 * h) * W
                      for a in controller.angles])
    for angle, rate in zip(controller.angles[::5], rates[::5], strict=True):
        x, acc = controller.reference_state(angle / W)   # step from theta2 = 0: theta2_r = W t
        assert x[0] == pytest.approx(angle, rel=1e-12) and x[r] == W and acc == 0.0
        q_s = model3.quasi_static_deflection(angle, W)
        np.testing.assert_allclose(x[1:r], q_s, rtol=1e-12, atol=1e-12 * np.max(np.abs(q_s)))
        residual = model3.prescribed_accelerations((angle, W, 0.0), x[1:r], np.zeros(r - 1))[0]
        undeformed = model3.prescribed_accelerations((angle, W, 0.0), np.zeros(r - 1),
                                                     np.zeros(r - 1))[0]
        assert np.max(np.abs(residual)) < 1e-8 * np.max(np.abs(undeformed))
        np.testing.assert_allclose(x[r + 1:], rate, atol=1e-4 * np.max(np.abs(rates)))
        # The thesis' reference: undeformed links.
        x_zero, _ = zero.reference_state(angle / W)
        assert np.all(x_zero[1:r] == 0.0) and np.all(x_zero[r + 1:] == 0.0)
    for speed in (1.45, 3.38):
        angles = controller.angles
        q, _ = controller.reference_deflection(angles, np.full(angles.size, speed),
                                               np.zeros(angles.size))
        exact = np.array([model3.quasi_static_deflection(a, speed) for a in angles])
        np.testing.assert_allclose(q, exact, atol=5e-3 * np.max(np.abs(exact)))
    with pytest.raises(ConfigError, match="deflection_table"):
        dataclasses.replace(zero, deflection_table=controller.deflection_table)


# ---------------------------------------------------------------- robustness to parameter errors
def _plant(mass_error, stiffness_error):
    """The 5-node plant of the issue: the design model's links with mass per length and EI off."""
    config = load_config(preset="cho1995-fourbar", overrides=[
        "plant.coupler.nodes=5", "plant.rocker.nodes=5",
        "plant.mechanism.chord_shortening=false",
        f"plant.error.mass_per_length={mass_error}",
        f"plant.error.flexural_rigidity={stiffness_error}"])
    return FourBarModel(from_config(plant_config(config)))


def _measurements_on(design, plant):
    """The controller's channels (encoder, midspan gauges of the design's node 2) on ``plant``."""
    rows = [np.eye(2 * plant.num_dof)[0]]
    for link in ("coupler", "rocker"):
        beam = design.fourbar.beams[LINK_NAMES.index(link)]
        rows.append(curvature_row_at(plant, link, beam.x[2]))
    return np.array(rows)


@pytest.fixture(scope="module")
def model5():
    return _model(5)


def test_frozen_loop_on_its_design_model_separates(model5):
    # Separation principle: on the design model the frozen loop's eigenvalues are those of
    # 1 + T (A_e - B_e K) and of 1 + T (A_e - H_e C); both sets computed here independently.
    controller = _design(model5, 5, schedule_points=1)
    compensator = frozen_compensator(controller, 0)
    plant = frozen_plant(model5, float(controller.angles[0]), controller.C)
    loop = np.linalg.eigvals(sampled_closed_loop(plant, compensator))
    n = controller.num_states
    A_e, B_e, K, H = compensator.A_e, compensator.B_e, compensator.K, compensator.H_e
    expected = np.concatenate([np.linalg.eigvals(np.eye(n) + T * (A_e - B_e @ K)),
                               np.linalg.eigvals(np.eye(n) + T * (A_e - H @ controller.C))])
    # Sorted on the real then imaginary part; 1e-9 allows the eigensolver's rounding on a
    # 28 x 28 matrix whose entries span 1e-6 to 1e3 (ZOH exactly equals 1 + T A_e on a model).
    key = lambda z: np.lexsort((np.round(z.imag, 6), np.round(z.real, 6)))
    assert loop[key(loop)] == pytest.approx(expected[key(expected)], abs=1e-9)


def test_torque_noise_enters_the_rigid_body_mode_or_the_actuator(model3):
    # The rigid-body mode of M'' v_dot + diag(0, Omega) phi = p tau is e_0, so a torque d gives
    # it the acceleration d / M''_00; through the actuator it is M''^-1 p d (linear_model's B).
    r = model3.num_dof
    angle = 1.3
    phi = np.zeros(r)
    phi[0] = angle
    inertia = model3.coupled(phi, np.zeros(r)).mass[0, 0]
    rigid = process_noise_input(model3, angle, NocLqgOptions())
    assert rigid[:, 0] == pytest.approx(np.eye(2 * r)[r] / inertia, rel=1e-12)
    actuator = process_noise_input(model3, angle, NocLqgOptions(torque_noise_input="actuator"))
    assert actuator[:, 0] == pytest.approx(linear_model(model3, angle)[1], rel=1e-12)
    assert rigid[:, 1:] == pytest.approx(actuator[:, 1:])
    assert rigid[r + 1:, 1:] == pytest.approx(np.eye(model3.num_elastic))


@pytest.mark.parametrize("mass_error, stiffness_error",
                         [(0.1, 0.1), (0.1, -0.1), (-0.1, 0.1), (-0.1, -0.1)])
def test_frozen_loops_hold_ten_percent_mass_and_stiffness_errors(model5, mass_error,
                                                                   stiffness_error):
    """The preset's design (torque disturbance on the rigid-body mode) is stable at every
    scheduling angle on the 5-node plant with mass per length and EI each 10 % off; the earlier
    design (the disturbance through the actuator, i.e. into every elastic mode) is not where the
    two errors move the frequencies (``sqrt(EI / m)``: -9.5 % and +10.6 %).

    Measured at 12 angles (largest radius): preset design 0.9929 / 0.9977 / 0.9975 / 0.9929,
    earlier 0.9913 / 1.0375 / 1.0502 / 0.9908 for (m, EI) = (+, +), (+, -), (-, +), (-, -).
    The criterion is the discrete-time one itself (< 1); the 10 s simulations of the same plants
    (control/noc_lqg.py notes) agree: the earlier design loses tracking on (+, -) and (-, +).
    """
    plant = _plant(mass_error, stiffness_error)
    measurements = _measurements_on(model5, plant)
    chosen = frozen_spectral_radii(_design(model5, 5, schedule_points=12), plant, measurements)
    assert chosen.max() < 1.0
    if mass_error * stiffness_error < 0:      # the frequencies move: the earlier design fails
        earlier = _design(model5, 5, schedule_points=12, torque_noise_input="actuator")
        assert frozen_spectral_radii(earlier, plant, measurements).max() > 1.0
