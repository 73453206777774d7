"""Closed-loop runs of the flexible four-bar (Secs. 7.2-7.5): plant, sensors, controller.

:func:`run_fourbar_loop` builds the sampled-data loop of Sec. 7.2 around the nonlinear coupled
equations (eq. 4.67) of :class:`~flexmech.mechanisms.fourbar.dynamics.FourBarModel`:

* sensors (Sec. 7.3): the crank encoder (``counts_per_revolution``, quantized), the crank rate
  from a tachometer (noisy) or from the backward difference of the encoder (computed inside
  the controller, as on the DSP), and strain gauges at chosen nodes of the flexible links
  reading the nodal curvature with noise, offset and gain error (default: the midspans of
  coupler and rocker, as in the experiment);
* the actuator: a held crank torque, saturated at ``torque_limit``;
* the controller: the NOC-LQG of :mod:`flexmech.control.noc_lqg` or the PID of
  :mod:`flexmech.control.pid`, both designed on the *design model*;
* the plant: the design model itself, another flexmech model (the ``[plant]`` truth model,
  :func:`~flexmech.experiments.fourbar_config.plant_from_config`) or a
  :class:`~flexmech.plants.Plant` such as Exudyn's ANCF four-bar, driven through
  :class:`~flexmech.control.interface.DigitalController`.

Before the run the sampling rate is compared with the highest resonance of the design model
(its linearization at 12 crank angles): a rate slower than twice it is flagged with a
:class:`~flexmech.control.digital.SamplingWarning` and in the result. A run that diverges or
loses tracking raises :class:`~flexmech.errors.SimulationError` naming the time and the
quantity (a curvature beyond ``divergence_curvature``, a non-finite state, a loop that cannot
close, sustained saturation or speed error, :func:`tracking_failure`); nothing is returned
then, so nothing half-done can be written.
"""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from flexmech._environment import kernels_cached
from flexmech._progress import report
from flexmech.control.digital import SamplingWarning
from flexmech.control.fourbar_sampling import SamplingCheck, check_loop_sampling
from flexmech.control.noc_lqg import NocLqgController, NocLqgOptions, design_noc_lqg
from flexmech.control.pid import RATE_SOURCES, PIDOptions, crank_pid, pid_details
from flexmech.errors import ConfigError, ModelError, SimulationError, field_error
from flexmech.experiments import CONTROLLERS
from flexmech.io.cache import cached_design
from flexmech.mechanisms.fourbar.dynamics import FourBarModel
from flexmech.mechanisms.fourbar.geometry import LINK_NAMES
from flexmech.simulation import BACKENDS
from flexmech.simulation.sampled_data import (
    OPERATOR_POINTS,
    SampledDataResult,
    integrator_problems,
    run_sampled_loop,
    scipy_advance,
)
from flexmech.simulation.sensors import encoder_resolution, linear_sensor
from flexmech.simulation.trajectories import CrankSpeedReference

if TYPE_CHECKING:
    from collections.abc import Callable

    from flexmech.mechanisms.fourbar.compiled import CompiledFourBar


#: [rad] The largest initial crank angle: beyond ~1e4 rad a double holds the angle to worse
#: than 1e-12 rad, the encoder's quantization no longer means what it says.
MAX_ANGLE = 1e4

#: Largest crank speed of a run [rad/s] (1600 turns a second; the experiment's is 2.4166):
#: beyond it the reference angle of a long run leaves the float64 resolution of an angle.
MAX_CRANK_SPEED = 1e4

#: Start [s] of the window of the ``*_estimation_error_ratio`` metrics ("after 1 s").
ESTIMATION_WINDOW_START_S = 1.0

#: A loop has lost tracking when, after the settling time, the speed error exceeds this multiple
#: of the set speed (the crank stops or runs at twice the speed) ...
TRACKING_LIMIT = 1.0
#: ... or the torque is saturated, at more than this fraction of the samples.
SATURATION_LIMIT = 0.05


@dataclass(frozen=True)
class Gauge:
    """A strain gauge reading the curvature [1/m] at node ``node`` (0-based, ends included)
    of a flexible link."""

    link: str
    node: int
    noise_std: float = 2e-4
    offset: float = 0.0
    gain_error: float = 0.0

    @property
    def name(self) -> str:
        return f"{self.link}_curvature@{self.node}"


@dataclass(frozen=True)
class SensorSet:
    """The sensors of the experiment (Sec. 7.3).

    Parameters
    ----------
    encoder_counts : int
        Counts per revolution of the crank encoder (quantum ``2 pi / counts``).
    crank_rate : {"finite-difference", "tachometer"}
        Source of the crank rate: the encoder's backward difference (the thesis' PID) or a
        tachometer channel with white noise ``tachometer_noise`` [rad/s].
    gauges : tuple of Gauge
        ``None`` in :func:`run_fourbar_loop` means the midspans of coupler and rocker.
    """

    encoder_counts: int = 4096
    crank_rate: str = "finite-difference"
    tachometer_noise: float = 0.01
    gauges: tuple[Gauge, ...] | None = None


def midspan_node(model: FourBarModel, link: str) -> int:
    """Index of the node nearest to the midspan of a flexible link."""
    beam = model.fourbar.beams[LINK_NAMES.index(link)]
    if beam is None:
        raise ConfigError(field_error("sensors.gauge_links", "must name flexible links", link))
    return int(np.argmin(np.abs(beam.x - beam.properties.length / 2)))


def default_gauges(model: FourBarModel, noise_std: float = 2e-4) -> tuple[Gauge, ...]:
    return tuple(Gauge(link, midspan_node(model, link), noise_std)
                 for link in ("coupler", "rocker"))


def curvature_row(model: FourBarModel, link: str, node: int) -> np.ndarray:
    """The row ``c`` with ``c @ x`` the curvature [1/m] at a node of a link (x = [phi, v])."""
    if link not in LINK_NAMES:
        raise ConfigError(field_error("sensors.gauge_links", f"must be one of {LINK_NAMES}",
                                      link))
    i = LINK_NAMES.index(link)
    beam = model.fourbar.beams[i]
    if beam is None:
        raise ConfigError(field_error("sensors.gauge_links", "must name a flexible link", link,
                                      f"{link} is rigid in this config"))
    if not (isinstance(node, (int, np.integer)) and 0 <= node < beam.x.size):
        raise ConfigError(field_error("sensors.gauge_nodes",
                                      f"must be a node index in [0, {beam.x.size - 1}] for the "
                                      f"{link}", node))
    row = np.zeros(2 * model.num_dof)
    row[model.layout.elastic_in_phi(i)] = beam.nodal_curvature[node]
    return row


