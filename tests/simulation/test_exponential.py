"""The exponential integrator ETDRK4 (flexmech.simulation.exponential) against references that
are not its own output.

* The per-mode matrix functions against SciPy's ``expm`` of the augmented block matrix
  (Higham, *Functions of Matrices*, Thm. 10.40) and against the closed form of the undamped
  oscillator (``e^{tB} = [[cos wt, sin wt / w], [-w sin wt, cos wt]]``).
* The four-bar integrated over held-torque samples against the compiled DOPRI5 at rtol 1e-11:
  the error falls by ~2^4 per halving of the step (Cox and Matthews 2002: fourth order).
* The closed loop with ETDRK4 against the same loop with DOPRI5.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from flexmech.errors import ConfigError
from flexmech.io.config import load_config
from flexmech.mechanisms.fourbar.compiled import compile_model
from flexmech.mechanisms.fourbar.dynamics import FourBarModel
from flexmech.mechanisms.fourbar.geometry import from_config
from flexmech.simulation import exponential
from flexmech.simulation.integrators import NOT_FINITE, dopri5, fourbar_torque_rhs

SAMPLE = 0.005


def _augmented_reference(lam, damp, t):
    """``[e^{tB}, t phi1, t^2 phi2, t^3 phi3]`` from SciPy's expm of the 8x8 block matrix."""
    Z = np.zeros((8, 8))
    Z[:2, :2] = t * np.array([[0.0, 1.0], [-lam, -damp]])
    for b in range(3):
        Z[2 * b:2 * b + 2, 2 * b + 2:2 * b + 4] = t * np.eye(2)
    E = scipy.linalg.expm(Z)
    return np.array([E[:2, 2 * k:2 * k + 2] for k in range(4)])


@pytest.mark.parametrize("lam, damp, h", [
    (0.0, 0.0, 0.005),            # the rigid crank mode: nilpotent B
    (900.0 ** 2, 0.0, 0.005),     # the fastest mode of the 5-node links, h w = 4.5
    (4000.0 ** 2, 0.0, 0.005),    # h w = 20: many squarings
    (300.0 ** 2, 60.0, 0.005),    # damped
    (1.0, 50.0, 0.01),            # overdamped
    (1e-9, 0.0, 0.005),           # nearly rigid (a round-off eigenvalue)
])
def test_mode_phis_match_scipy_expm_of_the_augmented_matrix(lam, damp, h):
    out = np.empty((2, 4, 2, 2))
    exponential.mode_phis(lam, damp, h, out)
    for m, t in enumerate((0.5 * h, h)):
        ref = _augmented_reference(lam, damp, t)
        scale = np.max(np.abs(ref), axis=(1, 2), keepdims=True)
        assert np.all(np.abs(out[m] - ref) <= 1e-12 * scale), (m, out[m] - ref)


def test_mode_phis_of_the_undamped_oscillator_in_closed_form():
    w, h = 900.0, 0.005
    out = np.empty((2, 4, 2, 2))
    exponential.mode_phis(w * w, 0.0, h, out)
    c, s = math.cos(w * h), math.sin(w * h)
    np.testing.assert_allclose(out[1, 0], [[c, s / w], [-w * s, c]], rtol=0, atol=1e-12 * w)
    # t phi1(tB) = int_0^t e^{sB} ds: first row [sin wt / w, (1 - cos wt) / w^2]
    np.testing.assert_allclose(out[1, 1, 0], [s / w, (1 - c) / w ** 2], rtol=1e-11)


def test_mode_phis_refuses_a_non_finite_step_instead_of_looping():
    out = np.zeros((2, 4, 2, 2))
    exponential.mode_phis(1.0, 0.0, math.inf, out)
    assert np.all(np.isnan(out))


def _plant(nodes=3):
    config = load_config(preset="cho1995-fourbar",
                         overrides=[f"coupler.nodes={nodes}", f"rocker.nodes={nodes}"])
    return compile_model(FourBarModel(from_config(config)))


def _torque(k):
    t = k * SAMPLE
    return 0.4 * (1.0 - math.exp(-t)) + 0.15 * math.sin(2 * math.pi * 7.0 * t)


def _run(plant, steps, substeps=None, refresh_angle=0.05):
    """States at the samples under the held-torque sequence: DOPRI5 at rtol 1e-11
    (``substeps`` None) or ETDRK4."""
    n = 2 * plant.num_dof
    x = np.zeros(n)
    out = [x.copy()]
    ops, scratch = exponential.workspace(n)
    work, stats = np.zeros((8, n)), np.zeros(3, dtype=np.int64)
    h, refreshed = 0.0, 0.0
    for k in range(steps):
        if substeps is None:
            status, h = dopri5(fourbar_torque_rhs, x, k * SAMPLE, (k + 1) * SAMPLE, _torque(k),
                               plant.data, 1e-11, 1e-14, h, work, stats)
        else:
            if k == 0 or not abs(x[0] - refreshed) <= refresh_angle:
                assert exponential.refresh(x, SAMPLE / substeps, plant.data, ops) == 0
                refreshed = x[0]
            status = exponential.etdrk4(x, substeps, _torque(k), plant.data, ops, scratch, stats)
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
        states, stats = _run(plant, steps, substeps, refresh_angle=0.0)
        assert stats[0] == 4 * substeps * steps and stats[1] == substeps * steps
        errors.append(np.max(np.abs(states[:, 1:r] - reference[:, 1:r])))
    # Fourth order: 16 per halving (measured 15.9 and 15.3; errors 5.3e-10, 3.3e-11, 2.2e-12
    # 1/m against a peak curvature of 2.9e-3 1/m).
    assert errors[0] / errors[1] > 12 and errors[1] / errors[2] > 12, errors
    assert errors[0] < 1e-6 * scale, (errors, scale)


