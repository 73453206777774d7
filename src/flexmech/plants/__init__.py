"""Plants that a digital controller can drive sample by sample, other than flexmech's own models.

* :mod:`flexmech.plants.exudyn_ancf`: the four-bar (torque on the crank) and the rotating beam
  (torque on the hub) in Exudyn, an independent nonlinear finite-element multibody code, with
  ANCF cable elements for the flexible links.
* :mod:`flexmech.simulation.plant_loop`: the sampled-data loop that composes such a plant, the sensors and
  a :class:`flexmech.control.interface.DigitalController` (plants know nothing of the loop).

A plant here is an object with ``reset()``, ``advance(torque, duration)`` (the torque held
constant, zero-order hold), ``time`` [s], ``angle`` [rad] and ``rate`` [rad/s] of the actuated
joint, ``links`` (names of its flexible links, with ``link_length(link)`` [m]) and
``curvature(link, x)`` [1/m] at abscissa ``x`` [m] along a link (:class:`Plant`).
"""

from __future__ import annotations

from typing import Protocol


class Plant(Protocol):
    """What :func:`flexmech.simulation.plant_loop.run_with_plant` needs of a plant."""

    links: tuple[str, ...]

    def reset(self) -> None: ...

    def advance(self, torque: float, duration: float) -> None: ...

    @property
    def time(self) -> float: ...

    @property
    def angle(self) -> float: ...

    @property
    def rate(self) -> float: ...

    def link_length(self, link: str) -> float: ...

    def curvature(self, link: str, x: float) -> float: ...