def curvature_row_at(model: FourBarModel, link: str, x: float) -> np.ndarray:
    """The row ``c`` with ``c @ x`` the curvature [1/m] at abscissa ``x`` [m] of a link.

    The gauge of a design-model node read on a plant with other nodes: the spline's curvature
    is linear between nodes (Sec. 2.4), so at a node of the plant this is the node's coordinate
    and :func:`curvature_row` at the same place.
    """
    i = LINK_NAMES.index(link)
    beam = model.fourbar.beams[i]
    if beam is None:
        raise ConfigError(field_error("sensors.gauge_links", "must name a link that is flexible "
                                      "in the plant too", link, f"set plant.{link}.flexible = true"))
    row = np.zeros(2 * model.num_dof)
    row[model.layout.elastic_in_phi(i)] = beam.shape(float(x), 2)
    return row


def design_view(design: FourBarModel, plant: FourBarModel) -> np.ndarray:
    """``P`` (r_d, r_p): the design model's coordinates read on the plant's ``phi``.

    Row 0 is the crank angle; the others are the plant's curvatures at the abscissae of the
    design model's curvature coordinates. For ``plant = design`` it is the identity, so that
    estimation errors ``xhat - P x`` compare like with like on any plant.
    """
    rows = [np.eye(1, plant.num_dof)[0]]
    for link, beam in zip(LINK_NAMES, design.fourbar.beams, strict=True):
        if beam is not None:
            rows += [curvature_row_at(plant, link, beam.x[k])[:plant.num_dof]
                     for k in beam.coordinate_nodes]
    return np.array(rows)


def model_description(model: FourBarModel) -> dict[str, Any]:
    """What a result file records of a four-bar model: per link its discretization and
    parameters, and the kinematic options."""
    fourbar = model.fourbar
    links = {}
    for name, beam in zip(LINK_NAMES, fourbar.beams, strict=True):
        spec = getattr(fourbar, name)
        entry = {"flexible": spec.flexible, "length_m": spec.length,
                 "mass_per_length_kg_m": spec.mass_per_length,
                 "proximal_mass_kg": spec.proximal_mass, "distal_mass_kg": spec.distal_mass}
        if beam is not None:
            entry.update(nodes=int(beam.num_nodes), flexural_rigidity_N_m2=spec.flexural_rigidity,
                         damping_model=spec.damping_model)
            entry.update({"slope-rate": {"damping_N_s": spec.damping},
                          "kelvin-voigt": {"kelvin_voigt_time_s": spec.kelvin_voigt_time},
                          "modal": {"modal_damping_ratio": spec.modal_damping_ratio}
                          }[spec.damping_model])
        links[name] = entry
    return {"kind": "flexmech", "discretization": "spline", "links": links,
            "crank_shortening": fourbar.crank_shortening,
            "chord_shortening": fourbar.chord_shortening, "num_states": 2 * model.num_dof}


