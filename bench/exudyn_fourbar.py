"""Independent nonlinear finite-element reference of the flexible four-bar (issue 4 item 5, issue 6 B3).

The Table 7.1 linkage (Cho 1995, Sec. 7.3) is built in Exudyn (Gerstmayr, https://github.com/jgerstmayr/EXUDYN)
from the same preset flexmech uses (``load_config(preset="cho1995-fourbar")`` and
:func:`flexmech.mechanisms.fourbar.geometry.from_config`), so lengths, masses per length, EI, joint
masses, branch and the initial crank angle are shared:

* coupler (A -> B) and rocker (O4 -> B): chains of ``ObjectANCFCable2D`` elements, the planar
  Euler-Bernoulli ANCF cable of Gerstmayr & Irschik (2008) with the exact (geometrically nonlinear)
  axial strain ``|r'| - 1`` and curvature ``r' x r'' / |r'|^3``. The axial load that the joints put
  into these slender links therefore changes their bending stiffness by itself; no shortening
  assumption is made. Axial stiffness: the preset gives EI only, from an aluminium 3 mm x 30 mm
  section (E = 71 GPa, ``EI = E b h^3 / 12 = 4.7925 N m^2``); the same section gives
  ``EA = 71e9 * 9e-5 = 6.39e6 N`` (:data:`AXIAL_STIFFNESS`). flexmech's links are inextensible.
* crank: an ``ObjectRigidBody2D`` (rod of ``m_2 a_2`` plus the 0.0613 kg joint mass at A, as in the
  preset) pinned to the ground at O2 by a revolute joint; its rotation coordinate is prescribed by
  an ``ObjectConnectorCoordinate`` whose offset user function is the spin-up profile
  (:class:`flexmech.mechanisms.spinning_beam.SpinUpProfile`) with its time derivative. That is the
  constraint Exudyn offers for a prescribed coordinate; it enters the index-3 generalized-alpha
  solver exactly (no penalty spring, so no extra stiffness or compliance in the drive), and the
  crank's reaction torque is its Lagrange multiplier.
* revolute joints (position constraints, slopes free) at A (crank tip - first coupler node),
  B (last coupler node - joint point mass - last rocker node) and O4 (first rocker node - ground);
  the joint masses are point masses exactly where the preset puts them (a mass at the ground pivot
  O4 has no dynamic effect and is left out).
* midspan curvature: ``CurvatureLocal`` of the two elements that meet at the midspan node
  (an even number of elements), averaged; their jump is reported and falls as h^3.

No gravity (the linkage moves in the horizontal plane), no structural damping (the preset's
``damping = 0``). Exudyn integrates with its generalized-alpha method (spectral radius 0.9 by
default; index-3 constraints need < 1) at a fixed step.

The script prints a human table and a JSON document (the last stdout block, or only JSON with
``--json``): for every crank speed, Exudyn's max |midspan curvature| after the spin-up for coupler
and rocker at several element counts and time steps (its own convergence), then flexmech's prescribed-crank
simulation (:func:`flexmech.simulation.open_loop.simulate`, ``drive="prescribed"``) with the
thesis' chords (``a_i' = a_i``) and with chord shortening, at 9 and 17 nodes per flexible link, the
relative differences against the finest Exudyn run, and the wall times of both (issue 6, B3).
flexmech runs with ``backend="compiled"`` by default, twice: with the compiled DOPRI5 at
``--flexmech-rtol`` (``compiled``) and with the exponential ETDRK4, one step per output
interval (``etdrk4``); the one-off Numba compilation is done before the timings and reported as
``flexmech_compile_s``; ``--flexmech-backends plain compiled etdrk4`` times the plain
``solve_ivp`` path too.

Run: ``python bench/exudyn_fourbar.py`` (about 15 min; ``--quick`` for a two-minute smoke run).
Needs ``pip install exudyn`` (the ``bench`` extra).
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
from dataclasses import dataclass, replace

import numpy as np

from flexmech.io.config import load_config
from flexmech.mechanisms.fourbar.dynamics import CrankTrajectory, FourBarModel
from flexmech.mechanisms.fourbar.geometry import FourBar, from_config
from flexmech.mechanisms.fourbar.kinematics import configuration
from flexmech.mechanisms.spinning_beam import SpinUpProfile
from flexmech.simulation.open_loop import simulate

PRESET = "cho1995-fourbar"

#: E A [N] of the aluminium 3 mm x 30 mm section of Table 7.1 (E = 71 GPa as in the preset's EI).
AXIAL_STIFFNESS = 71e9 * 0.003 * 0.030

#: Newton absolute tolerance of the Exudyn solver (residual norm per coordinate, N or m).
#: Exudyn's default 1e-10 lies below the round-off floor of this model (about 2e-8: EA = 6.4e6 N
#: times the rounding of nodal positions); with it Newton never converges and the step size
#: collapses. 1e-6 is 1e-6 of the joint forces; 1e-5 and 1e-7 change the curvature amplitudes by
#: < 1e-7 relative (checked when this script was written).
NEWTON_ABSOLUTE_TOLERANCE = 1e-6


def fourbar_from_preset(*, nodes: int | None = None, chord_shortening: bool | None = None,
                        overrides: tuple[str, ...] = ()) -> tuple[FourBar, dict]:
    """The preset four-bar (and its config), with optional nodes per flexible link and chord
    shortening switch, through the same ``--set`` overrides the CLI uses."""
    sets = list(overrides)
    if nodes is not None:
        sets += [f"coupler.nodes={nodes}", f"rocker.nodes={nodes}"]
    if chord_shortening is not None:
        sets.append(f"mechanism.chord_shortening={'true' if chord_shortening else 'false'}")
    config = load_config(preset=PRESET, overrides=sets)
    return from_config(config), config


@dataclass(frozen=True)
class Run:
    """Midspan curvature histories of one simulation.

    Attributes
    ----------
    time : (K,) array [s]
    coupler, rocker : (K,) arrays
        Midspan curvature [1/m] (positive: counter-clockwise bending in the link's own frame,
        the sign of flexmech's ``u''``).
    wall_time : float
        Seconds for the solve alone (model building and output extraction excluded).
    midspan_jump : float
        Exudyn only: max |difference| [1/m] of the curvatures of the two elements that meet at
        midspan (0 for flexmech, whose spline curvature is continuous).
    coupler_axial, rocker_axial : (K,) arrays or None
        Exudyn only: axial force [N] at midspan (tension positive).
    """

    time: np.ndarray
    coupler: np.ndarray
    rocker: np.ndarray
    wall_time: float
    midspan_jump: float = 0.0
    coupler_axial: np.ndarray | None = None
    rocker_axial: np.ndarray | None = None

    def amplitudes(self, after: float) -> tuple[float, float]:
        """``max |curvature|`` [1/m] of coupler and rocker for ``t >= after``."""
        keep = self.time >= after - 1e-12
        return float(np.max(np.abs(self.coupler[keep]))), float(np.max(np.abs(self.rocker[keep])))


def _crank_rigid_body(fourbar: FourBar) -> tuple[float, float, float]:
    """Mass [kg], centre-of-mass abscissa from O2 [m] and inertia about the centre [kg m^2] of
    the rigid crank: a uniform rod with the preset's proximal and distal joint masses."""
    crank = fourbar.crank
    rod = crank.mass_per_length * crank.length
    mass = rod + crank.proximal_mass + crank.distal_mass
    centre = (rod * crank.length / 2 + crank.distal_mass * crank.length) / mass
    inertia = (rod * crank.length**2 / 12 + rod * (crank.length / 2 - centre) ** 2
               + crank.distal_mass * (crank.length - centre) ** 2
               + crank.proximal_mass * centre**2)
    return mass, centre, inertia


@dataclass
class ExudynModel:
    """An assembled Exudyn system of the four-bar and the indices of its outputs."""

    system_container: object
    mbs: object
    curvature_sensors: list      #: [[left, right] element sensors at midspan] for coupler, rocker
    axial_sensors: list          #: midspan axial-force sensors of coupler, rocker


def build_exudyn(fourbar: FourBar, crank: CrankTrajectory, *, elements: int,
                 axial_stiffness: float = AXIAL_STIFFNESS) -> ExudynModel:
    """The four-bar in Exudyn with ANCF cable coupler and rocker under the prescribed crank
    (module docstring), assembled in the undeformed configuration at ``theta2(0)``.

    Parameters
    ----------
    fourbar : FourBar
        Rigid crank, flexible coupler and rocker (the preset's layout); only its geometry,
        masses, EI, damping and branch are used (nodes and the shortening switches are
        flexmech's).
    crank : CrankTrajectory
        ``theta2(t)``; the linkage starts undeformed at rest at ``theta2(0)``.
    elements : int
        ANCF elements per flexible link, even (midspan is a node).
    axial_stiffness : float
        ``EA`` [N].
    """
    import exudyn as exu
    from exudyn.itemInterface import (
        MarkerBodyPosition,
        MarkerNodeCoordinate,
        MarkerNodePosition,
        NodePoint2D,
        NodePoint2DSlope1,
        NodePointGround,
        NodeRigidBody2D,
        ObjectANCFCable2D,
        ObjectConnectorCoordinate,
        ObjectGround,
        ObjectJointRevolute2D,
        ObjectMassPoint2D,
        ObjectRigidBody2D,
        SensorBody,
    )

    if fourbar.crank.flexible or not (fourbar.coupler.flexible and fourbar.rocker.flexible):
        raise ValueError("the Exudyn model has a rigid crank and flexible coupler and rocker "
                         "(the preset's layout); got flexible = "
                         f"{[link.flexible for link in fourbar.links]}")
    if elements < 2 or elements % 2:
        raise ValueError(f"`elements` must be even and >= 2 so that midspan is a node (got {elements})")
    theta0, _, _ = crank(0.0)
    config = configuration(fourbar, np.concatenate([[theta0], np.zeros(fourbar.num_dof - 1)]))
    _, A0, B0, O4 = config.joints

    SC = exu.SystemContainer()
    mbs = SC.AddSystem()
    ground = mbs.AddObject(ObjectGround(referencePosition=[0.0, 0.0, 0.0]))
    ground_node = mbs.AddNode(NodePointGround(referenceCoordinates=[0.0, 0.0, 0.0]))
    ground_coordinate = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=ground_node, coordinate=0))

    # Crank: rigid body, node at its centre of mass, pinned at O2, rotation prescribed.
    mass, centre, inertia = _crank_rigid_body(fourbar)
    crank_node = mbs.AddNode(NodeRigidBody2D(referenceCoordinates=[
        centre * math.cos(theta0), centre * math.sin(theta0), theta0]))
    crank_body = mbs.AddObject(ObjectRigidBody2D(mass=mass, inertia=inertia, nodeNumber=crank_node))
    mbs.AddObject(ObjectJointRevolute2D(markerNumbers=[
        mbs.AddMarker(MarkerBodyPosition(bodyNumber=ground, localPosition=[0.0, 0.0, 0.0])),
        mbs.AddMarker(MarkerBodyPosition(bodyNumber=crank_body, localPosition=[-centre, 0.0, 0.0]))]))

    # The node's coordinate is the rotation relative to its reference theta0.
    def offset(mbs, t, item, value):
        return crank(t)[0] - theta0

    def offset_rate(mbs, t, item, value):
        return crank(t)[1]

    mbs.AddObject(ObjectConnectorCoordinate(markerNumbers=[
        ground_coordinate, mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=crank_node, coordinate=2))],
        offsetUserFunction=offset, offsetUserFunction_t=offset_rate))
    crank_tip = mbs.AddMarker(MarkerBodyPosition(bodyNumber=crank_body,
                                                 localPosition=[fourbar.crank.length - centre, 0.0, 0.0]))

    def cable(start: np.ndarray, end: np.ndarray, link) -> tuple[list[int], list[int]]:
        chord = end - start
        direction = chord / np.linalg.norm(chord)
        nodes = [mbs.AddNode(NodePoint2DSlope1(referenceCoordinates=[
            *(start + k / elements * chord), *direction])) for k in range(elements + 1)]
        objects = [mbs.AddObject(ObjectANCFCable2D(
            nodeNumbers=[nodes[k], nodes[k + 1]], length=link.length / elements,
            massPerLength=link.mass_per_length, bendingStiffness=link.flexural_rigidity,
            axialStiffness=axial_stiffness, bendingDamping=link.damping, axialDamping=0.0))
            for k in range(elements)]
        return nodes, objects

    def point_mass(position: np.ndarray, value: float) -> int:
        node = mbs.AddNode(NodePoint2D(referenceCoordinates=list(position)))
        mbs.AddObject(ObjectMassPoint2D(mass=value, nodeNumber=node))
        return mbs.AddMarker(MarkerNodePosition(nodeNumber=node))

    def pin(marker_a: int, marker_b: int) -> None:
        mbs.AddObject(ObjectJointRevolute2D(markerNumbers=[marker_a, marker_b]))

    coupler_nodes, coupler_elements = cable(A0, B0, fourbar.coupler)
    rocker_nodes, rocker_elements = cable(O4, B0, fourbar.rocker)
    coupler_start = mbs.AddMarker(MarkerNodePosition(nodeNumber=coupler_nodes[0]))
    pin(crank_tip, coupler_start)
    if fourbar.coupler.proximal_mass > 0:     # a mass at A carried by the coupler
        pin(coupler_start, point_mass(A0, fourbar.coupler.proximal_mass))
    pin(mbs.AddMarker(MarkerBodyPosition(bodyNumber=ground, localPosition=[*O4, 0.0])),
        mbs.AddMarker(MarkerNodePosition(nodeNumber=rocker_nodes[0])))
    joint_B = point_mass(B0, fourbar.coupler.distal_mass + fourbar.rocker.distal_mass)
    pin(mbs.AddMarker(MarkerNodePosition(nodeNumber=coupler_nodes[-1])), joint_B)
    pin(mbs.AddMarker(MarkerNodePosition(nodeNumber=rocker_nodes[-1])), joint_B)

    sensors = []
    half = elements // 2
    for objects, link in ((coupler_elements, fourbar.coupler), (rocker_elements, fourbar.rocker)):
        sensors.append([mbs.AddSensor(SensorBody(
            bodyNumber=objects[k], localPosition=[where, 0.0, 0.0], storeInternal=True,
            writeToFile=False, outputVariableType=exu.OutputVariableType.CurvatureLocal))
            for k, where in ((half - 1, link.length / elements), (half, 0.0))])
    axial = [mbs.AddSensor(SensorBody(
        bodyNumber=objects[half], localPosition=[0.0, 0.0, 0.0], storeInternal=True,
        writeToFile=False, outputVariableType=exu.OutputVariableType.ForceLocal))
        for objects in (coupler_elements, rocker_elements)]
    mbs.Assemble()
    return ExudynModel(SC, mbs, sensors, axial)


