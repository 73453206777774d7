"""Exudyn ANCF plants: the flexible four-bar and the rotating beam, torque-driven, sample by sample.

Exudyn (Gerstmayr, https://github.com/jgerstmayr/EXUDYN) is an independent nonlinear
finite-element multibody code. These plants build the mechanisms of flexmech's presets in it, so
that a controller designed on flexmech's spline model can be run against a plant nobody here
wrote:

* flexible links: chains of ``ObjectANCFCable2D``, the planar Euler-Bernoulli ANCF cable
  (Gerstmayr & Irschik 2008) with the exact axial strain ``|r'| - 1`` and curvature
  ``r' x r'' / |r'|^3``: geometrically nonlinear, extensible, no shortening assumption;
* :class:`ExudynFourBar` (Table 7.1): a rigid crank (``ObjectRigidBody2D``: rod ``m_2 a_2`` plus
  its joint masses) pinned at ``O2``, ANCF coupler ``A -> B`` and rocker ``O4 -> B``, revolute
  joints at ``A``, ``B``, ``O4`` and the joint point masses where the preset puts them (as in
  ``bench/exudyn_fourbar.py``, whose construction this is, with the prescribed crank replaced by a
  torque: a ``LoadCoordinate`` on the crank's rotation coordinate);
* :class:`ExudynRotatingBeam` (Table 7.2): a hub (``ObjectRigidBody2D`` of inertia ``I_h``, pinned
  at its centre) with the ANCF beam clamped to it (Exudyn's ``GenericJoint`` between the root
  node's rigid marker and the hub, position and rotation constrained, as in Exudyn's example
  ``ANCFrotatingCable2D.py``), torque on the hub's rotation coordinate.

Both start undeformed and at rest (the four-bar at ``initial_angle``), in the horizontal plane (no
gravity).

Advancing. The plant is integrated by Exudyn's generalized-alpha solver
(``MainSolverImplicitSecondOrder``, index-3 constraints, spectral radius ``rho_inf``) at the fixed
step ``options.time_step``. The solver is initialized once (:meth:`reset`) and every
:meth:`advance` moves its end time on and calls ``SolveSteps``: the state, the algorithmic
accelerations and the Jacobian factorization carry over between samples, exactly as in one long
run (checked in ``tests/plants/test_exudyn_ancf.py``: advancing in 5 ms pieces gives the
crank angle of one 50 ms call to 1.2e-9 relative, the Newton tolerance: the modified Newton
method takes a fresh Jacobian at each advance). The torque is a ``LoadCoordinate`` whose value is
set with ``mbs.SetLoadParameter`` before each advance: a zero-order hold with no Python in
Exudyn's step. Calling the public ``mbs.SolveDynamic`` once per sample instead re-initializes the
solver (initial accelerations, Jacobian) every time.

Cost (the preset four-bar, 16 elements a link, ``h`` = 5e-4 s, one core shared with other
jobs): 1.1-3.6 s of wall time per simulated second, closed loop included; advancing in 200
pieces of 5 ms costs the same as one 1 s call (3.5-4.0 s against 3.8-4.1 s under load), while
200 ``SolveDynamic`` calls continuing from the last state (``updateInitialValues``) cost 40 %
more and, restarting the integrator each time, end 6e-4 relative away in the crank angle.

Axial stiffness. flexmech's links are inextensible; the ANCF cable needs ``EA``. The presets
give ``EI`` of a solid rectangular section, so ``EA = 12 EI / h^2`` with ``h`` the section's
thickness in the bending plane (:attr:`AncfOptions.section_thickness`): Table 7.1's 3 mm bars give
``EA = 6.39e6 N`` (``71e9 * 0.003 * 0.030``), Table 7.2's 3.2 mm beam ``1.73e7 N``.

Damping. flexmech's structural damping is the Rayleigh function ``D = 1/2 int c u_xt^2 dx``
(eq. 4.3, coefficient ``c`` [N s]): it damps the *slope* rate. Exudyn's ``bendingDamping`` ``d``
[N m^2 s] adds the virtual work ``int d kappa_t delta kappa dx``: it damps the *curvature* rate,
``d / EI`` times the stiffness (stiffness-proportional). No ``d`` reproduces ``c`` for every mode
(a mode of wavenumber ``beta`` gets ``c beta^2`` from one and ``d beta^4`` from the other); the
mapping :func:`matched_bending_damping` gives the first elastic mode of the link the same damping
ratio in both codes, ``d = EI phi^T Lambda phi / phi^T Omega phi`` on flexmech's discretization
(for a pinned-pinned link ``d -> c (a / pi)^2``), and the higher modes more damping in Exudyn
than in flexmech. ``axialDamping`` is 0 (flexmech has no axial motion).

What a controller meets here. The preset's links have no structural damping, and at
``rho_inf = 0.9`` the generalized-alpha method leaves the ANCF's many bending modes above the
design model's almost undamped. The preset's NOC-LQG (5-node design, 200 Hz, 2.4166 rad/s)
holds the speed on this plant for about 1.5 s, then drives them unstable (diverged at 4.4 s;
as unstable with 32 elements or ``h = 2.5e-4`` s). flexmech's own 9-node plant under the same
5-node controller does the same (spillover into modes the design does not have), and both are
stable with 1 % damping of each link's first mode (``c = 2 zeta sqrt(EI m) = 0.0216 N s``, in
the design and the plant): RMS speed error 0.157 rad/s and midspan curvatures 6.8e-3 /
7.0e-3 1/m over 1-6 s here, 0.154 rad/s and 7.0e-3 / 6.6e-3 1/m on the 9-node plant.
``rho_inf = 0.5`` (numerical damping of the high modes) also keeps the undamped loop stable.

Curvature readout. ``curvature(link, x)`` is ``CurvatureLocal`` of the element containing ``x``
at its local abscissa (sign: counter-clockwise bending in the link's own frame, proximal to
distal, as flexmech's ``u''``); at an element boundary (e.g. midspan with an even element count)
the mean of the two elements that meet there (their jump falls as ``h^3``, bench B3).

Symbol table
------------
| Quantity                     | Symbol   | Code name                            | Unit     |
|------------------------------|----------|--------------------------------------|----------|
| ANCF elements per link       | n_e      | ``AncfOptions.elements``             | -        |
| integrator step              | h        | ``AncfOptions.time_step``            | s        |
| generalized-alpha rho_inf    | rho_inf  | ``AncfOptions.spectral_radius``      | -        |
| axial stiffness              | EA       | ``12 EI / h_s^2``                    | N        |
| section thickness            | h_s      | ``AncfOptions.section_thickness``    | m        |
| ANCF bending damping         | d        | :func:`matched_bending_damping`      | N m^2 s  |
| flexmech structural damping  | c        | ``LinkSpec.damping``                 | N s      |
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from flexmech.errors import ConfigError, SimulationError, field_error, is_finite_number
from flexmech.mechanisms.fourbar.geometry import FourBar
from flexmech.mechanisms.rotating_beam import RotatingBeam

#: Section thickness [m] of Table 7.1's links (3 mm x 30 mm aluminium bars, Sec. 7.3).
FOURBAR_SECTION_THICKNESS = 0.003
#: Section thickness [m] of Table 7.2's beam (0.0762 m x 0.0032 m; see the preset's notes).
ROTATING_BEAM_SECTION_THICKNESS = 0.0032

#: Newton absolute tolerance (residual per coordinate, N or m). Exudyn's default 1e-10 lies
#: below the round-off floor of these models (about 2e-8: EA ~ 1e7 N times the rounding of the
#: nodal positions), where Newton never converges (bench/exudyn_fourbar.py measured this; 1e-5
#: and 1e-7 changed its curvature amplitudes by < 1e-7 relative).
NEWTON_ABSOLUTE_TOLERANCE = 1e-6


def _exudyn():
    """Import Exudyn where it is needed, so that importing flexmech never needs it."""
    try:
        import exudyn
    except ImportError:
        raise ConfigError(field_error(
            "simulation.plant", "needs the Exudyn package, which is not installed",
            "exudyn-ancf", "pip install exudyn (or flexmech's dev extra)")) from None
    return exudyn


@dataclass(frozen=True)
class AncfOptions:
    """Discretization and integrator of an Exudyn ANCF plant.

    Parameters
    ----------
    elements : int
        ANCF elements per flexible link, even (so that midspan is a node), >= 2. 16 (default)
        resolves a link as finely as flexmech's 17-node spline. Measured on the preset's
        NOC-LQG at 200 Hz (links with 1 % first-mode damping, RMS over 1-3 s): 8, 16 and 32
        elements give speed errors 0.1725, 0.1744, 0.1748 rad/s and coupler midspan curvatures
        7.574e-3, 7.520e-3, 7.503e-3 1/m (16 to 32: 0.2-0.3 %).
    time_step : float
        Fixed step ``h`` [s] of the generalized-alpha solver; every advance must be a whole
        number of steps. 5e-4 s is 10 steps a 200 Hz sample; halving it changed the run above
        by 0.6 % (speed error) and 0.1-0.3 % (curvatures).
    spectral_radius : float
        Generalized-alpha ``rho_inf`` in [0, 1) (index-3 constraints need < 1).
    section_thickness : float or None
        ``h_s`` [m] of ``EA = 12 EI / h_s^2``; None: the preset's (3 mm four-bar, 3.2 mm beam).
    newton_tolerance : float
        Newton absolute tolerance (see :data:`NEWTON_ABSOLUTE_TOLERANCE`).
    """

    elements: int = 16
    time_step: float = 5e-4
    spectral_radius: float = 0.9
    section_thickness: float | None = None
    newton_tolerance: float = NEWTON_ABSOLUTE_TOLERANCE

    def __post_init__(self) -> None:
        problems = []
        if not (isinstance(self.elements, (int, np.integer)) and not isinstance(self.elements, bool)
                and self.elements >= 2 and self.elements % 2 == 0):
            problems.append(field_error("plant.exudyn.elements", "must be an even integer "
                                        ">= 2 (midspan is a node)", self.elements, "16"))
        if not (is_finite_number(self.time_step) and self.time_step > 0):
            problems.append(field_error("plant.exudyn.time_step",
                                        "must be a positive number of seconds", self.time_step,
                                        "5e-4 (10 steps a 200 Hz sample)"))
        if not (is_finite_number(self.spectral_radius) and 0 <= self.spectral_radius < 1):
            problems.append(field_error("plant.exudyn.spectral_radius",
                                        "must lie in [0, 1) (index-3 constraints)",
                                        self.spectral_radius, "0.9"))
        if self.section_thickness is not None and not (
                is_finite_number(self.section_thickness) and self.section_thickness > 0):
            problems.append(field_error("plant.exudyn.section_thickness",
                                        "must be a positive length [m] or None",
                                        self.section_thickness))
        if not (is_finite_number(self.newton_tolerance) and self.newton_tolerance > 0):
            problems.append(field_error("plant.exudyn.newton_tolerance",
                                        "must be a positive number", self.newton_tolerance))
        if problems:
            raise ConfigError(problems)


def matched_bending_damping(mass: np.ndarray, stiffness: np.ndarray, damping: np.ndarray,
                            flexural_rigidity: float) -> float:
    """Exudyn ``bendingDamping`` ``d`` [N m^2 s] giving the first elastic mode the damping ratio
    that flexmech's structural damping gives it (module notes).

    ``mass``, ``stiffness``, ``damping``: flexmech's matrices on one set of coordinates (a
    link's ``Gamma, Omega, Lambda``, or a hub-beam's ``M, K, C``); the stiffness is
    ``int EI Phi''^T Phi''``, so Exudyn's damping on the same coordinates is ``(d / EI) Omega``
    and ``d = EI phi^T Lambda phi / phi^T Omega phi`` for the lowest mode ``phi`` with
    ``phi^T Omega phi > 0`` (a rigid mode is skipped).
    """
    from scipy.linalg import eigh

    if not np.any(damping):
        return 0.0
    values, vectors = eigh(stiffness, mass)
    scale = max(float(np.max(np.abs(values))), 1e-300)
    for value, phi in zip(values, vectors.T, strict=True):
        if value > 1e-9 * scale:
            return float(flexural_rigidity * (phi @ damping @ phi) / (phi @ stiffness @ phi))
    return 0.0


class _AncfPlant:
    """What both plants share: the solver, stepping, the torque load and the readouts."""

    options: AncfOptions
    links: tuple[str, ...]

    def __init__(self, options: AncfOptions | None) -> None:
        self.options = options or AncfOptions()
        self._exu = _exudyn()
        self.reset()

    # ---------------------------------------------------------------- subclass hooks
    def _build(self, mbs: Any) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    # ---------------------------------------------------------------- state
    def reset(self) -> None:
        """Rebuild the Exudyn system undeformed and at rest at ``t = 0`` and initialize its
        solver."""
        exu = self._exu
        self._system_container = exu.SystemContainer()
        self.mbs = self._system_container.AddSystem()
        self._elements: dict[str, list[int]] = {}
        self._lengths: dict[str, float] = {}
        self._build(self.mbs)
        self.mbs.Assemble()
        settings = exu.SimulationSettings()
        h = self.options.time_step
        # The horizon only sets the step size (endTime / numberOfSteps); each advance moves the
        # solver's end time, nothing is stored per step.
        horizon_steps = 10**9
        settings.timeIntegration.numberOfSteps = horizon_steps
        settings.timeIntegration.endTime = horizon_steps * h
        settings.timeIntegration.verboseMode = 0
        settings.timeIntegration.generalizedAlpha.spectralRadius = self.options.spectral_radius
        settings.timeIntegration.newton.absoluteTolerance = self.options.newton_tolerance
        settings.solution.file.write = False
        settings.solution.sensors.writePeriod = settings.timeIntegration.endTime
        self._settings = settings
        self._solver = exu.MainSolverImplicitSecondOrder()
        if not self._solver.InitializeSolver(self.mbs, settings):
            raise SimulationError("Exudyn could not initialize its solver at t = 0 s: "
                                  f"{self._solver.GetErrorString()}")
        self._steps = 0
        self.torque = 0.0

    @property
    def time(self) -> float:
        """Plant time [s] (a whole number of steps ``h``)."""
        return self._steps * self.options.time_step

    def advance(self, torque: float, duration: float) -> None:
        """Hold ``torque`` [N m] on the actuated joint over ``[t, t + duration]``.

        Raises
        ------
        ConfigError
            If ``duration`` is not a positive whole number of steps ``h`` or the torque is not
            finite.
        SimulationError
            If Exudyn's Newton iteration fails (the message names the time).
        """
        h = self.options.time_step
        steps = round(duration / h) if is_finite_number(duration) else 0
        if not (is_finite_number(duration) and steps >= 1
                and abs(steps * h - duration) <= 1e-9 * duration):
            raise ConfigError(field_error(
                "duration", f"must be a positive whole number of plant steps h = {h:g} s",
                duration, "set plant.exudyn.time_step to the sample time / an integer"))
        if not is_finite_number(torque):
            raise ConfigError(field_error("torque", "must be a finite number [N m]", torque))
        self.torque = float(torque)
        self.mbs.SetLoadParameter(self._load, "load", self.torque)
        t0 = self.time
        self._steps += steps
        it = self._solver.it
        it.endTime = self._steps * h
        self._solver.it = it
        if not self._solver.SolveSteps(self.mbs, self._settings):
            raise SimulationError(f"Exudyn's generalized-alpha solver failed between t = "
                                  f"{t0:.4f} s and {self.time:.4f} s (held torque "
                                  f"{self.torque:.4g} N m): {self._solver.GetErrorString()}")

    # ---------------------------------------------------------------- readouts
    def _coordinate(self, node: int, index: int, rate: bool = False) -> float:
        kind = (self._exu.OutputVariableType.Coordinates_t if rate
                else self._exu.OutputVariableType.Coordinates)
        return float(self.mbs.GetNodeOutput(node, kind)[index])

    @property
    def angle(self) -> float:
        """Angle [rad] of the actuated joint (crank or hub) from the ground's x axis."""
        return self._angle0 + self._coordinate(self._drive_node, 2)

    @property
    def rate(self) -> float:
        """Rate [rad/s] of the actuated joint."""
        return self._coordinate(self._drive_node, 2, rate=True)

    def link_length(self, link: str) -> float:
        """Undeformed length [m] of a flexible link."""
        self._check_link(link)
        return self._lengths[link]

    def _check_link(self, link: str) -> None:
        if link not in self._elements:
            raise ConfigError(field_error("link", f"must be one of {tuple(self._elements)}",
                                          link))

    def curvature(self, link: str, x: float) -> float:
        """Curvature [1/m] of ``link`` at abscissa ``x`` [m] from its proximal end (module
        notes: the mean of the two elements at an element boundary)."""
        self._check_link(link)
        length = self._lengths[link]
        if not (is_finite_number(x) and -1e-12 * length <= x <= length * (1 + 1e-12)):
            raise ConfigError(field_error("x", f"must lie in [0, {length:g}] m along the {link}",
                                          x))
        elements = self._elements[link]
        n = len(elements)
        h = length / n
        position = min(max(x / h, 0.0), float(n))
        k = round(position)
        kind = self._exu.OutputVariableType.CurvatureLocal
        if abs(position - k) <= 1e-9 and 0 < k < n:     # an interior element boundary
            left = self.mbs.GetObjectOutputBody(elements[k - 1], kind, [h, 0.0, 0.0])
            right = self.mbs.GetObjectOutputBody(elements[k], kind, [0.0, 0.0, 0.0])
            return 0.5 * float(np.ravel(left)[0] + np.ravel(right)[0])
        k = min(int(position), n - 1)
        local = min(max(x - k * h, 0.0), h)
        return float(np.ravel(self.mbs.GetObjectOutputBody(elements[k], kind,
                                                           [local, 0.0, 0.0]))[0])

    def axial_force(self, link: str, x: float) -> float:
        """Axial force [N] (tension positive) of ``link`` at abscissa ``x`` [m]: ``ForceLocal``
        of the element containing ``x`` (the first of two at a boundary)."""
        self._check_link(link)
        length = self._lengths[link]
        if not (is_finite_number(x) and 0 <= x <= length):
            raise ConfigError(field_error("x", f"must lie in [0, {length:g}] m along the {link}",
                                          x))
        elements = self._elements[link]
        h = length / len(elements)
        k = min(int(x / h), len(elements) - 1)
        value = self.mbs.GetObjectOutputBody(elements[k], self._exu.OutputVariableType.ForceLocal,
                                             [min(max(x - k * h, 0.0), h), 0.0, 0.0])
        return float(np.ravel(value)[0])

    # ---------------------------------------------------------------- building blocks
    def _cable(self, mbs: Any, name: str, start: np.ndarray, end: np.ndarray, *, length: float,
               mass_per_length: float, flexural_rigidity: float, bending_damping: float,
               section_thickness: float) -> list[int]:
        """An undeformed straight chain of ANCF cable elements from ``start`` to ``end``;
        returns its node numbers."""
        from exudyn.itemInterface import NodePoint2DSlope1, ObjectANCFCable2D

        n = self.options.elements
        chord = np.asarray(end, dtype=float) - np.asarray(start, dtype=float)
        direction = chord / np.linalg.norm(chord)
        nodes = [mbs.AddNode(NodePoint2DSlope1(referenceCoordinates=[
            *(start + k / n * chord), *direction])) for k in range(n + 1)]
        axial = 12.0 * flexural_rigidity / section_thickness**2
        self._elements[name] = [mbs.AddObject(ObjectANCFCable2D(
            nodeNumbers=[nodes[k], nodes[k + 1]], length=length / n,
            massPerLength=mass_per_length, bendingStiffness=flexural_rigidity,
            axialStiffness=axial, bendingDamping=bending_damping, axialDamping=0.0))
            for k in range(n)]
        self._lengths[name] = float(length)
        return nodes

    def _torque_load(self, mbs: Any, node: int) -> None:
        from exudyn.itemInterface import LoadCoordinate, MarkerNodeCoordinate

        self._drive_node = node
        self._load = mbs.AddLoad(LoadCoordinate(
            markerNumber=mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=node, coordinate=2)),
            load=0.0))