@dataclass(frozen=True)
class FourBarLoopResult:
    """A closed-loop run, one row per sample ``time[k] = k T`` (the state before the held
    torque of that sample is applied).

    Attributes
    ----------
    time : (K,) [s]
    states : (K, 2 r) true ``[phi, v]`` (``[theta2, theta2_dot]`` for a plant that is not a
        flexmech model)
    reference : (K, 3) crank ``[angle, rate, acceleration]`` demanded
    measurements : (K, p), channel_names : tuple of str
        Raw sensor readings (units of each channel).
    measured_rate : (K,)
        The measured crank rate [rad/s]: the tachometer channel, or the backward difference of
        the encoder readings (before the PID's optional Butterworth filter).
    estimates : (K, 2 r) or None
        The NOC-LQG's a-priori state estimates (None for the PID).
    torque : (K,)
        Held, saturated crank torque [N m].
    curvatures : dict link -> (K, n_i)
        True nodal curvatures [1/m] of each flexible link (ends included).
    midspan_nodes : dict link -> int
    metrics : dict
        RMS after the settling time and other headline numbers (see :func:`loop_metrics`).
    sampling : SamplingCheck
    controller : str
    design, plant : FourBarModel
        The models the controller was designed on and the one that ran (the same object
        when the plant is the design model; ``plant`` is None for a plant that is not a
        flexmech model, e.g. Exudyn's).
    abscissae : dict link -> (n_i,) [m]
        Where along each link ``curvatures`` are (the plant's nodes or element boundaries).
    """

    time: np.ndarray
    states: np.ndarray
    reference: np.ndarray
    measurements: np.ndarray
    channel_names: tuple[str, ...]
    measured_rate: np.ndarray
    estimates: np.ndarray | None
    torque: np.ndarray
    curvatures: dict[str, np.ndarray]
    midspan_nodes: dict[str, int]
    metrics: dict[str, Any]
    sampling: SamplingCheck
    controller: str
    details: dict[str, Any] = field(default_factory=dict)
    design: FourBarModel | None = None
    plant: FourBarModel | None = None
    abscissae: dict[str, np.ndarray] = field(default_factory=dict)

    def estimated_curvature(self, link: str, node: int) -> np.ndarray:
        """(K,) the NOC-LQG's estimate of the curvature [1/m] where ``curvatures[link][:, node]``
        is (the design model's estimate read at that abscissa)."""
        return self.estimates @ curvature_row_at(self.design, link, self.abscissae[link][node])

    def columns(self) -> tuple[dict[str, np.ndarray], dict[str, str]]:
        """Flat columns (name -> (K,) array) and units for CSV / NetCDF output.

        The elastic coordinates are named after their link and node: ``q_<link>_<k>`` and
        ``q_<link>_<k>_dot`` are the plant's curvature coordinate at node ``k`` of ``link``
        (0-based, ends included, as in ``<link>_curvature_<k>``) and its rate;
        ``design_q_<link>_<k>_est`` / ``..._dot_est`` the NOC-LQG's estimate of the design
        model's coordinate at *its* node ``k``. :meth:`descriptions` says what each column is.
        """
        return self._columns()[:2]

    def descriptions(self) -> dict[str, dict[str, Any]]:
        """Per column of :meth:`columns`: ``long_name`` (what it is, in words) and, for the
        elastic coordinates, ``link``, ``node`` and ``abscissa`` [m] of the node."""
        return self._columns()[2]

    def _columns(self):
        r = self.states.shape[1] // 2
        cols: dict[str, np.ndarray] = {"time": self.time,
                                       "theta2_ref": self.reference[:, 0],
                                       "theta2_dot_ref": self.reference[:, 1],
                                       "theta2": self.states[:, 0],
                                       "theta2_dot": self.states[:, r],
                                       "theta2_dot_measured": self.measured_rate,
                                       "torque": self.torque}
        units = {"time": "s", "theta2_ref": "rad", "theta2_dot_ref": "rad/s", "theta2": "rad",
                 "theta2_dot": "rad/s", "theta2_dot_measured": "rad/s", "torque": "N m"}
        info: dict[str, dict[str, Any]] = {
            "time": {"long_name": "time"},
            "theta2_ref": {"long_name": "demanded crank angle"},
            "theta2_dot_ref": {"long_name": "demanded crank rate"},
            "theta2": {"long_name": "crank angle (plant)"},
            "theta2_dot": {"long_name": "crank rate (plant)"},
            "theta2_dot_measured": {"long_name": "measured crank rate (tachometer, or backward "
                                                 "difference of the encoder readings)"},
            "torque": {"long_name": "held, saturated crank torque"}}
        for j, name in enumerate(self.channel_names):
            cols[f"measured_{name}"] = self.measurements[:, j]
            units[f"measured_{name}"] = "rad" if name == "crank_angle" else \
                "rad/s" if name == "crank_rate" else "1/m"
            link, _, node = name.partition("_curvature@")
            info[f"measured_{name}"] = {"long_name": (
                f"strain-gauge reading: {link} curvature at node {node} of the design model"
                if node else f"sensor reading: {name.replace('_', ' ')}")}
        for i, (link, node, x) in enumerate(_coordinate_nodes(self.plant, r), 1):
            base = f"q_{link}_{node}" if link else f"q{i}"
            where = {"link": link, "node": node, "abscissa": x} if link else {}
            cols[base] = self.states[:, i]
            cols[f"{base}_dot"] = self.states[:, r + i]
            units[base], units[f"{base}_dot"] = "1/m", "1/(m s)"
            info[base] = {"long_name": f"plant {link} curvature coordinate at node {node} "
                                       f"(x = {x:.6g} m)" if link else f"plant coordinate {i}",
                          **where}
            info[f"{base}_dot"] = {"long_name": "rate of " + info[base]["long_name"], **where}
        if self.estimates is not None:
            r = self.estimates.shape[1] // 2      # the design model's, not the plant's
            cols["theta2_est"] = self.estimates[:, 0]
            cols["theta2_dot_est"] = self.estimates[:, r]
            units["theta2_est"], units["theta2_dot_est"] = "rad", "rad/s"
            info["theta2_est"] = {"long_name": "NOC-LQG a-priori estimate of the crank angle"}
            info["theta2_dot_est"] = {"long_name": "NOC-LQG a-priori estimate of the crank rate"}
            for i, (link, node, x) in enumerate(_coordinate_nodes(self.design, r), 1):
                base = f"design_q_{link}_{node}" if link else f"q{i}"
                where = {"link": link, "node": node, "abscissa": x} if link else {}
                cols[f"{base}_est"] = self.estimates[:, i]
                cols[f"{base}_dot_est"] = self.estimates[:, r + i]
                units[f"{base}_est"], units[f"{base}_dot_est"] = "1/m", "1/(m s)"
                text = (f"design-model {link} curvature coordinate at its node {node} "
                        f"(x = {x:.6g} m)" if link else f"design coordinate {i}")
                info[f"{base}_est"] = {"long_name": f"NOC-LQG a-priori estimate of the {text}",
                                       **where}
                info[f"{base}_dot_est"] = {"long_name": "NOC-LQG a-priori estimate of the rate "
                                                        f"of the {text}", **where}
        for link, values in self.curvatures.items():
            for k in range(values.shape[1]):
                cols[f"{link}_curvature_{k}"] = values[:, k]
                units[f"{link}_curvature_{k}"] = "1/m"
                info[f"{link}_curvature_{k}"] = {"long_name": f"plant {link} curvature at "
                                                              f"node {k}"}
        return cols, units, info


def _coordinate_nodes(model: FourBarModel | None, r: int) -> list[tuple[str, int, float]]:
    """``(link, node, abscissa [m])`` of each elastic coordinate ``phi[1:r]`` of ``model`` (the
    spline coordinates are nodal curvatures); ``("", i, nan)`` when ``model`` is None or its
    coordinates do not match ``r`` (a plant that is not a flexmech model)."""
    if model is None or model.num_dof != r:
        return [("", i, math.nan) for i in range(1, r)]
    out = []
    for i, beam in enumerate(model.fourbar.beams):
        if beam is not None:
            out += [(LINK_NAMES[i], int(k), float(beam.x[k])) for k in beam.coordinate_nodes]
    return out


def vibration_metrics(result: FourBarLoopResult, model: FourBarModel | None = None, *,
                      settling_time: float, angles: int = 36) -> dict[str, float]:
    """The midspan curvature split into what the motion imposes and what vibrates.

    ``rms_quasi_static_<link>_mid``: the RMS after ``settling_time`` of the quasi-static
    curvature at the set speed (:meth:`FourBarModel.quasi_static_deflection` of ``model``,
    default the plant, tabulated at ``angles`` crank angles and interpolated periodically at
    the true crank angle), the part no controller that holds the speed can remove;
    ``rms_vibration_<link>_mid``: the RMS of the curvature less that part.
    """
    model = model or result.plant
    speed = float(result.reference[-1, 1])
    grid = np.arange(angles) * 2 * math.pi / angles
    static = _quasi_static_curvatures(model, speed, angles)
    after = result.time >= settling_time
    angle = np.mod(result.states[after, 0], 2 * math.pi)
    out = {}
    for link, node in result.midspan_nodes.items():
        beam = model.fourbar.beams[LINK_NAMES.index(link)]
        where = result.abscissae[link][node]
        mid = np.array([np.interp(where, beam.x, row) for row in static[link]])
        quasi = np.interp(angle, np.append(grid, 2 * math.pi), np.append(mid, mid[0]))
        out[f"rms_quasi_static_{link}_mid"] = _rms(quasi)
        out[f"rms_vibration_{link}_mid"] = _rms(result.curvatures[link][after, node] - quasi)
    return out


