"""The compiled NOC-LQG step against the plain one (issue 6: "tests compare the two").

References: :meth:`NocLqgController.step` (plain NumPy, the definition); the rigid four-bar's
inverse dynamics (:class:`RigidFourBar`, a centre-of-mass formulation independent of the NOC)
for the reference torque; :func:`flexmech.mechanisms.fourbar.noc.noc` for the crank column.
Tolerances: both paths evaluate the same formulas in a different order, so they agree to
round-off amplified by the conditioning of the mass matrix (~1e3): 1e-10 relative.
"""

import math
import warnings

import numpy as np
import pytest

from flexmech.control.compiled_noc_lqg import (
    REFERENCE_CANNOT_CLOSE,
    ROW_ACCEL,
    ROW_FORCES,
    ROW_STATUS,
    ROW_TORQUE,
    compile_controller,
    noc_lqg_step,
    reference_rows,
    row_width,
)
from flexmech.control.digital import SamplingWarning
from flexmech.control.noc_lqg import NocLqgOptions, design_noc_lqg
from flexmech.errors import ConfigError
from flexmech.experiments.fourbar_loop import curvature_row
from flexmech.io.config import load_config
from flexmech.mechanisms.fourbar.compiled import compile_model, noc_crank_column, rigid_motion_forces
from flexmech.mechanisms.fourbar.dynamics import FourBarModel
from flexmech.mechanisms.fourbar.geometry import from_config
from flexmech.mechanisms.fourbar.kinematics import configuration
from flexmech.mechanisms.fourbar.noc import noc
from flexmech.mechanisms.fourbar.rigid import RigidFourBar
from flexmech.simulation.trajectories import CrankSpeedReference

T = 0.005


@pytest.fixture(scope="module")
def model():
    config = load_config(preset="cho1995-fourbar", overrides=["coupler.nodes=5", "rocker.nodes=5"])
    return FourBarModel(from_config(config))


def _design(model, **options):
    n = 2 * model.num_dof
    C = np.array([np.eye(n)[0], curvature_row(model, "coupler", 2),
                  curvature_row(model, "rocker", 2)])
    std = np.array([2 * math.pi / 4096 / math.sqrt(12), 2e-4, 2e-4])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SamplingWarning)
        return design_noc_lqg(model, CrankSpeedReference(2.4166, "spin-up", 0.5), C, std,
                              sample_time=T, options=NocLqgOptions(**options), input_limit=1.0)