def _rigid_crank(fourbar: FourBar) -> tuple[float, float, float]:
    """Mass [kg], centre-of-mass abscissa from O2 [m], central inertia [kg m^2] of the rigid
    crank: the uniform rod ``m_2 a_2`` with its proximal and distal joint masses (the body of
    :func:`flexmech.mechanisms.fourbar.rigid.rigid_body`)."""
    from flexmech.mechanisms.fourbar.rigid import rigid_body

    crank = fourbar.crank
    body = rigid_body(crank.length, crank.mass_per_length, crank.proximal_mass,
                      crank.distal_mass)
    return body.mass, body.center, body.inertia


class ExudynFourBar(_AncfPlant):
    """The flexible four-bar in Exudyn with a torque on the rigid crank (module notes).

    Parameters
    ----------
    fourbar : FourBar
        Rigid crank, flexible coupler and rocker (the preset's layout): lengths, masses per
        length, EI, damping, joint masses and branch are used; flexmech's nodes and shortening
        switches are not.
    initial_angle : float
        ``theta2(0)`` [rad]; the linkage starts there undeformed and at rest.
    options : AncfOptions
    crank_motion : callable or None
        ``t -> (theta2, theta2_dot, theta2_ddot)`` to *prescribe* the crank instead of driving
        it by a torque (the open-loop reference of ``bench/exudyn_fourbar.py``): an
        ``ObjectConnectorCoordinate`` whose offset user functions are the motion, exact in the
        index-3 solver; ``advance`` then only accepts a zero torque. ``theta2(0)`` must be
        ``initial_angle``.

    Readouts: ``crank_angle`` (= ``angle``) [rad], ``crank_rate`` (= ``rate``) [rad/s],
    ``curvature("coupler" | "rocker", x)`` [1/m], ``axial_force(link, x)`` [N].

    Raises
    ------
    ConfigError
        For another layout than rigid crank / flexible coupler and rocker, or bad options.
    """

    links = ("coupler", "rocker")

    def __init__(self, fourbar: FourBar, *, initial_angle: float,
                 options: AncfOptions | None = None,
                 crank_motion: Callable[[float], tuple[float, float, float]] | None = None
                 ) -> None:
        problems = []
        if fourbar.crank.flexible or not (fourbar.coupler.flexible and fourbar.rocker.flexible):
            problems.append(field_error(
                "mechanism", "must have a rigid crank and a flexible coupler and rocker for the "
                "Exudyn plant", [link.flexible for link in fourbar.links],
                "set crank.flexible = false, coupler.flexible = rocker.flexible = true"))
        if not is_finite_number(initial_angle):
            problems.append(field_error("drive.initial_angle", "must be a finite angle [rad]",
                                        initial_angle))
        elif crank_motion is not None and not math.isclose(
                crank_motion(0.0)[0], initial_angle, rel_tol=0.0, abs_tol=1e-12):
            problems.append(field_error("crank_motion", "must start at initial_angle",
                                        crank_motion(0.0)[0], f"theta2(0) = {initial_angle}"))
        if problems:
            raise ConfigError(problems)
        self.fourbar = fourbar
        self.initial_angle = float(initial_angle)
        self.crank_motion = crank_motion
        super().__init__(options)

    @property
    def crank_angle(self) -> float:
        """``theta2`` [rad]."""
        return self.angle

    @property
    def crank_rate(self) -> float:
        """``theta2_dot`` [rad/s]."""
        return self.rate

    def bending_damping(self, link: str) -> float:
        """Exudyn ``bendingDamping`` [N m^2 s] of a link (:func:`matched_bending_damping` on
        the link's own pinned-pinned spline discretization)."""
        spec = getattr(self.fourbar, link)
        if not (spec.damping or spec.kelvin_voigt_time or spec.modal_damping_ratio):
            return 0.0
        beam = spec.beam("pinned-pinned")       # any damping model: its matrix, matched on mode 1
        return matched_bending_damping(beam.Gamma, beam.Omega, beam.damping_matrix(),
                                       spec.flexural_rigidity)

    def _prescribe(self, mbs: Any, crank_node: int) -> None:
        from exudyn.itemInterface import (
            MarkerNodeCoordinate,
            NodePointGround,
            ObjectConnectorCoordinate,
        )

        motion, theta0 = self.crank_motion, self.initial_angle
        ground_node = mbs.AddNode(NodePointGround(referenceCoordinates=[0.0, 0.0, 0.0]))

        # The node's coordinate is the rotation relative to its reference theta0.
        def offset(mbs, t, item, value):
            return motion(t)[0] - theta0

        def offset_rate(mbs, t, item, value):
            return motion(t)[1]

        mbs.AddObject(ObjectConnectorCoordinate(
            markerNumbers=[mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=ground_node,
                                                              coordinate=0)),
                           mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=crank_node,
                                                              coordinate=2))],
            offsetUserFunction=offset, offsetUserFunction_t=offset_rate))

    def advance(self, torque: float, duration: float) -> None:
        """As :meth:`_AncfPlant.advance`; with a prescribed crank only ``torque = 0``."""
        if self.crank_motion is not None and torque != 0:
            raise ConfigError(field_error("torque", "must be 0 when the crank motion is "
                                          "prescribed", torque, "drop crank_motion to drive "
                                          "the crank by a torque"))
        super().advance(torque, duration)

    def _build(self, mbs: Any) -> None:
        from exudyn.itemInterface import (
            MarkerBodyPosition,
            MarkerNodePosition,
            NodePoint2D,
            NodeRigidBody2D,
            ObjectGround,
            ObjectJointRevolute2D,
            ObjectMassPoint2D,
            ObjectRigidBody2D,
        )

        from flexmech.mechanisms.fourbar.kinematics import configuration

        fourbar = self.fourbar
        theta0 = self.initial_angle
        config = configuration(fourbar, np.concatenate([[theta0],
                                                        np.zeros(fourbar.num_dof - 1)]))
        _, A0, B0, O4 = config.joints
        thickness = self.options.section_thickness or FOURBAR_SECTION_THICKNESS
        ground = mbs.AddObject(ObjectGround(referencePosition=[0.0, 0.0, 0.0]))

        # Crank: rigid body, node at its centre of mass, pinned at O2, torque on its rotation.
        mass, centre, inertia = _rigid_crank(fourbar)
        crank_node = mbs.AddNode(NodeRigidBody2D(referenceCoordinates=[
            centre * math.cos(theta0), centre * math.sin(theta0), theta0]))
        crank_body = mbs.AddObject(ObjectRigidBody2D(mass=mass, inertia=inertia,
                                                     nodeNumber=crank_node))
        mbs.AddObject(ObjectJointRevolute2D(markerNumbers=[
            mbs.AddMarker(MarkerBodyPosition(bodyNumber=ground, localPosition=[0.0, 0.0, 0.0])),
            mbs.AddMarker(MarkerBodyPosition(bodyNumber=crank_body,
                                             localPosition=[-centre, 0.0, 0.0]))]))
        self._angle0 = theta0
        self._torque_load(mbs, crank_node)
        if self.crank_motion is not None:
            self._prescribe(mbs, crank_node)
        crank_tip = mbs.AddMarker(MarkerBodyPosition(
            bodyNumber=crank_body, localPosition=[fourbar.crank.length - centre, 0.0, 0.0]))

        def cable(name: str, start: np.ndarray, end: np.ndarray) -> list[int]:
            spec = getattr(fourbar, name)
            return self._cable(mbs, name, start, end, length=spec.length,
                               mass_per_length=spec.mass_per_length,
                               flexural_rigidity=spec.flexural_rigidity,
                               bending_damping=self.bending_damping(name),
                               section_thickness=thickness)

        def point_mass(position: np.ndarray, value: float) -> int:
            node = mbs.AddNode(NodePoint2D(referenceCoordinates=list(position)))
            mbs.AddObject(ObjectMassPoint2D(mass=value, nodeNumber=node))
            return mbs.AddMarker(MarkerNodePosition(nodeNumber=node))

        def pin(marker_a: int, marker_b: int) -> None:
            mbs.AddObject(ObjectJointRevolute2D(markerNumbers=[marker_a, marker_b]))

        coupler_nodes = cable("coupler", A0, B0)
        rocker_nodes = cable("rocker", O4, B0)
        coupler_start = mbs.AddMarker(MarkerNodePosition(nodeNumber=coupler_nodes[0]))
        pin(crank_tip, coupler_start)
        if fourbar.coupler.proximal_mass > 0:     # a mass at A carried by the coupler
            pin(coupler_start, point_mass(A0, fourbar.coupler.proximal_mass))
        # A mass at the ground pivot O4 (the rocker's proximal mass) has no dynamic effect.
        pin(mbs.AddMarker(MarkerBodyPosition(bodyNumber=ground, localPosition=[*O4, 0.0])),
            mbs.AddMarker(MarkerNodePosition(nodeNumber=rocker_nodes[0])))
        joint_B = point_mass(B0, fourbar.coupler.distal_mass + fourbar.rocker.distal_mass)
        pin(mbs.AddMarker(MarkerNodePosition(nodeNumber=coupler_nodes[-1])), joint_B)
        pin(mbs.AddMarker(MarkerNodePosition(nodeNumber=rocker_nodes[-1])), joint_B)


