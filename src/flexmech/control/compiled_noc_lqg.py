"""The NOC-LQG controller step in compiled code (Fig. 6.1; issue 6, B4).

:func:`noc_lqg_step_kernel` (from Python: :func:`noc_lqg_step`) is one sample of
:meth:`flexmech.control.noc_lqg.NocLqgController.step` as a Numba kernel over the controller's
precomputed arrays and the four-bar kernels of :mod:`flexmech.mechanisms.fourbar.compiled`:

1. the reference state ``x_r``, the rigid-motion decoupled forces ``w_r``
   (:func:`~flexmech.mechanisms.fourbar.compiled.rigid_motion_forces`, eq. 4.46), and from
   the same link terms ``M''`` and the rhs of eq. (4.61) at the reference, solved for the
   reference accelerations of eq. (4.61) (for the linear predictor, and for the nonlinear
   one's fallback to it). These depend on the reference alone, not on the measurements, so
   they come with the reference row (:func:`reference_rows`, :meth:`CompiledNocLqg.references`):
   a loop computes them for all its samples before it starts, and a real-time controller
   would compute them before the sample's measurements arrive;
2. the gain schedule, interpolated linearly in the reference crank angle; the interpolation is
   applied to the products (``(b K_i + a K_j) e = b K_i e + a K_j e``), which is the same
   number and never forms the blended matrices;
3. the NOC filter ``tau = p^T N(xhat)^T w`` (eq. 6.3) with the crank column of ``N`` at the
   estimate (:func:`~flexmech.mechanisms.fourbar.compiled.noc_crank_column`), falling back to
   ``N_r`` when the estimate leaves the closable range;
4. ``u = tau_ff - K (xhat - x_r)`` (eq. 6.22), the clipped torque fed to the predictor;
5. the Euler-form Kalman predictor: ``"nonlinear"`` integrates the coupled equations over the
   sample with classical RK4 (``predictor_substeps`` steps, the compiled ``torque_rhs``) or
   one ETDRK4 step (:func:`flexmech.integrators.etdrk4.etdrk4` with the design-time
   operators of the nearest scheduling angle), or ``"linear"``, the thesis' eq. (6.10) on
   the deviation.

:class:`CompiledNocLqg` wraps it in the controller protocol of the sampled-data loop
(``reset``, ``step``); :func:`flexmech.simulation.compiled_loop.simulate_noc_lqg_compiled`
calls the kernel directly inside the compiled loop. ``tests/control/test_compiled_noc_lqg.py``
compares every output with the plain step.

What a step costs (``bench/run.py``, B4; 5-node links, 200 Hz, 2026-12-13): the nonlinear
predictor with RK4 is ``4 x substeps`` right-hand-side evaluations of the plant model itself (10
substeps here: 40 evaluations, ~65 us in the compiled loop against ~16 ms for the NumPy step),
with ETDRK4 four evaluations and seven ``(n, n)`` products (~8-10 us against ~2.3 ms); the
linear one a handful of ``(n, n)`` matrix-vector products (0.9-1.0 us against ~0.6 ms). Common
to all three: the NOC column at the estimate (~0.5 us). The reference row costs one assembly
at the reference (rigid-motion forces and ``M''`` from the same link terms) and a Cholesky
solve, ~1.4-1.9 us a sample, before the step; with them in the step, the linear step took
2.6 us (interleaved runs: 2.58-2.62 us then, 0.91-0.97 us now).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import types
from numba.extending import overload

from flexmech._kernels import OVERLOAD_OPTIONS, borrowed, c_view, kernel, packed, table_view
from flexmech.control.noc_lqg import NocLqgController
from flexmech.errors import ConfigError, field_error
from flexmech.integrators.dopri5 import rhs_call
from flexmech.integrators.etdrk4 import etdrk4_kernel
from flexmech.integrators.etdrk4 import scratch as exponential_scratch
from flexmech.mechanisms.fourbar.compiled import (
    CompiledFourBar,
    MechanismData,
    cholesky_solve,
    compile_model,
    noc_crank_column_kernel,
    rigid_motion_forces,
)
from flexmech.mechanisms.fourbar.terms import fourbar_torque_rhs

#: Status of a step: 0 ok; 1 the reference motion itself cannot close (the controller cannot
#: be evaluated, the plain step raises there too).
REFERENCE_CANNOT_CLOSE = 1
#: Columns of a reference row after the six of the reference (:func:`reference_rows`): its
#: status, the rigid torque, the decoupled forces ``w_r`` (3 x 3, row-major), the reference
#: accelerations (r); then, from ``ROW_ACCEL + r`` (:func:`row_width`), the elastic reference
#: ``[q_r(t), q_r_dot(t), q_r(t + T), q_r_dot(t + T)]`` (4 n_e; zeros unless
#: ``options.reference_deflection = "quasi-static"``, :meth:`NocLqgController.reference_deflection`).
ROW_STATUS, ROW_TORQUE, ROW_FORCES, ROW_ACCEL = 6, 7, 8, 17


def row_width(r: int) -> int:
    """Columns of a reference row for ``r`` independent coordinates: ``17 + r + 4 (r - 1)``."""
    return ROW_ACCEL + r + 4 * (r - 1)


#: The views of :attr:`ControllerData.memory`, by their row of its layout (``S`` scheduling
#: angles, ``n`` states, ``p`` measurements, ``r = n / 2``): the error dynamics ``A_e (S, n,
#: n)`` at each angle and the drift's input to them ``E_e (S, n, n)``, the torque input ``B (S,
#: n)``, the LQ gains ``K (S, n)`` (eq. 6.22), the Kalman predictor gains ``H (S, n, p)``, the
#: measurement matrix ``C (p, n)``; scratch ``WORK (10, max(n, p, 9))`` (rows: 0 e,
#: 1 innovation, 2 w_r and 4 the rhs of the reference rows, 3 the NOC column, 4 the drift, 5-8
#: the RK4 stages k1..k4, 9 the RK4 stage state) and ``MASS (r, r)``, ``M''`` at the reference.
C_A_E, C_E_E, C_B, C_K, C_H, C_C, C_WORK, C_MASS = range(8)
_v2, _v3 = table_view(2), table_view(3)


class ControllerData(NamedTuple):
    """What the compiled step reads of a :class:`NocLqgController`, by name
    (:func:`compile_controller` builds it); its matrices and scratch are the named views
    ``C_...`` of one array (:func:`~flexmech._kernels.packed`: 0.4 us less a step called from
    Python than an array each)."""

    schedule_points: int         #: ``S``, the angles of the gain schedule
    substeps: int                #: RK4 steps of the nonlinear predictor a sample
    linear: bool                 #: the linear predictor (eq. 6.10) instead of the nonlinear
    deformed_reference: bool     #: the reference carries the quasi-static deflection
    sample_time: float           #: ``T`` [s]
    input_limit: float           #: the torque limit [N m]
    memory: np.ndarray           #: the matrices and scratch, views ``C_...``
    layout: np.ndarray           #: their offsets and shapes (:func:`~flexmech._kernels.packed`)
    #: (S, 7, n, n) the ETDRK4 predictor's operators, or None for RK4 (typed: an RK4
    #: controller never compiles ETDRK4)
    operators: np.ndarray | None
    etd_scratch: np.ndarray      #: ETDRK4's scratch (:func:`flexmech.integrators.etdrk4.scratch`)
    etd_stats: np.ndarray        #: (2,) ETDRK4's counters


@dataclass(frozen=True)
class CompiledNocLqg:
    """A :class:`NocLqgController` with its step compiled; build with :func:`compile_controller`.

    Same protocol and outputs as the plain controller: ``reset(x0) -> xhat`` and
    ``step(t, y, xhat) -> (u, xhat_next, xhat)``.
    """

    controller: NocLqgController
    plant: CompiledFourBar
    data: ControllerData

    @property
    def sample_time(self) -> float:
        return self.controller.sample_time

    def reset(self, x0: np.ndarray) -> np.ndarray:
        return self.controller.reset(x0)

    def references(self, times: np.ndarray, *, terms: bool = True) -> np.ndarray:
        """The reference rows of :func:`noc_lqg_step` for every ``t`` in ``times``: ``(K,
        row_width(r))``, ``[angle, rate, acc]`` at ``t`` and at ``t + T``, then the terms of
        the step that depend on the reference alone (:func:`reference_rows`; zeros with
        ``terms=False``, for compiled code that computes them itself), then the elastic
        reference at ``t`` and ``t + T`` (computed here, in NumPy, either way)."""
        T = self.controller.sample_time
        reference = self.controller.reference
        r = self.plant.num_dof
        ne = r - 1
        out = np.zeros((np.size(times), row_width(r)))
        for k, t in enumerate(np.ravel(times)):
            out[k, :3] = reference(float(t))
            out[k, 3:6] = reference(float(t) + T)
        if self.controller.deflection_coefficients is not None:
            start = ROW_ACCEL + r
            for offset, motion in ((start, out[:, 0:3]), (start + 2 * ne, out[:, 3:6])):
                q, qdot = self.controller.reference_deflection(*motion.T)
                out[:, offset:offset + ne] = q
                out[:, offset + ne:offset + 2 * ne] = qdot
        if terms:
            reference_rows(out, self.data, self.plant.data)
        return out

    def step(self, t: float, y: np.ndarray, xhat: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ref = self.references(np.array([t]))[0]
        xhat = np.asarray(xhat, dtype=float)
        y = np.asarray(y, dtype=float)
        # The kernel does not check bounds: refuse shapes it would read past.
        p, n = self.controller.C.shape
        if y.shape != (p,) or xhat.shape != (n,):
            raise ConfigError(field_error("step(y, xhat)", f"must be shaped ({p},) and ({n},)",
                                          (y.shape, xhat.shape)))
        xhat_next = np.empty_like(xhat)
        status, u = noc_lqg_step(ref, y, xhat, self.data, self.plant.data, xhat_next)
        if status != 0:
            raise ValueError(f"the reference motion cannot close at t = {t:.4f} s "
                             f"(theta2_r = {ref[0]:.6g} rad)")
        return np.array([u]), xhat_next, xhat


def compile_controller(controller: NocLqgController,
                       plant: CompiledFourBar | None = None) -> CompiledNocLqg:
    """Lay out the arrays of ``controller`` for :func:`noc_lqg_step`.

    ``plant``: the compiled kernels of ``controller.model`` (built here if not given; pass the
    loop's own to share it -- one model's kernels must not run concurrently, and the step and
    the plant run one after the other).
    """
    if plant is None:
        plant = compile_model(controller.model)
    elif plant.model is not controller.model:
        raise ValueError("plant must be compile_model(controller.model)")
    n = controller.num_states
    p = controller.C.shape[0]
    operators = controller.predictor_operators
    memory, layout = packed(
        {C_A_E: controller.A_e, C_E_E: controller.E_e, C_B: controller.B, C_K: controller.K,
         C_H: controller.H, C_C: controller.C},
        {C_WORK: (10, max(n, p, 9)), C_MASS: (n // 2, n // 2)})
    data = ControllerData(
        schedule_points=int(controller.angles.size),
        substeps=int(controller.predictor_substeps),
        linear=controller.options.estimator == "linear",
        deformed_reference=controller.deflection_coefficients is not None,
        sample_time=float(controller.sample_time), input_limit=float(controller.input_limit),
        memory=memory, layout=layout,
        operators=None if operators is None else np.ascontiguousarray(operators),
        etd_scratch=exponential_scratch(n), etd_stats=np.zeros(2, dtype=np.int64))
    return CompiledNocLqg(controller=controller, plant=plant, data=data)


@kernel(no_cpython_wrapper=True, fastmath={"reassoc", "contract"})
def _matvec_add(A, x, scale, out):
    """``out += scale * A @ x``. ``reassoc`` lets LLVM sum each row in SIMD lanes (the six
    products of the linear predictor 0.33 -> 0.22 us; the sums change in the last bits only)."""
    for a in range(A.shape[0]):
        acc = 0.0
        for b in range(A.shape[1]):
            acc += A[a, b] * x[b]
        out[a] += scale * acc


@kernel
def reference_rows(rows, ctrl, plant):
    """:func:`reference_rows_kernel` from Python (compiled code calls that one, as
    :func:`~flexmech.integrators.dopri5.dopri5` says); refuses rows too short for the
    terms (the kernel checks no bounds)."""
    r = ctrl.layout[C_MASS, 1]
    if rows.ndim != 2 or rows.shape[1] < ROW_ACCEL + r + 4 * (r - 1):
        raise ValueError("rows must be (K, 17 + r + 4 (r - 1)), as CompiledNocLqg.references "
                         "makes them")
    reference_rows_kernel(rows, ctrl, plant)


@kernel(no_cpython_wrapper=True, inline="always")
def reference_rows_kernel(rows, ctrl, plant):
    """Item 1 of the module notes for every row of ``rows`` (the references' ``[angle, rate,
    acc]`` in its first three columns), into its columns from :data:`ROW_STATUS` on: status
    (0, or :data:`REFERENCE_CANNOT_CLOSE`), the rigid torque ``p^T N^T w_r``, ``w_r`` and the
    reference accelerations ``M''^-1 (rhs + tau_r e_0)`` of eq. (4.61) -- with the
    quasi-static reference (the row's elastic columns, ``ctrl.deformed_reference``) those of the
    coupled equations at the deformed reference state under ``tau_r`` (``torque_rhs``, the
    plain ``reference_terms``).

    Inlined into its two callers, the loop and :func:`reference_rows`: as a library of its own
    it held the whole right-hand side once more (2.9-3.6 CPU-s of the cold NOC-LQG command)."""
    rows, ctrl, plant = borrowed((rows, ctrl, plant))
    work, mass = _v2(ctrl.memory, ctrl.layout, C_WORK), _v2(ctrl.memory, ctrl.layout, C_MASS)
    r = mass.shape[0]
    ne = r - 1
    deformed = ctrl.deformed_reference
    elastic = ROW_ACCEL + r
    w_ref, rhs = c_view(work[2], 0, (3, 3)), work[4, :r]
    state, rate_of = work[5, :2 * r], work[6, :2 * r]
    for k in range(rows.shape[0]):
        row = rows[k]
        status, torque_ref = rigid_motion_forces(row[0], row[1], row[2], plant, w_ref, mass, rhs)
        row[ROW_TORQUE] = torque_ref
        for a in range(3):
            for b in range(3):
                row[ROW_FORCES + 3 * a + b] = w_ref[a, b]
        if deformed and status == 0:
            state[0], state[r] = row[0], row[1]
            for a in range(ne):
                state[1 + a] = row[elastic + a]
                state[r + 1 + a] = row[elastic + ne + a]
            status = rhs_call(fourbar_torque_rhs, 0.0, state, torque_ref, plant, rate_of)
            for a in range(r):
                row[ROW_ACCEL + a] = rate_of[r + a]
        elif status == 0:
            rhs[0] += torque_ref
            cholesky_solve(mass, rhs, r, row[ROW_ACCEL:ROW_ACCEL + r])
        row[ROW_STATUS] = REFERENCE_CANNOT_CLOSE if status != 0 else 0


def noc_lqg_step(ref, y, xhat, ctrl, plant, xhat_next):
    """:func:`noc_lqg_step_kernel` from Python: ``(status, u)``; refuses a reference row too
    short for the terms (the kernel checks no bounds; a check in the kernel itself cost 0.14 us
    a step in the compiled loop).

    ``ctrl`` and ``plant`` cross into compiled code as plain tuples and are named again there
    (:func:`_noc_lqg_step`), as
    :attr:`~flexmech.mechanisms.fourbar.compiled.CompiledFourBar.fields` explains: a kernel that
    does nothing, called with the step's arguments, took 4.5 us with the named tuples and
    2.0 us with plain ones."""
    return _noc_lqg_step(ref, y, xhat, tuple(ctrl), tuple(plant), xhat_next)


@kernel
def _noc_lqg_step(ref, y, xhat, ctrl, plant, xhat_next):
    r = xhat.size // 2
    if ref.size < ROW_ACCEL + r + 4 * (r - 1):
        raise ValueError("ref must be a row of CompiledNocLqg.references (17 + r + 4 (r - 1) "
                         "entries)")
    return noc_lqg_step_kernel(ref, y, xhat, ControllerData(*ctrl), MechanismData(*plant),
                               xhat_next)


@kernel(no_cpython_wrapper=True, inline="always")
def noc_lqg_step_kernel(ref, y, xhat, ctrl, plant, xhat_next):
    """One sample of Fig. 6.1 (module notes). Returns ``(status, u)``; ``xhat_next`` (n,)
    receives the predicted estimate.

    Inlined at Numba IR level into its two callers, the compiled loop and :func:`noc_lqg_step`:
    as a kernel of its own it was one more library holding the whole right-hand side (2.2-2.7
    CPU-s of the cold NOC-LQG command, :mod:`flexmech.mechanisms.fourbar.compiled`, "Compile
    time").

    Parameters
    ----------
    ref : (row_width(r),) array
        Reference row (:meth:`CompiledNocLqg.references`): ``[angle, rate, acc]`` at ``t`` and
        at ``t + T``, the terms that depend on them alone (:func:`reference_rows`) and the
        elastic reference at ``t`` and ``t + T``.
    y : (p,) array
        Measurements.
    xhat : (n,) array
        A-priori estimate ``[phi, v]``.
    ctrl : ControllerData
        :attr:`CompiledNocLqg.data`.
    plant : MechanismData
        :attr:`CompiledFourBar.data` of the design model.
    """
    ref, y, xhat, ctrl, plant, xhat_next = borrowed((ref, y, xhat, ctrl, plant, xhat_next))
    mem, lay = ctrl.memory, ctrl.layout
    A_e, E_e, H = _v3(mem, lay, C_A_E), _v3(mem, lay, C_E_E), _v3(mem, lay, C_H)
    B, K, C, work = _v2(mem, lay, C_B), _v2(mem, lay, C_K), _v2(mem, lay, C_C), _v2(mem, lay, C_WORK)
    S, substeps, linear = ctrl.schedule_points, ctrl.substeps, ctrl.linear
    T, limit = ctrl.sample_time, ctrl.input_limit
    n = xhat.size
    r = n // 2
    ne = r - 1
    elastic = ROW_ACCEL + r                    # q_r, q_r_dot at t, then at t + T
    p = y.size
    e, innovation = work[0, :n], work[1, :p]
    col = c_view(work[3], 0, (3, 3))
    # Reference state and the rigid-motion forces (eqs. 4.46, 6.22), from the reference row.
    angle, rate, acc = ref[0], ref[1], ref[2]
    if ref[ROW_STATUS] != 0:
        return REFERENCE_CANNOT_CLOSE, math.nan
    torque_ref = ref[ROW_TORQUE]
    w_ref = c_view(ref, ROW_FORCES, (3, 3))
    drift = work[4, :n]
    for a in range(n):
        e[a] = xhat[a]
    e[0] -= angle
    e[r] -= rate
    for a in range(ne):
        e[1 + a] -= ref[elastic + a]
        e[r + 1 + a] -= ref[elastic + ne + a]
    # Schedule: indices and weights of the linear (periodic) interpolation.
    i, j, wi, wj = 0, 0, 1.0, 0.0
    if S > 1:
        position = (angle % (2 * math.pi)) / (2 * math.pi) * S
        base = math.floor(position)
        i = int(base) % S
        j = (i + 1) % S
        wj = position - base
        wi = 1.0 - wj
    # NOC filter at the estimate (eq. 6.3), N_r if the estimate cannot close.
    if noc_crank_column_kernel(xhat[:r], plant, col) == 0:
        feedforward = 0.0
        for a in range(3):
            for b in range(3):
                feedforward += col[a, b] * w_ref[a, b]
    else:
        feedforward = torque_ref
    ke_i = 0.0
    ke_j = 0.0
    for a in range(n):
        ke_i += K[i, a] * e[a]
        ke_j += K[j, a] * e[a]
    u = feedforward - (wi * ke_i + wj * ke_j)                  # eq. 6.22
    applied = min(max(u, -limit), limit)
    for a in range(p):
        acc_y = y[a]
        for b in range(n):
            acc_y -= C[a, b] * xhat[b]
        innovation[a] = acc_y
    nearest = i if wj < 0.5 else j             # the scheduling angle nearest the reference
    if not linear and _predict(xhat, applied, T, substeps, plant, ctrl, nearest,
                               xhat_next) == 0:
        _matvec_add(H[i], innovation, T * wi, xhat_next)
        _matvec_add(H[j], innovation, T * wj, xhat_next)
        return 0, u
    # Linear predictor (eq. 6.10): e + T (A_e e + E_e (B (u - tau_r) + c) + H (y - C xhat)),
    # the drift c from the reference accelerations less the reference's own (the elastic
    # q_r_ddot as the difference over the sample, as in the plain reference_terms).
    for a in range(r):
        drift[a] = 0.0
        drift[r + a] = ref[ROW_ACCEL + a]
    drift[r] -= acc
    for a in range(ne):
        drift[r + 1 + a] -= (ref[elastic + 3 * ne + a] - ref[elastic + ne + a]) / T
    du = applied - torque_ref
    for a in range(n):
        drift[a] += (wi * B[i, a] + wj * B[j, a]) * du
    for a in range(n):
        xhat_next[a] = e[a]
    _matvec_add(A_e[i], e, T * wi, xhat_next)
    _matvec_add(A_e[j], e, T * wj, xhat_next)
    _matvec_add(E_e[i], drift, T * wi, xhat_next)
    _matvec_add(E_e[j], drift, T * wj, xhat_next)
    _matvec_add(H[i], innovation, T * wi, xhat_next)
    _matvec_add(H[j], innovation, T * wj, xhat_next)
    xhat_next[0] += ref[3]
    xhat_next[r] += ref[4]
    for a in range(ne):
        xhat_next[1 + a] += ref[elastic + 2 * ne + a]
        xhat_next[r + 1 + a] += ref[elastic + 3 * ne + a]
    return 0, u


@kernel(no_cpython_wrapper=True, inline="always")
def _predict(x0, torque, T, steps, plant, ctrl, nearest, out):
    """The nonlinear predictor's ``x(T)`` into ``out``: RK4 (:func:`_rk4`) or one ETDRK4 step
    with the operators of the scheduling angle ``nearest``. Status. Which one is decided when
    the step is typed (:func:`_nonlinear_predictor`), so a controller compiles only its own."""
    return _nonlinear_predictor(ctrl.operators, x0, torque, T, steps, plant, ctrl, nearest, out)


def _nonlinear_predictor(table, x0, torque, T, steps, plant, ctrl, nearest, out):
    """RK4 if ``table`` (``ctrl.operators``) is None, else one ETDRK4 step with ``table[nearest]``
    (typed at compile time by the overload below: B6 cold start)."""
    raise NotImplementedError("only callable from compiled code")


def _etdrk4_predictor(table, x0, torque, T, steps, plant, ctrl, nearest, out):
    for a in range(x0.size):
        out[a] = x0[a]
    return etdrk4_kernel(None, out, 0.0, np.int64(1), T, torque, plant, table[nearest],
                         ctrl.etd_scratch, ctrl.etd_stats)


# With an entry point's flags (a CPython wrapper), as the loop that inlines the step has: the
# four-bar's rhs_call is then compiled once for both (compiled.py's notes, "Compile time").
@overload(_nonlinear_predictor, jit_options={**OVERLOAD_OPTIONS, "no_cpython_wrapper": False})
def _nonlinear_predictor_overload(table, x0, torque, T, steps, plant, ctrl, nearest, out):
    if isinstance(table, types.NoneType):
        return lambda table, x0, torque, T, steps, plant, ctrl, nearest, out: \
            _rk4(x0, torque, T, steps, plant, _v2(ctrl.memory, ctrl.layout, C_WORK), out)
    return _etdrk4_predictor


@kernel(no_cpython_wrapper=True, inline="always")
def _rk4(x0, torque, T, steps, plant, work, out):
    """``x(T)`` of the coupled equations under a held torque by classical RK4 (the plain
    ``NocLqgController._propagate``) into ``out``; the RHS status (non-zero: cannot close).

    The four stages share one call of the RHS (``work`` rows 5-8 hold ``k1..k4``, row 9 the
    stage state): each call site of the inlined RHS is typed and lowered again, and one site
    instead of four made the cold NOC-LQG command execute 2.4 % fewer instructions (B6,
    cachegrind: 66.41 -> 64.83 G). The stage states and the update are the textbook
    expressions, evaluated in the same order, so the result is unchanged to the last bit."""
    x0, plant, work, out = borrowed((x0, plant, work, out))
    n = x0.size
    xs = work[9, :n]
    h = T / steps
    for a in range(n):
        out[a] = x0[a]
    for _ in range(steps):
        status = 0
        for s in range(4):
            if s == 0:
                for a in range(n):
                    xs[a] = out[a]
            else:
                c = 1.0 if s == 3 else 0.5
                k_prev = work[4 + s, :n]
                for a in range(n):
                    xs[a] = out[a] + c * h * k_prev[a]
            status |= rhs_call(fourbar_torque_rhs, 0.0, xs, torque, plant, work[5 + s, :n])
        if status != 0:
            return status
        k1, k2, k3, k4 = work[5, :n], work[6, :n], work[7, :n], work[8, :n]
        for a in range(n):
            out[a] += h / 6.0 * (k1[a] + 2.0 * k2[a] + 2.0 * k3[a] + k4[a])
    return 0
