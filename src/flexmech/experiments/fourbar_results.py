"""The four-bar's result sets: one builder for the NetCDF files and the Python API's datasets.

``flexmech simulate`` writes ``fourbar.nc`` and :func:`flexmech.simulate` returns an
:class:`xarray.Dataset`; both come from the :class:`ResultSet` built here, so that a file and a
dataset of the same config hold the same variables, coordinates, units and provenance:

* :func:`open_loop_set` of an open-loop response (:func:`run_open_loop`, a config's ``[drive]``);
* :func:`closed_loop_set` of a closed-loop result
  (:func:`flexmech.experiments.fourbar_config.run_from_config`).

Variables are on the ``time`` coordinate [s]; the nodal curvatures [1/m] of each flexible link
are 2-d, ``(time, <link>_node)``, with the node abscissae [m] as the ``<link>_node`` coordinate.
The global attributes are the CF provenance of :func:`flexmech.io.provenance.netcdf_attributes`
(``Conventions``, ``history``, ``source``, ``flexmech_config``: the effective config as TOML).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from flexmech.errors import ConfigError, field_error
from flexmech.experiments import DRIVES
from flexmech.io.provenance import netcdf_attributes

if TYPE_CHECKING:
    import xarray

    from flexmech.experiments.fourbar_loop import FourBarLoopResult
    from flexmech.mechanisms.fourbar.dynamics import FourBarModel
    from flexmech.simulation.responses import FourBarResponse

LINKS = ("crank", "coupler", "rocker")


@dataclass(frozen=True)
class ResultSet:
    """Variables, coordinates and global attributes of a result, in xarray's tuple form.

    Attributes
    ----------
    variables : dict name -> (dims, values, attrs)
        Every variable has a ``units`` attribute.
    coords : dict name -> (dim, values, attrs)
        ``time`` [s] and the ``<link>_node`` abscissae [m].
    attrs : dict
        Global attributes (strings).
    """

    variables: dict[str, tuple]
    coords: dict[str, tuple]
    attrs: dict[str, str]

    def to_xarray(self) -> xarray.Dataset:
        """The result set as an :class:`xarray.Dataset` (what ``xarray.open_dataset`` reads
        back from the NetCDF file :func:`flexmech.io.results.write_netcdf` writes of it)."""
        import xarray

        return xarray.Dataset(self.variables, coords=self.coords, attrs=self.attrs)


#: ``long_name`` of the open loop's columns (:func:`~flexmech.simulation.responses.response_columns`).
OPEN_LOOP_LONG_NAMES = {"time": "time", "theta2": "crank angle theta2",
                        "theta3": "coupler angle theta3", "theta4": "rocker angle theta4",
                        "crank_rate": "crank rate", "crank_torque": "crank driving torque",
                        "loop_residual": "loop-closure residual (norm of the closure equations)"}


def netcdf_name(column: str) -> str:
    """A column's NetCDF variable name, usable as an attribute (``ds.name``): ``@`` (a gauge
    at a node, ``coupler_curvature@2``) becomes ``_node`` (``coupler_curvature_node2``)."""
    return column.replace("@", "_node")


def netcdf_variables(columns: Mapping[str, np.ndarray], units: Mapping[str, str],
                     info: Mapping[str, Mapping[str, str]], abscissae: Mapping[str, np.ndarray],
                     node_note: str = "") -> tuple[dict, dict]:
    """``(variables, coords)`` of a result set in xarray's tuple form.

    Every variable has ``units`` and ``long_name`` (CF); ``<link>_curvature_<k>`` columns are
    stacked into ``<link>_curvature`` over the coordinate ``<link>_node`` (the node abscissae
    [m], ``abscissae[link]``), the same in the open- and the closed-loop files; a column
    renamed by :func:`netcdf_name` keeps its CSV name in the attribute ``flexmech_name``."""
    variables = {}
    for name, values in columns.items():
        if name == "time" or "_curvature_" in name:
            continue
        attrs = {"units": units[name], **info.get(name, {})}
        attrs.setdefault("long_name", name.replace("_", " "))
        if netcdf_name(name) != name:
            attrs["flexmech_name"] = name
        variables[netcdf_name(name)] = ("time", values, attrs)
    coords = {"time": ("time", columns["time"], {"units": "s", "long_name": "time",
                                                 "standard_name": "time"})}
    for link, x in abscissae.items():
        keys = [f"{link}_curvature_{k}" for k in range(len(x))]
        variables[f"{link}_curvature"] = (
            ("time", f"{link}_node"), np.column_stack([columns[k] for k in keys]),
            {"units": "1/m", "long_name": f"{link} curvature at the nodes",
             "flexmech_name": f"{keys[0]} .. {keys[-1]} (CSV columns, one a node)"})
        coords[f"{link}_node"] = (f"{link}_node", np.asarray(x, dtype=float),
                                  {"units": "m", "long_name": f"{link} node abscissa",
                                   **({"comment": node_note} if node_note else {})})
    return variables, coords


def open_loop_set(model: FourBarModel, response: FourBarResponse, *, drive: str,
                  preset: str, record: Mapping[str, Any]) -> ResultSet:
    """The result set of an open-loop run.

    Parameters
    ----------
    model : FourBarModel
        The model that ran (its nodes are the curvature coordinates).
    response : FourBarResponse
    drive : {"prescribed", "rigid-torque"}
    preset : str
        The config's base preset.
    record : dict
        The run's :func:`flexmech.io.provenance.provenance`.
    """
    from flexmech.simulation.responses import response_columns

    columns, units = response_columns(model, response)
    info = {name: {"long_name": text} for name, text in OPEN_LOOP_LONG_NAMES.items()}
    abscissae = {link: beam.x for link, beam in zip(LINKS, model.fourbar.beams, strict=True)
                 if beam is not None}
    variables, coords = netcdf_variables(columns, units, info, abscissae)
    attrs = {"title": "flexmech simulate: flexible four-bar", "drive": drive,
             "preset": preset, **netcdf_attributes(record)}
    return ResultSet(variables, coords, attrs)


def closed_loop_set(result: FourBarLoopResult, *, preset: str,
                    record: Mapping[str, Any]) -> ResultSet:
    """The result set of a closed-loop run (:class:`FourBarLoopResult`): the columns of
    :meth:`FourBarLoopResult.columns` on ``time``, the plant's nodal curvatures at its node
    abscissae, and the plant and design descriptions of the metrics as JSON attributes."""
    columns, units = result.columns()
    variables, coords = netcdf_variables(
        columns, units, result.descriptions(), result.abscissae,
        node_note="nodes (or element boundaries) of the simulated plant")
    attrs = {"title": "flexmech simulate: flexible four-bar, closed loop",
             "controller": result.controller, "preset": preset,
             "plant": json.dumps(result.metrics["plant"]),
             "design": json.dumps(result.metrics["design"]), **netcdf_attributes(record)}
    return ResultSet(variables, coords, attrs)


# ---------------------------------------------------------------------------- open loop
@dataclass(frozen=True)
class OpenLoopRun:
    """An open-loop run of a ``fourbar`` config (:func:`run_open_loop`).

    Attributes
    ----------
    model : FourBarModel
    response : FourBarResponse
    drive : {"prescribed", "rigid-torque"}
    backend : {"compiled", "plain"}
    integrator : str
        ``"dopri5"`` / ``"etdrk4"`` (compiled) or the ``solve_ivp`` method (plain).
    """

    model: FourBarModel
    response: FourBarResponse
    drive: str
    backend: str
    integrator: str


def run_open_loop(config: Mapping[str, Any], *, drive: str = "prescribed",
                  backend: str | None = None, integrator: str = "dopri5",
                  substeps: int = 1, substeps_name: str = "substeps") -> OpenLoopRun:
    """Run the open loop of a ``fourbar`` config's ``[drive]`` table.

    Parameters
    ----------
    config : dict
        A resolved ``fourbar`` config (:func:`flexmech.io.config.load_config`).
    drive : {"prescribed", "rigid-torque"}
        ``"prescribed"``: the crank follows the spin-up profile to ``drive.crank_speed`` over
        ``drive.spin_up_time`` and the model returns the torque; ``"rigid-torque"``: the torque
        that drives the rigid counterpart through that motion (Sec. 7.5.1) is applied.
    backend : {"compiled", "plain"}, optional
        Default ``"compiled"`` for the prescribed drive, ``"plain"`` (``solve_ivp`` with
        ``drive.method``) for the rigid-body torque, a Python function only ``plain`` calls.
    integrator : {"dopri5", "etdrk4"}
        The compiled backend's integrator.
    substeps : int
        ETDRK4 steps per output step.
    substeps_name : str
        How an error names ``substeps`` (the command line: ``"--substeps"``).

    Raises
    ------
    ConfigError
        Naming ``drive``, ``backend``, ``integrator`` or the ``drive.*`` field at fault.
    SimulationError
        A curvature beyond ``drive.divergence_curvature`` (the time and the link named).
    """
    from flexmech.mechanisms.fourbar.dynamics import CrankTrajectory, FourBarModel
    from flexmech.mechanisms.fourbar.geometry import from_config
    from flexmech.mechanisms.spinning_beam import SpinUpProfile
    from flexmech.simulation.open_loop import simulate

    if drive not in DRIVES:
        raise ConfigError(field_error("drive", f"must be one of {DRIVES}", drive))
    backend = backend or ("plain" if drive == "rigid-torque" else "compiled")
    if backend not in ("compiled", "plain"):
        raise ConfigError(field_error("backend", "must be 'compiled' or 'plain'", backend))
    if integrator not in ("dopri5", "etdrk4"):
        raise ConfigError(field_error("integrator", "must be 'dopri5' or 'etdrk4'", integrator))
    if integrator == "etdrk4" and backend != "compiled":
        raise ConfigError(field_error("integrator", "etdrk4 runs on the compiled backend",
                                      integrator, "use backend 'compiled'"))
    if backend == "compiled" and drive == "rigid-torque":
        raise ConfigError(field_error("backend", "compiled applies to the prescribed drive and "
                                      "the closed loop, not to the rigid-torque drive", backend,
                                      "use backend 'plain', or the prescribed drive"))
    fourbar = from_config(dict(config))
    params = config["drive"]
    problems = [field_error(f"drive.{name}", "must be positive", params[name])
                for name in ("duration", "output_step", "rtol", "atol", "divergence_curvature")
                if not params[name] > 0]
    problems += open_loop_problems(fourbar, params, backend=backend, integrator=integrator,
                                   substeps=substeps, substeps_name=substeps_name)
    if problems:
        raise ConfigError(problems)
    try:
        profile = SpinUpProfile(params["crank_speed"], params["spin_up_time"])
    except ConfigError as exc:      # the profile's own names -> this config's paths
        raise ConfigError([p.replace("`omega_s`", "`drive.crank_speed`", 1)
                           .replace("`spin_up_time`", "`drive.spin_up_time`", 1)
                           for p in exc.problems]) from None
    crank = CrankTrajectory(profile, params["initial_angle"])
    model = FourBarModel(fourbar)
    duration = params["duration"]
    steps = int(round(duration / params["output_step"]))
    options = dict(duration=duration, output_times=np.linspace(0.0, duration, max(steps, 1) + 1),
                   method=params["method"], rtol=params["rtol"], atol=params["atol"],
                   divergence_curvature=params["divergence_curvature"])
    initial = np.zeros(model.num_dof)
    initial[0] = params["initial_angle"]
    if drive == "prescribed":
        response = simulate(model, drive="prescribed", crank=crank, initial_phi=initial,
                            backend=backend, integrator=integrator, substeps=substeps, **options)
    else:
        from flexmech.mechanisms.fourbar.rigid import RigidFourBar

        rigid = RigidFourBar.from_fourbar(fourbar)
        response = simulate(model, drive="torque", initial_phi=initial,
                            torque=lambda t, x: rigid.inverse_dynamics(*crank(t)), **options)
    return OpenLoopRun(model, response, drive, backend,
                       integrator if backend == "compiled" else params["method"])


def open_loop_problems(fourbar, params: Mapping[str, Any], *, backend: str, integrator: str,
                       substeps: int, substeps_name: str = "substeps") -> list[str]:
    """The open loop's ``[drive]`` options against solve_ivp's methods and
    :mod:`flexmech.limits` (nodes a link, stored samples, ETDRK4 steps), before anything runs."""
    from flexmech.experiments.fourbar_loop import MAX_ANGLE, MAX_CRANK_SPEED, SOLVE_IVP_METHODS
    from flexmech.limits import MAX_SIMULATED_NODES, MAX_STEPS, count_problem, samples_problems

    flexible = [(name, beam) for name, beam in zip(LINKS, fourbar.beams, strict=True)
                if beam is not None]
    states = 2 * (1 + sum(beam.num_coordinates for _, beam in flexible))
    problems = []
    if backend == "plain" and params["method"] not in SOLVE_IVP_METHODS:
        problems.append(field_error("drive.method", f"must be one of {SOLVE_IVP_METHODS}",
                                    params["method"]))
    if not abs(params["crank_speed"]) <= MAX_CRANK_SPEED:
        problems.append(field_error("drive.crank_speed", f"must be at most {MAX_CRANK_SPEED:g} "
                                    "rad/s in magnitude", params["crank_speed"]))
    if not abs(params["initial_angle"]) <= MAX_ANGLE:
        problems.append(field_error("drive.initial_angle", f"must be a finite angle of at most "
                                    f"{MAX_ANGLE:g} rad in magnitude", params["initial_angle"],
                                    "angles are periodic: use one in [-pi, pi]"))
    for link, beam in flexible:
        problems += count_problem(f"{link}.nodes", beam.num_nodes, beam.num_nodes,
                                  MAX_SIMULATED_NODES, "nodes for a simulated link",
                                  "use fewer nodes")
    if not (isinstance(substeps, int) and substeps >= 1):
        problems.append(field_error(substeps_name, "must be a positive integer", substeps))
    if problems or not (params["duration"] > 0 and params["output_step"] > 0):
        return problems
    problems += samples_problems("drive.duration", params["duration"], params["output_step"],
                                 states, "shorten the run or raise drive.output_step")
    if not problems and integrator == "etdrk4":
        problems += count_problem(substeps_name, substeps,
                                  params["duration"] / params["output_step"] * substeps,
                                  MAX_STEPS, "ETDRK4 steps in the run", "1 is the default")
    return problems


def open_loop_summary(run: OpenLoopRun, config: Mapping[str, Any]) -> dict[str, Any]:
    """Headline numbers of an open-loop run: peak torque, peak midspan curvature of each
    flexible link (the node nearest to midspan), final crank state, loop residual."""
    response = run.response
    flexible = [(name, beam) for name, beam in zip(LINKS, run.model.fourbar.beams, strict=True)
                if beam is not None]
    mids = {}
    for (name, beam), curvature in zip(flexible, run.model.nodal_curvatures(response.phi),
                                       strict=True):
        # The node nearest to midspan (exactly midspan for odd equal spacings).
        k = int(np.argmin(np.abs(beam.x - beam.properties.length / 2)))
        mids[name] = float(np.max(np.abs(curvature[:, k])))
    return {"preset": config["preset"], "drive": run.drive,
            "crank_speed_rad_s": config["drive"]["crank_speed"],
            "spin_up_time_s": config["drive"]["spin_up_time"],
            "duration_s": float(response.time[-1]), "samples": int(response.time.size),
            "final_theta2_rad": float(response.theta[-1, 0]),
            "final_crank_rate_rad_s": float(response.v[-1, 0]),
            "max_abs_crank_torque_Nm": float(np.max(np.abs(response.torque))),
            "max_abs_midspan_curvature_per_m": mids,
            "max_loop_residual_m": float(np.max(response.loop_residual)),
            "nfev": response.nfev, "solver_message": response.message,
            "backend": run.backend, "integrator": run.integrator}