def test_rigid_motion_forces_give_the_rigid_inverse_dynamics(model):
    fast = compile_model(model)
    rigid = RigidFourBar.from_fourbar(model.fourbar)
    controller = _design(model, schedule_points=1)
    r = model.num_dof
    w, mass, rhs = np.zeros((3, 3)), np.zeros((r, r)), np.zeros(r)
    for angle, rate, acc in [(0.0, 2.4166, 0.0), (1.3, -1.0, 4.0), (4.9, 5.0, -2.0)]:
        status, torque = rigid_motion_forces(angle, rate, acc, fast.data, w, mass, rhs)
        assert status == 0
        assert torque == pytest.approx(rigid.inverse_dynamics(angle, rate, acc), rel=1e-9)
        # The coupled terms at the undeformed state come out of the same assembly.
        phi, v = np.zeros(r), np.zeros(r)
        phi[0], v[0] = angle, rate
        terms = model.coupled(phi, v)
        np.testing.assert_allclose(mass, terms.mass, rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(rhs, terms.rhs, rtol=1e-10, atol=1e-12)
        # The dense rows of the plain decoupled forces, link by link.
        x_ref = np.zeros(2 * r)
        x_ref[0], x_ref[r] = angle, rate
        w_plain, _, _ = controller.reference_terms(x_ref, acc)
        starts = np.cumsum([0] + [3 + link.num_elastic for link in model.links])[:3]
        for i, start in enumerate(starts):
            np.testing.assert_allclose(w[i], w_plain[start:start + 3], rtol=1e-10, atol=1e-12)


def test_reference_rows_hold_the_terms_of_the_reference_alone(model):
    """The rows' terms against independent formulations: the rigid torque against the rigid
    four-bar's inverse dynamics, the reference accelerations against the plain model's
    coupled equations (eq. 4.61) solved by NumPy, ``w_r`` against the plain decoupled forces.

    Tolerances: the torque and ``w_r`` as in the rigid-forces test above (sums of the same
    products in another order); the accelerations are a solve with ``M''``, whose condition
    number at the undeformed reference is 1.8e4-3.8e5 (crank angles 0-4.5 rad, measured), so
    machine precision times it is <= 1e-10, and 1e-9 leaves a factor of ten."""
    controller = _design(model)
    fast = compile_controller(controller)
    rigid = RigidFourBar.from_fourbar(model.fourbar)
    r = model.num_dof
    times = np.array([0.0, 0.2, 0.37, 1.3])
    rows = fast.references(times)
    assert rows.shape == (4, row_width(r))
    starts = np.cumsum([0] + [3 + link.num_elastic for link in model.links])[:3]
    for t, row in zip(times, rows, strict=True):
        angle, rate, acc = controller.reference(t)
        np.testing.assert_allclose(row[:6], [angle, rate, acc, *controller.reference(t + T)])
        assert row[ROW_STATUS] == 0
        assert row[ROW_TORQUE] == pytest.approx(rigid.inverse_dynamics(angle, rate, acc), rel=1e-9)
        phi, v = np.zeros(r), np.zeros(r)
        phi[0], v[0] = angle, rate
        terms = model.coupled(phi, v)
        forcing = terms.rhs + row[ROW_TORQUE] * np.eye(r)[0]
        accel = row[ROW_ACCEL:ROW_ACCEL + r]
        np.testing.assert_allclose(accel, np.linalg.solve(terms.mass, forcing),
                                   rtol=1e-9, atol=1e-9 * np.max(np.abs(accel)))
        x_ref = np.zeros(2 * r)
        x_ref[0], x_ref[r] = angle, rate
        w_plain, _, _ = controller.reference_terms(x_ref, acc)
        for i, start in enumerate(starts):
            np.testing.assert_allclose(row[ROW_FORCES + 3 * i:ROW_FORCES + 3 * i + 3],
                                       w_plain[start:start + 3], rtol=1e-10, atol=1e-12)
    assert np.all(fast.references(times, terms=False)[:, ROW_STATUS:] == 0.0)


def test_reference_rows_of_the_quasi_static_reference(model):
    """With ``reference_deflection = "quasi-static"`` the rows carry the elastic reference at
    ``t`` and ``t + T`` (the plain :meth:`reference_state`, the same NumPy code: equal) and the
    accelerations of the plain coupled equations (eq. 4.67) at the deformed reference under the
    rigid torque (tolerance as for the undeformed accelerations above). The elastic columns:
    the same NumPy series, evaluated for all rows at once or for one: the matrix products sum
    in another order, equal to a few ulp of the largest entry (1e-13 relative)."""
    controller = _design(model, reference_deflection="quasi-static")
    fast = compile_controller(controller)
    r, ne = model.num_dof, model.num_elastic
    times = np.array([0.0, 0.2, 0.37, 1.3])
    rows = fast.references(times)
    assert rows.shape == (4, row_width(r))
    start = ROW_ACCEL + r
    for t, row in zip(times, rows, strict=True):
        x_ref, _ = controller.reference_state(t)
        x_next, _ = controller.reference_state(t + T)
        for columns, x in ((slice(start, start + 2 * ne), x_ref),
                           (slice(start + 2 * ne, None), x_next)):
            elastic = np.concatenate([x[1:r], x[r + 1:]])
            np.testing.assert_allclose(row[columns], elastic, rtol=1e-13,
                                       atol=1e-13 * np.max(np.abs(elastic)))
        assert row[ROW_STATUS] == 0
        accel = model.accelerations(x_ref[:r], x_ref[r:], row[ROW_TORQUE])
        np.testing.assert_allclose(row[ROW_ACCEL:ROW_ACCEL + r], accel, rtol=1e-9,
                                   atol=1e-9 * np.max(np.abs(accel)))
    assert np.any(rows[1:, start:] != 0.0)           # deformed once the spin-up has speed


def test_a_reference_that_cannot_close_is_flagged_and_stops_the_step(model):
    controller = _design(model, schedule_points=1)
    fast = compile_controller(controller)
    rows = fast.references(np.array([0.0]), terms=False)
    rows[0, 0] = np.nan                              # no configuration closes at a nan angle
    reference_rows(rows, fast.data, fast.plant.data)
    assert rows[0, ROW_STATUS] == REFERENCE_CANNOT_CLOSE
    xhat = controller.reset(np.zeros(2 * model.num_dof))
    status, u = noc_lqg_step(rows[0], controller.C @ xhat, xhat, fast.data, fast.plant.data,
                             np.empty_like(xhat))
    assert status == REFERENCE_CANNOT_CLOSE and math.isnan(u)
    with pytest.raises(ValueError, match="17 \\+ r"):          # the rows of the third session
        noc_lqg_step(rows[0, :6], controller.C @ xhat, xhat, fast.data, fast.plant.data,
                     np.empty_like(xhat))
    with pytest.raises(ValueError, match="17 \\+ r"):
        reference_rows(rows[:, :6].copy(), fast.data, fast.plant.data)


def test_crank_column_of_the_noc(model):
    fast = compile_model(model)
    r = model.num_dof
    rng = np.random.default_rng(4)
    col = np.zeros((3, 3))
    for angle in (0.3, 2.0, 5.1):
        phi = np.concatenate([[angle], 0.05 * rng.standard_normal(r - 1)])
        assert noc_crank_column(phi, fast.data, col) == 0
        N = noc(model.fourbar, configuration(model.fourbar, phi))
        starts = np.cumsum([0] + [3 + link.num_elastic for link in model.links])
        for i in range(3):
            np.testing.assert_allclose(col[i], N[starts[i]:starts[i] + 3, 0], rtol=1e-12, atol=1e-14)
            assert np.all(N[starts[i] + 3:starts[i + 1], 0] == 0.0)   # curvature rows


@pytest.mark.parametrize("estimator, predictor, deflection", [
    ("nonlinear", "rk4", "zero"), ("nonlinear", "etdrk4", "zero"), ("linear", "rk4", "zero"),
    ("nonlinear", "rk4", "quasi-static"), ("linear", "rk4", "quasi-static")])
def test_compiled_step_matches_the_plain_step(model, estimator, predictor, deflection):
    controller = _design(model, estimator=estimator, predictor=predictor,
                         reference_deflection=deflection)
    fast = compile_controller(controller)
    r = model.num_dof
    rng = np.random.default_rng(7)
    xhat = controller.reset(np.zeros(2 * r))
    # During the spin-up (acceleration), at and between scheduling angles, with deformed
    # estimates and innovations of the size the loop sees; the torque exceeds the 1 N m limit
    # in some of them (the predictor must see the clipped torque in both; asserted below).
    clipped = 0
    for t in (0.0, 0.1, 0.37, 1.0, 2.2):
        angle, rate, _ = controller.reference(t)
        x = np.zeros(2 * r)
        x[0], x[r] = angle + 0.01 * rng.standard_normal(), rate + 0.1 * rng.standard_normal()
        x[1:r] = 0.01 * rng.standard_normal(r - 1)
        x[r + 1:] = 0.5 * rng.standard_normal(r - 1)
        y = controller.C @ x + np.array([1e-3, 2e-3, -2e-3])
        u_plain, next_plain, _ = controller.step(t, y, x)
        u_fast, next_fast, _ = fast.step(t, y, x)
        assert u_fast[0] == pytest.approx(u_plain[0], rel=1e-10, abs=1e-12)
        np.testing.assert_allclose(next_fast, next_plain, rtol=1e-10,
                                   atol=1e-10 * np.max(np.abs(next_plain)))
        clipped += abs(u_plain[0]) > 1.0
    assert clipped > 0
    with pytest.raises(ConfigError, match="must be shaped"):      # the kernel checks no bounds
        fast.step(0.1, np.zeros(5), xhat)


@pytest.mark.parametrize("predictor", ["rk4", "etdrk4"])
def test_an_estimate_that_cannot_close_falls_back_alike(predictor):
    """Flexible crank, crank curvatures of 60 1/m at theta2 = pi: the crank tip leaves the
    reachable annulus (as in tests/mechanisms/fourbar/test_compiled.py), so both steps take
    ``N_r`` for the NOC filter and the linear prediction instead of the nonlinear one."""
    config = load_config(preset="cho1995-fourbar", overrides=[
        "crank.flexible=true", "crank.nodes=3", "coupler.nodes=3", "rocker.nodes=3"])
    model = FourBarModel(from_config(config))
    controller = _design(model, estimator="nonlinear", predictor=predictor, schedule_points=4)
    fast = compile_controller(controller)
    r = model.num_dof
    x = np.zeros(2 * r)
    x[0], x[r] = np.pi, 2.0
    x[1:1 + model.fourbar.num_elastic[0]] = 60.0
    assert noc_crank_column(x[:r], fast.plant.data, np.zeros((3, 3))) != 0   # cannot close
    y = controller.C @ x
    u_plain, next_plain, _ = controller.step(1.0, y, x)
    u_fast, next_fast, _ = fast.step(1.0, y, x)
    assert u_fast[0] == pytest.approx(u_plain[0], rel=1e-10, abs=1e-12)
    np.testing.assert_allclose(next_fast, next_plain, rtol=1e-10,
                               atol=1e-10 * np.max(np.abs(next_plain)))
