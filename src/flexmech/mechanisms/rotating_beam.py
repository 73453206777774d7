"""The rotating flexible beam: a hub driving a clamped-free beam (Sec. 4.3, Tables 5.1 and 7.2).

Lagrangian (4.73) linearized in the elastic coordinates (the rigid-body rotation is kept exact,
only ``u^2 theta_dot^2`` is dropped): with ``u(x, t) = Phi(x) q(t)``

    M = [[I_t, gamma^T], [gamma, Gamma]],  K = [[0, 0], [0, Omega]],  tau = [tau, 0, ..]

(eqs. 4.78-4.85 for normal modes, 4.93-4.97 for splines), ``I_t = I_h + I_b`` (4.75),
``gamma = int m x Phi dx`` (4.76, 4.90). The tip angle ``psi = theta + u(L)/L`` (eqs. 4.68-4.69)
is ``xi^T q`` with ``xi = [1, Phi(L)/L]`` (eqs. 4.86-4.87, 4.98-4.99). Optional structural
damping adds ``[[0, 0], [0, Lambda]]``, ``Lambda`` the discretized beam's damping matrix of the
beam's ``damping_model``: the slope-rate Rayleigh function (4.3), Kelvin-Voigt, or a modal ratio
on the modes of the clamped-free beam alone (:mod:`flexmech.beams.damping`, docs/damping.md).

Symbol table
------------
| Quantity                         | Symbol   | Code name                         | Unit      |
|----------------------------------|----------|-----------------------------------|-----------|
| hub inertia                      | I_h      | ``hub_inertia``                   | kg m^2    |
| rigid-beam inertia about hub     | I_b      | ``beam.inertia_about_root``       | kg m^2    |
| rigid-elastic coupling           | gamma    | ``coupling``                      | kg m^2    |
| elastic mass / stiffness         | Gamma, Omega | ``discretized.Gamma / .Omega`` | -         |
| generalized coordinates          | q        | [theta, q_1 .. q_{n-1}]           | rad, 1/m  |
| damping model, its parameter     | c, eta, zeta | ``beam.damping_model``, ...   | N s, s, - |
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from flexmech.beams import BeamProperties, CubicSplineBeam, NormalModeBeam, node_positions
from flexmech.beams.damping import MODEL_PARAMETER
from flexmech.beams.modes import check_modes
from flexmech.errors import ConfigError, field_error, prefixed
from flexmech.linear.state_space import StateSpaceModel, second_order_state_space

DISCRETIZATIONS = ("spline", "modes")


@dataclass(frozen=True)
class RotatingBeam:
    """Hub plus clamped-free beam rotating in a horizontal plane.

    Parameters
    ----------
    beam : BeamProperties
    hub_inertia : float
        ``I_h`` [kg m^2], >= 0.
    discretization : {"spline", "modes"}
    nodes : int or tuple of float
        Spline supporting points (>= 3) when ``discretization == "spline"``.
    modes : int
        Number of normal modes when ``discretization == "modes"``.
    strain_gauges : tuple of float
        Abscissae [m] where curvature outputs ``curvature@x`` are added to C.
    include_damping : bool
        Add the structural damping matrix of ``beam.damping_model`` (``Lambda`` of the
        discretization).
    free_end : {"zero-moment", "zero-shear"}
        Spline free-end condition; ``"zero-shear"`` is the thesis' printed (wrong) eq. (2.53),
        kept to reproduce the discrepancy (see :mod:`flexmech.beams.splines`).
    """

    beam: BeamProperties
    hub_inertia: float
    discretization: str = "spline"
    nodes: int | tuple[float, ...] = 5
    modes: int = 4
    strain_gauges: tuple[float, ...] = ()
    include_damping: bool = True
    free_end: str = "zero-moment"

    def __post_init__(self) -> None:
        problems = []
        if self.discretization not in DISCRETIZATIONS:
            problems.append(field_error("discretization", f"must be one of {DISCRETIZATIONS}",
                                        self.discretization))
        if not np.isfinite(self.hub_inertia) or self.hub_inertia < 0:
            problems.append(field_error("hub.inertia", "must be a non-negative finite number",
                                        self.hub_inertia))
        for x in self.strain_gauges:
            if not 0 <= x <= self.beam.length:
                problems.append(field_error("sensors.strain_gauges",
                                            f"positions must lie in [0, {self.beam.length}]", x))
        if problems:
            raise ConfigError(problems)
        object.__setattr__(self, "strain_gauges", tuple(float(x) for x in self.strain_gauges))

    @cached_property
    def discretized(self) -> CubicSplineBeam | NormalModeBeam:
        """The clamped-free beam discretization (spline or modal)."""
        if self.discretization == "spline":
            return CubicSplineBeam(self.beam, "clamped-free", self.nodes, free_end=self.free_end)
        return NormalModeBeam(self.beam, "clamped-free", self.modes)

    @property
    def num_elastic(self) -> int:
        return self.discretized.num_coordinates

    @cached_property
    def coupling(self) -> np.ndarray:
        """``gamma = int m x Phi dx`` (eqs. 4.76, 4.90), shape (n-1,)."""
        b = self.beam
        return self.discretized.integrate_vector(0, lambda x: b.mass_at(x) * x)

    @cached_property
    def total_inertia(self) -> float:
        """``I_t = I_h + int m x^2 dx`` (eq. 4.75)."""
        return self.hub_inertia + self.beam.inertia_about_root

    @cached_property
    def mass_matrix(self) -> np.ndarray:
        """``M`` of eqs. (4.79) / (4.94), shape (n, n)."""
        g = self.coupling
        return np.block([[np.array([[self.total_inertia]]), g[None, :]],
                         [g[:, None], self.discretized.Gamma]])

    @cached_property
    def stiffness_matrix(self) -> np.ndarray:
        """``K`` of eqs. (4.80) / (4.95)."""
        K = np.zeros((self.num_elastic + 1,) * 2)
        K[1:, 1:] = self.discretized.Omega
        return K

    @cached_property
    def damping_matrix(self) -> np.ndarray:
        """``[[0, 0], [0, Lambda]]``, (n, n): no damping on the hub angle, the beam's
        ``Lambda`` (:meth:`CubicSplineBeam.damping_matrix`, :attr:`NormalModeBeam.Lambda`) on the
        elastic coordinates. ``modal`` damping sets its ratio on the modes of the clamped-free
        beam alone, so the hub + beam modes get ratios near, not equal to, it (docs/damping.md).
        """
        C = np.zeros((self.num_elastic + 1,) * 2)
        if self.include_damping and _damping_parameter(self.beam) > 0:
            C[1:, 1:] = self.discretized.Lambda
        return C

    @cached_property
    def tip_angle_row(self) -> np.ndarray:
        """``xi = [1, Phi(L)/L]``: tip angle ``psi = xi^T q`` (eqs. 4.87, 4.99)."""
        return np.concatenate([[1.0], self.discretized.shape(self.beam.length) / self.beam.length])

    def coordinate_names(self) -> tuple[str, ...]:
        return ("theta",) + tuple(f"q{i}" for i in range(1, self.num_elastic + 1))

    def state_names(self) -> tuple[str, ...]:
        names = self.coordinate_names()
        return names + tuple(f"{name}_dot" for name in names)

    def frequencies(self) -> np.ndarray:
        """Elastic natural frequencies of hub + beam [rad/s] (the rigid mode removed)."""
        from flexmech.beams import natural_frequencies

        w = natural_frequencies(self.mass_matrix, self.stiffness_matrix)
        return w[1:]

    def state_space(self) -> StateSpaceModel:
        """State-space model with input torque [N m] (eqs. 5.1-5.7).

        States ``[q, q_dot]``; outputs ``tip_angle`` [rad], ``hub_angle`` [rad] and
        ``curvature@x`` [1/m] for every strain gauge.
        """
        n = self.num_elastic + 1
        p = np.zeros((n, 1))
        p[0, 0] = 1.0
        A, B = second_order_state_space(self.mass_matrix, self.stiffness_matrix,
                                        self.damping_matrix, p)
        rows = [self.tip_angle_row, np.eye(n)[0]]
        names = ["tip_angle", "hub_angle"]
        for x in self.strain_gauges:
            rows.append(np.concatenate([[0.0], self.discretized.shape(x, 2)]))
            names.append(f"curvature@{x:g}")
        C = np.hstack([np.array(rows), np.zeros((len(rows), n))])
        return StateSpaceModel(A, B, C, np.zeros((len(rows), 1)), self.state_names(),
                               ("torque",), tuple(names))


def _damping_parameter(beam: BeamProperties) -> float:
    """The parameter of the beam's damping model (``c``, ``eta`` or ``zeta``)."""
    return float(getattr(beam, MODEL_PARAMETER[beam.damping_model]))


