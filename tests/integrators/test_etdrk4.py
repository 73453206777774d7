"""The exponential integrator ETDRK4 (flexmech.integrators.etdrk4) against references that
are not its own output.

* The operators (:func:`flexmech.integrators.etdrk4.etdrk4_operators`) against the closed form of
  the undamped oscillator (``e^{hB} = [[cos wh, sin wh / w], [-w sin wh, cos wh]]``,
  ``h phi_1(hB) = int_0^h e^{sB} ds``) and against a Taylor series of the phi functions.
* The four-bar integrated over held-torque samples against the compiled DOPRI5 at rtol 1e-11:
  the error falls by ~2^4 per halving of the step (Cox and Matthews 2002: fourth order).
* The compiled step against the NumPy step (:func:`flexmech.integrators.etdrk4.etdrk4_step`).
* The closed loop with ETDRK4 against the same loop with DOPRI5.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from flexmech.errors import ConfigError
from flexmech.integrators import etdrk4 as exponential
from flexmech.integrators.dopri5 import dopri5
from flexmech.integrators.etdrk4 import etdrk4_operators, etdrk4_step
from flexmech.io.config import load_config
from flexmech.mechanisms.fourbar.compiled import compile_model
from flexmech.mechanisms.fourbar.dynamics import FourBarModel
from flexmech.mechanisms.fourbar.geometry import from_config
from flexmech.mechanisms.fourbar.terms import fourbar_torque_rhs, operator_table
from flexmech.simulation.sampled_data import OPERATOR_POINTS

SAMPLE = 0.005


def test_operators_of_the_undamped_oscillator_in_closed_form():
    w, h = 900.0, 0.005                        # the fastest mode of the 5-node links, h w = 4.5
    A, E2, P1h, E, F1, F2, F3 = etdrk4_operators(np.array([[0.0, 1.0], [-w * w, 0.0]]), h)
    for t, Et in ((h, E), (h / 2, E2)):
        c, s = math.cos(w * t), math.sin(w * t)
        np.testing.assert_allclose(Et, [[c, s / w], [-w * s, c]], rtol=0, atol=1e-12 * w)
    c, s = math.cos(w * h / 2), math.sin(w * h / 2)
    np.testing.assert_allclose(P1h[0], [s / w, (1 - c) / w ** 2], rtol=1e-11)


def test_operators_against_the_series_of_the_phi_functions():
    """``phi_k(Z) = sum_j Z^j / (j + k)!`` summed directly for a small ``h A`` (damped, with a
    rigid mode): the weights F1-F3 of Cox and Matthews (2002) eq. (29)."""
    A = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [0, 0, 0, 0], [0, -4.0, 0, -0.3]])
    h = 0.2
    Z = h * A

    def phi(k):
        out, term = np.zeros((4, 4)), np.eye(4)
        for j in range(30):
            out += term / math.factorial(j + k)
            term = term @ Z
        return out

    ops = etdrk4_operators(A, h)
    p1, p2, p3 = phi(1), phi(2), phi(3)
    np.testing.assert_allclose(ops[3], phi(0), atol=1e-14)
    np.testing.assert_allclose(ops[4], h * (p1 - 3 * p2 + 4 * p3), atol=1e-14)
    np.testing.assert_allclose(ops[5], h * (p2 - 2 * p3), atol=1e-14)
    np.testing.assert_allclose(ops[6], h * (4 * p3 - p2), atol=1e-14)


@pytest.mark.parametrize("angle, points, expected", [
    (0.0, 72, 0), (2 * math.pi - 1e-9, 72, 0), (2 * math.pi / 72 * 0.49, 72, 0),
    (2 * math.pi / 72 * 0.51, 72, 1), (-0.01, 72, 0), (-1.0, 4, 3), (123.0, 1, 0)])
def test_table_index_is_the_nearest_angle(angle, points, expected):
    assert exponential.table_index(angle, points) == expected


def _plant(nodes=3):
    config = load_config(preset="cho1995-fourbar",
                         overrides=[f"coupler.nodes={nodes}", f"rocker.nodes={nodes}"])
    return compile_model(FourBarModel(from_config(config)))


def _torque(k):
    t = k * SAMPLE
    return 0.4 * (1.0 - math.exp(-t)) + 0.15 * math.sin(2 * math.pi * 7.0 * t)


def _run(plant, steps, substeps=None, points=OPERATOR_POINTS):
    """States at the samples under the held-torque sequence: DOPRI5 at rtol 1e-11
    (``substeps`` None) or ETDRK4 with ``points`` tabulated angles."""
    n = 2 * plant.num_dof
    x = np.zeros(n)
    out = [x.copy()]
    work, stats = np.zeros((8, n)), np.zeros(3, dtype=np.int64)
    h = 0.0
    if substeps is not None:
        table = operator_table(plant, SAMPLE / substeps, points)
        scratch = exponential.scratch(n)
    for k in range(steps):
        if substeps is None:
            status, h = dopri5(fourbar_torque_rhs, x, k * SAMPLE, (k + 1) * SAMPLE, _torque(k),
                               plant.data, 1e-11, 1e-14, h, work, stats)
        else:
            ops = table[exponential.table_index(x[0], points)]
            status = exponential.etdrk4(None, x, k * SAMPLE, substeps, SAMPLE / substeps,
                                        _torque(k), plant.data, ops, scratch, stats)
        assert status == 0
        out.append(x.copy())
    return np.array(out), stats


def test_etdrk4_converges_at_fourth_order_on_the_fourbar():
    plant = _plant(3)
    steps = 60                                     # 0.3 s: the spin-up and the 7 Hz torque
    reference, _ = _run(plant, steps)
    r = plant.num_dof
    scale = np.max(np.abs(reference[:, 1:r]))
    errors = []
    for substeps in (1, 2, 4):
        states, stats = _run(plant, steps, substeps, points=720)
        assert stats[0] == 4 * substeps * steps and stats[1] == substeps * steps
        errors.append(np.max(np.abs(states[:, 1:r] - reference[:, 1:r])))
    # Fourth order: 16 per halving (measured 15.9 and 15.3; errors 5.3e-10, 3.3e-11, 2.2e-12
    # 1/m against a peak curvature of 2.9e-3 1/m).
    assert errors[0] / errors[1] > 12 and errors[1] / errors[2] > 12, errors
    assert errors[0] < 1e-6 * scale, (errors, scale)


def test_a_splitting_from_elsewhere_changes_the_accuracy_not_the_equations():
    """One tabulated angle (``A`` of the crank at 0 for the whole run) still integrates the
    same equations: the error stays a fraction of the signal, and finer tables make it smaller.
    Measured over 1 s (the crank turns 0.85 rad; peak curvature 0.11 1/m), two steps a sample:
    4.4e-7 with 1 angle, 1.06e-7 with 72, 9.3e-8 with 720."""
    plant = _plant(3)
    steps = 200
    reference, _ = _run(plant, steps)
    r = plant.num_dof
    scale = np.max(np.abs(reference[:, 1:r]))
    errors = [np.max(np.abs(_run(plant, steps, 2, points=points)[0][:, 1:r] - reference[:, 1:r]))
              for points in (1, 72, 720)]
    # Deterministic (no noise): 720 angles beat 72 by 12 % here, 72 beat 1 by a factor 4.
    assert errors[2] < errors[1] < errors[0] < 1e-5 * scale, (errors, scale)


def _loop_config(integrator, substeps=1, extra=()):
    return load_config(preset="cho1995-fourbar", overrides=[
        "coupler.nodes=3", "rocker.nodes=3", "simulation.duration=0.6",
        "simulation.settling_time=0.3", "simulation.rtol=1e-10", "simulation.atol=1e-13",
        f'simulation.integrator="{integrator}"', f"simulation.substeps={substeps}",
        "controller.schedule_points=12", 'simulation.plant="design"',
        # The thesis' zero reference deflection: with 12 scheduling angles on 3-node links the
        # quasi-static reference saturates the start-up step longer, and the saturated loop
        # amplifies the integrators' differences; the comparison is of the integrators.
        'controller.reference_deflection="zero"',
        "simulation.tracking_limit=1e9", "simulation.saturation_limit=1.0", *extra])


@pytest.mark.parametrize("controller", ["noc-lqg", "pid"])
def test_closed_loop_with_etdrk4_matches_dopri5(controller):
    """Same controller, sensors and noise; the plants differ by the integration error only.
    Two ETDRK4 steps a sample (measured: curvatures within 1.3-1.7e-5 of their peak, crank
    angle within 8e-6 rad, the same quantized measurements and torques). With one step a sample
    a count of the 1.5 mrad encoder flips and the runs part (3 % of the peak): the loop's
    sensitivity, not the integrator's accuracy, which the tests above measure."""
    import warnings

    from flexmech.control.digital import SamplingWarning
    from flexmech.experiments.fourbar_config import run_from_config

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SamplingWarning)
        ref = run_from_config(_loop_config("dopri5"), controller=controller)
        etd = run_from_config(_loop_config("etdrk4", 2), controller=controller)
    for link in ("coupler", "rocker"):
        peak = np.max(np.abs(ref.curvatures[link]))
        assert np.max(np.abs(etd.curvatures[link] - ref.curvatures[link])) < 1e-4 * peak
    np.testing.assert_allclose(etd.states[:, 0], ref.states[:, 0], rtol=0, atol=5e-5)
    # The controllers see the same quantized measurements, so they command the same torques
    # (measured difference 0.0 for both); 1e-6 N m of the 5 N m limit leaves only round-off.
    np.testing.assert_allclose(etd.torque, ref.torque, rtol=0, atol=1e-6)
    assert etd.metrics["rhs_evaluations"] == 8 * etd.torque.size