def simulate_exudyn(fourbar: FourBar, crank: CrankTrajectory, *, duration: float, elements: int,
                    step: float, sample_step: float, spectral_radius: float = 0.9,
                    axial_stiffness: float = AXIAL_STIFFNESS) -> Run:
    """Midspan curvatures of the Exudyn model (:func:`build_exudyn`) under the prescribed crank.

    Parameters
    ----------
    duration, step, sample_step : float
        End time, fixed time step and output period [s].
    spectral_radius : float
        Generalized-alpha ``rho_inf`` (< 1 for index-3 constraints).
    """
    import exudyn as exu

    model = build_exudyn(fourbar, crank, elements=elements, axial_stiffness=axial_stiffness)
    mbs, sensors, axial = model.mbs, model.curvature_sensors, model.axial_sensors
    settings = exu.SimulationSettings()
    settings.timeIntegration.endTime = duration
    settings.timeIntegration.numberOfSteps = int(round(duration / step))
    settings.timeIntegration.verboseMode = 0
    settings.timeIntegration.generalizedAlpha.spectralRadius = spectral_radius
    settings.timeIntegration.newton.absoluteTolerance = NEWTON_ABSOLUTE_TOLERANCE
    settings.solution.file.write = False
    settings.solution.sensors.writePeriod = max(sample_step, step)
    start = time.perf_counter()
    mbs.SolveDynamic(settings)
    wall = time.perf_counter() - start
    series = []
    jump = 0.0
    for left, right in sensors:
        a, b = mbs.GetSensorStoredData(left), mbs.GetSensorStoredData(right)
        series.append(0.5 * (a[:, 1] + b[:, 1]))
        jump = max(jump, float(np.max(np.abs(a[:, 1] - b[:, 1]))))
        times = a[:, 0]
    forces = [mbs.GetSensorStoredData(k)[:, 1] for k in axial]
    return Run(time=times, coupler=series[0], rocker=series[1], wall_time=wall, midspan_jump=jump,
               coupler_axial=forces[0], rocker_axial=forces[1])


