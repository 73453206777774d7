"""Mechanism description of the flexible four-bar crank-rocker (Sec. 3.3, Table 7.1).

The loop is ``a2 + a3 = a1 + a4`` (eq. 3.16): ground ``O2 -> O4`` of length ``a1`` along the
inertial x axis, crank ``O2 -> A`` (``a2``), coupler ``A -> B`` (``a3``) and rocker ``O4 -> B``
(``a4``). Each moving link is rigid or flexible; a flexible crank is a clamped-free beam whose
tip shortens axially (Sec. 3.3.1), a flexible coupler or rocker is pinned-pinned.

Joint masses (Table 7.1). The table lists one "joint" mass, 0.0613 kg, beside each moving link,
three entries for four joints, of which only ``A`` and ``B`` move. We read each entry as the
bearing that link carries at the joint where it meets the next link of the chain
``O2 -> A -> B -> O4``: the crank carries it at ``A`` (its distal end), the coupler at ``B`` (its
distal end) and the rocker at ``O4`` (its proximal end, the ground pivot, where a point mass has
no dynamic effect). The preset writes this reading out and every joint mass is a field
(``proximal_mass``, ``distal_mass`` of each link), so any other reading is one ``--set`` away.

Symbol table
------------
| Quantity                          | Symbol  | Code name                              | Unit  |
|-----------------------------------|---------|----------------------------------------|-------|
| ground, crank, coupler, rocker    | a1..a4  | ``ground_length``, ``crank.length``... | m     |
| mass per length of link i         | m_i     | ``LinkSpec.mass_per_length``           | kg/m  |
| flexural rigidity                 | EI_i    | ``LinkSpec.flexural_rigidity``         | N m^2 |
| damping model (docs/damping.md)   | -       | ``LinkSpec.damping_model``             | -     |
| slope-rate damping (eq. 4.3)      | c_i     | ``LinkSpec.damping``                   | N s   |
| Kelvin-Voigt retardation time     | eta_i   | ``LinkSpec.kelvin_voigt_time``         | s     |
| modal damping ratio               | zeta_i  | ``LinkSpec.modal_damping_ratio``       | -     |
| assembly branch (eqs. 3.30-3.31)  | K       | ``FourBar.branch``                     | -     |
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from flexmech.beams import BeamProperties, CubicSplineBeam
from flexmech.beams.damping import damping_problems
from flexmech.beams.splines import node_positions
from flexmech.errors import ConfigError, field_error, is_finite_number, prefixed

LINK_NAMES = ("crank", "coupler", "rocker")
BOUNDARY = {"crank": "clamped-free", "coupler": "pinned-pinned", "rocker": "pinned-pinned"}


@dataclass(frozen=True)
class LinkSpec:
    """One moving link of the four-bar.

    Parameters
    ----------
    length : float
        Undeformed length ``a_i`` [m], > 0.
    mass_per_length : float
        ``m_i`` [kg/m], > 0.
    flexible : bool
        ``False``: rigid link (no elastic coordinates). ``True``: cubic-spline beam (Sec. 2.4)
        with nodal curvatures as coordinates.
    nodes : int or tuple of float
        Flexible links: number of equally spaced supporting points (>= 3) or their abscissae [m].
    flexural_rigidity : float
        ``EI_i`` [N m^2], > 0 (read only when ``flexible``).
    damping : float
        Slope-rate damping coefficient ``c_i`` of ``D = 1/2 int c u_xt^2`` (eq. 4.3) [N s], >= 0;
        read when ``damping_model == "slope-rate"``.
    proximal_mass, distal_mass : float
        Point masses [kg] at the link's proximal (``x = 0``) and distal (``x = a_i``) joints, >= 0.
    damping_model : {"slope-rate", "kelvin-voigt", "modal"}
        Structural damping of a flexible link (:mod:`flexmech.beams.damping`); the thesis'
        ``"slope-rate"`` by default.
    kelvin_voigt_time : float
        ``eta_i`` of ``sigma = E (eps + eta eps_dot)`` [s], >= 0, for ``"kelvin-voigt"``.
    modal_damping_ratio : float
        ``zeta_i`` [-], ``0 <= zeta < 1``, on every mode of the link alone, for ``"modal"``.

    The parameter of a model that is not selected must be zero. The fields are listed after the
    joint masses so that positional construction of the older fields still works.

    Construction never raises: :meth:`FourBar.validate` collects the problems of all links.
    """

    length: float
    mass_per_length: float
    flexible: bool = False
    nodes: int | tuple[float, ...] = 5
    flexural_rigidity: float = 1.0
    damping: float = 0.0
    proximal_mass: float = 0.0
    distal_mass: float = 0.0
    damping_model: str = "slope-rate"
    kelvin_voigt_time: float = 0.0
    modal_damping_ratio: float = 0.0

    def __post_init__(self) -> None:
        if isinstance(self.nodes, (list, tuple, np.ndarray)):
            object.__setattr__(self, "nodes", tuple(float(v) for v in self.nodes))

    def problems(self) -> list[str]:
        """Every problem of this link, one line each (field names unqualified)."""
        found = []
        for name in ("length", "mass_per_length"):
            value = getattr(self, name)
            if not is_finite_number(value) or value <= 0:
                found.append(field_error(name, "must be a positive finite number", value))
        for name in ("proximal_mass", "distal_mass"):
            value = getattr(self, name)
            if not is_finite_number(value) or value < 0:
                found.append(field_error(name, "must be a non-negative finite number", value))
        found += damping_problems(self.damping_model, self.damping, self.kelvin_voigt_time,
                                  self.modal_damping_ratio)
        if not isinstance(self.flexible, bool):
            found.append(field_error("flexible", "must be true or false", self.flexible))
        if self.flexible:
            if not is_finite_number(self.flexural_rigidity) or self.flexural_rigidity <= 0:
                found.append(field_error("flexural_rigidity", "must be a positive finite number",
                                         self.flexural_rigidity))
            if not (isinstance(self.nodes, int) and not isinstance(self.nodes, bool)) and \
                    not isinstance(self.nodes, tuple):
                found.append(field_error("nodes", "must be an integer >= 3 or a list of "
                                         "abscissae", self.nodes))
            elif is_finite_number(self.length) and self.length > 0:
                try:
                    node_positions(self.length, self.nodes)
                except ConfigError as exc:
                    found += exc.problems
        return found

    def beam(self, boundary: str) -> CubicSplineBeam | None:
        """The cubic-spline discretization of a flexible link, ``None`` for a rigid one."""
        if not self.flexible:
            return None
        properties = BeamProperties(self.length, self.mass_per_length, self.flexural_rigidity,
                                    self.damping, self.damping_model, self.kelvin_voigt_time,
                                    self.modal_damping_ratio)
        return CubicSplineBeam(properties, boundary, self.nodes)

    @property
    def mass(self) -> float:
        """Total mass of the link with its joint masses [kg]."""
        return self.mass_per_length * self.length + self.proximal_mass + self.distal_mass


@dataclass(frozen=True)
class FourBar:
    """A planar four-bar linkage with rigid or flexible moving links (Sec. 3.3, Fig. 3.3).

    Parameters
    ----------
    ground_length : float
        ``a1`` [m]: ``O4`` sits at ``(a1, 0)``, ``O2`` at the origin.
    crank, coupler, rocker : LinkSpec
        Links 2, 3 and 4. A flexible crank is clamped-free at ``O2``; a flexible coupler or
        rocker is pinned-pinned.
    branch : {+1, -1}
        Assembly branch ``K`` of eqs. (3.30)-(3.31). ``+1``: ``B`` lies to the left of the
        directed line from ``A`` to ``O4`` (for the Table 7.1 linkage at ``theta2 = 0`` this is
        ``B`` above the ground line).
    crank_shortening : bool
        Axial shortening of a flexible crank in the loop closure and its kinetic energy
        (eqs. 3.9-3.14, 4.10): ``True`` in the thesis.
    chord_shortening : bool
        The same shortening for flexible coupler and rocker (issue 4, item 5): their chords
        become ``a_i' = a_i - s_i(a_i)``. ``False`` is the thesis' ``a_i' = a_i`` (end of
        Sec. 3.3.1).
    full_rotation : bool
        The crank is to be driven through full turns: the Grashof class must allow it.

    Raises
    ------
    ConfigError
        Listing every problem at once (see :meth:`validate`).
    """

    ground_length: float
    crank: LinkSpec
    coupler: LinkSpec
    rocker: LinkSpec
    branch: int = 1
    crank_shortening: bool = True
    chord_shortening: bool = False
    full_rotation: bool = True

    def __post_init__(self) -> None:
        self.validate()

    # ------------------------------------------------------------------ validation
    def validate(self) -> None:
        """Check every field and the linkage as a whole; raise one ConfigError listing all.

        Rules: positive finite lengths, masses per length and rigidities; non-negative joint
        masses; the damping rules of :func:`flexmech.beams.damping.damping_problems` (a known
        ``damping_model``, non-negative ``damping`` and ``kelvin_voigt_time``,
        ``0 <= modal_damping_ratio < 1``, zero parameters for the models not selected);
        nodes >= 3 (or valid abscissae); ``branch`` is +1 or -1; the loop can close (the longest
        link is shorter than the sum of the other three); and, with ``full_rotation``, the
        Grashof condition ``s + l < p + q`` holds with the crank or the ground the shortest link
        (crank-rocker or double crank), so that the crank turns fully.
        """
        problems: list[str] = []
        if not is_finite_number(self.ground_length) or self.ground_length <= 0:
            problems.append(field_error("mechanism.ground_length",
                                        "must be a positive finite number", self.ground_length))
        for name in LINK_NAMES:
            link = getattr(self, name)
            if not isinstance(link, LinkSpec):
                problems.append(field_error(name, "must be a LinkSpec", link))
                continue
            problems += prefixed(link.problems(), name)
        if self.branch not in (1, -1) or isinstance(self.branch, bool):
            problems.append(field_error("mechanism.branch", "must be +1 or -1 (eqs. 3.30-3.31)",
                                        self.branch))
        for name in ("crank_shortening", "chord_shortening", "full_rotation"):
            if not isinstance(getattr(self, name), bool):
                problems.append(field_error(f"mechanism.{name}", "must be true or false",
                                            getattr(self, name)))
        lengths = self._lengths_if_valid()
        if lengths is not None:
            problems += _linkage_problems(lengths, self.full_rotation)
        if problems:
            raise ConfigError(problems)

    def _lengths_if_valid(self) -> tuple[float, float, float, float] | None:
        values = [self.ground_length] + [getattr(getattr(self, n), "length", None)
                                         for n in LINK_NAMES]
        if all(is_finite_number(v) and v > 0 for v in values):
            return tuple(float(v) for v in values)  # type: ignore[return-value]
        return None

    # ------------------------------------------------------------------ derived
    @property
    def lengths(self) -> np.ndarray:
        """``[a1, a2, a3, a4]`` [m]."""
        return np.array([self.ground_length, self.crank.length, self.coupler.length,
                         self.rocker.length])

    @property
    def links(self) -> tuple[LinkSpec, LinkSpec, LinkSpec]:
        return (self.crank, self.coupler, self.rocker)

    @cached_property
    def beams(self) -> tuple[CubicSplineBeam | None, CubicSplineBeam | None,
                             CubicSplineBeam | None]:
        """Spline discretizations of (crank, coupler, rocker); ``None`` for rigid links."""
        return tuple(getattr(self, n).beam(BOUNDARY[n]) for n in LINK_NAMES)  # type: ignore

    @property
    def shortening(self) -> tuple[bool, bool, bool]:
        """Whether each link's tip (or chord) shortens in the loop closure."""
        return (self.crank.flexible and self.crank_shortening,
                self.coupler.flexible and self.chord_shortening,
                self.rocker.flexible and self.chord_shortening)

    @property
    def num_elastic(self) -> tuple[int, int, int]:
        """Number of curvature coordinates of each link (0 for rigid links)."""
        return tuple(0 if b is None else b.num_coordinates for b in self.beams)  # type: ignore

    @property
    def num_dof(self) -> int:
        """Degrees of freedom ``r = 1 + sum nq_i`` (eq. 3.78)."""
        return 1 + sum(self.num_elastic)

    @property
    def grashof_class(self) -> str:
        """Name of the Grashof class of the linkage (e.g. ``"crank-rocker"``)."""
        return grashof_class(tuple(self.lengths))


