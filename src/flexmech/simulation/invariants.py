"""Invariants of a sampled four-bar run: loop closure and the work-energy balance.

Checks of a simulation that need no second simulation (STYLE.md, "invariants"):

* **Loop closure.** The four-bar's eight holonomic constraints ``Phi(Z)`` (eq. 3.75,
  :func:`~flexmech.mechanisms.fourbar.kinematics.constraint_residual`) at the dependent
  coordinates ``Z`` that the ERLS kinematics (Sec. 3.5) build from the independent ``phi``:
  zero by construction, so any residual is rounding.
* **Work-energy balance** of an undamped mechanism under a zero-order-held crank torque: the
  torque ``u_k`` is the generalized force on ``theta2`` alone
  (:meth:`~flexmech.mechanisms.fourbar.dynamics.FourBarModel.applied_force`) and is constant
  over the sample, so its work is exactly ``W = sum_k u_k (theta2(t_{k+1}) - theta2(t_k))``;
  no force does work but the torque (no damping, no gravity in the model's plane), so the
  kinetic + strain energy ``E = T + V`` (eqs. 4.1-4.2,
  :meth:`~flexmech.mechanisms.fourbar.dynamics.FourBarModel.energy`) changes by ``W``. What
  differs is the integrator's error.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexmech.mechanisms.fourbar.dynamics import FourBarModel
from flexmech.mechanisms.fourbar.kinematics import configuration, constraint_residual


def loop_closure_residuals(model: FourBarModel, states: np.ndarray) -> np.ndarray:
    """``max |Phi(Z(phi_k))|`` [m] at every row of ``states`` (K, 2 r) ``[phi, v]``; (K,)."""
    r = model.num_dof
    out = np.empty(len(states))
    for k, x in enumerate(states):
        Z = configuration(model.fourbar, x[:r]).Z
        out[k] = np.max(np.abs(constraint_residual(model.fourbar, Z)))
    return out


@dataclass(frozen=True)
class EnergyBalance:
    """The work-energy balance at the rows ``index`` of a run (module notes); all [J].

    Attributes
    ----------
    index : (m,) int
        The sample rows the energies were evaluated at (the first and last among them).
    work : (m,)
        The crank torque's work from the start to each row.
    kinetic, strain : (m,)
        ``T`` and ``V`` at each row.
    """

    index: np.ndarray
    work: np.ndarray
    kinetic: np.ndarray
    strain: np.ndarray

    @property
    def error(self) -> np.ndarray:
        """``(E - E_0) - W`` at each row [J]: zero for an exact integration."""
        energy = self.kinetic + self.strain
        return energy - energy[0] - self.work


def energy_balance(model: FourBarModel, states: np.ndarray, torque: np.ndarray, *,
                   every: int = 1) -> EnergyBalance:
    """The work-energy balance (module notes) of an undamped run.

    Parameters
    ----------
    states : (K, 2 r) array
        ``[phi, v]`` at the sample instants.
    torque : (K,) or (K - 1,) array
        The torque [N m] held over ``[t_k, t_{k+1}]``.
    every : int
        Evaluate the energies at every ``every``-th row (and the last); the work uses every
        sample.

    Raises
    ------
    ValueError
        For a damped model (its dissipation is not a function of the samples).
    """
    if np.any(model.elastic_damping):
        raise ValueError("energy_balance: the model is damped; its dissipated energy needs the "
                         "trajectory between samples. Use an undamped model")
    states = np.asarray(states, dtype=float)
    r = model.num_dof
    theta2 = states[:, 0]
    u = np.asarray(torque, dtype=float)[:len(states) - 1]
    work = np.concatenate([[0.0], np.cumsum(u * np.diff(theta2))])
    index = np.unique(np.append(np.arange(0, len(states), max(int(every), 1)), len(states) - 1))
    energies = np.array([model.energy(states[k, :r], states[k, r:]) for k in index])
    return EnergyBalance(index, work[index], energies[:, 0], energies[:, 1])
