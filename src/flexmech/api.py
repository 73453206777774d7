"""The Python API in a few lines: a model from a preset, a run, an :class:`xarray.Dataset` back.

```python
import flexmech as fm

fourbar = fm.FourBarSystem.from_preset("cho1995-fourbar", overrides={"coupler.nodes": 9})
run = fm.simulate(fourbar, controller="noc-lqg", plant="flexmech", duration=3.0)
run["coupler_curvature"].sel(coupler_node=0.36, method="nearest")
```

A *system* is a validated config -- a shipped preset, optionally a TOML file, and overrides,
resolved by :func:`flexmech.io.config.load_config`, the path every command takes -- and the
models built from it. :func:`simulate` runs what ``flexmech simulate`` runs for the same config
and returns the dataset whose NetCDF form that command writes (one builder:
:mod:`flexmech.experiments.fourbar_results`): the same variables, ``time`` [s] and node
abscissae [m] as coordinates, a ``units`` attribute on every variable and the provenance
attributes (``history`` records the Python call instead of the command line).
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

from flexmech.errors import ConfigError, field_error
from flexmech.experiments import CONTROLLERS, DRIVES, PLANTS
from flexmech.simulation import BACKENDS

if TYPE_CHECKING:
    import xarray

    from flexmech.control.design import StateFeedbackDesign
    from flexmech.experiments.fourbar_loop import SensorSet
    from flexmech.linear.state_space import StateSpaceModel
    from flexmech.mechanisms.fourbar.dynamics import FourBarModel
    from flexmech.mechanisms.rotating_beam import RotatingBeam



def _resolve(kind: str, preset: str | None, config: str | Path | None,
             overrides: Mapping[str, Any] | None) -> dict[str, Any]:
    from flexmech.io.config import load_config, with_values

    resolved = load_config(preset=preset, config=config, model=kind)
    return with_values(resolved, overrides or {})


@dataclass(frozen=True)
class _System:
    _config: dict[str, Any] = field(repr=False)

    @property
    def config(self) -> dict[str, Any]:
        """The effective config (a copy: a system is immutable, see :meth:`with_overrides`)."""
        return copy.deepcopy(self._config)

    @property
    def preset(self) -> str:
        """The preset the config starts from."""
        return self._config["preset"]


@dataclass(frozen=True)
class FourBarSystem(_System):
    """The flexible four-bar of a ``fourbar`` config: design model, plant and loop settings.

    Build it with :meth:`from_preset` or :meth:`from_file`; every field of the preset can be
    overridden (``{"coupler.nodes": 9, "plant.error.flexural_rigidity": -0.1}``), checked as
    ``--set`` is: an unknown field or an ill-typed value raises
    :class:`~flexmech.errors.ConfigError` naming it, range rules (positive lengths, at least
    3 nodes, a linkage that closes) are checked when the system is built.
    """

    @classmethod
    def from_preset(cls, name: str = "cho1995-fourbar", *,
                    overrides: Mapping[str, Any] | None = None) -> FourBarSystem:
        """The system of a shipped preset (``flexmech preset list``) with ``overrides``
        (dotted field path -> value) applied."""
        return cls._build(_resolve("fourbar", name, None, overrides))

    @classmethod
    def from_file(cls, path: str | Path, *,
                  overrides: Mapping[str, Any] | None = None) -> FourBarSystem:
        """The system of a TOML config file (``--config FILE``; a result folder's
        ``config.toml`` runs again), with ``overrides`` applied."""
        return cls._build(_resolve("fourbar", None, path, overrides))

    @classmethod
    def _build(cls, config: dict[str, Any]) -> FourBarSystem:
        system = cls(config)
        system.sensors     # noqa: B018 -- validate the geometry, links and gauges now
        return system

    def __repr__(self) -> str:
        links = ", ".join(f"{name}={beam.num_nodes} nodes" if beam is not None else
                          f"{name}=rigid" for name, beam in
                          zip(("crank", "coupler", "rocker"), self.model.fourbar.beams,
                              strict=True))
        return f"FourBarSystem(preset={self.preset!r}, {links})"

    def with_overrides(self, overrides: Mapping[str, Any]) -> FourBarSystem:
        """A new system with more fields changed."""
        from flexmech.io.config import with_values

        return self._build(with_values(self._config, overrides))

    @cached_property
    def model(self) -> FourBarModel:
        """The design model: the controllers are designed on it (5 nodes a link in the
        preset)."""
        from flexmech.mechanisms.fourbar.dynamics import FourBarModel
        from flexmech.mechanisms.fourbar.geometry import from_config

        return FourBarModel(from_config(self._config))

    @cached_property
    def sensors(self) -> SensorSet:
        """Encoder, crank-rate source and strain gauges of ``[sensors]`` on the design model
        (a gauge is a link and a node index, ends included)."""
        from flexmech.experiments.fourbar_config import sensors_from_config

        return sensors_from_config(self.model, self._config)

    @cached_property
    def plant_model(self) -> FourBarModel:
        """The ``[plant]`` truth model closed loops run on by default (``plant="flexmech"``:
        17 nodes a link, chord shortening, 0.5 % modal damping in the preset)."""
        from flexmech.errors import prefixed
        from flexmech.io.config import plant_config
        from flexmech.mechanisms.fourbar.dynamics import FourBarModel
        from flexmech.mechanisms.fourbar.geometry import from_config

        try:
            return FourBarModel(from_config(plant_config(self._config)))
        except ConfigError as error:
            raise ConfigError(prefixed(error.problems, "plant")) from None


@dataclass(frozen=True)
class RotatingBeamSystem(_System):
    """The rotating flexible beam of a ``rotating-beam`` config: the model, its state space
    and the LQ design of its ``[design]`` weights (what ``flexmech design`` computes)."""

    @classmethod
    def from_preset(cls, name: str = "cho1995-rotating-beam", *,
                    overrides: Mapping[str, Any] | None = None) -> RotatingBeamSystem:
        """The system of a shipped preset with ``overrides`` (``{"discretization.nodes": 9}``)
        applied."""
        return cls._build(_resolve("rotating-beam", name, None, overrides))

    @classmethod
    def from_file(cls, path: str | Path, *,
                  overrides: Mapping[str, Any] | None = None) -> RotatingBeamSystem:
        """The system of a TOML config file, with ``overrides`` applied."""
        return cls._build(_resolve("rotating-beam", None, path, overrides))

    @classmethod
    def _build(cls, config: dict[str, Any]) -> RotatingBeamSystem:
        system = cls(config)
        system.model     # noqa: B018 -- validate now
        return system

    def __repr__(self) -> str:
        return (f"RotatingBeamSystem(preset={self.preset!r}, {self.model.discretization}, "
                f"{self.model.num_elastic} elastic coordinates)")

    def with_overrides(self, overrides: Mapping[str, Any]) -> RotatingBeamSystem:
        """A new system with more fields changed."""
        from flexmech.io.config import with_values

        return self._build(with_values(self._config, overrides))

    @cached_property
    def model(self) -> RotatingBeam:
        """The hub-beam model (Sec. 4.3)."""
        from flexmech.mechanisms.rotating_beam import from_config

        return from_config(self._config)

    def state_space(self) -> StateSpaceModel:
        """The linear model ``x' = A x + B tau`` with the tip-angle (and strain-gauge) outputs;
        ``.to_control()`` makes it a ``control.StateSpace``."""
        return self.model.state_space()

    def lq_design(self) -> StateFeedbackDesign:
        """The LQ gain (eqs. 5.24-5.25) with the ``[design]`` weights of eq. (5.36) and its
        Theorem 5.1 robustness bound ``zeta``."""
        from flexmech.control.design import lq_design

        weights = self._config["design"]
        return lq_design(self.state_space(), q_position=weights["q_position"],
                         q_velocity=weights["q_velocity"], r=weights["r"])


def simulate(system: FourBarSystem, *, duration: float | None = None,
             controller: str | None = None, plant: str | None = None,
             crank_speed: float | None = None, drive: str | None = None,
             spin_up_time: float | None = None, sample_time: float | None = None,
             seed: int | None = None, backend: str | None = None,
             integrator: str | None = None, substeps: int | None = None) -> xarray.Dataset:
    """Run the four-bar open or closed loop; what ``flexmech simulate`` runs and writes.

    Every option left ``None`` takes the config's value, as the command's flags do.

    Parameters
    ----------
    system : FourBarSystem
    duration : float, optional
        Simulated time [s] (``simulation.duration``, open loop ``drive.duration``).
    controller : {"noc-lqg", "pid"}, optional
        Run the sampled-data closed loop of Sec. 7.2 with this controller; ``None``: the open
        loop of ``drive``.
    plant : {"flexmech", "design", "exudyn-ancf"}, optional
        The closed loop's plant (``simulation.plant``): the ``[plant]`` truth model, the
        design model itself (a consistency check), or Exudyn's ANCF four-bar.
    crank_speed : float, optional
        Set crank speed [rad/s] (``drive.crank_speed``).
    drive : {"prescribed", "rigid-torque"}, optional
        Open loop only (default ``"prescribed"``).
    spin_up_time : float, optional
        [s] ``drive.spin_up_time`` (open loop) or ``simulation.spin_up_time`` (closed loop,
        ``simulation.reference = "spin-up"``).
    sample_time : float, optional
        Controller sampling interval [s] (closed loop).
    seed : int, optional
        Sensor-noise seed (closed loop).
    backend : {"compiled", "plain"}, optional
        ``"compiled"``: the Numba kernels (the first run in a fresh cache compiles them,
        13-35 CPU-seconds by the machine, once); ``"plain"``: the NumPy model under ``solve_ivp``.
    integrator : {"etdrk4", "dopri5"}, optional
        The compiled backend's integrator.
    substeps : int, optional
        ETDRK4 steps a sample (closed loop) or an output step (open loop).

    Returns
    -------
    xarray.Dataset
        Time series on ``time`` [s]; ``<link>_curvature`` (time, ``<link>_node``) [1/m] with
        the node abscissae [m] as coordinates; ``units`` on every variable; the provenance
        attributes (``flexmech_config`` is the effective config as TOML).

    Raises
    ------
    ConfigError
        A bad option or config value, naming it (before anything is computed).
    SimulationError
        A run that diverges or loses tracking, naming the time and the quantity.
    """
    from flexmech.io.config import with_values
    from flexmech.io.provenance import provenance

    if not isinstance(system, FourBarSystem):
        raise TypeError(f"simulate() runs a FourBarSystem, got {type(system).__name__}; the "
                        "rotating beam's closed loop is `flexmech study fig7.8`")
    options = {"duration": duration, "controller": controller, "plant": plant,
               "crank_speed": crank_speed, "drive": drive, "spin_up_time": spin_up_time,
               "sample_time": sample_time, "seed": seed, "backend": backend,
               "integrator": integrator, "substeps": substeps}
    given = {name: value for name, value in options.items() if value is not None}
    for name, allowed in (("controller", CONTROLLERS), ("plant", PLANTS),
                          ("drive", DRIVES), ("backend", BACKENDS)):
        if name in given and given[name] not in allowed:
            raise ConfigError(field_error(name, f"must be one of {allowed}", given[name]))
    call = "flexmech.simulate(" + ", ".join(
        [f"FourBarSystem(preset={system.preset!r})"] + [f"{k}={v!r}" for k, v in given.items()]
    ) + ")"
    if controller is None:
        misplaced = [name for name in ("plant", "sample_time", "seed") if name in given]
        if misplaced:
            raise ConfigError(field_error(misplaced[0], "applies to the closed loop",
                                          given[misplaced[0]], "add controller='noc-lqg' or 'pid'"))
        return _open_loop(system, given, call)
    if drive is not None:
        raise ConfigError(field_error("drive", "applies to the open loop, not with a controller",
                                      drive, "drop it: the closed loop drives the crank by its "
                                      "controller"))
    paths = {"duration": "simulation.duration", "plant": "simulation.plant",
             "crank_speed": "drive.crank_speed", "spin_up_time": "simulation.spin_up_time",
             "sample_time": "simulation.sample_time", "seed": "simulation.seed",
             "backend": "simulation.backend", "integrator": "simulation.integrator",
             "substeps": "simulation.substeps"}
    values = {paths[name]: value for name, value in given.items() if name in paths}
    if backend == "plain" and integrator is None:
        values["simulation.integrator"] = "dopri5"       # plain: solve_ivp(method), as the CLI
    config = with_values(system.config, values)
    from flexmech.experiments.fourbar_config import run_from_config
    from flexmech.experiments.fourbar_results import closed_loop_set

    # The options change [drive] and [simulation] only: the system's design model stands.
    result = run_from_config(config, controller=controller, model=system.model)
    record = {**provenance(config, None), "command": call}
    return closed_loop_set(result, preset=config["preset"], record=record).to_xarray()


def _open_loop(system: FourBarSystem, given: dict[str, Any], call: str) -> xarray.Dataset:
    from flexmech.experiments.fourbar_results import open_loop_set, run_open_loop
    from flexmech.io.config import with_values
    from flexmech.io.provenance import provenance

    paths = {"duration": "drive.duration", "crank_speed": "drive.crank_speed",
             "spin_up_time": "drive.spin_up_time"}
    config = with_values(system.config, {paths[k]: v for k, v in given.items() if k in paths})
    run = run_open_loop(config, drive=given.get("drive", "prescribed"),
                        backend=given.get("backend"), integrator=given.get("integrator", "dopri5"),
                        substeps=given.get("substeps", 1))
    record = {**provenance(config, None), "command": call}
    return open_loop_set(run.model, run.response, drive=run.drive, preset=config["preset"],
                         record=record).to_xarray()


__all__ = ["FourBarSystem", "RotatingBeamSystem", "simulate"]
