"""Compiled open-loop run of the four-bar under a prescribed crank motion (issue 6, B3).

The same problem as :func:`flexmech.simulation.open_loop.simulate` with
``drive="prescribed"``: the crank angle follows ``initial_angle + spin-up(t)``
(:class:`flexmech.mechanisms.spinning_beam.SpinUpProfile`), the state is the elastic
``x = [q, q_dot]`` and the crank torque that produces the motion is an output (eqs. 4.61-4.67
with the crank row solved for the torque, :meth:`FourBarModel.prescribed_accelerations`). Here
the right-hand side is :func:`flexmech.mechanisms.fourbar.compiled.prescribed_rhs` and the
integrator the compiled DOPRI5 of :mod:`flexmech.integrators.dopri5`, with the spin-up
profile evaluated in compiled code (:class:`~flexmech.mechanisms.fourbar.terms.SpinUpDrive`), so
the whole run, output included (torque, ERLS angles, loop residual at every output time), is one
compiled call.

How it differs from the plain path, by construction: DOPRI5 (5th order, SciPy's ``RK45``
controller) instead of the solver chosen by ``method``, and every output time is a step end
(the plain path interpolates ``solve_ivp``'s dense output), so the two agree to the integration
tolerance, not to rounding (``tests/mechanisms/fourbar/test_compiled_open_loop.py``). With
``integrator="etdrk4"`` the elastic state is advanced by fixed exponential steps instead
(:mod:`flexmech.integrators.etdrk4`, the operators of the elastic Jacobian tabulated over
the crank angle), fourth order in the step, without error control.
"""

from __future__ import annotations

import math

import numpy as np

from flexmech._kernels import borrowed, kernel
from flexmech.errors import ConfigError, SimulationError, field_error
from flexmech.integrators.etdrk4 import advance, scratch
from flexmech.mechanisms.fourbar.compiled import _kinematics, compile_model, prescribed_rhs
from flexmech.mechanisms.fourbar.dynamics import CrankTrajectory, FourBarModel
from flexmech.mechanisms.fourbar.terms import SpinUpDrive, operator_table, spin_up_motion, status_message
from flexmech.mechanisms.spinning_beam import SpinUpProfile
from flexmech.simulation.responses import FourBarResponse
from flexmech.simulation.sampled_data import OPERATOR_POINTS, integrator_problems


@kernel(error_model="python", boundscheck=None)   # Numba's defaults, in flexmech's cache
def _run(x, times, drive, data, rtol, atol, states, torques, angles, residuals, stats, h_etd,
         table, work, etd_work):
    """Integrate from ``t = 0`` through every ``times[k]``, storing the state, the torque, the
    frame angles ``[theta2, theta3, theta4]`` and the loop-closure residual there. Returns
    ``(status, k)``: 0 and ``times.size`` on success, else the status and the index of the
    output interval that failed. One of ``table`` and ``work`` is None
    (:func:`~flexmech.integrators.etdrk4.advance`): ``work`` (8, n), DOPRI5 at
    ``rtol``/``atol`` in that scratch; ``table``, ETDRK4 steps of ``h_etd`` with those
    operators (every output time a multiple of it) in the scratch ``etd_work``
    (:func:`~flexmech.integrators.etdrk4.scratch`)."""
    x, times, data, states, torques, angles, residuals, stats, etd_work = borrowed(
        (x, times, data, states, torques, angles, residuals, stats, etd_work))
    n = x.size
    r = data.num_dof
    out = np.empty(n)
    phi = np.zeros(r)
    theta = np.zeros(3)
    rr = np.zeros((3, 2))
    R = np.zeros((3, 2, 2))
    p3 = np.zeros(2)
    a1 = data.ground_length
    h = 0.0
    t = 0.0
    for k in range(times.size):
        if times[k] > t:     # n == 0 (all links rigid): no elastic state, only the outputs
            if n > 0:
                angle, _, _ = spin_up_motion(t, drive.final_speed, drive.spin_up_time)
                status, h = advance(table, drive, x, t, times[k], 0.0, drive.initial_angle + angle,
                                    data, rtol, atol, h, h_etd, work, etd_work, stats)
                if status != 0:
                    return status, k
            t = times[k]
        for a in range(n):
            states[k, a] = x[a]
        angle, rate, acc = spin_up_motion(t, drive.final_speed, drive.spin_up_time)
        theta2 = drive.initial_angle + angle
        status, torque = prescribed_rhs(x, theta2, rate, acc, data, out)
        if status != 0:
            return status, k
        torques[k] = torque
        phi[0] = theta2
        for a in range(r - 1):
            phi[1 + a] = x[a]
        status = _kinematics(phi, data, theta, rr, R, p3)
        if status != 0:
            return status, k
        for i in range(3):
            angles[k, i] = theta[i]
        # Loop closure p3 + R3 r3 - O4 - R4 r4 (the last rows of constraint_residual; the
        # others vanish identically: p2 = 0, p3 = R2 r2, p4 = O4 by construction).
        res = 0.0
        for j in range(2):
            e = p3[j] + R[1, j, 0] * rr[1, 0] + R[1, j, 1] * rr[1, 1] \
                - R[2, j, 0] * rr[2, 0] - R[2, j, 1] * rr[2, 1]
            if j == 0:
                e -= a1
            res = max(res, abs(e))
        residuals[k] = res
    return 0, times.size


