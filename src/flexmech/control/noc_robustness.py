"""Frozen-angle stability of the NOC-LQG on a plant it was not designed on.

At a scheduling angle ``theta_s`` of a :class:`~flexmech.control.noc_lqg.NocLqgController` the
loop is frozen: the plant is linearized about rest at the same crank angle
(:func:`~flexmech.control.noc_lqg.linear_model`, eq. 6.1 projected by the NOC) and sampled
exactly under ZOH (eq. 6.5); the controller is its Euler-form predictor with the gains of that
angle (eqs. 6.10, 6.22). The nonlinear predictor of the default ``estimator = "nonlinear"``
linearizes to the same thing: ``Phi_T(x, u) = x + T (A_e x + B_e u)`` for the design model's
linear part. The loop is :func:`flexmech.control.compensator.sampled_closed_loop` on the state
``[x_plant; xhat]``; it is stable iff its spectral radius is below 1.

The crank turns at 2.4 rad/s (0.38 Hz) against elastic modes from 13 Hz up, so the frozen loop
is a good guide to the scheduled one, not a proof (the schedule is slowly time-varying; the
closed loop also has the reference's quasi-static loads and the Coriolis terms the
linearization drops). Confirm by simulation.
"""

from __future__ import annotations

import numpy as np

from flexmech.control.compensator import EulerLQG, sampled_closed_loop
from flexmech.control.noc_lqg import NocLqgController, linear_model
from flexmech.linear.state_space import StateSpaceModel
from flexmech.mechanisms.fourbar.dynamics import FourBarModel


def frozen_compensator(controller: NocLqgController, index: int) -> EulerLQG:
    """The NOC-LQG frozen at its scheduling angle ``controller.angles[index]``.

    ``K`` (1, n) and ``H_e`` (n, p) of that angle, ``A_e`` and ``B_e = E_e B`` (the ZOH
    averaging matrix times the torque column) of the design model there, the Kalman filter's
    ``C`` (p, n) on the design model.
    """
    return EulerLQG(K=controller.K[index][None, :], H_e=controller.H[index],
                    A_e=controller.A_e[index],
                    B_e=(controller.E_e[index] @ controller.B[index])[:, None],
                    C=controller.C, sample_time=controller.sample_time)


def frozen_plant(plant: FourBarModel, angle: float, measurements: np.ndarray
                 ) -> StateSpaceModel:
    """``(A, B, C)`` of ``plant`` linearized about rest at crank angle ``angle`` [rad].

    ``measurements`` (p, 2 r_p): the rows of the channels the controller reads, on the plant's
    state (the crank angle, and each gauge by
    :func:`flexmech.experiments.fourbar_loop.curvature_row_at` at the design node's abscissa).
    """
    A, B = linear_model(plant, angle)
    C = np.atleast_2d(np.asarray(measurements, dtype=float))
    n = A.shape[0]
    return StateSpaceModel(A=A, B=B[:, None], C=C, D=np.zeros((C.shape[0], 1)),
                           state_names=tuple(f"x{i}" for i in range(n)),
                           input_names=("torque",),
                           output_names=tuple(f"y{i}" for i in range(C.shape[0])))


def frozen_spectral_radii(controller: NocLqgController, plant: FourBarModel,
                          measurements: np.ndarray) -> np.ndarray:
    """Spectral radius of the frozen sampled loop at every scheduling angle, (S,) array.

    Parameters
    ----------
    controller : NocLqgController
        The design (its model need not be ``plant``).
    plant : FourBarModel
        The plant; any number of nodes.
    measurements : (p, 2 r_p) array
        The measured channels on the plant's state, in the order of ``controller.C``.
    """
    radii = np.zeros(controller.angles.size)
    for index, angle in enumerate(controller.angles):
        loop = sampled_closed_loop(frozen_plant(plant, float(angle), measurements),
                                   frozen_compensator(controller, index))
        radii[index] = np.max(np.abs(np.linalg.eigvals(loop)))
    return radii
