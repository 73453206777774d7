"""Open-loop runs of the flexible four-bar: the coupled equations (eq. 4.67) in time.

:func:`simulate` integrates :class:`flexmech.mechanisms.fourbar.dynamics.FourBarModel` under a
crank torque or a prescribed crank motion, with SciPy's ``solve_ivp`` (``backend="plain"``) or
the compiled DOPRI5 / ETDRK4 run of :mod:`flexmech.simulation.compiled_open_loop`
(``backend="compiled"``), and returns a :class:`FourBarResponse`. The model knows nothing of
this module: it provides the right-hand sides (``torque_dynamics``, ``prescribed_dynamics``),
the Jacobian and the torque; this module drives them.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from flexmech.errors import ConfigError, ModelError, SimulationError, field_error
from flexmech.mechanisms.fourbar.dynamics import CrankMotion, FourBarModel
from flexmech.mechanisms.fourbar.geometry import LINK_NAMES
from flexmech.mechanisms.fourbar.kinematics import configuration, constraint_residual
from flexmech.simulation import BACKENDS
from flexmech.simulation.responses import FourBarResponse

DRIVES = ("torque", "prescribed")


def simulate(model: FourBarModel, *, drive: str, duration: float,
             initial_phi: np.ndarray | None = None, initial_v: np.ndarray | None = None,
             torque: Callable[[float, np.ndarray], float] | None = None,
             crank: Callable[[float], CrankMotion] | None = None,
             output_times: np.ndarray | None = None, method: str = "DOP853",
             rtol: float = 1e-8, atol: float = 1e-10,
             max_step: float = math.inf, backend: str = "plain", integrator: str = "dopri5",
             substeps: int = 1, divergence_curvature: float = math.inf) -> FourBarResponse:
    """Integrate the coupled equations (eq. 4.67) open loop.

    Parameters
    ----------
    drive : {"torque", "prescribed"}
        ``"torque"``: ``torque(t, x)`` [N m] drives the crank, the state is ``[phi, v]``.
        ``"prescribed"``: ``crank(t)`` gives ``(theta2, theta2_dot, theta2_ddot)``, the state is
        ``[q, q_dot]`` and the response carries the required torque.
    initial_phi, initial_v : (r,) arrays
        Initial coordinates and speeds (for ``"prescribed"`` their crank entries are replaced
        by ``crank(0)``). Default: undeformed, at rest, ``theta2 = 0``.
    method : str
        A :func:`scipy.integrate.solve_ivp` method. The default DOP853 (explicit, 8th order)
        suits the Table 7.1 discretizations, whose elastic modes are stiff only mildly; use
        ``"Radau"`` or ``"BDF"`` (Gear's method, as in the thesis, Sec. 7.2) for many nodes.
        The implicit methods get the model's Jacobian
        (:meth:`~flexmech.mechanisms.fourbar.dynamics.FourBarModel.linearized_jacobian`)
        instead of a finite-difference one.
    backend : {"plain", "compiled"}
        ``"compiled"`` (``drive="prescribed"`` with a spin-up crank motion and ``output_times``
        only): the compiled RHS and DOPRI5 of
        :func:`flexmech.simulation.compiled_open_loop.simulate_prescribed`; ``method`` and
        ``max_step`` are then unused. Same response, agreeing to the integration tolerance.
    integrator, substeps
        The compiled backend's integrator: ``"dopri5"`` at ``rtol``/``atol``, or ``"etdrk4"``,
        ``substeps`` exponential steps per output interval (uniform ``output_times``).
    divergence_curvature : float
        [1/m] A nodal curvature beyond this at an output time ends the run as diverged: the
        small-deflection theory of the model (Sec. 2.2) no longer holds there (the preset's
        10 1/m is a 1.5 % strain in the 3 mm Table 7.1 links).

    Raises
    ------
    SimulationError
        When the loop cannot close, the state stops being finite or a curvature exceeds
        ``divergence_curvature``; the message names the time and the quantity.
    """
    response = _simulate(model, drive=drive, duration=duration, initial_phi=initial_phi,
                         initial_v=initial_v, torque=torque, crank=crank,
                         output_times=output_times, method=method, rtol=rtol, atol=atol,
                         max_step=max_step, backend=backend, integrator=integrator,
                         substeps=substeps)
    check_deflection(model, response.time, response.phi, divergence_curvature, "drive")
    return response


def check_deflection(model: FourBarModel, time: np.ndarray, phi: np.ndarray, limit: float,
                     section: str) -> None:
    """Raise :class:`SimulationError` at the first sample whose nodal curvature is not finite
    or exceeds ``limit`` [1/m] (``section``: the config table of ``divergence_curvature``)."""
    names = [n for n, b in zip(LINK_NAMES, model.fourbar.beams, strict=True) if b is not None]
    for name, curvature in zip(names, model.nodal_curvatures(phi), strict=True):
        bad = ~np.isfinite(curvature) | (np.abs(curvature) > limit)
        if bad.any():
            k, node = np.argwhere(bad)[0]
            raise SimulationError(
                f"at t = {time[k]:.4f} s the {name} curvature at node {node} reached "
                f"{curvature[k, node]:.3g} 1/m, beyond {section}.divergence_curvature = "
                f"{limit:g} 1/m: the deflection left the small-deflection theory of the model, "
                "the run diverged")


def _simulate(model: FourBarModel, *, drive: str, duration: float,
              initial_phi: np.ndarray | None, initial_v: np.ndarray | None,
              torque: Callable[[float, np.ndarray], float] | None,
              crank: Callable[[float], CrankMotion] | None, output_times: np.ndarray | None,
              method: str, rtol: float, atol: float, max_step: float, backend: str,
              integrator: str, substeps: int) -> FourBarResponse:
    if drive not in DRIVES:
        raise ConfigError(field_error("drive", f"must be one of {DRIVES}", drive))
    if backend not in BACKENDS:
        raise ConfigError(field_error("backend", f"must be one of {BACKENDS}", backend))
    if integrator != "dopri5" and backend != "compiled":
        raise ConfigError(field_error("integrator", "must be 'dopri5' with backend='plain' "
                                      "(which integrates with solve_ivp's `method`)", integrator,
                                      "use backend='compiled'"))
    if backend == "compiled":
        if drive != "prescribed":
            raise ConfigError(field_error("backend", "'compiled' needs drive='prescribed' (a "
                                          "torque given as a Python function cannot run in "
                                          "compiled code)", backend, "use backend='plain'"))
        from flexmech.simulation.compiled_open_loop import simulate_prescribed  # loads Numba

        return simulate_prescribed(model, crank=crank, duration=duration,
                                   output_times=output_times, initial_phi=initial_phi,
                                   initial_v=initial_v, rtol=rtol, atol=atol,
                                   integrator=integrator, substeps=substeps)
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise ConfigError(field_error("duration", "must be a positive finite number", duration))
    r = model.num_dof
    ne = model.num_elastic
    phi0 = np.zeros(r) if initial_phi is None else np.asarray(initial_phi, dtype=float).copy()
    v0 = np.zeros(r) if initial_v is None else np.asarray(initial_v, dtype=float).copy()
    if drive == "torque":
        if torque is None:
            raise ConfigError(field_error("torque", "is needed for drive='torque'", None))
        x0 = np.concatenate([phi0, v0])

        def rhs(t, x):
            return model.torque_dynamics(t, x, torque(t, x))
    else:
        if crank is None:
            raise ConfigError(field_error("crank", "is needed for drive='prescribed'", None))
        x0 = np.concatenate([phi0[1:], v0[1:]])

        def rhs(t, x):
            return model.prescribed_dynamics(t, x, crank(t))

    def safe_rhs(t, x):
        try:
            out = rhs(t, x)
        except ModelError as exc:
            raise SimulationError(f"at t = {t:.6g} s: {exc}") from None
        if not np.all(np.isfinite(out)):
            raise SimulationError(f"at t = {t:.6g} s the state derivative is not finite "
                                  f"(|x| = {np.linalg.norm(x):.3g})")
        return out

    options = {}
    if method in ("Radau", "BDF"):
        def jacobian(t, x):
            if drive == "torque":
                return model.linearized_jacobian(x[:r], x[r:], prescribed=False)
            a, w, _ = crank(t)
            return model.linearized_jacobian(np.concatenate([[a], x[:ne]]),
                                             np.concatenate([[w], x[ne:]]), prescribed=True)
        options["jac"] = jacobian
    t_eval = None if output_times is None else np.asarray(output_times, dtype=float)
    import scipy.integrate  # here: the compiled paths never need it (B6 start-up, 0.15 s)

    sol = scipy.integrate.solve_ivp(safe_rhs, (0.0, float(duration)), x0, method=method,
                                    t_eval=t_eval, rtol=rtol, atol=atol, max_step=max_step,
                                    **options)
    if sol.status < 0:
        raise SimulationError(f"integration stopped at t = {sol.t[-1]:.6g} s: {sol.message}")
    K = sol.t.size
    phi = np.zeros((K, r))
    v = np.zeros((K, r))
    torques = np.zeros(K)
    for k, t in enumerate(sol.t):
        x = sol.y[:, k]
        if drive == "torque":
            phi[k], v[k] = x[:r], x[r:]
            torques[k] = torque(t, x)
        else:
            a, w, _ = crank(t)
            phi[k] = np.concatenate([[a], x[:ne]])
            v[k] = np.concatenate([[w], x[ne:]])
            torques[k] = model.prescribed_torque(t, x, crank(t))
    theta = np.zeros((K, 3))
    residual = np.zeros(K)
    for k in range(K):
        config = configuration(model.fourbar, phi[k])
        theta[k] = config.theta
        residual[k] = np.max(np.abs(constraint_residual(model.fourbar, config.Z)))
    return FourBarResponse(time=sol.t, phi=phi, v=v, theta=theta, torque=torques,
                           loop_residual=residual, drive=drive, nfev=int(sol.nfev),
                           status=int(sol.status), message=str(sol.message))