def grashof_class(lengths: Sequence[float]) -> str:
    """Grashof class of a four-bar with lengths ``(a1, a2, a3, a4)`` (ground, crank, coupler,
    rocker).

    Returns one of ``"crank-rocker"``, ``"double-crank"``, ``"double-rocker"`` (Grashof, the
    coupler shortest), ``"rocker-crank"`` (Grashof, the rocker shortest), ``"change-point"``
    (``s + l = p + q``) or ``"non-Grashof"`` (triple rocker). Textbook rule: e.g. Norton,
    *Design of Machinery*, Sec. 2.12.
    """
    a = [float(v) for v in lengths]
    ordered = sorted(a)
    s, p, q, l = ordered
    margin = (p + q) - (s + l)
    if abs(margin) <= 1e-12 * max(a):
        return "change-point"
    if margin < 0:
        return "non-Grashof"
    shortest = int(np.argmin(a))
    return {0: "double-crank", 1: "crank-rocker", 2: "double-rocker", 3: "rocker-crank"}[shortest]


def _linkage_problems(lengths: tuple[float, float, float, float],
                      full_rotation: bool) -> list[str]:
    names = ("mechanism.ground_length", "crank.length", "coupler.length", "rocker.length")
    longest = int(np.argmax(lengths))
    others = sum(lengths) - lengths[longest]
    problems = []
    if lengths[longest] >= others:
        problems.append(field_error(
            names[longest], f"must be shorter than the sum of the other three links ({others:g} "
            "m) or the loop a2 + a3 = a1 + a4 (eq. 3.16) cannot close", lengths[longest],
            "shorten it or lengthen the others"))
        return problems
    if full_rotation:
        kind = grashof_class(lengths)
        if kind not in ("crank-rocker", "double-crank"):
            problems.append(field_error(
                "mechanism", "must let the crank make full turns (Grashof s + l < p + q with the "
                "crank or the ground shortest)", f"{kind}, lengths a1..a4 = {list(lengths)}",
                "e.g. make the crank the shortest link, or set mechanism.full_rotation = false"))
    return problems


