"""A controller object any plant can drive: ``reset()``, then ``step(t, y) -> u`` once a sample.

flexmech's controllers are functional: ``reset(x0) -> state`` and ``step(t, y, state) ->
(u, state, estimate)`` (the protocol of :mod:`flexmech.simulation.sampled_data`), implemented by
:class:`~flexmech.control.noc_lqg.NocLqgController`, its compiled step
:class:`~flexmech.control.compiled_noc_lqg.CompiledNocLqg` and
:class:`~flexmech.control.pid.CrankPID`. :class:`DigitalController` keeps the state between
calls, so that a rig, a simulator (e.g. :mod:`flexmech.plants.exudyn_ancf`) or a user's loop only
has to read its sensors and apply one torque per sample.

The measurement vector ``y`` (one entry per channel, in the order the controller was designed
with; :attr:`DigitalController.channel_names` and :attr:`~DigitalController.channel_units` name
them):

=====================  ========  ==============================================================
channel                unit      reading
=====================  ========  ==============================================================
``crank_angle``        rad       actuated-joint encoder (crank or hub), quantized:
(or ``hub_angle``)               ``(2 pi / counts) floor(theta / (2 pi / counts))``; first
``crank_rate``         rad/s     optional tachometer (absent: the controller differences the
(or ``hub_rate``)                encoder itself)
``<link>_curvature@k`` 1/m       strain-gauge curvature of a flexible link at node ``k`` of the
                                 design model (its abscissa ``x_k``), with noise, offset and gain
                                 error, in the order of the design's ``C`` rows
=====================  ========  ==============================================================

Every sample: ``u = step(t, y)`` with ``t = k T`` [s]; ``u`` is the torque [N m] to hold over
``[t, t + T)``, already saturated at ``input_limit``, and the controller's internal predictor is
told the same saturated value (the NOC-LQG clips at its own ``input_limit``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from flexmech.errors import ConfigError, SimulationError, field_error, is_finite_number

#: Units a channel may have: angles, rates, curvatures.
UNITS = ("rad", "rad/s", "1/m")


def channel_unit(name: str) -> str:
    """The unit of a channel by flexmech's naming: ``*_angle`` rad, ``*_rate`` rad/s,
    ``*curvature*`` 1/m.

    Raises
    ------
    ConfigError
        For a name that follows none of these.
    """
    if name.endswith("_angle"):
        return "rad"
    if name.endswith("_rate"):
        return "rad/s"
    if "curvature" in name:
        return "1/m"
    raise ConfigError(field_error("channel_names", "must end in _angle or _rate or contain "
                                  "curvature (the unit follows the name)", name,
                                  "pass channel_units explicitly"))


class DigitalController:
    """A stateful wrapper of a functional controller: ``reset()``, then ``step(t, y) -> u``.

    Parameters
    ----------
    controller : object
        ``reset(x0) -> state``, ``step(t, y, state) -> (u, state, estimate)``, ``u`` of size 1
        (a single torque).
    channel_names : sequence of str
        Names of the entries of ``y``, in order (module table).
    channel_units : sequence of str or None
        Their units, each one of :data:`UNITS`; None: from the names (:func:`channel_unit`).
    input_limit : float
        Saturation [N m] of the returned torque, > 0 (``inf``: none).
    x0 : (n,) array or None
        Passed to ``controller.reset`` (the functional controllers here use their own initial
        estimate and ignore it); None: an empty array.

    Attributes
    ----------
    estimate : (n_e,) array or None
        What the last ``step`` reported: the NOC-LQG's a-priori state estimate ``xhat_k``
        (``[phi, v]``), the PID's ``[angle, measured rate, filtered rate]``; None before the
        first step.
    unsaturated : float
        The last torque before saturation [N m].
    saturated : bool
        Whether the last torque was clipped.
    """

    def __init__(self, controller: Any, channel_names: Sequence[str], *,
                 channel_units: Sequence[str] | None = None, input_limit: float = math.inf,
                 x0: np.ndarray | None = None) -> None:
        names = tuple(str(name) for name in channel_names)
        problems = []
        if not names:
            problems.append(field_error("channel_names", "must name at least one channel",
                                        list(names)))
        if len(set(names)) != len(names):
            problems.append(field_error("channel_names", "must be distinct", list(names)))
        units = tuple(channel_units) if channel_units is not None else None
        if units is None:
            try:
                units = tuple(channel_unit(name) for name in names)
            except ConfigError as exc:
                problems += exc.problems
        elif len(units) != len(names) or any(unit not in UNITS for unit in units):
            problems.append(field_error("channel_units", f"must give one of {UNITS} for each "
                                        f"of the {len(names)} channels", list(units)))
        if not (isinstance(input_limit, (int, float)) and not isinstance(input_limit, bool)
                and input_limit > 0 and not math.isnan(input_limit)):
            problems.append(field_error("input_limit", "must be a positive torque [N m] or inf",
                                        input_limit))
        for method in ("reset", "step"):
            if not callable(getattr(controller, method, None)):
                problems.append(field_error("controller", f"must have a {method}() method "
                                            "(the functional controller protocol)",
                                            type(controller).__name__))
        if problems:
            raise ConfigError(problems)
        self.controller = controller
        self.channel_names: tuple[str, ...] = names
        self.channel_units: tuple[str, ...] = units  # type: ignore[assignment]
        self.input_limit = float(input_limit)
        self._x0 = np.zeros(0) if x0 is None else np.asarray(x0, dtype=float).copy()
        self.reset()

    @property
    def num_channels(self) -> int:
        return len(self.channel_names)

    def reset(self) -> None:
        """Return to the initial controller state (before the first sample)."""
        self._state = self.controller.reset(self._x0.copy())
        self.estimate: np.ndarray | None = None
        self.unsaturated = 0.0
        self.saturated = False

    def step(self, t: float, y: np.ndarray) -> float:
        """One sample: the torque [N m] to hold over ``[t, t + T)``, saturated.

        Raises
        ------
        ConfigError
            If ``y`` does not hold one finite number per channel.
        SimulationError
            If the controller returns a non-finite torque.
        """
        y = np.asarray(y, dtype=float)
        if y.shape != (self.num_channels,) or not np.all(np.isfinite(y)):
            raise ConfigError(field_error(
                "y", f"must hold {self.num_channels} finite numbers {self.channel_names}",
                y.tolist() if y.size <= 16 else y.shape))
        u, self._state, estimate = self.controller.step(float(t), y, self._state)
        u = np.ravel(np.asarray(u, dtype=float))
        if u.size != 1:
            raise ConfigError(field_error("controller", "must return one torque per sample",
                                          u.shape))
        value = float(u[0])
        if not is_finite_number(value):
            raise SimulationError(f"the controller returned a non-finite torque at t = "
                                  f"{float(t):.4f} s")
        self.estimate = np.asarray(estimate, dtype=float).copy()
        self.unsaturated = value
        held = min(max(value, -self.input_limit), self.input_limit)
        self.saturated = held != value
        return held


def noc_lqg_controller(controller: Any, channel_names: Sequence[str], *,
                       compiled: bool = True) -> DigitalController:
    """:class:`DigitalController` of a designed NOC-LQG
    (:func:`flexmech.control.noc_lqg.design_noc_lqg`), saturated at the design's
    ``input_limit``; ``compiled``: its compiled step
    (:func:`flexmech.control.compiled_noc_lqg.compile_controller`, built on the controller's
    own model kernels, which nothing else uses at the same time).

    Raises
    ------
    ConfigError
        If the channel count is not the design's number of ``C`` rows.
    """
    if len(channel_names) != controller.C.shape[0]:
        raise ConfigError(field_error("channel_names", f"must name the {controller.C.shape[0]} "
                                      "channels of the design's C", list(channel_names)))
    step = controller
    if compiled:
        from flexmech.control.compiled_noc_lqg import compile_controller

        step = compile_controller(controller)
    return DigitalController(step, channel_names, input_limit=controller.input_limit)