def simulate_flexmech(fourbar: FourBar, crank: CrankTrajectory, *, duration: float,
                      sample_step: float, method: str = "DOP853", rtol: float = 1e-6,
                      atol: float = 1e-8, backend: str = "plain") -> Run:
    """flexmech's prescribed-crank simulation; the wall time includes its output loop (torque,
    ERLS angles, loop residual at every output time) and, for ``backend="compiled"``, building
    the kernel arrays (``compile_model``), but not the one-off Numba compilation, which
    :func:`warm_up_compiled` does first (cached on disk after the first run of an install; B6
    measures it)."""
    model = FourBarModel(fourbar)
    times = np.arange(0.0, duration + 0.5 * sample_step, sample_step)
    times = times[times <= duration]
    start = time.perf_counter()
    # "etdrk4": the compiled backend with the exponential integrator, one step per output
    # interval (flexmech.integrators.etdrk4).
    integrator = "etdrk4" if backend == "etdrk4" else "dopri5"
    res = simulate(model, drive="prescribed", duration=duration, crank=crank, output_times=times,
                   method=method, rtol=rtol, atol=atol,
                   backend="plain" if backend == "plain" else "compiled", integrator=integrator)
    wall = time.perf_counter() - start
    coupler, rocker = model.nodal_curvatures(res.phi)
    # Equally spaced nodes, an odd count: midspan is node (n - 1) / 2 (ends included).
    return Run(time=res.time, coupler=coupler[:, coupler.shape[1] // 2],
               rocker=rocker[:, rocker.shape[1] // 2], wall_time=wall)


def warm_up_compiled(fourbar: FourBar, crank: CrankTrajectory) -> float:
    """Compile (or load from the Numba cache) the compiled prescribed-crank kernels: short
    runs, whose wall time is returned. The kernels' types depend on whether a link shortens and
    on whether the Woodbury solve is used (``compile_model``: from ``STRUCTURED_MIN_DOF`` = 40
    coordinates, 22 nodes a link); both shortening variants are compiled here, dense, which
    covers the default node counts (9, 17)."""
    start = time.perf_counter()
    for chord in (False, True):
        model = FourBarModel(replace(fourbar, chord_shortening=chord))
        for integrator in ("dopri5", "etdrk4"):
            simulate(model, drive="prescribed", duration=1e-3, crank=crank,
                     output_times=np.array([0.0, 1e-3]), backend="compiled",
                     integrator=integrator)
    return time.perf_counter() - start


def frozen_modes(fourbar: FourBar, speed: float, *, angles: int = 24) -> dict:
    """Why the variants differ: the linearized elastic equations of flexmech about the rigid
    motion (``q = q_dot = 0``, crank at ``theta2`` turning at ``speed``, no crank acceleration),
    frozen at ``angles`` crank angles over a turn.

    The Jacobian of :meth:`FourBarModel.prescribed_dynamics` by central differences (step 1e-6,
    truncation ~1e-12 relative to its entries of order omega^2 ~ 1e4) gives eigenvalues
    ``lambda = sigma +- i omega``. Returns the range of the two lowest bending frequencies
    [rad/s] and the largest ``sigma`` [1/s] (> 0: locally growing, e.g. two modes coalescing
    under the axial joint loads), with the crank angles [rad] where ``sigma > 0``.
    """
    model = FourBarModel(fourbar)
    size = 2 * model.num_elastic
    step = 1e-6
    lowest, growth, growing = [], [], []
    for theta2 in np.linspace(0.0, 2 * math.pi, angles, endpoint=False):
        J = np.empty((size, size))
        for j in range(size):
            e = np.zeros(size)
            e[j] = step
            J[:, j] = (model.prescribed_dynamics(0.0, e, (theta2, speed, 0.0))
                       - model.prescribed_dynamics(0.0, -e, (theta2, speed, 0.0))) / (2 * step)
        eig = np.linalg.eigvals(J)
        omegas = np.sort(np.abs(eig.imag))
        lowest.append(omegas[::2][:2])            # each frequency appears as a +- pair
        sigma = float(np.max(eig.real))
        growth.append(sigma)
        if sigma > 1e-6 * omegas[-1]:
            growing.append(float(theta2))
    lowest = np.array(lowest)
    return {"first_frequency_range_rad_s": [float(lowest[:, 0].min()), float(lowest[:, 0].max())],
            "second_frequency_range_rad_s": [float(lowest[:, 1].min()), float(lowest[:, 1].max())],
            "max_growth_rate_1_s": max(growth), "growing_at_crank_angles_rad": growing,
            "nearest_crank_harmonic": int(round(float(np.mean(lowest[:, 0])) / speed)),
            "nodes_per_link": fourbar.coupler.nodes}


def _relative(value: float, reference: float) -> float:
    return value / reference - 1.0


def run_speed(speed: float, *, spin_up_time: float, revolutions: float, elements: list[int],
              steps: list[float], nodes: list[int], sample_step: float, flexmech_method: str,
              flexmech_rtol: float, backends: tuple[str, ...] = ("compiled",), log) -> dict:
    """All runs at one crank speed; the Exudyn reference is the finest elements and step."""
    fourbar, config = fourbar_from_preset()
    crank = CrankTrajectory(SpinUpProfile(speed, spin_up_time), config["drive"]["initial_angle"])
    duration = spin_up_time + revolutions * 2 * math.pi / speed
    case = {"crank_speed_rad_s": speed, "spin_up_time_s": spin_up_time, "duration_s": duration,
            "revolutions_after_spin_up": revolutions, "exudyn": [], "flexmech": []}
    grid = [(n, min(steps)) for n in sorted(elements)] + \
           [(max(elements), s) for s in sorted(steps, reverse=True) if s != min(steps)]
    exudyn_runs = {}
    for n, s in grid:
        run = simulate_exudyn(fourbar, crank, duration=duration, elements=n, step=s,
                              sample_step=sample_step)
        exudyn_runs[(n, s)] = run
        c, r = run.amplitudes(spin_up_time)
        log(f"  exudyn  {n:3d} elements  step {s:.3g} s: coupler {c:.5f}  rocker {r:.5f} 1/m  "
            f"({run.wall_time:.2f} s)")
    ref_key = (max(elements), min(steps))
    ref = exudyn_runs[ref_key]
    ref_c, ref_r = ref.amplitudes(spin_up_time)
    for (n, s), run in exudyn_runs.items():
        c, r = run.amplitudes(spin_up_time)
        case["exudyn"].append({
            "elements_per_link": n, "step_s": s, "coupler_amplitude": c, "rocker_amplitude": r,
            "coupler_error_vs_reference": _relative(c, ref_c),
            "rocker_error_vs_reference": _relative(r, ref_r),
            "midspan_jump": run.midspan_jump, "wall_time_s": run.wall_time,
            "is_reference": (n, s) == ref_key})
    case["reference"] = {"elements_per_link": ref_key[0], "step_s": ref_key[1],
                         "coupler_amplitude": ref_c, "rocker_amplitude": ref_r}
    # Why the chords matter: the midspan axial force of the reference run against the Euler
    # load pi^2 EI / a^2 of a pinned-pinned link (the first bending frequency under an axial
    # force P scales as sqrt(1 + P / P_E), tension positive).
    after = ref.time >= spin_up_time - 1e-12
    for name, link, force in (("coupler", fourbar.coupler, ref.coupler_axial),
                              ("rocker", fourbar.rocker, ref.rocker_axial)):
        euler = math.pi**2 * link.flexural_rigidity / link.length**2
        case["reference"][f"{name}_axial_force_N"] = {
            "max_tension": float(np.max(force[after])), "max_compression": float(-np.min(force[after])),
            "euler_load": euler, "max_abs_over_euler": float(np.max(np.abs(force[after])) / euler)}
    log("  exudyn reference axial force / Euler load: " + ", ".join(
        f"{n} {case['reference'][f'{n}_axial_force_N']['max_abs_over_euler']:.2f}"
        for n in ("coupler", "rocker")))
    ref_grid = ref.time
    if "compiled" in backends or "etdrk4" in backends:
        case["flexmech_compile_s"] = warm_up_compiled(fourbar, crank)
        log(f"  flexmech compiled kernels ready in {case['flexmech_compile_s']:.1f} s "
            "(compiled or loaded from the numba cache; not in the timings below)")
    for variant, chord, count, backend in [(v, c, n, b) for v, c in (("thesis", False),
                                                                    ("chord-shortening", True))
                                           for n in nodes for b in backends]:
        f, _ = fourbar_from_preset(nodes=count, chord_shortening=chord)
        # DOP853 is the faster integrator up to 9 nodes, Radau (with flexmech's linearized
        # Jacobian) beyond: 6 s against 39 s for 0.3 s of a 17-node run (measured). The
        # compiled backend always uses its DOPRI5.
        method = flexmech_method if flexmech_method != "auto" else \
            ("DOP853" if count <= 9 else "Radau")
        if backend == "compiled":
            method = "DOPRI5 (compiled)"
        if backend == "etdrk4":
            method = f"ETDRK4 (compiled, step {sample_step:g} s)"
        run = simulate_flexmech(f, crank, duration=duration, sample_step=sample_step,
                                method=method, rtol=flexmech_rtol,
                                atol=flexmech_rtol * 1e-2, backend=backend)
        c, r = run.amplitudes(spin_up_time)
        keep = ref_grid >= spin_up_time - 1e-12
        # Shape agreement on the common grid: max |difference| over the reference amplitude.
        diffs = []
        for mine, theirs, amp in ((run.coupler, ref.coupler, ref_c), (run.rocker, ref.rocker, ref_r)):
            interp = np.interp(ref_grid[keep], run.time, mine)
            diffs.append(float(np.max(np.abs(interp - theirs[keep])) / amp))
        log(f"  flexmech {variant:16s} {count:2d} nodes {backend:8s}: coupler {c:.5f} "
            f"({_relative(c, ref_c):+.2%})  "
            f"rocker {r:.5f} ({_relative(r, ref_r):+.2%})  ({run.wall_time:.1f} s)")
        case["flexmech"].append({
            "variant": variant, "chord_shortening": chord, "nodes_per_link": count,
            "backend": backend,
            "coupler_amplitude": c, "rocker_amplitude": r,
            "coupler_deviation_from_exudyn": _relative(c, ref_c),
            "rocker_deviation_from_exudyn": _relative(r, ref_r),
            "coupler_max_history_difference": diffs[0],
            "rocker_max_history_difference": diffs[1],
            "wall_time_s": run.wall_time, "method": method, "rtol": flexmech_rtol})
    case["frozen_modes"] = {}
    for variant, chord in (("thesis", False), ("chord-shortening", True)):
        f, _ = fourbar_from_preset(nodes=min(nodes), chord_shortening=chord)
        modes = frozen_modes(f, speed)
        case["frozen_modes"][variant] = modes
        log(f"  frozen modes {variant}: first {modes['first_frequency_range_rad_s']}, second "
            f"{modes['second_frequency_range_rad_s']} rad/s, max growth "
            f"{modes['max_growth_rate_1_s']:.3g} 1/s")
    case["matched_accuracy"] = _matched(case)
    return case


def _matched(case: dict) -> list[dict]:
    """B3: for each flexmech run, the cheapest Exudyn run at least as close to the Exudyn reference
    (max over both links of |amplitude error|), and the wall-time ratio."""
    out = []
    candidates = [e for e in case["exudyn"] if not e["is_reference"]]
    for fm in case["flexmech"]:
        error = max(abs(fm["coupler_deviation_from_exudyn"]), abs(fm["rocker_deviation_from_exudyn"]))
        good = [e for e in candidates if max(abs(e["coupler_error_vs_reference"]),
                                             abs(e["rocker_error_vs_reference"])) <= error]
        if not good:
            continue
        best = min(good, key=lambda e: e["wall_time_s"])
        out.append({"variant": fm["variant"], "nodes_per_link": fm["nodes_per_link"],
                    "backend": fm["backend"],
                    "flexmech_error": error, "flexmech_wall_time_s": fm["wall_time_s"],
                    "exudyn_elements_per_link": best["elements_per_link"],
                    "exudyn_step_s": best["step_s"],
                    "exudyn_error": max(abs(best["coupler_error_vs_reference"]),
                                        abs(best["rocker_error_vs_reference"])),
                    "exudyn_wall_time_s": best["wall_time_s"],
                    "exudyn_over_flexmech_time": best["wall_time_s"] / fm["wall_time_s"]})
    return out


def _table(report: dict) -> str:
    lines = []
    for case in report["cases"]:
        lines.append(f"\ncrank speed {case['crank_speed_rad_s']} rad/s, spin-up {case['spin_up_time_s']} s, "
                     f"duration {case['duration_s']:.3f} s; max |midspan curvature| [1/m] for t >= spin-up")
        lines.append(f"{'model':28s} {'disc.':>14s} {'coupler':>9s} {'rel.':>8s} {'rocker':>9s} "
                     f"{'rel.':>8s} {'wall s':>8s}")
        for e in case["exudyn"]:
            tag = " (ref)" if e["is_reference"] else ""
            disc = f"{e['elements_per_link']} el {e['step_s']:.3g}"
            lines.append(f"{'exudyn ANCF' + tag:28s} {disc:>14s} "
                         f"{e['coupler_amplitude']:9.5f} {e['coupler_error_vs_reference']:+8.2%} "
                         f"{e['rocker_amplitude']:9.5f} {e['rocker_error_vs_reference']:+8.2%} "
                         f"{e['wall_time_s']:8.2f}")
        for f in case["flexmech"]:
            lines.append(f"{'flexmech ' + f['variant'] + ' ' + f['backend']:28s} "
                         f"{str(f['nodes_per_link']) + ' nodes':>14s} "
                         f"{f['coupler_amplitude']:9.5f} {f['coupler_deviation_from_exudyn']:+8.2%} "
                         f"{f['rocker_amplitude']:9.5f} {f['rocker_deviation_from_exudyn']:+8.2%} "
                         f"{f['wall_time_s']:8.2f}")
        for variant, modes in case["frozen_modes"].items():
            lines.append(f"frozen-time modes, {variant}: first bending {modes['first_frequency_range_rad_s'][0]:.1f}"
                         f"-{modes['first_frequency_range_rad_s'][1]:.1f} rad/s, second "
                         f"{modes['second_frequency_range_rad_s'][0]:.1f}-{modes['second_frequency_range_rad_s'][1]:.1f}"
                         f" rad/s (crank harmonic ~{modes['nearest_crank_harmonic']}), max growth rate "
                         f"{modes['max_growth_rate_1_s']:.3g} 1/s")
        for m in case["matched_accuracy"]:
            lines.append(f"B3 {m['variant']} {m['nodes_per_link']} nodes {m['backend']} "
                         f"(error {m['flexmech_error']:.2%}, "
                         f"{m['flexmech_wall_time_s']:.2f} s) vs Exudyn {m['exudyn_elements_per_link']} el "
                         f"{m['exudyn_step_s']:.3g} s (error {m['exudyn_error']:.2%}, "
                         f"{m['exudyn_wall_time_s']:.2f} s): Exudyn/flexmech time = "
                         f"{m['exudyn_over_flexmech_time']:.3g}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--speeds", type=float, nargs="+", default=[2.4166, 8.0],
                        help="final crank speeds [rad/s] (2.4166: the experiment's, Sec. 7.5.3)")
    parser.add_argument("--spin-up-time", type=float, default=1.0, help="T_s [s]")
    parser.add_argument("--revolutions", type=float, nargs="+", default=[2.0, 1.0],
                        help="crank revolutions simulated after the spin-up, one per speed (the "
                             "last repeats). Undamped, the linkage at 8 rad/s is dynamically "
                             "unstable (see README): its amplitudes grow past 1 1/m in the second "
                             "revolution and neither model converges there")
    parser.add_argument("--elements", type=int, nargs="+", default=[4, 8, 16, 32],
                        help="ANCF elements per link (even); the largest is the reference")
    parser.add_argument("--steps", type=float, nargs="+", default=[1e-3, 5e-4, 2.5e-4, 1.25e-4],
                        help="Exudyn time steps [s]; the smallest is the reference")
    parser.add_argument("--nodes", type=int, nargs="+", default=[9, 17],
                        help="flexmech nodes per flexible link (odd)")
    parser.add_argument("--sample-step", type=float, default=5e-4, help="output period [s]")
    parser.add_argument("--flexmech-method", default="Radau",
                        help="solve_ivp method (auto: DOP853 up to 9 nodes, Radau above). Radau "
                             "with flexmech's linearized Jacobian was measured faster: 9 nodes, "
                             "6.2 s at 2.4166 rad/s, DOP853 119 s against Radau at 17 nodes 66 s")
    parser.add_argument("--flexmech-rtol", type=float, default=1e-6)
    parser.add_argument("--flexmech-backends", nargs="+", choices=("compiled", "etdrk4", "plain"),
                        default=["compiled", "etdrk4"],
                        help="flexmech backends timed (default compiled and etdrk4: the "
                             "compiled RHS with DOPRI5 or with ETDRK4 at one step per output "
                             "interval, compile time excluded and reported separately; plain: "
                             "solve_ivp with --flexmech-method on the NumPy model)")
    parser.add_argument("--quick", action="store_true",
                        help="one speed (8 rad/s), 0.5 s spin-up, 1 revolution, 8/16 elements, 9 nodes")
    parser.add_argument("--json", action="store_true", help="print only the JSON document")
    args = parser.parse_args(argv)
    if args.quick:
        args.speeds, args.spin_up_time, args.revolutions = [8.0], 0.5, [1.0]
        args.elements, args.steps, args.nodes = [8, 16], [5e-4, 2.5e-4], [9]
    import exudyn

    def log(message: str) -> None:
        if not args.json:
            print(message, file=sys.stderr, flush=True)

    report = {
        "benchmark": "issue 4 item 5 / issue 6 B3: prescribed-crank four-bar, flexmech vs Exudyn ANCF",
        "metric": "max |midspan curvature| [1/m] of coupler and rocker for t >= spin-up time",
        "machine": {"python": platform.python_version(), "platform": platform.platform(),
                    "processor": platform.processor() or platform.machine(),
                    "exudyn": exudyn.__version__, "numpy": np.__version__},
        "exudyn_model": {"element": "ObjectANCFCable2D", "axial_stiffness_N": AXIAL_STIFFNESS,
                         "integrator": "generalized-alpha, spectral radius 0.9, index 3",
                         "newton_absolute_tolerance": NEWTON_ABSOLUTE_TOLERANCE,
                         "crank": "rigid body, rotation prescribed by a coordinate constraint"},
        "cases": []}
    for k, speed in enumerate(args.speeds):
        log(f"crank speed {speed} rad/s")
        report["cases"].append(run_speed(
            speed, spin_up_time=args.spin_up_time,
            revolutions=args.revolutions[min(k, len(args.revolutions) - 1)],
            elements=args.elements, steps=args.steps, nodes=args.nodes,
            sample_step=args.sample_step, flexmech_method=args.flexmech_method,
            flexmech_rtol=args.flexmech_rtol, backends=tuple(args.flexmech_backends), log=log))
    if not args.json:
        print(_table(report))
        print()
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