# ---------------------------------------------------------------------------- config
def link_from_config(section: dict[str, Any]) -> LinkSpec:
    """A :class:`LinkSpec` from one ``[crank]`` / ``[coupler]`` / ``[rocker]`` table."""
    nodes = section["nodes"]
    return LinkSpec(length=section["length"], mass_per_length=section["mass_per_length"],
                    flexible=section["flexible"],
                    nodes=tuple(nodes) if isinstance(nodes, list) else nodes,
                    flexural_rigidity=section["flexural_rigidity"], damping=section["damping"],
                    proximal_mass=section["proximal_mass"], distal_mass=section["distal_mass"],
                    damping_model=section["damping_model"],
                    kelvin_voigt_time=section["kelvin_voigt_time"],
                    modal_damping_ratio=section["modal_damping_ratio"])


def from_config(config: dict[str, Any]) -> FourBar:
    """Build the mechanism from a validated ``fourbar`` config (``presets/cho1995-fourbar.toml``).

    Raises
    ------
    ConfigError
        Every problem of every link and of the linkage, in one error.
    """
    mech = config["mechanism"]
    return FourBar(ground_length=mech["ground_length"],
                   crank=link_from_config(config["crank"]),
                   coupler=link_from_config(config["coupler"]),
                   rocker=link_from_config(config["rocker"]),
                   branch=mech["branch"], crank_shortening=mech["crank_shortening"],
                   chord_shortening=mech["chord_shortening"],
                   full_rotation=mech["full_rotation"])