def test_an_older_splitting_changes_the_accuracy_not_the_equations():
    """``A`` from the start state for the whole run (never refreshed) still integrates the
    same equations: the error stays a fraction of the signal and refreshing makes it smaller."""
    plant = _plant(3)
    steps = 60
    reference, _ = _run(plant, steps)
    r = plant.num_dof
    scale = np.max(np.abs(reference[:, 1:r]))
    stale, _ = _run(plant, steps, 2, refresh_angle=math.inf)
    fresh, _ = _run(plant, steps, 2, refresh_angle=0.0)
    err_stale = np.max(np.abs(stale[:, 1:r] - reference[:, 1:r]))
    err_fresh = np.max(np.abs(fresh[:, 1:r] - reference[:, 1:r]))
    # Measured: 3.3e-11 refreshed at every sample, 9.4e-11 never (peak 2.9e-3 1/m).
    assert err_fresh < err_stale < 1e-6 * scale


def test_refresh_reports_a_bad_step_by_status():
    plant = _plant(3)
    ops, _ = exponential.workspace(2 * plant.num_dof)
    x = np.zeros(2 * plant.num_dof)
    assert exponential.refresh(x, math.inf, plant.data, ops) == NOT_FINITE
    assert exponential.refresh(x, 0.0, plant.data, ops) == NOT_FINITE
    assert exponential.refresh(x, 0.005, plant.data, ops) == 0


def _loop_config(integrator, substeps=1, extra=()):
    return load_config(preset="cho1995-fourbar", overrides=[
        "coupler.nodes=3", "rocker.nodes=3", "simulation.duration=0.6",
        "simulation.settling_time=0.3", "simulation.rtol=1e-10", "simulation.atol=1e-13",
        f'simulation.integrator="{integrator}"', f"simulation.substeps={substeps}",
        "controller.schedule_points=12", *extra])


@pytest.mark.parametrize("controller", ["noc-lqg", "pid"])
def test_closed_loop_with_etdrk4_matches_dopri5(controller):
    """Same controller, sensors and noise; the plants differ by the integration error only.
    Two ETDRK4 steps a sample (measured: curvatures within 1.4-1.8e-5 of their peak, crank
    angle within 8e-6 rad, the same quantized measurements and torques). With one step a sample
    a count of the 1.5 mrad encoder flips and the runs part (3 % of the peak): the loop's
    sensitivity, not the integrator's accuracy, which the tests above measure."""
    import warnings

    from flexmech.control.digital import SamplingWarning
    from flexmech.simulation.fourbar_loop import run_from_config

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SamplingWarning)
        ref = run_from_config(_loop_config("dopri5"), controller=controller)
        etd = run_from_config(_loop_config("etdrk4", 2), controller=controller)
    for link in ("coupler", "rocker"):
        peak = np.max(np.abs(ref.curvatures[link]))
        assert np.max(np.abs(etd.curvatures[link] - ref.curvatures[link])) < 1e-4 * peak
    np.testing.assert_allclose(etd.states[:, 0], ref.states[:, 0], rtol=0, atol=5e-5)
    np.testing.assert_allclose(etd.torque, ref.torque, rtol=0, atol=1e-6)
    assert etd.metrics["rhs_evaluations"] == 8 * etd.torque.size


def test_integrator_options_are_checked():
    from flexmech.simulation.fourbar_loop import run_from_config

    with pytest.raises(ConfigError, match="simulation.integrator"):
        run_from_config(_loop_config("rk45"))
    with pytest.raises(ConfigError, match="simulation.integrator"):
        run_from_config(_loop_config("etdrk4", extra=['simulation.backend="plain"']))
    with pytest.raises(ConfigError, match="simulation.substeps"):
        run_from_config(_loop_config("etdrk4", 0))


def test_compiled_operators_match_scipy_expm_of_the_whole_splitting():
    """:func:`exponential.refresh` (modes, 2x2 squaring) against
    :func:`flexmech.control.sampling.etdrk4_operators` (SciPy's expm of the (4n, 4n) block of
    the full ``A``): undamped links, so the modal splitting is ``A`` itself."""
    from flexmech.control.noc_lqg import linear_model
    from flexmech.control.sampling import etdrk4_operators

    plant = _plant(5)
    n = 2 * plant.num_dof
    for angle in (0.0, 1.3, 4.0):
        x = np.zeros(n)
        x[0] = angle
        ops, _ = exponential.workspace(n)
        assert exponential.refresh(x, SAMPLE, plant.data, ops) == 0
        A, _ = linear_model(plant.model, angle)
        ref = etdrk4_operators(A, SAMPLE)
        for k in range(exponential.NUM_OPERATORS):
            scale = np.max(np.abs(ref[k]))
            assert np.max(np.abs(ops[k] - ref[k])) <= 1e-9 * scale, k


def test_numpy_step_matches_the_compiled_step():
    from flexmech.control.sampling import etdrk4_step

    plant = _plant(3)
    n = 2 * plant.num_dof
    x = np.zeros(n)
    x[0], x[n // 2] = 0.4, 2.0
    x[1:n // 2] = 1e-3
    ops, scratch = exponential.workspace(n)
    assert exponential.refresh(x, SAMPLE, plant.data, ops) == 0
    plain = etdrk4_step(lambda z: plant.model.torque_dynamics(0.0, z, 0.3), x, ops)
    fast = x.copy()
    assert exponential.etdrk4(fast, 1, 0.3, plant.data, ops, scratch,
                              np.zeros(2, dtype=np.int64)) == 0
    np.testing.assert_allclose(fast, plain, rtol=1e-11, atol=1e-13)