@functools.lru_cache(maxsize=64)
def _quasi_static_curvatures(model: FourBarModel, speed: float, angles: int
                             ) -> dict[str, np.ndarray]:
    """Nodal curvatures (angles, n_i) of each flexible link in quasi-static equilibrium at
    ``angles`` equally spaced crank angles (models are frozen, so a study that runs several
    controllers on one plant computes the table once)."""
    grid = np.arange(angles) * 2 * math.pi / angles
    phi = np.array([np.concatenate([[a], model.quasi_static_deflection(a, speed)]) for a in grid])
    flexible = [n for n, b in zip(LINK_NAMES, model.fourbar.beams, strict=True) if b is not None]
    return dict(zip(flexible, model.nodal_curvatures(phi), strict=True))


def _rms(values: np.ndarray) -> float:
    values = np.asarray(values, dtype=float)
    return float(np.sqrt(np.mean(values**2))) if values.size else math.nan


def loop_metrics(time: np.ndarray, speed_error: np.ndarray, midspans: dict[str, np.ndarray],
                 torque: np.ndarray, *, settling_time: float) -> dict[str, Any]:
    """RMS speed error and midspan curvatures after ``settling_time``; peak torque.

    ``speed_settling_time_s`` is the last instant the speed error is outside 10 % of its
    peak (0 if never), informative only: the doublet disturbances of Sec. 7.5.1 recur every turn.
    """
    after = time >= settling_time
    peak = np.max(np.abs(speed_error)) if speed_error.size else 0.0
    outside = np.flatnonzero(np.abs(speed_error) > 0.1 * peak)
    out = {"settling_time_s": float(settling_time),
           "rms_speed_error_rad_s": _rms(speed_error[after]),
           "max_abs_speed_error_after_settling_rad_s":
               float(np.max(np.abs(speed_error[after]))) if after.any() else math.nan,
           "speed_settling_time_s": float(time[outside[-1]]) if outside.size else 0.0,
           "max_abs_torque_Nm": float(np.max(np.abs(torque))) if torque.size else 0.0}
    for link, values in midspans.items():
        out[f"rms_curvature_{link}_mid"] = _rms(values[after])
    return out


def tracking_failure(time: np.ndarray, speed_error: np.ndarray, torque: np.ndarray, *,
                     settling_time: float, set_speed: float, torque_limit: float,
                     tracking_limit: float = TRACKING_LIMIT,
                     saturation_limit: float = SATURATION_LIMIT) -> str | None:
    """Why a run that stayed bounded still failed, or None. After ``settling_time``, a loop has
    lost tracking when at more than ``saturation_limit`` of the samples the speed error is
    beyond ``tracking_limit * |set_speed|`` (the crank stopped, reversed or ran at twice the
    speed), or the torque is saturated (a bang-bang loop is not tracking). Brief excursions,
    such as the overshoot of a step from rest, are reported by the metrics, not failed."""
    after = time >= settling_time
    if not after.any():
        return None
    t, error = time[after], speed_error[after]
    beyond = np.abs(error) > tracking_limit * abs(set_speed)
    if np.mean(beyond) > saturation_limit:
        k = int(np.argmax(beyond))
        return (f"after t = {settling_time:g} s the crank speed error was beyond "
                f"simulation.tracking_limit = {tracking_limit:g} x the set speed {set_speed:g} "
                f"rad/s at {100 * np.mean(beyond):.1f} % of the samples (first at t = {t[k]:.4f} "
                f"s: {error[k]:.3g} rad/s; more than {100 * saturation_limit:g} % is a loop that "
                "has lost tracking)")
    saturated = float(np.mean(np.abs(torque[after]) >= torque_limit * (1 - 1e-12)))
    if saturated > saturation_limit:
        return (f"after t = {settling_time:g} s the torque was saturated at "
                f"{100 * saturated:.1f} % of the samples (limit simulation.torque_limit = "
                f"{torque_limit:g} N m; more than {100 * saturation_limit:g} % is a loop that has "
                "lost tracking)")
    return None


#: solve_ivp's methods (``simulation.method``, ``drive.method``).
SOLVE_IVP_METHODS = ("RK23", "RK45", "DOP853", "Radau", "BDF", "LSODA")


def size_problems(model: FourBarModel, plant: Any, *, sample_time: float, duration: float,
                  integrator: str, substeps: int, operator_points: int) -> list[str]:
    """The closed loop's sizes against :mod:`flexmech.limits`: nodes a link of the design and
    the plant, stored samples and their memory, ETDRK4 steps and operator tables."""
    from flexmech.limits import (
        MAX_RESULT_BYTES,
        MAX_SIMULATED_NODES,
        MAX_STEPS,
        MAX_TABLE_POINTS,
        count_problem,
        samples_problems,
    )

    problems: list[str] = []
    for prefix, mechanism in (("", model), ("plant.", plant)):
        if not isinstance(mechanism, FourBarModel):
            continue
        for link, beam in zip(LINK_NAMES, mechanism.fourbar.beams, strict=True):
            if beam is not None:
                problems += count_problem(f"{prefix}{link}.nodes", beam.num_nodes,
                                          beam.num_nodes, MAX_SIMULATED_NODES,
                                          "nodes for a simulated link", "use fewer nodes")
    if problems:
        return problems
    states = 2 * (plant.num_dof if isinstance(plant, FourBarModel) else model.num_dof)
    problems += samples_problems("simulation.duration", duration, sample_time, states,
                                 "shorten the run or sample more slowly")
    if not problems and integrator == "etdrk4":
        problems += count_problem("simulation.substeps", substeps,
                                  duration / sample_time * substeps, MAX_STEPS,
                                  "ETDRK4 steps in the run", "4 a sample is the default")
        table_bytes = operator_points * 7 * states**2 * 8.0
        problems += count_problem("simulation.operator_points", operator_points,
                                  operator_points, MAX_TABLE_POINTS, "tabulated angles",
                                  "72 (every 5 degrees) is the default") or count_problem(
            "simulation.operator_points", operator_points, table_bytes, MAX_RESULT_BYTES,
            "bytes of operator tables", "use fewer points")
    return problems


