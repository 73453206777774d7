"""A planar mechanism as data: links, joints, ground points and the actuated joint (Ch. 3-4).

The thesis builds every mechanism from the same parts (Sec. 3.2, Sec. 4.2): links, each a beam
in its floating (ERLS) frame with its boundary conditions and spline discretization (the
per-link energies of :class:`~flexmech.mechanisms.links.LinkModel`, Tables 4.1-4.2); revolute
joints that pin the distal end of one link to the proximal end of the next, or a link to a
ground point; and one actuated joint, whose angle is the first independent coordinate (the
crank angle ``theta2`` of eq. 3.76). The independent coordinates are that angle and every
link's curvatures, in link order: ``phi = [theta_a, q_1, ..., q_n]``, ``r = 1 + sum nq_i``
(eq. 3.78).

:class:`PlanarMechanism` holds that description and nothing that depends on the state;
:func:`fourbar_mechanism` builds the four-bar (Fig. 3.1, Table 7.1) from a
:class:`~flexmech.mechanisms.fourbar.geometry.FourBar`. The compiled equations of
:mod:`flexmech.mechanisms.fourbar.compiled` are built from this description link by link (one
per-link entry per :class:`MechanismLink`, in the description's order); what is four-bar
specific there is the closed-loop kinematics alone (the ERLS loop closure of eqs. 3.17-3.34,
the loop Jacobian of eq. 3.75 and the NOC's dense rows), which :attr:`PlanarMechanism.loop`
names. A slider-crank or a serial arm is a new description and a kinematics kernel for its
``loop``; the link terms, the coupled equations (eq. 4.61) and their solves are reused.

Quantities:

====================  ==========  ========================  ======
Quantity              Symbol      Code name                 Unit
====================  ==========  ========================  ======
link length           ``a_i``     ``MechanismLink.length``  m
nodal curvatures      ``q_i``     ``num_elastic`` entries   1/m
ground point          ``O_j``     ``GroundPoint.position``  m
actuated joint angle  ``theta2``  ``phi[0]``                rad
====================  ==========  ========================  ======
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexmech.errors import ModelError
from flexmech.mechanisms.links import LinkModel

#: Boundary conditions a link's beam may have (Sec. 2.3): a rigid link has none.
BOUNDARY_CONDITIONS = ("rigid", "clamped-free", "pinned-pinned")

#: Closed-loop kinematics the compiled equations know (``PlanarMechanism.loop``).
LOOPS = ("fourbar",)


@dataclass(frozen=True)
class MechanismLink:
    """One link: its name, boundary conditions and per-link model (discretization included).

    ``model`` carries the beam (its nodes: the discretization), the mass distribution, the
    point masses and whether its axial shortening enters (eq. 4.10).
    """

    name: str
    boundary: str
    model: LinkModel

    @property
    def length(self) -> float:
        """``a_i`` [m]."""
        return self.model.length

    @property
    def num_elastic(self) -> int:
        """``nq_i``, the link's curvature coordinates (0 for a rigid link)."""
        return self.model.num_elastic


@dataclass(frozen=True)
class GroundPoint:
    """A fixed point of the ground frame: ``position`` (2,) [m]."""

    name: str
    position: tuple[float, float]


#: The ends of a link a joint may hold: the proximal end carries the link's frame (Sec. 3.2).
LINK_ENDS = ("proximal", "distal")


@dataclass(frozen=True)
class RevoluteJoint:
    """A pin between two points, each ``"<link>.proximal"``, ``"<link>.distal"`` or
    ``"ground.<point>"``: e.g. the four-bar's ``B`` joins ``"coupler.distal"`` and
    ``"rocker.distal"``."""

    name: str
    first: str
    second: str

    @property
    def ends(self) -> tuple[str, str]:
        return (self.first, self.second)


