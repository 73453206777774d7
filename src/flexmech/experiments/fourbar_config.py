"""A four-bar closed loop from a validated ``fourbar`` configuration (:mod:`flexmech.io.config`).

The typed options of :func:`flexmech.experiments.fourbar_loop.run_fourbar_loop` -- the sensor set,
the NOC-LQG and PID options, the crank-speed reference, the plant -- built from the
configuration's tables, and :func:`run_from_config`, the loop with all of them. The loop itself
takes only typed options; this module is the one place that reads the configuration for it.
"""

from __future__ import annotations

from flexmech.control.noc_lqg import NocLqgOptions
from flexmech.control.pid import PIDOptions
from flexmech.errors import ConfigError, field_error, is_finite_number, prefixed
from flexmech.experiments import PLANTS
from flexmech.experiments.fourbar_loop import (
    MAX_CRANK_SPEED,
    FourBarLoopResult,
    Gauge,
    SensorSet,
    curvature_row,
    run_fourbar_loop,
)
from flexmech.io.config import plant_config
from flexmech.mechanisms.fourbar.dynamics import FourBarModel
from flexmech.mechanisms.fourbar.geometry import from_config
from flexmech.simulation.trajectories import CrankSpeedReference


def sensors_from_config(model: FourBarModel, config: dict) -> SensorSet:
    """The :class:`SensorSet` of a ``fourbar`` config's ``[sensors]`` table."""
    sec = config["sensors"]
    links, nodes = list(sec["gauge_links"]), list(sec["gauge_nodes"])
    if len(links) != len(nodes):
        raise ConfigError(field_error("sensors.gauge_nodes",
                                      f"must list one node per gauge link ({len(links)})", nodes))
    problems = []
    for name, low in (("gauge_noise", 0.0), ("tachometer_noise", 0.0)):
        if not (is_finite_number(sec[name]) and sec[name] >= low):
            problems.append(field_error(f"sensors.{name}", "must be a non-negative finite number",
                                        sec[name]))
    if not is_finite_number(sec["gauge_offset"]):
        problems.append(field_error("sensors.gauge_offset", "must be a finite number [1/m]",
                                    sec["gauge_offset"]))
    if not (is_finite_number(sec["gauge_gain_error"]) and sec["gauge_gain_error"] > -1):
        problems.append(field_error("sensors.gauge_gain_error", "must be a finite number > -1 "
                                    "(a relative scale error)", sec["gauge_gain_error"]))
    if problems:
        raise ConfigError(problems)
    gauges = tuple(Gauge(link, int(node), sec["gauge_noise"], sec["gauge_offset"],
                         sec["gauge_gain_error"]) for link, node in zip(links, nodes, strict=True))
    for gauge in gauges:
        curvature_row(model, gauge.link, gauge.node)      # validates link and node
    return SensorSet(encoder_counts=sec["encoder_counts"], crank_rate=sec["crank_rate"],
                     tachometer_noise=sec["tachometer_noise"], gauges=gauges)


def noc_options_from_config(config: dict) -> NocLqgOptions:
    """The :class:`~flexmech.control.noc_lqg.NocLqgOptions` of the ``[controller]`` table."""
    sec = config["controller"]
    return NocLqgOptions(**{name: sec[name] for name in NocLqgOptions.__dataclass_fields__
                            if name in sec})


#: The reference's own field names -> the config paths they come from.
REFERENCE_FIELDS = {"reference.crank_speed": "drive.crank_speed",
                    "reference.profile": "simulation.reference",
                    "reference.spin_up_time": "simulation.spin_up_time"}