def run_fourbar_loop(model: FourBarModel, reference: CrankSpeedReference, *,
                     plant: FourBarModel | None = None, gauge_shift: float = 0.0,
                     controller: str = "noc-lqg", sensors: SensorSet | None = None,
                     sample_time: float = 0.005, duration: float = 5.0,
                     settling_time: float = 1.0, torque_limit: float = 5.0,
                     noc_options: NocLqgOptions | None = None,
                     pid_options: PIDOptions | None = None, seed: int = 0,
                     method: str = "DOP853", rtol: float = 1e-6, atol: float = 1e-9,
                     max_curvature: float = 10.0, backend: str = "compiled",
                     integrator: str = "dopri5", substeps: int = 1,
                     operator_points: int = OPERATOR_POINTS,
                     tracking_limit: float = TRACKING_LIMIT,
                     saturation_limit: float = SATURATION_LIMIT
                     ) -> FourBarLoopResult:
    """Run the four-bar under NOC-LQG or PID in the sampled-data loop of Sec. 7.2.

    Parameters
    ----------
    model : FourBarModel
        The design model: the NOC-LQG is designed on it, the PID tuned on its rigid
        counterpart, the gauges placed at its nodes.
    reference : CrankSpeedReference
        Demanded crank motion.
    plant : FourBarModel, optional
        The simulated plant (default: ``model`` itself, a consistency check only). It may
        have other nodes, parameters, damping and kinematic options; the gauges read its
        curvature at the abscissae of the design model's gauge nodes
        (:func:`curvature_row_at`), and the result holds its states.
    gauge_shift : float
        [m] The plant's gauges sit this far distal of where the design assumes them (a
        misplaced gauge; clipped to the link).
    controller : {"noc-lqg", "pid"}
    sensors : SensorSet
    sample_time, duration, settling_time : float
        [s]. RMS values are taken over ``t >= settling_time``.
    torque_limit : float
        Actuator saturation [N m].
    noc_options : NocLqgOptions
    pid_options : PIDOptions
        Tuning rule, inertia schedule, rate filter and anti-windup of the PID
        (:func:`flexmech.control.pid.crank_pid`).
    seed : int
        Seed of the sensor noise.
    method, rtol, atol
        The plant integrator between samples (:func:`scipy.integrate.solve_ivp`). DOP853 at
        ``rtol = 1e-6`` keeps the curvature error ~1e-7 1/m over a sample (0.1 % of the
        suppressed vibration); ``"LSODA"`` or ``"BDF"`` (Gear's method, Sec. 7.2) for models
        with many nodes.
    max_curvature : float
        [1/m] A curvature beyond this is a divergence (10 1/m is a strain of 1.5 % in the
        3 mm Table 7.1 links, far beyond yield).
    backend : {"compiled", "plain"}
        How the plant is advanced over a sample (default ``"compiled"``, the preset's too).
        ``"plain"``, the NumPy reference: ``solve_ivp(method)`` on
        :meth:`FourBarModel.torque_dynamics`, the divergence checks made at every right-hand-side
        evaluation. ``"compiled"``: the compiled DOPRI5 of
        :func:`flexmech.simulation.compiled_loop.dopri5_advance` on
        :func:`~flexmech.mechanisms.fourbar.compiled.compile_model` at the same ``rtol`` /
        ``atol`` (``method`` is not used), the divergence checks made on the state at the end
        of every sample. With the NOC-LQG the whole loop (sensors, the compiled controller step
        of :mod:`flexmech.control.compiled_noc_lqg`, hold, plant) runs in one compiled call
        (:func:`~flexmech.simulation.compiled_loop.simulate_noc_lqg_compiled`); the PID stays in
        Python. The controller, sensors and noise are the same as with ``"plain"``; the first
        compiled run in a fresh cache compiles the kernels (then cached on disk).
    integrator, substeps, operator_points
        The compiled backend's plant integrator (``"dopri5"`` at ``rtol``/``atol``, or the
        exponential ``"etdrk4"`` with ``substeps`` fixed steps a sample and its operators
        tabulated at ``operator_points`` crank angles; see
        :mod:`flexmech.integrators.etdrk4`). ``"etdrk4"`` needs ``backend="compiled"``.
    tracking_limit, saturation_limit : float
        A run that has lost tracking fails (:func:`tracking_failure`): after the settling
        time, a speed error beyond ``tracking_limit`` times the set speed, or the torque
        saturated, at more than a fraction ``saturation_limit`` of the samples.

    Raises
    ------
    ConfigError
        Bad option values (every problem at once).
    SimulationError
        The run diverged or lost tracking; the message names the time and the quantity.

    Warns
    -----
    SamplingWarning
        Before the run, if ``1 / sample_time`` is slower than twice the highest resonance.
    """
    sensors = sensors or SensorSet()
    problems = []
    if controller not in CONTROLLERS:
        problems.append(field_error("simulation.controller", f"must be one of {CONTROLLERS}",
                                    controller))
    if sensors.crank_rate not in RATE_SOURCES:
        problems.append(field_error("sensors.crank_rate", f"must be one of {RATE_SOURCES}",
                                    sensors.crank_rate))
    pid_options = pid_options or PIDOptions()
    problems += pid_options.problems()
    for name, value in (("simulation.sample_time", sample_time),
                        ("simulation.duration", duration),
                        ("simulation.torque_limit", torque_limit),
                        ("simulation.divergence_curvature", max_curvature),
                        ("simulation.tracking_limit", tracking_limit),
                        ("simulation.saturation_limit", saturation_limit)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            problems.append(field_error(name, "must be a positive number", value))
    for name, value in (("simulation.rtol", rtol), ("simulation.atol", atol)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            problems.append(field_error(name, "must be a positive number", value,
                                        "e.g. rtol = 1e-6, atol = 1e-9"))
    if all(isinstance(v, (int, float)) and v > 0 for v in (sample_time, duration)) and \
            sample_time > duration:
        problems.append(field_error("simulation.sample_time", f"must not exceed the duration "
                                    f"{duration:g} s", sample_time))
    start = reference(0.0)[0]
    if not (math.isfinite(start) and abs(start) <= MAX_ANGLE):
        problems.append(field_error("drive.initial_angle", f"must be a finite angle of at most "
                                    f"{MAX_ANGLE:g} rad in magnitude", start,
                                    "angles are periodic: use one in [-pi, pi]"))
    if backend not in BACKENDS:
        problems.append(field_error("simulation.backend", f"must be one of {BACKENDS}", backend))
    problems += integrator_problems(integrator, substeps, operator_points)
    if integrator == "etdrk4" and backend == "plain":
        problems.append(field_error("simulation.integrator", "must be \"dopri5\" with the plain "
                                    "backend (which integrates with solve_ivp's `method`)",
                                    integrator, 'set simulation.backend = "compiled"'))
    if not (isinstance(settling_time, (int, float)) and 0 <= settling_time):
        problems.append(field_error("simulation.settling_time", "must be >= 0", settling_time))
    elif isinstance(duration, (int, float)) and settling_time >= duration:
        problems.append(field_error("simulation.settling_time",
                                    f"must be shorter than the duration {duration:g} s",
                                    settling_time))
    if not (isinstance(sensors.encoder_counts, int) and sensors.encoder_counts >= 1):
        problems.append(field_error("sensors.encoder_counts", "must be a positive integer",
                                    sensors.encoder_counts))
    if not (isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) and seed >= 0):
        problems.append(field_error("simulation.seed", "must be an integer >= 0", seed,
                                    "e.g. --seed 0"))
    if method not in SOLVE_IVP_METHODS:
        problems.append(field_error("simulation.method", f"must be one of {SOLVE_IVP_METHODS}",
                                    method))
    if not problems:
        problems += size_problems(model, plant, sample_time=sample_time, duration=duration,
                                  integrator=integrator, substeps=substeps,
                                  operator_points=operator_points)
    if problems:
        raise ConfigError(problems)
    sampling = check_loop_sampling(model, sample_time)
    if sampling.too_slow:
        warnings.warn(sampling.message, SamplingWarning, stacklevel=2)
    plant = plant or model
    on_model = isinstance(plant, FourBarModel)      # else a Plant (flexmech.plants), e.g. Exudyn
    r_design = model.num_dof
    r = plant.num_dof if on_model else 1
    n = 2 * r
    gauges = sensors.gauges if sensors.gauges is not None else default_gauges(model)
    resolution = encoder_resolution(sensors.encoder_counts)
    angle_row = np.zeros(n)
    angle_row[0] = 1.0
    rate_row = np.zeros(n)
    rate_row[r] = 1.0
    channels = [linear_sensor("crank_angle", angle_row, resolution=resolution)]
    rows = [np.eye(1, 2 * r_design)[0]]         # the Kalman filter's C, on the design model
    stds = [resolution / math.sqrt(12.0)]     # uniform quantization error
    if sensors.crank_rate == "tachometer":
        channels.append(linear_sensor("crank_rate", rate_row,
                                      noise_std=sensors.tachometer_noise))
        rows.append(np.eye(1, 2 * r_design, r_design)[0])
        stds.append(max(sensors.tachometer_noise, 1e-6))
    where = {}
    for gauge in gauges:
        row = curvature_row(model, gauge.link, gauge.node)
        beam = model.fourbar.beams[LINK_NAMES.index(gauge.link)]
        where[gauge.name] = min(max(beam.x[gauge.node] + gauge_shift, 0.0),
                                beam.properties.length)
        if on_model:
            channels.append(linear_sensor(
                gauge.name, curvature_row_at(plant, gauge.link, where[gauge.name]),
                noise_std=gauge.noise_std, offset=gauge.offset, gain_error=gauge.gain_error))
        rows.append(row)
        # A noiseless gauge still has rounding; keep the filter's V positive definite.
        stds.append(max(gauge.noise_std, 1e-6))
    C = np.array(rows)
    rate_channel = 1 if sensors.crank_rate == "tachometer" else None
    initial_angle = float(reference(0.0)[0])
    details: dict[str, Any] = {}
    report(f"closed loop {controller}: designing the controller")
    if controller == "noc-lqg":
        with warnings.catch_warnings():
            # The loop has just warned about slow sampling itself (check_loop_sampling); the
            # design's own SamplingWarning would say the same once more.
            warnings.simplefilter("ignore", SamplingWarning)
            options = noc_options or NocLqgOptions()
            std = np.array(stds)
            control = cached_design(           # the design loaded when this one was run before
                lambda: design_noc_lqg(model, reference, C, std, sample_time=sample_time,
                                       options=options, input_limit=torque_limit),
                NocLqgController, kept={"model": model, "reference": reference,
                                        "options": options},
                inputs={"C": C, "measurement_std": std, "sample_time": float(sample_time),
                        "input_limit": float(torque_limit)})
        details["schedule_points"] = control.angles.size
        details["estimator"] = control.options.estimator
        details["predictor"] = control.options.predictor
        details["reference_deflection"] = control.options.reference_deflection
    else:
        control = crank_pid(model.fourbar, reference, sample_time, pid_options,
                            rate_source=sensors.crank_rate, rate_channel=rate_channel,
                            angle_channel=0, torque_limit=torque_limit)
        details.update(pid_details(control, pid_options))

    if not on_model:
        return _run_on_plant(plant, model, control, reference, sensors, gauges, where,
                             controller=controller, backend=backend, sample_time=sample_time,
                             duration=duration, settling_time=settling_time,
                             torque_limit=torque_limit, seed=seed, max_curvature=max_curvature,
                             tracking_limit=tracking_limit, saturation_limit=saturation_limit,
                             sampling=sampling, details=details)
    names = coordinate_names(plant)[1:r]

    def check(t: float, x: np.ndarray, u: np.ndarray) -> None:
        bad = np.flatnonzero(~np.isfinite(x))
        if bad.size:
            raise SimulationError(f"at t = {t:.4f} s the state "
                                  f"{_state_name(plant, int(bad[0]))} is not finite")
        q = x[1:r]
        if q.size and np.max(np.abs(q)) > max_curvature:
            j = int(np.argmax(np.abs(q)))
            raise SimulationError(
                f"at t = {t:.4f} s the curvature {names[j]} reached {q[j]:.3g} 1/m, beyond "
                f"simulation.divergence_curvature = {max_curvature:g} 1/m: the loop diverged "
                f"(held torque {float(u[0]):.3g} N m)")

    # The compiled NOC-LQG loop is one compiled call that integrates the plant itself (with
    # ETDRK4 operators of its own: building the Python loop's as well cost 0.27 s of a warm
    # start); every other loop advances the plant a sample at a time from Python.
    compiled_loop = backend == "compiled" and controller == "noc-lqg"
    if backend == "compiled":
        from flexmech.mechanisms.fourbar.compiled import compile_model

        compiled_plant = compile_model(plant)
    if compiled_loop:
        advance = None
    elif backend == "compiled":
        from flexmech.simulation.compiled_loop import dopri5_advance, etdrk4_advance

        compiled = (etdrk4_advance(compiled_plant, sample_time, substeps=substeps,
                                   operator_points=operator_points)
                    if integrator == "etdrk4" else dopri5_advance(compiled_plant, rtol=rtol,
                                                                  atol=atol))

        def advance(t0: float, t1: float, x: np.ndarray, u: np.ndarray
                    ) -> tuple[np.ndarray, int]:
            # The compiled integrator cannot call back into Python: the same checks as the
            # plain plant's, made on the state at the end of each sample.
            x1, nfev = compiled(t0, t1, x, u)
            check(t1, x1, u)
            return x1, nfev
    else:
        def plant_rhs(t: float, x: np.ndarray, u: np.ndarray, params: Any) -> np.ndarray:
            check(t, x, u)
            try:
                return plant.torque_dynamics(t, x, float(u[0]))
            except ModelError as exc:
                raise SimulationError(f"at t = {t:.4f} s the loop cannot close: {exc}") from None

        advance = scipy_advance(plant_rhs, None, method=method, rtol=rtol, atol=atol)

    x0 = np.zeros(n)
    x0[0] = initial_angle
    if compiled_loop:
        report(f"closed loop {controller}: simulating {duration:g} s (compiled"
               + ("; compiling the kernels, first run: 13-35 CPU-s)" if not kernels_cached()
                  else ")"))
        run = _run_compiled_noc_lqg(compiled_plant, control, x0, channels, check,
                                    sample_time=sample_time, duration=duration,
                                    torque_limit=torque_limit, seed=seed, rtol=rtol, atol=atol,
                                    max_curvature=max_curvature, integrator=integrator,
                                    substeps=substeps, operator_points=operator_points)
    else:
        run = run_sampled_loop(advance, x0, control, channels, sample_time=sample_time,
                               duration=duration, input_limit=torque_limit, seed=seed,
                               state_limit=math.inf)
    K = run.inputs.shape[0]
    time = run.time[:K]
    states = run.states[:K]
    ref = np.array([reference(float(t)) for t in time])
    measurements = run.measurements
    if rate_channel is None:
        angles = measurements[:, 0]
        measured_rate = np.diff(np.concatenate([[initial_angle], angles])) / sample_time
    else:
        measured_rate = measurements[:, rate_channel]
    estimates = run.estimates if controller == "noc-lqg" else None
    curvatures = {}
    flexible = [name for name, beam in zip(LINK_NAMES, plant.fourbar.beams, strict=True)
                if beam is not None]
    for name, values in zip(flexible, plant.nodal_curvatures(states[:, :r]), strict=True):
        curvatures[name] = values
    mids = {name: midspan_node(plant, name) for name in flexible}
    speed_error = states[:, r] - ref[:, 1]
    metrics = loop_metrics(time, speed_error,
                           {name: curvatures[name][:, mids[name]] for name in flexible},
                           run.inputs[:, 0], settling_time=settling_time)
    metrics.update(realtime_factor=run.realtime_factor, wall_time_s=run.wall_time_s,
                   rhs_evaluations=run.rhs_evaluations,
                   saturated_fraction=run.saturated_fraction,
                   sample_time_s=float(sample_time), duration_s=float(duration),
                   crank_speed_rad_s=reference.speed, controller=controller, backend=backend,
                   integrator=(integrator if backend == "compiled" else method),
                   substeps=int(substeps) if integrator == "etdrk4" else None,
                   sampling_too_slow=sampling.too_slow,
                   highest_resonance_hz=sampling.highest_resonance_hz,
                   plant=model_description(plant), design=model_description(model),
                   plant_is_design=plant is model)
    if estimates is not None:
        # The estimation metrics use a fixed window ("after 1 s"), not settling_time, so that
        # runs with different settling times report comparable estimate errors. The true
        # state is read as the design model's coordinates (design_view: the identity when the
        # plant is the design model).
        after = time >= ESTIMATION_WINDOW_START_S
        view = design_view(model, plant)
        true_q = states[after, :r] @ view[1:].T
        true_v = states[after, r:] @ view[1:].T
        est_q, est_v = estimates[after, 1:r_design], estimates[after, r_design + 1:]
        metrics["curvature_rate_estimation_error_ratio"] = (
            _rms(est_v - true_v) / max(_rms(true_v), 1e-300) if after.any() else math.nan)
        for name in flexible:
            if model.fourbar.beams[LINK_NAMES.index(name)] is None:
                continue
            where = plant.fourbar.beams[LINK_NAMES.index(name)].x[mids[name]]
            true_rate = states[after, r:] @ curvature_row_at(plant, name, where)[:r]
            est_rate = estimates[after, r_design:] @ \
                curvature_row_at(model, name, where)[:r_design]
            metrics[f"{name}_mid_curvature_rate_estimation_error_ratio"] = (
                _rms(est_rate - true_rate) / max(_rms(true_rate), 1e-300)
                if after.any() else math.nan)
        metrics["curvature_estimation_error_ratio"] = (
            _rms(est_q - true_q) / max(_rms(true_q), 1e-300) if after.any() else math.nan)
    metrics.update(details)
    failure = tracking_failure(time, speed_error, run.inputs[:, 0], settling_time=settling_time,
                               set_speed=reference.speed, torque_limit=torque_limit,
                               tracking_limit=tracking_limit,
                               saturation_limit=saturation_limit)
    if failure:
        raise SimulationError(failure)
    abscissae = {name: plant.fourbar.beams[LINK_NAMES.index(name)].x for name in flexible}
    return FourBarLoopResult(time=time, states=states, reference=ref,
                             measurements=measurements, channel_names=run.sensor_names,
                             measured_rate=measured_rate, estimates=estimates,
                             torque=run.inputs[:, 0], curvatures=curvatures,
                             midspan_nodes=mids, metrics=metrics, sampling=sampling,
                             controller=controller, details=details, design=model, plant=plant,
                             abscissae=abscissae)


def _run_on_plant(plant, model: FourBarModel, control, reference: CrankSpeedReference,
                  sensors: SensorSet, gauges: tuple[Gauge, ...], where: dict[str, float], *,
                  controller: str, backend: str, sample_time: float, duration: float,
                  settling_time: float, torque_limit: float, seed: int, max_curvature: float,
                  tracking_limit: float, saturation_limit: float, sampling: SamplingCheck,
                  details: dict[str, Any]) -> FourBarLoopResult:
    """The loop of :func:`run_fourbar_loop` on a :class:`~flexmech.plants.Plant` that is not a
    flexmech model (the Exudyn ANCF four-bar), through the controller interface any plant can
    drive (:class:`~flexmech.control.interface.DigitalController`). The result holds the crank
    angle and rate as its states and the curvatures at the plant's element boundaries."""
    from flexmech.control.interface import DigitalController, noc_lqg_controller
    from flexmech.simulation.plant_loop import PlantSensor, describe_plant, encoder_sensor, run_with_plant

    channels = [encoder_sensor("crank_angle", sensors.encoder_counts)]
    if sensors.crank_rate == "tachometer":
        channels.append(PlantSensor("crank_rate", "rate", noise_std=sensors.tachometer_noise))
    channels += [PlantSensor(g.name, "curvature", g.link, float(where[g.name]),
                             noise_std=g.noise_std, offset=g.offset, gain_error=g.gain_error)
                 for g in gauges]
    names = [c.name for c in channels]
    digital = (noc_lqg_controller(control, names, compiled=backend == "compiled")
               if controller == "noc-lqg" else
               DigitalController(control, names, input_limit=torque_limit))
    elements = plant.options.elements
    record = {link: np.linspace(0.0, plant.link_length(link), elements + 1)
              for link in plant.links}
    run = run_with_plant(plant, digital, channels, reference, sample_time=sample_time,
                         duration=duration, torque_limit=torque_limit, seed=seed,
                         record_abscissae=record, max_curvature=max_curvature)
    time = run.time
    states = np.column_stack([run.angle, run.rate])
    mids = {link: int(np.argmin(np.abs(x - x[-1] / 2))) for link, x in record.items()}
    speed_error = run.speed_error
    metrics = loop_metrics(time, speed_error,
                           {link: run.curvatures[link][:, mids[link]] for link in record},
                           run.torque, settling_time=settling_time)
    if sensors.crank_rate == "tachometer":
        measured_rate = run.measurements[:, 1]
    else:
        measured_rate = np.diff(np.concatenate([[float(reference(0.0)[0])],
                                                run.measurements[:, 0]])) / sample_time
    description = {"kind": "exudyn-ancf", **describe_plant(plant),
                   "links": model_description(FourBarModel(plant.fourbar))["links"],
                   "bending_damping_N_m2_s": {link: plant.bending_damping(link)
                                              for link in plant.links}}
    for entry in description["links"].values():
        entry.pop("nodes", None)
    metrics.update(realtime_factor=run.realtime_factor, wall_time_s=run.wall_time_s,
                   rhs_evaluations=None, saturated_fraction=run.saturated_fraction,
                   sample_time_s=float(sample_time), duration_s=float(duration),
                   crank_speed_rad_s=reference.speed, controller=controller, backend="exudyn",
                   integrator="generalized-alpha", substeps=None,
                   sampling_too_slow=sampling.too_slow,
                   highest_resonance_hz=sampling.highest_resonance_hz,
                   plant=description, design=model_description(model), plant_is_design=False)
    if run.estimates is not None and controller == "noc-lqg":
        # The design's curvature coordinates against the plant's curvature at their abscissae
        # (element boundaries hold them for 16 elements and 5 or 9 equally spaced nodes).
        after = time >= ESTIMATION_WINDOW_START_S
        est, true = [], []
        for link, beam in zip(LINK_NAMES, model.fourbar.beams, strict=True):
            if beam is None:
                continue
            start = model.layout.elastic_in_phi(LINK_NAMES.index(link)).start
            for j, k in enumerate(beam.coordinate_nodes):
                est.append(run.estimates[after, start + j])
                true.append([np.interp(beam.x[k], record[link], row)
                             for row in run.curvatures[link][after]])
        est, true = np.array(est).T, np.array(true).T
        metrics["curvature_estimation_error_ratio"] = (
            _rms(est - true) / max(_rms(true), 1e-300) if after.any() else math.nan)
    metrics.update(details)
    failure = tracking_failure(time, speed_error, run.torque, settling_time=settling_time,
                               set_speed=reference.speed, torque_limit=torque_limit,
                               tracking_limit=tracking_limit, saturation_limit=saturation_limit)
    if failure:
        raise SimulationError(failure)
    return FourBarLoopResult(time=time, states=states, reference=run.reference,
                             measurements=run.measurements, channel_names=run.channel_names,
                             measured_rate=measured_rate, estimates=run.estimates,
                             torque=run.torque, curvatures=run.curvatures, midspan_nodes=mids,
                             metrics=metrics, sampling=sampling, controller=controller,
                             details=details, design=model, plant=None, abscissae=record)


def _run_compiled_noc_lqg(plant: CompiledFourBar, control: NocLqgController, x0: np.ndarray,
                          channels: list, check: Callable[[float, np.ndarray, np.ndarray], None],
                          *, sample_time: float, duration: float, torque_limit: float,
                          seed: int, rtol: float, atol: float, max_curvature: float,
                          integrator: str, substeps: int, operator_points: int
                          ) -> SampledDataResult:
    """The NOC-LQG loop in one compiled call (:func:`simulate_noc_lqg_compiled`), the same
    divergence messages as the plain loop (``check`` on the state where it stopped)."""
    from flexmech.control.compiled_noc_lqg import compile_controller
    from flexmech.simulation.compiled_loop import STATE_LIMIT, simulate_noc_lqg_compiled

    design = plant if plant.model is control.model else None     # shared when they are one
    try:
        return simulate_noc_lqg_compiled(plant, x0, compile_controller(control, design), channels,
                                         sample_time=sample_time, duration=duration,
                                         input_limit=torque_limit, rtol=rtol, atol=atol,
                                         seed=seed, state_limit=math.inf,
                                         elastic_limit=max_curvature, integrator=integrator,
                                         substeps=substeps, operator_points=operator_points)
    except SimulationError as error:
        if getattr(error, "status", None) == STATE_LIMIT:
            check(error.time, error.state, np.array([error.input]))
        raise


def coordinate_names(model: FourBarModel) -> list[str]:
    """Names of ``phi``: ``theta2`` and ``<link> u''_k`` (1-based node k of the curvature)."""
    names = ["theta2"]
    for link, beam in zip(LINK_NAMES, model.fourbar.beams, strict=True):
        if beam is None:
            continue
        first = 2 if beam.boundary == "pinned-pinned" else 1
        names += [f"{link} u''_{first + j}" for j in range(beam.num_coordinates)]
    return names


def _state_name(model: FourBarModel, index: int) -> str:
    names = coordinate_names(model)
    r = len(names)
    return names[index] if index < r else names[index - r] + " rate"
