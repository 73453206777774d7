"""State-feedback design of a second-order mechanical model with the weights of eq. (5.36).

``Q = diag(p 1_n, v 1_n)``, ``R = r``: ``p`` weights the coordinates ``q``, ``v`` their rates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexmech.control.lq import LQResult, lqr
from flexmech.control.robustness import continuous_zeta
from flexmech.errors import ConfigError, field_error
from flexmech.linear.state_space import StateSpaceModel


def weights(num_coordinates: int, q_position: float, q_velocity: float) -> np.ndarray:
    """``Q = diag(p 1_n, v 1_n)`` of eq. (5.36), shape (2n, 2n)."""
    problems = []
    for name, value in (("q_position", q_position), ("q_velocity", q_velocity)):
        if not np.isfinite(value) or value < 0:
            problems.append(field_error(f"design.{name}", "must be a non-negative finite number",
                                        value))
    if problems:
        raise ConfigError(problems)
    return np.diag([q_position] * num_coordinates + [q_velocity] * num_coordinates)


@dataclass(frozen=True)
class StateFeedbackDesign:
    """A continuous LQ design of ``plant`` with its Theorem 5.1 bound ``zeta``."""

    plant: StateSpaceModel
    lq: LQResult
    zeta: float

    @property
    def gain(self) -> np.ndarray:
        return self.lq.gain


def lq_design(plant: StateSpaceModel, *, q_position: float = 100.0, q_velocity: float = 0.1,
              r: float = 1.0) -> StateFeedbackDesign:
    """LQ gain (eqs. 5.24-5.25) and robustness bound zeta (eq. 5.26) with eq. (5.36) weights."""
    if not np.isfinite(r) or r <= 0:
        raise ConfigError(field_error("design.r", "must be a positive finite number", r))
    Q = weights(plant.num_states // 2, q_position, q_velocity)
    design = lqr(plant.A, plant.B, Q, r)
    return StateFeedbackDesign(plant, design, continuous_zeta(design, plant.B))