@dataclass(frozen=True)
class PlanarMechanism:
    """A planar mechanism of flexible links (module notes).

    Parameters
    ----------
    links : tuple of MechanismLink
        In the order of their coordinates in ``phi``.
    ground : tuple of GroundPoint
    joints : tuple of RevoluteJoint
    actuated_joint : str
        Name of the joint whose angle is driven (torque or prescribed motion).
    loop : {"fourbar"}
        The closed-loop kinematics that relate the links' frame angles to ``phi``.
    branch : {+1, -1}
        Assembly branch of the loop (``K`` of eqs. 3.30-3.31).
    """

    links: tuple[MechanismLink, ...]
    ground: tuple[GroundPoint, ...]
    joints: tuple[RevoluteJoint, ...]
    actuated_joint: str
    loop: str
    branch: int = 1

    def __post_init__(self) -> None:
        problems = self.problems()
        if problems:
            raise ModelError("invalid planar mechanism: " + "; ".join(problems))

    def problems(self) -> list[str]:
        """Every inconsistency of the description at once (empty when valid)."""
        out = []
        names = [link.name for link in self.links]
        ground = [point.name for point in self.ground]
        if len(set(names)) != len(names):
            out.append(f"`links` names must be unique, got {names}")
        for link in self.links:
            if link.boundary not in BOUNDARY_CONDITIONS:
                out.append(f"`links.{link.name}.boundary` must be one of {BOUNDARY_CONDITIONS}, "
                           f"got {link.boundary!r}")
            elif (link.boundary == "rigid") != (link.model.beam is None):
                out.append(f"`links.{link.name}.boundary` is {link.boundary!r} but its model "
                           f"{'has' if link.model.beam is not None else 'has no'} beam")
            elif link.model.beam is not None and link.model.beam.boundary != link.boundary:
                out.append(f"`links.{link.name}.boundary` is {link.boundary!r} but its beam is "
                           f"{link.model.beam.boundary!r}")
        for joint in self.joints:
            for end in joint.ends:
                owner, _, part = end.partition(".")
                if owner == "ground":
                    if part not in ground:
                        out.append(f"`joints.{joint.name}` names ground point {part!r}, not "
                                   f"among {ground}")
                elif owner not in names or part not in LINK_ENDS:
                    out.append(f"`joints.{joint.name}` end {end!r} must be "
                               f"'<link>.proximal', '<link>.distal' (links {names}) or "
                               f"'ground.<point>' (points {ground})")
        if self.actuated_joint not in [joint.name for joint in self.joints]:
            out.append(f"`actuated_joint` {self.actuated_joint!r} is not a joint")
        if self.loop not in LOOPS:
            out.append(f"`loop` must be one of {LOOPS}, got {self.loop!r}")
        if self.branch not in (1, -1):
            out.append(f"`branch` must be +1 or -1, got {self.branch!r}")
        return out

    @property
    def num_dof(self) -> int:
        """``r = 1 + sum nq_i`` (eq. 3.78)."""
        return 1 + sum(link.num_elastic for link in self.links)

    @property
    def elastic_offsets(self) -> tuple[int, ...]:
        """Index in ``phi`` of each link's first curvature (after the actuated angle)."""
        offsets, start = [], 1
        for link in self.links:
            offsets.append(start)
            start += link.num_elastic
        return tuple(offsets)

    def ground_point(self, name: str) -> np.ndarray:
        """Position (2,) [m] of the ground point ``name``."""
        for point in self.ground:
            if point.name == name:
                return np.array(point.position, dtype=float)
        raise KeyError(name)


def fourbar_mechanism(fourbar, links: tuple[LinkModel, ...]) -> PlanarMechanism:
    """The four-bar of Fig. 3.1 as a :class:`PlanarMechanism`: crank ``O2 A``, coupler ``A B``,
    rocker ``O4 B``, the crank pivot ``O2`` at the origin and ``O4`` at ``(a1, 0)``, the crank
    pivot actuated.

    Parameters
    ----------
    fourbar : FourBar
        Geometry, discretization and branch.
    links : tuple of three LinkModel
        The per-link models of crank, coupler and rocker
        (:func:`flexmech.mechanisms.fourbar.dynamics.link_models`).
    """
    names = ("crank", "coupler", "rocker")
    members = []
    for name, beam, model in zip(names, fourbar.beams, links, strict=True):
        boundary = "rigid" if beam is None else beam.boundary
        members.append(MechanismLink(name=name, boundary=boundary, model=model))
    ground = (GroundPoint("O2", (0.0, 0.0)), GroundPoint("O4", (float(fourbar.ground_length), 0.0)))
    joints = (RevoluteJoint("O2", "ground.O2", "crank.proximal"),
              RevoluteJoint("A", "crank.distal", "coupler.proximal"),
              RevoluteJoint("B", "coupler.distal", "rocker.distal"),
              RevoluteJoint("O4", "ground.O4", "rocker.proximal"))
    return PlanarMechanism(links=tuple(members), ground=ground, joints=joints,
                           actuated_joint="O2", loop="fourbar", branch=int(fourbar.branch))