def test_integrator_options_are_checked():
    from flexmech.experiments.fourbar_config import run_from_config

    with pytest.raises(ConfigError, match="simulation.integrator"):
        run_from_config(_loop_config("rk45"))
    with pytest.raises(ConfigError, match="simulation.integrator"):
        run_from_config(_loop_config("etdrk4", extra=['simulation.backend="plain"']))
    with pytest.raises(ConfigError, match="simulation.substeps"):
        run_from_config(_loop_config("etdrk4", 0))
    with pytest.raises(ConfigError, match="simulation.operator_points"):
        run_from_config(_loop_config("etdrk4", extra=["simulation.operator_points=0"]))


def test_numpy_step_matches_the_compiled_step():
    plant = _plant(3)
    n = 2 * plant.num_dof
    x = np.zeros(n)
    x[0], x[n // 2] = 0.4, 2.0
    x[1:n // 2] = 1e-3
    ops = operator_table(plant, SAMPLE, 72)[4]
    scratch = exponential.scratch(n)
    plain = etdrk4_step(lambda z: plant.model.torque_dynamics(0.0, z, 0.3), x, ops)
    fast = x.copy()
    assert exponential.etdrk4(None, fast, 0.0, 1, SAMPLE, 0.3, plant.data, ops, scratch,
                              np.zeros(2, dtype=np.int64)) == 0
    np.testing.assert_allclose(fast, plain, rtol=1e-11, atol=1e-13)


@pytest.mark.parametrize("prescribed", [False, True])
def test_modal_operators_match_the_expm_of_the_whole_splitting(prescribed):
    """:func:`modal_etdrk4_operators` (SciPy ``eigh`` + 2x2 squaring per mode) against
    :func:`etdrk4_operators` (SciPy ``expm`` of the (4m)-square block of the full ``A``) for the
    undamped 5-node four-bar, whose modal splitting is ``A`` itself: 1e-9 of each operator's
    largest entry (the exponential's own accuracy at ``||hA||`` ~ 1e4)."""
    from flexmech.integrators.etdrk4 import modal_etdrk4_operators

    plant = _plant(5)
    model, r = plant.model, plant.num_dof
    table = operator_table(plant, SAMPLE, 4, prescribed=prescribed)
    for j, angle in enumerate((0.0, math.pi / 2, math.pi, 3 * math.pi / 2)):
        phi = np.zeros(r)
        phi[0] = angle
        A = model.linearized_jacobian(phi, np.zeros(r), prescribed=prescribed)
        ref = etdrk4_operators(A, SAMPLE)
        for k in range(7):
            scale = np.max(np.abs(ref[k]))
            assert np.max(np.abs(table[j, k] - ref[k])) <= 1e-9 * scale, (angle, k)
    # A damped system whose damping is not modal: the diagonal of V^T D V is kept. The reference
    # builds that modal A by the same rule, so this checks the exponentials, not the rule (which
    # only splits the equations: the remainder g carries the rest).
    M, K = np.diag([2.0, 1.0]), np.array([[3.0, -1.0], [-1.0, 1.0]])
    D = np.array([[0.0, 0.1], [0.1, 0.0]])
    ops = modal_etdrk4_operators(M, K, D, 0.1)
    lam, V = scipy.linalg.eigh(K, M)
    c = np.diag(V.T @ D @ V)
    A_modal = np.block([[np.zeros((2, 2)), np.eye(2)],
                        [-V @ np.diag(lam) @ V.T @ M, -V @ np.diag(c) @ V.T @ M]])
    np.testing.assert_allclose(ops, etdrk4_operators(A_modal, 0.1), atol=1e-13)
