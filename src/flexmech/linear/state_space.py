"""Linear state-space models: the common currency between models, designs and python-control."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class StateSpaceModel:
    """``x' = A x + B u``, ``y = C x + D u`` with named states, inputs and outputs.

    Shapes: A (n, n), B (n, m), C (p, n), D (p, m).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]

    @property
    def num_states(self) -> int:
        return self.A.shape[0]

    def output(self, name: str) -> np.ndarray:
        """The row of C for one named output, shape (n,)."""
        return self.C[self.output_names.index(name)]

    def select_outputs(self, names: tuple[str, ...] | list[str]) -> StateSpaceModel:
        rows = [self.output_names.index(name) for name in names]
        return StateSpaceModel(self.A, self.B, self.C[rows], self.D[rows], self.state_names,
                               self.input_names, tuple(names))

    def to_control(self):
        """Export as a ``control.StateSpace`` with the signal names attached.

        python-control forbids '.' in signal names, so ``curvature@0.5`` becomes ``curvature@0_5``.
        """
        import control

        clean = lambda names: [name.replace(".", "_") for name in names]
        return control.ss(self.A, self.B, self.C, self.D, states=clean(self.state_names),
                          inputs=clean(self.input_names), outputs=clean(self.output_names))


def second_order_state_space(M: np.ndarray, K: np.ndarray, C_damp: np.ndarray, P: np.ndarray
                             ) -> tuple[np.ndarray, np.ndarray]:
    """``A = [[0, I], [-M^-1 K, -M^-1 C]]``, ``B = [0; M^-1 P]`` (eqs. 5.3-5.4)."""
    n = M.shape[0]
    MK = np.linalg.solve(M, np.hstack([K, C_damp, P]))
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-MK[:, :n], -MK[:, n:2 * n]]])
    B = np.vstack([np.zeros((n, P.shape[1])), MK[:, 2 * n:]])
    return A, B
