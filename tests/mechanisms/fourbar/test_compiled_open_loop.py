"""The compiled prescribed-crank open loop agrees with the plain one (issue 6, B3).

Reference: :func:`flexmech.simulation.open_loop.simulate` with the plain backend
(``solve_ivp`` DOP853 on the NumPy model, checked against independent formulations in
test_fourbar_dynamics.py), and :class:`SpinUpProfile` for the compiled spin-up formula.
Tolerances: both backends integrate the same ODE at rtol 1e-10 / atol 1e-12 with different
schemes (DOP853 with dense output vs DOPRI5 stopping at every output time), so they differ by
their global errors: measured 1e-11 (angles, curvatures), 1e-9 (rates) and 2e-10 (torque) of
the largest value for the preset; checked at 1e-6 relative, which the different error
controls cannot reach but a wrong term in the RHS, a wrong stage time or a wrong crank motion
exceeds by orders of magnitude (a 1e-3 s shift of the crank motion changes the torque by ~1e-2).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from fourbar_cases import VARIANTS, table_7_1

from flexmech.errors import ConfigError
from flexmech.mechanisms.fourbar.dynamics import CrankTrajectory, FourBarModel
from flexmech.mechanisms.fourbar.terms import spin_up_motion
from flexmech.mechanisms.spinning_beam import SpinUpProfile
from flexmech.simulation.open_loop import simulate

RUN = dict(duration=0.15, rtol=1e-10, atol=1e-12, output_times=np.linspace(0.0, 0.15, 31))


def test_spin_up_motion_is_kanes_profile():
    """Reference: Kane, Ryan and Banerjee (1987) eq. 61 as printed, theta = (W / T_s)
    (t^2 / 2 + (T_s / 2 pi)^2 (cos(2 pi t / T_s) - 1)) for t < T_s, W (t - T_s / 2) after, and
    its derivatives by hand. Equal to round-off (1e-12: the forms differ in operation order)."""
    W, Ts = 8.0, 0.5
    for t in (-0.1, 0.0, 1e-6, 0.05, 0.25, 0.4999, 0.5, 0.9):
        if t <= 0:
            want = (0.0, 0.0, 0.0)
        elif t < Ts:
            c = 2 * math.pi / Ts
            want = (W / Ts * (t**2 / 2 + (Ts / (2 * math.pi)) ** 2 * (math.cos(c * t) - 1)),
                    W / Ts * (t - Ts / (2 * math.pi) * math.sin(c * t)),
                    W / Ts * (1 - math.cos(c * t)))
        else:
            want = (W * (t - Ts / 2), W, 0.0)
        for got, ref in zip(spin_up_motion(t, W, Ts), want, strict=True):
            assert math.isclose(got, ref, rel_tol=1e-12, abs_tol=1e-15), (t, got, ref)


@pytest.mark.parametrize("name,damping", [("preset-like", 0.0), ("chord", 0.02),
                                          ("branch+1", 0.0), ("thesis", 0.0)])
def test_compiled_prescribed_run_matches_plain(name, damping):
    fourbar = table_7_1(damping=damping, **VARIANTS[name])
    model = FourBarModel(fourbar)
    crank = CrankTrajectory(SpinUpProfile(8.0, 0.1), 0.3)
    phi0 = np.zeros(model.num_dof)
    phi0[0] = 0.3
    plain = simulate(model, drive="prescribed", crank=crank, initial_phi=phi0, **RUN)
    fast = simulate(model, drive="prescribed", crank=crank, initial_phi=phi0, backend="compiled",
                    **RUN)
    assert fast.success and fast.drive == "prescribed" and fast.nfev > 0
    np.testing.assert_array_equal(fast.time, plain.time)
    for field in ("phi", "v", "theta", "torque"):
        a, b = getattr(fast, field), getattr(plain, field)
        assert a.shape == b.shape, field
        scale = np.max(np.abs(b))
        assert np.max(np.abs(a - b)) <= 1e-6 * scale, (field, np.max(np.abs(a - b)), scale)
    # Loop closed to rounding in both (the plain path's own test bound, 1e-12 m).
    assert np.max(fast.loop_residual) < 1e-12 and np.max(plain.loop_residual) < 1e-12
    curv_fast, curv_plain = model.nodal_curvatures(fast.phi), model.nodal_curvatures(plain.phi)
    for a, b in zip(curv_fast, curv_plain, strict=True):
        assert np.max(np.abs(a - b)) <= 1e-6 * np.max(np.abs(b))


def test_all_rigid_links_give_the_rigid_torque():
    """No elastic state: the compiled run only evaluates the outputs; torque as the plain path."""
    model = FourBarModel(table_7_1(flexible=False))
    crank = CrankTrajectory(SpinUpProfile(3.0, 0.1), 0.0)
    plain = simulate(model, drive="prescribed", crank=crank, **RUN)
    fast = simulate(model, drive="prescribed", crank=crank, backend="compiled", **RUN)
    assert np.max(np.abs(fast.torque - plain.torque)) <= 1e-9 * np.max(np.abs(plain.torque))


def test_compiled_backend_errors_name_the_field():
    model = FourBarModel(table_7_1())
    crank = CrankTrajectory(SpinUpProfile(3.0, 0.1), 0.0)
    with pytest.raises(ConfigError, match="`backend`.*needs drive='prescribed'"):
        simulate(model, drive="torque", torque=lambda t, x: 0.0, duration=0.1,
                 backend="compiled")
    with pytest.raises(ConfigError, match="`backend` must be one of"):
        simulate(model, drive="prescribed", crank=crank, duration=0.1, backend="fast")
    with pytest.raises(ConfigError, match="`crank` must be a CrankTrajectory of a SpinUpProfile"):
        simulate(model, drive="prescribed", crank=lambda t: (0.0, 1.0, 0.0), duration=0.1,
                 output_times=[0.0, 0.1], backend="compiled")
    with pytest.raises(ConfigError, match="`output_times`.*needs a non-empty"):
        simulate(model, drive="prescribed", crank=crank, duration=0.1, backend="compiled")
    with pytest.raises(ConfigError, match="`output_times` must increase strictly"):
        simulate(model, drive="prescribed", crank=crank, duration=0.1,
                 output_times=[0.0, 0.2], backend="compiled")


@pytest.mark.parametrize("variant, damping", [({}, 0.0), ({}, 0.02), ({"chord_shortening": True}, 0.0)])
def test_etdrk4_prescribed_run_converges_to_the_plain_run(variant, damping):
    """The exponential integrator (1, 2, 4 steps per 5 ms output interval) against the plain
    DOP853 run at rtol 1e-10 during an 8 rad/s spin-up in 0.1 s: fourth order (measured on the
    preset-like case: 8.5e-6, 5.4e-7, 3.4e-8 1/m against a peak of 0.28 1/m; ratios 16; >= 12
    asserted) and within 1e-4 of the peak with two steps. Chord shortening makes the mass
    matrix depend on q; the splitting, taken undeformed, leaves that in the remainder
    (measured 1.4e-4, 1.0e-5, 5.9e-7 against 0.33 1/m).

    Not covered, and documented in flexmech.integrators.etdrk4: the flexible crank of the
    "chord" variant under this spin-up, where ETDRK4's error at 5 ms grows four-fold every
    15 ms to 6 % of the peak while DOPRI5 stays within 1e-6."""
    model = FourBarModel(table_7_1(damping=damping, **variant))
    crank = CrankTrajectory(SpinUpProfile(8.0, 0.1), 0.3)
    run = dict(RUN, output_times=np.linspace(0.0, 0.15, 31))
    plain = simulate(model, drive="prescribed", crank=crank, **run)
    ref = np.concatenate(model.nodal_curvatures(plain.phi), axis=1)
    errors = []
    for substeps in (1, 2, 4):
        fast = simulate(model, drive="prescribed", crank=crank, backend="compiled",
                        integrator="etdrk4", substeps=substeps, **run)
        assert fast.nfev == 4 * substeps * (run["output_times"].size - 1)
        errors.append(np.max(np.abs(np.concatenate(model.nodal_curvatures(fast.phi), axis=1) - ref)))
    scale = np.max(np.abs(ref))
    assert errors[0] / errors[1] > 12 and errors[1] / errors[2] > 12, errors
    assert errors[1] < 1e-4 * scale, (errors, scale)


def test_etdrk4_needs_a_uniform_grid_and_the_compiled_backend():
    model = FourBarModel(table_7_1(**VARIANTS["preset-like"]))
    crank = CrankTrajectory(SpinUpProfile(8.0, 0.1), 0.3)
    with pytest.raises(ConfigError, match="uniform grid"):
        simulate(model, drive="prescribed", crank=crank, duration=0.1, backend="compiled",
                 integrator="etdrk4", output_times=np.array([0.0, 0.01, 0.025]))
    with pytest.raises(ConfigError, match="integrator"):
        simulate(model, drive="prescribed", crank=crank, duration=0.1, integrator="etdrk4",
                 output_times=np.array([0.0, 0.01, 0.02]))