def reference_from_config(config: dict) -> CrankSpeedReference:
    """The crank-speed reference of ``[drive]`` and ``[simulation]``; problems name the
    config paths."""
    speed = config["drive"]["crank_speed"]
    problems = []
    if isinstance(speed, (int, float)) and abs(speed) > MAX_CRANK_SPEED:
        problems.append(field_error("drive.crank_speed", f"must be at most {MAX_CRANK_SPEED:g} "
                                    "rad/s in magnitude", speed))
    elif speed == 0 and config["controller"]["reference_deflection"] == "quasi-static":
        problems.append(field_error("drive.crank_speed", "must be non-zero with "
                                    "controller.reference_deflection = \"quasi-static\" (the "
                                    "deflection in equilibrium with the motion)", speed,
                                    'or set controller.reference_deflection = "zero"'))
    try:
        reference = CrankSpeedReference(speed, config["simulation"]["reference"],
                                        config["simulation"]["spin_up_time"],
                                        config["drive"]["initial_angle"])
    except ConfigError as exc:
        problems += [_renamed(p, REFERENCE_FIELDS) for p in exc.problems]
    if problems:
        raise ConfigError(problems)
    return reference


def _renamed(problem: str, names: dict[str, str]) -> str:
    for old, new in names.items():
        if problem.startswith(f"`{old}`"):
            return f"`{new}`" + problem[len(old) + 2:]
    return problem


def plant_from_config(config: dict, design: FourBarModel):
    """The simulated plant of ``simulation.plant``: ``"flexmech"`` builds the ``[plant]`` truth
    model (:func:`flexmech.io.config.plant_config`), ``"design"`` is ``design`` itself,
    ``"exudyn-ancf"`` Exudyn's ANCF model of the ``[plant]`` mechanism
    (:class:`flexmech.plants.exudyn_ancf.ExudynFourBar`, ``[plant.exudyn]`` its options: its
    own elements replace the spline nodes; the parameters, errors and damping are the
    truth model's)."""
    kind = config["simulation"]["plant"]
    if kind not in PLANTS:
        raise ConfigError(field_error("simulation.plant", f"must be one of {PLANTS}", kind))
    if kind == "design":
        errors = [name for name, value in config["plant"]["error"].items() if value != 0]
        if errors:
            raise ConfigError(field_error(f"plant.error.{errors[0]}", "applies to a plant that is "
                                          "not the design model", config["plant"]["error"][errors[0]],
                                          'set simulation.plant = "flexmech" (or "exudyn-ancf")'))
        return design
    try:
        fourbar = from_config(plant_config(config))
    except ConfigError as error:
        raise ConfigError(prefixed(error.problems, "plant")) from None
    if kind == "exudyn-ancf":
        from flexmech.plants.exudyn_ancf import AncfOptions, ExudynFourBar

        exudyn = config["plant"]["exudyn"]
        return ExudynFourBar(fourbar, initial_angle=config["drive"]["initial_angle"],
                             options=AncfOptions(elements=exudyn["elements"],
                                                 time_step=exudyn["time_step"],
                                                 spectral_radius=exudyn["spectral_radius"]))
    return FourBarModel(fourbar)


def run_from_config(config: dict, *, controller: str | None = None,
                    model: FourBarModel | None = None) -> FourBarLoopResult:
    """:func:`run_fourbar_loop` with every option from a ``fourbar`` config
    (``[drive]`` set speed and start, ``[simulation]``, ``[sensors]``, ``[controller]``; the
    mechanism sections give the design model, ``simulation.plant`` and ``[plant]`` the plant)."""
    model = model or FourBarModel(from_config(config))
    plant = plant_from_config(config, model)
    sim = config["simulation"]
    return run_fourbar_loop(
        model, reference_from_config(config), plant=plant,
        gauge_shift=config["plant"]["error"]["gauge_position"],
        controller=controller or sim["controller"],
        sensors=sensors_from_config(model, config), sample_time=sim["sample_time"],
        duration=sim["duration"], settling_time=sim["settling_time"],
        torque_limit=sim["torque_limit"], noc_options=noc_options_from_config(config),
        pid_options=PIDOptions.from_config(config),
        seed=sim["seed"], method=sim["method"], rtol=sim["rtol"], atol=sim["atol"],
        max_curvature=sim["divergence_curvature"], backend=sim["backend"],
        integrator=sim["integrator"], substeps=sim["substeps"],
        operator_points=sim["operator_points"], tracking_limit=sim["tracking_limit"],
        saturation_limit=sim["saturation_limit"])