class ExudynRotatingBeam(_AncfPlant):
    """The rotating flexible beam in Exudyn with a torque on the hub (module notes).

    Parameters
    ----------
    model : RotatingBeam
        flexmech's hub-beam model (e.g. ``flexmech.mechanisms.rotating_beam.from_config`` of
        the preset ``cho1995-rotating-beam-experiment``): beam length, mass per length, EI,
        damping (mapped by :func:`matched_bending_damping` on its hub-beam matrices when
        ``model.include_damping``) and hub inertia are used.
    options : AncfOptions

    Readouts: ``hub_angle`` (= ``angle``) [rad], ``hub_rate`` (= ``rate``) [rad/s],
    ``curvature("beam", x)`` [1/m] (``x = 0`` at the hub).
    """

    links = ("beam",)

    #: Mass [kg] of the hub body; it is pinned at its centre of mass, so the value has no
    #: dynamic effect (Exudyn's rigid body needs one).
    HUB_MASS = 1.0

    def __init__(self, model: RotatingBeam, *, options: AncfOptions | None = None) -> None:
        self.model = model
        super().__init__(options)

    @property
    def hub_angle(self) -> float:
        """``theta`` [rad]."""
        return self.angle

    @property
    def hub_rate(self) -> float:
        """``theta_dot`` [rad/s]."""
        return self.rate

    @property
    def tip_deflection(self) -> float:
        """Transverse displacement [m] of the beam's tip in the hub frame (the hub turns about
        the origin): ``-sin(theta) x + cos(theta) y`` of the tip node's position."""
        x, y = np.ravel(self.mbs.GetNodeOutput(self._tip_node,
                                               self._exu.OutputVariableType.Position))[:2]
        theta = self.angle
        return float(-math.sin(theta) * x + math.cos(theta) * y)

    def bending_damping(self) -> float:
        """Exudyn ``bendingDamping`` [N m^2 s] of the beam: the first hub-beam mode's damping
        ratio matched (:func:`matched_bending_damping` on ``M, K, C`` of the model)."""
        model = self.model
        if not (model.include_damping and model.beam.damping > 0):
            return 0.0
        return matched_bending_damping(model.mass_matrix, model.stiffness_matrix,
                                       model.damping_matrix, model.beam.flexural_rigidity)

    def _build(self, mbs: Any) -> None:
        from exudyn.itemInterface import (
            MarkerBodyPosition,
            MarkerBodyRigid,
            MarkerNodeRigid,
            NodeRigidBody2D,
            ObjectGround,
            ObjectJointGeneric,
            ObjectJointRevolute2D,
            ObjectRigidBody2D,
        )

        beam = self.model.beam
        ground = mbs.AddObject(ObjectGround(referencePosition=[0.0, 0.0, 0.0]))
        hub_node = mbs.AddNode(NodeRigidBody2D(referenceCoordinates=[0.0, 0.0, 0.0]))
        # Exudyn needs a positive inertia; a hub of I_h = 0 is the beam alone.
        hub = mbs.AddObject(ObjectRigidBody2D(mass=self.HUB_MASS,
                                              inertia=max(self.model.hub_inertia, 1e-12),
                                              nodeNumber=hub_node))
        mbs.AddObject(ObjectJointRevolute2D(markerNumbers=[
            mbs.AddMarker(MarkerBodyPosition(bodyNumber=ground, localPosition=[0.0, 0.0, 0.0])),
            mbs.AddMarker(MarkerBodyPosition(bodyNumber=hub, localPosition=[0.0, 0.0, 0.0]))]))
        self._angle0 = 0.0
        self._torque_load(mbs, hub_node)
        nodes = self._cable(mbs, "beam", np.zeros(2), np.array([beam.length, 0.0]),
                            length=beam.length, mass_per_length=beam.mass_per_length,
                            flexural_rigidity=beam.flexural_rigidity,
                            bending_damping=self.bending_damping(),
                            section_thickness=(self.options.section_thickness
                                               or ROTATING_BEAM_SECTION_THICKNESS))
        self._tip_node = nodes[-1]
        # Clamp: root node position and slope direction fixed to the hub (x, y, rotation z).
        mbs.AddObject(ObjectJointGeneric(
            markerNumbers=[mbs.AddMarker(MarkerNodeRigid(nodeNumber=nodes[0])),
                           mbs.AddMarker(MarkerBodyRigid(bodyNumber=hub,
                                                         localPosition=[0.0, 0.0, 0.0]))],
            constrainedAxes=[1, 1, 0, 0, 0, 1]))


def stiffened(fourbar: FourBar, factor: float) -> FourBar:
    """The four-bar with the flexural rigidity of coupler and rocker times ``factor``: with a
    large factor the ANCF plant moves as the rigid linkage (used to check it against
    :class:`flexmech.mechanisms.fourbar.rigid.RigidFourBar`)."""
    return replace(fourbar, coupler=replace(fourbar.coupler,
                                            flexural_rigidity=fourbar.coupler.flexural_rigidity
                                            * factor),
                   rocker=replace(fourbar.rocker,
                                  flexural_rigidity=fourbar.rocker.flexural_rigidity * factor))
