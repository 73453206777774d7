"""The four-bar's equations in the forms of the generic integrators (:mod:`flexmech.integrators`).

:func:`flexmech.integrators.dopri5.rhs_call` evaluates a right-hand side chosen by its type in
compiled code; this module teaches it the four-bar's two, both ordinary (disk-cacheable) Numba
types:

* ``None`` (:data:`fourbar_torque_rhs`): the coupled equations (eq. 4.67) under the crank
  torque ``u`` [N m] held over the interval, state ``[phi, v]``,
  :func:`flexmech.mechanisms.fourbar.compiled.torque_rhs`. ``None`` rather than the compiled
  function itself: a function-typed argument cannot be cached, so the kernels would compile in
  every process.
* :class:`SpinUpDrive`: the elastic state ``[q, q_dot]`` under a prescribed crank spin-up,
  :func:`flexmech.mechanisms.fourbar.compiled.prescribed_rhs` at each stage time.

Import this module before compiling a kernel that integrates the four-bar (the compiled loop,
the compiled NOC-LQG controller and the open-loop run do). :func:`operator_table` tabulates the
ETDRK4 splitting of the four-bar over the crank angle (:mod:`flexmech.integrators.etdrk4`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit, types
from numba.extending import overload

from flexmech._kernels import OVERLOAD_OPTIONS
from flexmech.integrators.dopri5 import STATUS_MESSAGES, rhs_call
from flexmech.integrators.etdrk4 import modal_etdrk4_operators
from flexmech.io.cache import cached_array
from flexmech.mechanisms.fourbar.compiled import CompiledFourBar, prescribed_rhs, torque_rhs
from flexmech.mechanisms.spinning_beam import spin_up

#: Statuses of the four-bar's right-hand sides (0 ok), beside the integrators' own.
RHS_STATUS = {1: "the loop cannot close (B^2 - AC < 0, eqs. 3.25-3.31)",
              2: "singular configuration (det J = 0, eq. 7.2) or a mass matrix that is not "
                 "positive definite"}


def status_message(status: int) -> str:
    """The meaning of a status returned by an integrator of the four-bar or its right-hand side."""
    return {**RHS_STATUS, **STATUS_MESSAGES}.get(int(status), f"status {int(status)}")


#: ``rhs`` value selecting the four-bar under a held crank torque (module notes).
fourbar_torque_rhs = None


class SpinUpDrive(NamedTuple):
    """``rhs`` value selecting the four-bar's elastic state ``x = [q, q_dot]`` under the crank
    motion ``theta2(t) = initial_angle + spin-up(t)`` (:func:`spin_up_motion`, the profile of
    :class:`flexmech.mechanisms.spinning_beam.SpinUpProfile`), i.e.
    :func:`flexmech.mechanisms.fourbar.compiled.prescribed_rhs` evaluated at each stage time.
    A named tuple of floats is an ordinary (cacheable) Numba type, unlike a function."""

    final_speed: float
    spin_up_time: float
    initial_angle: float


#: ``(angle, rate, acceleration)`` of the spin-up profile at ``t`` [s] in compiled code: the very
#: function behind :class:`flexmech.mechanisms.spinning_beam.SpinUpProfile` (Kane, Ryan and
#: Banerjee 1987, eq. 61), compiled.
# Not cached: a cache entry of a function defined in another module lands next to that module
# (inside the installed package); the kernels that call it carry its code in their own entries.
spin_up_motion = njit(spin_up)


def _spin_up_rhs(rhs, t, x, u, data, out):
    angle, rate, acc = spin_up_motion(t, rhs.final_speed, rhs.spin_up_time)
    status, _ = prescribed_rhs(x, rhs.initial_angle + angle, rate, acc, data, out)
    return status


@overload(rhs_call, jit_options=OVERLOAD_OPTIONS)
def _rhs_call_fourbar(rhs, t, x, u, data, out):
    if isinstance(rhs, types.NoneType):
        # The solve by the model's type (torque_rhs: a constant ``structured``).
        if isinstance(data[data.fields.index("G_inv")], types.NoneType):
            return lambda rhs, t, x, u, data, out: torque_rhs(x, u, data, out, False)
        return lambda rhs, t, x, u, data, out: torque_rhs(x, u, data, out, True)
    if isinstance(rhs, types.BaseNamedTuple) and rhs.instance_class is SpinUpDrive:
        return _spin_up_rhs
    return None


def operator_table(plant: CompiledFourBar, h: float, points: int, *,
                   prescribed: bool = False) -> np.ndarray:
    """``(points, 7, m, m)`` ETDRK4 operators of the step ``h`` [s] (layout of
    :data:`flexmech.integrators.etdrk4.ETDRK4_OPERATORS`) for the four-bar at the crank angles
    ``2 pi j / points``, undeformed and at rest: ``A`` is the stiff part of the Jacobian
    (:meth:`FourBarModel.stiff_terms`) there, ``M''`` from the model's own (NumPy) equations,
    0.55 ms an angle: the compiled ``coupled_terms`` would be an entry point of its own whose
    cold compile, the whole ``M''`` tree again, cost 3 CPU-s of the closed loop's, and the
    operators mode by mode (:func:`flexmech.integrators.etdrk4.modal_etdrk4_operators`; 72 angles:
    35 ms on 5-node links, 0.12 s on 17-node ones, before the run), kept on disk by the
    model, ``h``, ``points`` and ``prescribed`` (:func:`flexmech.io.cache.cached_array`: 0.19 s
    of a warm closed-loop command on the 17-node truth plant). ``prescribed``: for the
    elastic state ``[q, q_dot]`` under a prescribed crank motion (``m = 2 (r - 1)``), else for
    ``[phi, v]`` under a crank torque (``m = 2 r``)."""
    r = plant.num_dof
    m = 2 * (r - 1) if prescribed else 2 * r

    def compute() -> np.ndarray:
        table = np.empty((points, 7, m, m))
        for j in range(points):
            phi, v = np.zeros(r), np.zeros(r)
            phi[0] = 2 * math.pi * j / points
            mass = plant.model.coupled(phi, v).mass
            terms = plant.model.stiff_terms(phi, v, prescribed=prescribed, mass=mass)
            table[j] = modal_etdrk4_operators(*terms, h)
        return table

    return cached_array(compute, folder="etdrk4-operators",
                        inputs={"model": plant.model, "h": float(h), "points": int(points),
                                "prescribed": bool(prescribed)})

