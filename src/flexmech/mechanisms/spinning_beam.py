"""A hub-driven clamped-free beam with prescribed hub angle: the spin-up benchmark (issue 4).

The beam is the four-bar crank's link model, :class:`~flexmech.mechanisms.links.LinkModel`
(clamped-free spline, Table 4.1 terms), with its proximal joint ``p`` fixed at the origin and the
hub angle ``theta(t)`` prescribed. Only the elastic rows of the link equations (4.43) are free:

    M_qq(q) q_ddot = -M_q,theta(q) theta_ddot - h_q(q, q_dot, theta_dot) - Omega q - Lambda q_dot,

and the theta-row gives the torque the hub exerts on the beam,
``tau = M_theta,theta theta_ddot + M_theta,q q_ddot + h_theta`` (plus ``I_h theta_ddot`` for a hub
inertia). With ``stiffening=True`` the link keeps the axial shortening ``s = 1/2 q^T S(x) q``;
its terms ``theta_dot^2 int m x S(x) q`` in ``h_q`` are the centrifugal (geometric) stiffening.
With ``stiffening=False`` the same link without shortening is the "conventional" linear model
``Gamma q_ddot + (Omega - theta_dot^2 Gamma) q = -gamma theta_ddot``, whose effective stiffness
is lost once ``theta_dot`` exceeds the first clamped-free bending frequency
``3.516 sqrt(EI / (m L^4))`` (3.80 rad/s for the benchmark).

Benchmark: Kane, Ryan and Banerjee, "Dynamics of a cantilever beam attached to a moving base",
J. Guidance, Control, and Dynamics 10(2), 1987, 139-151: ``L = 10 m``, ``EI = 1.4e4 N m^2``,
``m = 1.2 kg/m``, the spin-up profile of :class:`SpinUpProfile` with ``T_s = 15 s``.

Tip deflection ``u(L, t) = Phi(L) q`` is measured in the rotating (hub) frame, positive in the
direction of rotation (the link frame's y axis), so a lagging tip is negative.

Symbol table
------------
| Quantity                  | Symbol     | Code name                   | Unit   |
|---------------------------|------------|-----------------------------|--------|
| hub angle, rate, accel.   | theta      | ``hub_angle`` ...           | rad    |
| final spin rate           | Omega_s    | ``final_speed``             | rad/s  |
| spin-up time              | T_s        | ``spin_up_time``            | s      |
| nodal curvatures          | q          | ``curvatures``              | 1/m    |
| tip deflection            | u(L, t)    | ``tip_deflection``          | m      |
| hub torque on the beam    | tau        | ``hub_torque``              | N m    |
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from flexmech.beams import BeamProperties, CubicSplineBeam, node_positions
from flexmech.errors import ConfigError, field_error, is_finite_number, prefixed
from flexmech.mechanisms.links import LinkModel

#: Kane, Ryan and Banerjee (1987): L = 10 m, E = 7e10 Pa, rho = 3000 kg/m^3, A = 4e-4 m^2,
#: I = 2e-7 m^4, hence m = rho A = 1.2 kg/m and EI = 1.4e4 N m^2.
KANE_1987_BEAM = BeamProperties(length=10.0, mass_per_length=3000.0 * 4e-4,
                                flexural_rigidity=7e10 * 2e-7)
KANE_1987_SPIN_UP_TIME = 15.0

#: Integrators accepted by :func:`simulate_spinup` (see its docstring for the default's reason).
METHODS = ("DOP853", "RK45", "Radau", "BDF", "LSODA")


#: Longest spin-up time [s]: the profile's angle ``t^2/2 + (cos(a t) - 1)/a^2`` (``a = 2 pi /
#: T_s``) cancels to an absolute error of ~``eps W T_s / 40`` rad, 6e-12 W at 1e6 s (11.6 days);
#: beyond 1e150 s ``a^2`` underflows to zero.
MAX_SPIN_UP_TIME = 1e6


@dataclass(frozen=True)
class SpinUpProfile:
    """Hub angle of the spin-up manoeuvre (Kane, Ryan and Banerjee 1987, eq. 61).

    ``theta = (Omega_s / T_s) (t^2 / 2 + (T_s / 2 pi)^2 (cos(2 pi t / T_s) - 1))`` for
    ``t < T_s``, then ``Omega_s (t - T_s / 2)``: the rate rises from 0 to ``Omega_s`` with an
    acceleration ``(Omega_s / T_s)(1 - cos(2 pi t / T_s))`` that starts and ends at zero.

    Parameters
    ----------
    final_speed : float
        ``Omega_s`` [rad/s].
    spin_up_time : float
        ``T_s`` [s], > 0.
    """

    final_speed: float
    spin_up_time: float = KANE_1987_SPIN_UP_TIME

    def __post_init__(self) -> None:
        problems = []
        if not is_finite_number(self.final_speed):
            problems.append(field_error("omega_s", "must be a finite number", self.final_speed))
        if not is_finite_number(self.spin_up_time) or self.spin_up_time <= 0:
            problems.append(field_error("spin_up_time", "must be a positive finite number",
                                        self.spin_up_time))
        elif self.spin_up_time > MAX_SPIN_UP_TIME:
            problems.append(field_error("spin_up_time", f"must be at most {MAX_SPIN_UP_TIME:g} s",
                                        self.spin_up_time))
        if problems:
            raise ConfigError(problems)

    def __call__(self, t: float) -> tuple[float, float, float]:
        """``(theta, theta_dot, theta_ddot)`` at time ``t`` [s] (rad, rad/s, rad/s^2)."""
        return spin_up(t, self.final_speed, self.spin_up_time)


def spin_up(t: float, final_speed: float, spin_up_time: float) -> tuple[float, float, float]:
    """The formula of :class:`SpinUpProfile` as a plain function of scalars, so that the compiled
    integrators can compile this very code (``flexmech.mechanisms.fourbar.terms.spin_up_motion``)."""
    W, Ts = final_speed, spin_up_time
    if t >= Ts:
        return W * (t - Ts / 2), W, 0.0
    if t <= 0:
        return 0.0, 0.0, 0.0
    a = 2 * math.pi / Ts
    c = W / Ts
    return (c * (t * t / 2 + (math.cos(a * t) - 1) / a**2),
            c * (t - math.sin(a * t) / a),
            c * (1 - math.cos(a * t)))


@dataclass(frozen=True)
class SpinningBeam:
    """Clamped-free spline beam on a hub with prescribed angle (issue 4, item 6).

    Parameters
    ----------
    properties : BeamProperties
        The beam (length, mass per length, EI, damping).
    nodes : int or tuple of float
        Spline supporting points (>= 3).
    stiffening : bool
        ``True``: the crank link with axial shortening (centrifugal stiffening);
        ``False``: the same link without shortening (the linear, unstiffened model).
    hub_inertia : float
        ``I_h`` [kg m^2], enters the hub torque only (the motion is prescribed).
    tip_mass : float
        Point mass [kg] at the free end.
    shortening_profile : {"exact", "nodal"}
        ``s(x)`` exact, or the thesis' piecewise-constant approximation (eq. 4.11).
    """

    properties: BeamProperties = KANE_1987_BEAM
    nodes: int | tuple[float, ...] = 5
    stiffening: bool = True
    hub_inertia: float = 0.0
    tip_mass: float = 0.0
    shortening_profile: str = "exact"
    link: LinkModel = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        problems = []
        if not is_finite_number(self.hub_inertia) or self.hub_inertia < 0:
            problems.append(field_error("hub_inertia", "must be a non-negative finite number",
                                        self.hub_inertia))
        if problems:
            raise ConfigError(problems)
        beam = CubicSplineBeam(self.properties, "clamped-free", self.nodes)
        link = LinkModel(self.properties.length, beam, self.properties.mass_per_length,
                         axial_shortening=bool(self.stiffening), distal_mass=self.tip_mass,
                         shortening_profile=self.shortening_profile)
        object.__setattr__(self, "link", link)

    @property
    def beam(self) -> CubicSplineBeam:
        return self.link.beam

    @property
    def num_elastic(self) -> int:
        return self.link.num_elastic

    @property
    def first_bending_frequency(self) -> float:
        """First clamped-free frequency of the non-rotating discretized beam [rad/s]."""
        return float(self.beam.frequencies()[0])

    def tip_deflection(self, q: np.ndarray) -> np.ndarray:
        """``u(L) = Phi(L) q`` [m], rotating frame; ``q`` of shape (nq,) or (..., nq)."""
        return np.asarray(q) @ self.beam.shape(self.properties.length)

    def _link_state(self, x: np.ndarray, hub: tuple[float, float, float]):
        nq = self.num_elastic
        z = np.empty(3 + nq)
        zdot = np.empty(3 + nq)
        z[:2] = zdot[:2] = 0.0
        z[2], zdot[2] = hub[0], hub[1]
        z[3:], zdot[3:] = x[:nq], x[nq:]
        return z, zdot

    def dynamics(self, t: float, x: np.ndarray, u: tuple[float, float, float],
                 params: object = None) -> np.ndarray:
        """State derivative ``[q_dot, q_ddot]`` for the prescribed hub motion ``u``.

        Parameters
        ----------
        t : float
            Time [s] (unused: the model is autonomous given ``u``).
        x : (2 nq,) array
            ``[q, q_dot]`` [1/m, 1/(m s)].
        u : tuple of float
            ``(theta, theta_dot, theta_ddot)`` of the hub [rad, rad/s, rad/s^2].
        params : None
            Unused, kept for the ``(t, x, u, params)`` convention.
        """
        return np.concatenate([x[self.num_elastic:], self._solve(x, u)[0]])

    def hub_torque(self, t: float, x: np.ndarray, u: tuple[float, float, float]) -> float:
        """Torque [N m] the hub applies to drive the prescribed motion (theta row of eq. 4.43)."""
        return self._solve(x, u)[1]

    def _solve(self, x: np.ndarray, u: tuple[float, float, float]) -> tuple[np.ndarray, float]:
        z, zdot = self._link_state(x, u)
        M, h = self.link.inertia_terms(z, zdot)
        f = self.link.elastic_forces(z, zdot)
        qddot = np.linalg.solve(M[3:, 3:], -M[3:, 2] * u[2] - h[3:] - f[3:])
        torque = M[2, 2] * u[2] + M[2, 3:] @ qddot + h[2] + self.hub_inertia * u[2]
        return qddot, float(torque)


@dataclass(frozen=True)
class SpinUpResult:
    """Time histories of a spin-up simulation.

    Attributes
    ----------
    time : (nt,) array [s]
    hub_angle, hub_rate : (nt,) arrays [rad], [rad/s]
    curvatures, curvature_rates : (nt, nq) arrays [1/m], [1/(m s)]
    tip_deflection : (nt,) array [m], rotating frame, positive in the direction of rotation
    hub_torque : (nt,) array [N m]
    status : int
        0 finished, 1 stopped by the divergence event, -1 integrator failure.
    message : str
    nfev, njev, nlu : int
        Integrator counters (scipy).
    """

    time: np.ndarray
    hub_angle: np.ndarray
    hub_rate: np.ndarray
    curvatures: np.ndarray
    curvature_rates: np.ndarray
    tip_deflection: np.ndarray
    hub_torque: np.ndarray
    status: int
    message: str
    nfev: int
    njev: int
    nlu: int
    method: str
    rtol: float
    atol: float
    nodes: int
    stiffening: bool
    final_speed: float
    spin_up_time: float

    @property
    def diverged(self) -> bool:
        return self.status == 1

    @property
    def min_tip_deflection(self) -> float:
        return float(np.min(self.tip_deflection))

    @property
    def time_of_min(self) -> float:
        return float(self.time[int(np.argmin(self.tip_deflection))])

    @property
    def final_tip_deflection(self) -> float:
        return float(self.tip_deflection[-1])

    def summary(self) -> dict:
        """JSON-ready summary: extrema, final value, divergence and solver counters."""
        return {
            "omega_s_rad_per_s": self.final_speed,
            "spin_up_time_s": self.spin_up_time,
            "stiffening": self.stiffening,
            "nodes": self.nodes,
            "min_tip_deflection_m": self.min_tip_deflection,
            "time_of_min_s": self.time_of_min,
            "max_abs_tip_deflection_m": float(np.max(np.abs(self.tip_deflection))),
            "final_tip_deflection_m": self.final_tip_deflection,
            "final_time_s": float(self.time[-1]),
            "diverged": self.diverged,
            "status": self.status,
            "message": self.message,
            "method": self.method,
            "rtol": self.rtol,
            "atol": self.atol,
            "nfev": self.nfev,
        }


def simulate_spinup(model: SpinningBeam, profile: SpinUpProfile, duration: float, *,
                    num_output: int | None = None, method: str = "DOP853",
                    rtol: float = 1e-8, atol: float = 1e-10,
                    divergence_limit: float | None = None) -> SpinUpResult:
    """Integrate the beam from rest, undeformed, under the prescribed hub angle.

    Parameters
    ----------
    model : SpinningBeam
    profile : SpinUpProfile
    duration : float
        End time [s], > 0.
    num_output : int, optional
        Number of equally spaced output times (dense output); default 100 per second + 1.
    method : str
        A scipy ``solve_ivp`` method. ``"DOP853"`` (explicit, 8th order) is the default: at the
        node counts that resolve the benchmark (5-9 nodes, highest spline frequency 133-621
        rad/s) the problem is only mildly stiff, and DOP853 at ``rtol=1e-8`` took as few
        right-hand-side evaluations as Radau with finite-difference Jacobians (5 nodes,
        30 s: 20.7k vs 21.8k) and less time at 9 nodes (5.7 s vs 7.7 s), while agreeing
        with it to 1e-10 m in the tip deflection. Radau or BDF are the choice for dense
        meshes (>= 17 nodes), where the highest frequency makes explicit steps tiny.
    rtol, atol : float
        Tolerances; ``atol`` applies to curvatures [1/m] and their rates. The benchmark's
        curvatures are ~1e-2 1/m, so 1e-10 is 1e-8 relative.
    divergence_limit : float, optional
        Stop when ``|tip deflection|`` exceeds this [m]; default 1000 beam lengths (the linear
        model grows exponentially past the first bending frequency and would overflow).

    Returns
    -------
    SpinUpResult
    """
    problems = []
    if not is_finite_number(duration) or duration <= 0:
        problems.append(field_error("duration", "must be a positive finite number", duration))
    if method not in METHODS:
        problems.append(field_error("method", f"must be one of {METHODS}", method))
    if num_output is not None and (not isinstance(num_output, int) or num_output < 2):
        problems.append(field_error("num_output", "must be an integer >= 2", num_output))
    for name, tol in (("rtol", rtol), ("atol", atol)):
        if not is_finite_number(tol) or tol <= 0:
            problems.append(field_error(name, "must be a positive finite number", tol))
    if problems:
        raise ConfigError(problems)
    limit = 1000.0 * model.properties.length if divergence_limit is None else divergence_limit
    nq = model.num_elastic
    tip = model.beam.shape(model.properties.length)

    from scipy.integrate import solve_ivp  # lazy: the CLI imports this module to register

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        return model.dynamics(t, x, profile(t))

    def diverging(t: float, x: np.ndarray) -> float:
        return limit - abs(float(tip @ x[:nq]))

    diverging.terminal = True
    # Break the integration at the end of the spin-up, where theta_ddot has a kink.
    segments = [0.0, min(profile.spin_up_time, duration), duration]
    segments = sorted(set(segments))
    state = np.zeros(2 * nq)
    pieces, counters = [], np.zeros(3, dtype=int)
    status, message = 0, "finished"
    for t0, t1 in zip(segments[:-1], segments[1:], strict=True):
        sol = solve_ivp(rhs, (t0, t1), state, method=method, rtol=rtol, atol=atol,
                        dense_output=True, events=diverging)
        counters += (sol.nfev, sol.njev, sol.nlu)
        pieces.append(sol)
        state = sol.y[:, -1]
        if sol.status == -1:
            status, message = -1, f"integrator failed at t = {sol.t[-1]:.6g} s: {sol.message}"
            break
        if sol.status == 1:
            status = 1
            message = (f"tip deflection exceeded {limit:g} m at t = {sol.t[-1]:.6g} s "
                       "(diverged)")
            break
    t_end = float(pieces[-1].t[-1])
    count = num_output if num_output is not None else int(round(100 * duration)) + 1
    times = np.linspace(0.0, duration, count)
    times = times[times <= t_end]
    if times.size == 0 or times[-1] < t_end:
        times = np.append(times, t_end)
    states = np.empty((times.size, 2 * nq))
    for i, t in enumerate(times):
        piece = next(p for p in pieces if t <= p.t[-1])
        states[i] = piece.sol(t)
    hub = np.array([profile(t) for t in times])
    torque = np.array([model.hub_torque(t, x, tuple(h)) for t, x, h in zip(times, states, hub,
                                                                          strict=True)])
    return SpinUpResult(
        time=times, hub_angle=hub[:, 0], hub_rate=hub[:, 1], curvatures=states[:, :nq],
        curvature_rates=states[:, nq:], tip_deflection=states[:, :nq] @ tip, hub_torque=torque,
        status=status, message=message, nfev=int(counters[0]), njev=int(counters[1]),
        nlu=int(counters[2]), method=method, rtol=float(rtol), atol=float(atol),
        nodes=model.beam.num_nodes, stiffening=bool(model.stiffening),
        final_speed=float(profile.final_speed), spin_up_time=float(profile.spin_up_time))


@dataclass(frozen=True)
class SpinUpCase:
    """A complete spin-up run: model, manoeuvre and integrator settings (from a config)."""

    model: SpinningBeam
    profile: SpinUpProfile
    duration: float
    method: str = "DOP853"
    rtol: float = 1e-8
    atol: float = 1e-10
    samples_per_second: int = 100

    def run(self) -> SpinUpResult:
        count = int(round(self.samples_per_second * self.duration)) + 1
        return simulate_spinup(self.model, self.profile, self.duration, num_output=count,
                               method=self.method, rtol=self.rtol, atol=self.atol)


def from_config(config: dict) -> SpinUpCase:
    """Build a :class:`SpinUpCase` from a validated ``spinning-beam`` config.

    See ``presets/kane1987-spinup.toml`` for the fields. Every problem is reported in one
    ConfigError, each naming its config field.
    """
    problems: list[str] = []
    b = config["beam"]
    try:
        props = BeamProperties(b["length"], b["mass_per_length"], b["flexural_rigidity"],
                               b["damping"])
    except ConfigError as exc:
        problems += prefixed(exc.problems, "beam")
        props = None
    if not is_finite_number(b["tip_mass"]) or b["tip_mass"] < 0:
        problems.append(field_error("beam.tip_mass", "must be a non-negative finite number",
                                    b["tip_mass"]))
    hub_inertia = config["hub"]["inertia"]
    if not is_finite_number(hub_inertia) or hub_inertia < 0:
        problems.append(field_error("hub.inertia", "must be a non-negative finite number",
                                    hub_inertia))
    disc = config["discretization"]
    nodes = disc["nodes"]
    try:                         # the rule lives with the splines; applied here to report it
        node_positions(props.length if props else 1.0, nodes)     # with the other problems
    except ConfigError as exc:
        problems += prefixed(exc.problems, "discretization")
    man = config["manoeuvre"]
    try:
        profile = SpinUpProfile(man["omega_s"], man["spin_up_time"])
    except ConfigError as exc:
        problems += prefixed(exc.problems, "manoeuvre")
        profile = None
    if not is_finite_number(man["duration"]) or man["duration"] <= 0:
        problems.append(field_error("manoeuvre.duration", "must be a positive finite number",
                                    man["duration"]))
    integ = config["integrator"]
    if integ["method"] not in METHODS:
        problems.append(field_error("integrator.method", f"must be one of {METHODS}",
                                    integ["method"]))
    for name in ("rtol", "atol"):
        if not is_finite_number(integ[name]) or integ[name] <= 0:
            problems.append(field_error(f"integrator.{name}", "must be a positive finite number",
                                        integ[name]))
    if integ["samples_per_second"] < 1:
        problems.append(field_error("integrator.samples_per_second", "must be an integer >= 1",
                                    integ["samples_per_second"]))
    if not problems:
        from flexmech.limits import MAX_SIMULATED_NODES, count_problem, samples_problems

        count = len(nodes) if isinstance(nodes, list) else nodes
        problems += count_problem("discretization.nodes", nodes, count, MAX_SIMULATED_NODES,
                                  "nodes for a simulated beam", "use fewer nodes")
        problems += samples_problems("manoeuvre.duration", man["duration"],
                                     1.0 / integ["samples_per_second"], 2 * count,
                                     "shorten the run or lower integrator.samples_per_second")
    model = None
    if props is not None and not problems:
        try:
            model = SpinningBeam(props, tuple(nodes) if isinstance(nodes, list) else nodes,
                                 disc["stiffening"], hub_inertia, b["tip_mass"])
        except ConfigError as exc:
            problems += prefixed(exc.problems, "discretization")
    if problems or model is None or profile is None:
        raise ConfigError(problems)
    return SpinUpCase(model, profile, float(man["duration"]), integ["method"],
                      float(integ["rtol"]), float(integ["atol"]),
                      int(integ["samples_per_second"]))