def simulate_prescribed(model: FourBarModel, *, crank: CrankTrajectory, duration: float,
                        output_times: np.ndarray, initial_phi: np.ndarray | None = None,
                        initial_v: np.ndarray | None = None, rtol: float = 1e-8,
                        atol: float = 1e-10, integrator: str = "dopri5",
                        substeps: int = 1) -> FourBarResponse:
    """The prescribed-crank run of :func:`~flexmech.simulation.open_loop.simulate`,
    compiled (module notes).

    Parameters
    ----------
    crank : CrankTrajectory
        With a :class:`SpinUpProfile` profile (the motion compiled code can evaluate).
    duration : float
        [s], > 0.
    output_times : (K,) array
        Increasing times in ``[0, duration]`` [s] at which the response is stored.
    initial_phi, initial_v : (r,) arrays
        As for the plain path; their crank entries are replaced by the crank motion.
    rtol, atol : float
        Tolerances of the DOPRI5 error norm.
    integrator : {"dopri5", "etdrk4"}
        ``"etdrk4"``: ``substeps`` exponential steps per output interval
        (:mod:`flexmech.integrators.etdrk4`; the elastic modes' linear part exactly, no error
        control), with the operators of the crank angle nearest the interval's start among
        :data:`~flexmech.simulation.sampled_data.OPERATOR_POINTS`;
        the output times must then lie on a uniform grid starting at ``0`` or one interval.

    Raises
    ------
    ConfigError
        For a crank motion other than a spin-up profile, or bad output times.
    SimulationError
        When the integration fails; the message names the output interval and the cause.
    """
    problems = []
    if not (isinstance(crank, CrankTrajectory) and isinstance(crank.profile, SpinUpProfile)):
        problems.append(field_error("crank", "must be a CrankTrajectory of a SpinUpProfile for "
                                    "backend='compiled' (the motion is evaluated in compiled "
                                    "code)", type(crank).__name__, "use backend='plain' for "
                                    "other crank motions"))
    duration_ok = isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0
    if not duration_ok:
        problems.append(field_error("duration", "must be a positive finite number", duration))
    times = None if output_times is None else np.asarray(output_times, dtype=float)
    if times is None or times.ndim != 1 or times.size == 0:
        problems.append(field_error("output_times", "backend='compiled' needs a non-empty 1-D "
                                    "array of output times", output_times))
    elif not (np.all(np.isfinite(times)) and np.all(np.diff(times) > 0) and times[0] >= 0
              and (not duration_ok or times[-1] <= duration * (1 + 1e-12))):
        problems.append(field_error("output_times", "must increase strictly within [0, "
                                    "duration]", f"[{times[0]:.6g} ... {times[-1]:.6g}]"))
    for name, value in (("rtol", rtol), ("atol", atol)):
        if not (isinstance(value, (int, float)) and value > 0):
            problems.append(field_error(name, "must be positive", value))
    problems += integrator_problems(integrator, substeps, OPERATOR_POINTS)
    h_etd = 0.0
    grid = None
    if integrator == "etdrk4" and not problems:
        grid = np.concatenate([[0.0], times]) if times[0] > 0 else times
    if grid is not None and grid.size > 1:          # times = [0.0]: nothing to integrate
        h_etd = float(np.median(np.diff(grid))) / substeps
        counts = np.diff(grid) / h_etd
        if np.max(np.abs(counts - np.round(counts))) > 1e-6:
            problems.append(field_error("output_times", "must be a uniform grid (from 0) for "
                                        "integrator='etdrk4' (each interval is a whole number "
                                        "of steps)", f"[{times[0]:.6g} ... {times[-1]:.6g}]",
                                        "use np.arange(0, duration, dt) or integrator='dopri5'"))
    if problems:
        raise ConfigError(problems)
    r = model.num_dof
    ne = model.num_elastic
    phi0 = np.zeros(r) if initial_phi is None else np.asarray(initial_phi, dtype=float)
    v0 = np.zeros(r) if initial_v is None else np.asarray(initial_v, dtype=float)
    x = np.concatenate([phi0[1:], v0[1:]]).astype(float)
    fast = compile_model(model)
    K = times.size
    states = np.zeros((K, 2 * ne))
    torques = np.zeros(K)
    angles = np.zeros((K, 3))
    residuals = np.zeros(K)
    stats = np.zeros(3, dtype=np.int64)
    profile = crank.profile
    drive = SpinUpDrive(float(profile.final_speed), float(profile.spin_up_time),
                        float(crank.initial_angle))
    table = operator_table(fast, h_etd, OPERATOR_POINTS, prescribed=True) if h_etd > 0 else None
    work = np.zeros((8, x.size)) if table is None else None      # DOPRI5's scratch
    status, k = _run(x, times, drive, fast.data, float(rtol), float(atol), states, torques,
                     angles, residuals, stats, h_etd, table, work, scratch(2 * ne))
    if status != 0:
        start = 0.0 if k == 0 else times[k - 1]
        raise SimulationError(f"between t = {start:.6g} s and t = {times[k]:.6g} s: "
                              f"{status_message(status)}")
    phi = np.zeros((K, r))
    v = np.zeros((K, r))
    for j, t in enumerate(times):
        a, w, _ = crank(float(t))
        phi[j, 0], v[j, 0] = a, w
    phi[:, 1:] = states[:, :ne]
    v[:, 1:] = states[:, ne:]
    return FourBarResponse(time=times.copy(), phi=phi, v=v, theta=angles, torque=torques,
                           loop_residual=residuals, drive="prescribed", nfev=int(stats[0]),
                           status=0, message=f"compiled {integrator.upper()}: the integration "
                                             f"reached the end ({int(stats[1])} steps, "
                                             f"{int(stats[2])} rejected)")