def from_config(config: dict) -> RotatingBeam:
    """Build the model from a validated ``rotating-beam`` config (see presets/*.toml).

    Every problem in the beam properties and the model fields is reported in one ConfigError.
    """
    problems: list[str] = []
    section = config["beam"]
    try:
        beam = BeamProperties(section["length"], section["mass_per_length"],
                              section["flexural_rigidity"], section["damping"],
                              section["damping_model"], section["kelvin_voigt_time"],
                              section["modal_damping_ratio"])
    except ConfigError as exc:
        problems += prefixed(exc.problems, "beam")
        beam = None
    disc = config["discretization"]
    nodes = tuple(disc["nodes"]) if isinstance(disc["nodes"], list) else disc["nodes"]
    # The rules live with the discretizations; here they are only applied up front so that
    # every problem of the config is reported together, named by its config path.
    for check in (lambda: node_positions(beam.length if beam else 1.0, nodes),
                  lambda: check_modes(disc["modes"])):
        try:
            check()
        except ConfigError as exc:
            problems += prefixed(exc.problems, "discretization")
    if not problems:
        from flexmech.limits import MAX_DESIGN_COORDINATES

        field, count = (("discretization.modes", disc["modes"]) if disc["method"] == "modes" else
                        ("discretization.nodes", len(nodes) if isinstance(nodes, tuple)
                         else nodes))
        if count > MAX_DESIGN_COORDINATES:
            problems.append(field_error(field, f"must be at most {MAX_DESIGN_COORDINATES} for a "
                                        "rotating beam, whose LQ and Kalman designs are "
                                        "O(n^3) Riccati solves (flexmech.limits)", count,
                                        "use fewer"))
    if problems or beam is None:
        raise ConfigError(problems)
    return RotatingBeam(beam, config["hub"]["inertia"], disc["method"], nodes, disc["modes"],
                        tuple(config["sensors"]["strain_gauges"]))
