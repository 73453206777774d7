"""Compiled (Numba) equations of motion of the flexible four-bar: the hot path of every run.

Same equations as :mod:`flexmech.mechanisms.fourbar.dynamics` (eqs. 4.46-4.67), the per-link
terms of :mod:`flexmech.mechanisms.links` (Tables 4.1-4.2) and the NOC of
:mod:`flexmech.mechanisms.fourbar.noc` (eqs. 3.70-3.80), written as kernels
(:func:`flexmech._kernels.kernel`: ``njit``, cached) over arrays extracted once from a
:class:`FourBarModel` by :func:`compile_model`; the entry points hand their kernels
:func:`~flexmech._kernels.borrowed` data, whose arrays count no references.
``tests/mechanisms/fourbar/test_compiled.py`` checks them against the plain path entry by entry.

What the kernels exploit, so that a right-hand side costs ``O(nodes^2)`` (issue 6, B5):

* **Structure of the NOC.** Of the ``N`` rows of ``N`` (eq. 3.75) only five are dense: the
  crank angle, the coupler origin ``p3`` (2 rows, eq. 3.70 at ``x = a2``) and the ERLS angles
  ``theta3, theta4`` (from the 2x2 loop Jacobian); the ground pivots ``p2, p4`` are zero rows
  and every curvature row is a row of the identity. ``M'' = N^T M N`` is therefore assembled
  link by link as ``D^T M_dd D + D^T M_dq P + P^T M_qd D + P^T M_qq P`` (``D`` the <= 3 dense
  rows of the link, ``P`` the selection of its curvatures) in ``O(r^2)``, never forming the
  ``(N, N)`` block-diagonal ``M`` or the ``(N, r)`` ``N``.
* **``N_dot v`` without ``N_dot``.** The right-hand side needs only ``N_dot v``; with
  ``J N_theta + G = 0`` it is ``-J^-1 (J_dot [theta3_dot, theta4_dot] + G_dot v)`` in ``O(r)``.
* **Link terms from the link's own tables.** ``M_i`` and ``h_i + f_i`` of each link are
  :func:`flexmech.mechanisms.links._link_terms` on the tables of
  :func:`flexmech.mechanisms.links.link_tables` (the shortening by polynomials of each spline
  interval, in ``O(K nq)`` a link); this module lays them out with the loop closure's own and
  assembles them.
* **A rank-11 mass matrix update** (:func:`_structured_solve`). Without shortening of a
  flexible link its ``M_qq = Gamma`` is constant (Table 4.2), so
  ``M'' = G + L C L^T`` with ``G = diag(g0, Gamma_2, Gamma_3, Gamma_4)`` constant and inverted
  once, ``L = [D^T, P^T M_qd, e0]`` of width 11 (five non-zero dense rows of ``N``) and
  ``C = [[M_dd, I, 0], [I, 0, 0], [0, 0, -g0]]``. The Woodbury identity then solves ``M'' v_dot = b`` in
  ``O(nodes^2)`` instead of the ``O(nodes^3)`` of a dense Cholesky. The dense Cholesky is used
  for small ``r`` (where it is faster) and whenever a flexible link shortens (its ``M_qq``
  depends on ``q``).

Compile time (measured with ``bench/startup.py --compile-profile`` and the ``timers`` of each
kernel's ``get_metadata``). Numba compiles each kernel into a library of its own, and each
library, when it is finished, optimizes and emits as machine code its own code and that of every
callee linked into it: the cold compile of a kernel costs about (levels above the big code) x
(size of the tree), and every entry point called from Python pays for its whole tree again.
The right-hand side's code (``_assemble`` and its inlined kernels, 9.4k LLVM instructions)
is therefore in as few libraries as the closed loop allows: ``_assemble`` itself, the
four-bar's implementation of ``rhs_call`` (:mod:`flexmech.mechanisms.fourbar.terms`, with
:func:`torque_rhs` and the solve inlined), and above it the RK4 predictor and the loop: four
libraries, against eleven and then six before (cold NOC-LQG command 46.7 -> 33.1-34.4 CPU-s,
then, back to back in a slow spell of the machine, 37.6 -> 33.1 and 32.6 -> 29.4 CPU-s when
the ETDRK4 ``advance`` and ``reference_rows_kernel`` joined the loop; ``bench/startup.py
--compile-profile noc-lqg-compiled``, which shows each kernel's share; ``bench/README.md``).
What that takes:

* thin kernels with one call site are inlined at Numba IR level (``inline="always"``: no
  library of their own): :func:`torque_rhs`, :func:`prescribed_rhs`, the ETDRK4 step, its
  remainder and ``advance``, the NOC-LQG step and its reference rows in the loop;
* large kernels are not: Numba's inliner copies the callee block by block, each block with the
  whole variable scope, so a kernel that itself inlines others costs seconds to inline (the
  NOC-LQG step with :func:`noc_crank_column_kernel` inlined in it cost the loop 8.5 CPU-s of
  inlining; with that kernel a library of its own, 0.3-0.4 s for the step and, then, 2.1-3.3 s
  for the kernel). Inlining ``_assemble`` was measured slower, and so was inlining every small kernel
  of the link terms and of ETDRK4 (cold NOC-LQG command 59 + 8 CPU-s against 44 + 3);
* an ``@overload`` implementation is a library of its own even with ``inline="always"``
  (Numba compiles it to type it), and is compiled again for every kind of caller: Numba keys
  it by the caller's flags, which differ in ``no_cpython_wrapper`` between an entry point
  and a callee (an overload's own implementation is a callee by default). Everything that
  calls ``rhs_call`` therefore has an entry point's flags: the loop itself (ETDRK4's stages
  and the reference rows inlined in it) and the RK4 predictor, whose overload is compiled
  with ``no_cpython_wrapper=False``; one implementation of the four-bar's ``rhs_call`` serves
  them (a second one, when the loop called it beside callees, cost 2.2 CPU-s);
* a choice by type that needs no library of its own is a constant argument of an inlined
  kernel (:func:`torque_rhs`'s ``structured``, the model's kind): Numba drops the branch not
  taken before typing it;
* code that two kernels need is a library of its own, called by both, not inlined into each:
  the loop closure and the NOC's dense rows (:func:`_configure`), which ``_assemble`` and the
  NOC-LQG step's :func:`noc_crank_column_kernel` both need. Inlined into both, Numba typed and
  lowered them twice, and inlining them (with the two kernels they inline) into ``_assemble``
  cost more than the code itself: the cold NOC-LQG command 28.0 -> 23.6 CPU-s (``_assemble``
  7.0 -> 4.5 s, the crank column 2.9 -> 0.2 s, ``_configure`` 1.3 s; ``--compile-profile``,
  one run each, back to back). The call cost the right-hand side at 5 nodes no measurable
  instruction: 168.7 and 170.8 M instructions a B5 repeat with it, 169.9 and 167.9 M
  without (cachegrind, two runs each; the spread between runs of the same code is ~2 %), and
  LLVM now inlines it (``forceinline``, below).

The workspace views ``_w1/_w2/_w3`` are intrinsics (``flexmech._kernels.table_view``), built
where they are called, with no function for Numba to inline at each of their ~45 call sites
(as inlined functions they cost 1.2-2.8 s of a 15 s cold ``flexmech simulate --controller
noc-lqg --backend compiled``; a specialization per literal workspace index, before that, made
30 kernels); kernels only other kernels call have no CPython wrapper
(``no_cpython_wrapper=True``); loop offsets start as ``np.int64(1)`` so that type inference
does not first compile a callee for ``Literal[int](1)`` and then again for ``int64``.
The kernels of one right-hand side that are called once each (``_kinematics`` and
``_dense_rows`` in :func:`_configure`, ``_velocity_terms`` and ``_link_terms`` in ``_assemble``)
are inlined: a call of a kernel that calls another costs a reference-count call per array
argument on entry and exit (:func:`~flexmech._kernels.borrowed`), and inlined they made the
right-hand side at 5 nodes 2.9-3.1 -> 2.3-2.5 us (B5, interleaved runs, before the arrays were
borrowed) with the cold command unchanged (49.1 against 48.8 CPU-s, one run each). Every
kernel that cuts views of its arrays or passes them on now borrows them on entry, and the
views ``table_view`` cuts are borrowed: no reference-count call is left in the right-hand
side's machine code (``_assemble`` had 179), the right-hand side at 5 nodes 2.05-2.41 ->
1.75-1.93 us and the NOC-LQG step with the RK4 predictor 87-96 -> 70-73 us (interleaved runs
in a slow spell of the machine; ``bench/README.md``).
The kernels the right-hand side calls and that are libraries of their own (:func:`_configure`,
:func:`_end_r`, :func:`cholesky_solve`, the links' ``_link_moments``) carry Numba's
``forceinline=True``: LLVM inlines them where they are called (the ``alwaysinline``
attribute), which IR-level inlining could not do without typing them again at each site. B5 at
5 nodes: 172.2 -> 160.2 M instructions a repeat (cachegrind), medians of five interleaved runs
2.33 -> 2.20 us (9 nodes 4.36 -> 4.26 us); the cold NOC-LQG command 26.6 against 26.8 CPU-s,
back to back. Numba passes the option on to the callees it compiles for such a kernel
(``erls_joint_angles`` from :func:`_configure`), which LLVM then inlines too.
The shortening quadrature is in every model's data (empty for links that do not shorten,
skipped by a test on the link), so that the plant and the controller of a closed loop, one
with chord shortening and one without, share one compiled set of kernels: the cold NOC-LQG
command 44.4 + 2.8 -> 35.8 + 1.8 CPU-s, when the quadrature chosen by type (None without
shortening) compiled everything twice. The dense Cholesky or the Woodbury solve is chosen by
the model's type (``G^-1`` is None in a dense model's data): a dense model's kernels carry no
Woodbury code (the cold NOC-LQG command executed 9.8 % fewer instructions, cachegrind 62.82 ->
56.65 G); a process that simulates both kinds compiles the kernels twice.

Kernels return a status code instead of raising inside compiled code: 0 ok, 1 the loop cannot
close (``B^2 - AC < 0``, eqs. 3.25-3.31), 2 a singular configuration (``det J = 0``, eq. 7.2).
The Python wrappers turn a non-zero status into the same :class:`~flexmech.errors.ModelError`
as the plain path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np

from flexmech._kernels import borrowed, kernel, packed
from flexmech.errors import ModelError
from flexmech.mechanisms.fourbar.dynamics import FourBarModel
from flexmech.mechanisms.fourbar.kinematics import erls_joint_angles, link_ends
from flexmech.mechanisms.links import (
    LENGTH,
    LINK_ROWS,
    NQ,
    SHORTENS,
    W_H_LINK,
    W_M_LINK,
    _link_terms,
    _w1,
    _w2,
    _w3,
    link_tables,
)

#: Status codes of the kernels (SINGULAR also when a Cholesky finds a mass matrix not positive
#: definite).
OK, CANNOT_CLOSE, SINGULAR = 0, 1, 2

#: From this many independent coordinates on the Woodbury solve replaces the dense Cholesky
#: (bench/run.py B5: equal cost near r = 31, i.e. 17 nodes per link; Woodbury 25 % faster at
#: r = 63 and 2x at r = 127).
STRUCTURED_MIN_DOF = 40


# ============================================================================ data
class MechanismData(NamedTuple):
    """What the kernels read of a mechanism, by name (:func:`compile_model` builds it from the
    mechanism's description, :class:`~flexmech.mechanisms.planar.PlanarMechanism`).

    Per-link entries are over its ``L`` links in the order of the description (the four-bar:
    crank, coupler, rocker); tables are stacked over them and zero-padded to the largest link
    (``K`` integration points, ``nq`` curvatures, ``E`` spline intervals). A link's numbers are
    the named columns of two small arrays rather than tuples (a tuple indexed by a run-time
    link index made the compiled right-hand side 2x slower, 7.9 against 3.6 us at 5 nodes).
    The link tables and the kernels' scratch are named views ``T_...`` and ``W_...`` of one
    flat array, ``memory`` (:func:`~flexmech._kernels.packed`), rather than fields of their
    own: Numba passes a named tuple to a kernel as every member of every array in it and, in a
    kernel that calls another, took and dropped a reference to each array on entry and exit
    before the kernels borrowed their arrays, so that thirteen array fields more cost ~25 % of
    the right-hand side at 5 nodes (3.7-3.9 against 2.9-3.1 us, ``bench/README.md``). The loop
    closure and the NOC's dense rows (``branch``, ``ground_length``; :func:`_kinematics`,
    :func:`_dense_rows`, :func:`_velocity_terms`) are the four-bar's (the description's
    ``loop``); the link terms, the assembly of eq. (4.61) and the solves take any number of
    links.
    """

    num_dof: int                 #: ``r`` (eq. 3.78)
    branch: int                  #: ``K`` of eqs. (3.30)-(3.31), the assembly branch
    ground_length: float         #: ``a1`` [m], between the ground pivots
    num_links: int               #: ``L``
    #: (L, 4) int64 and float, a row a link: the columns ``NQ ...`` and ``LENGTH ...`` of
    #: :mod:`flexmech.mechanisms.links` (:class:`~flexmech.mechanisms.links.LinkTables`)
    link_ints: np.ndarray
    link_floats: np.ndarray
    #: (L, K) int64: the spline interval of each integration point (its shortening
    #: polynomials, :func:`flexmech.mechanisms.links.link_tables`)
    interval: np.ndarray
    #: (r, r) inverse of the constant ``G`` of the Woodbury solve; None in a dense model,
    #: whose kernels are then compiled without the Woodbury solve
    G_inv: np.ndarray | None
    memory: np.ndarray           #: the link tables, then the kernels' scratch, flat
    #: (views, 6) int64, a row a view ``T_...``/``W_...`` of ``memory``: its offset, its shape
    #: (up to four extents, zero-padded), its number of dimensions
    layout: np.ndarray

    def view(self, row: int) -> np.ndarray:
        """The view ``row`` (``T_...`` or ``W_...``) of :attr:`memory`, from Python."""
        offset, ndim = self.layout[row, 0], self.layout[row, 5]
        shape = tuple(int(d) for d in self.layout[row, 1:1 + ndim])
        return self.memory[offset:offset + int(np.prod(shape))].reshape(shape)


#: The loop closure's tables in :attr:`MechanismData.memory`, after the links' own
#: (:data:`flexmech.mechanisms.links.LINK_ROWS`; stacked over the links, zero-padded):
#: ``Upsilon = S(a_i) (L, nq, nq)`` (``s(a_i) = q^T Upsilon q / 2``, eq. 3.9), ``tip (L, nq)``
#: (``u(a_i) = tip . q``, eq. 3.10).
T_UPSILON, T_TIP = range(LINK_ROWS, LINK_ROWS + 2)

#: The views of the scratch, by their row of the layout (:func:`_scratch_shapes` sizes them;
#: the per-link terms' own are :data:`flexmech.mechanisms.links.LINK_ROWS` before them):
#: loop closure and NOC (eqs. 3.25-3.77) ...
(W_THETA, W_ENDS, W_R, W_P3, W_N_DENSE, W_J_INV, W_ER_R, W_R_Q_TOP, W_Z_DOT, W_RR_DOT,
 W_RRQ_QDOT, W_NDOT_V,
 # ... the Woodbury solve ...
 W_L, W_G_INV_L, W_COLUMN, W_G_INV_COLUMN, W_G_INV_B, W_CAPACITANCE, W_CAPACITANCE_RHS,
 # ... and the coupled equations (eq. 4.61) and their solves.
 W_RHS, W_L_COLS, W_M_DD, W_EMPTY, W_MASS, W_V_DOT, W_PHI, W_V, W_M0E, W_M_EE, W_B_E,
 W_Q_DDOT) = range(LINK_ROWS + 2, LINK_ROWS + 2 + 31)


@dataclass(frozen=True)
class CompiledFourBar:
    """Arrays of a :class:`FourBarModel` laid out for the compiled kernels.

    ``data`` (:class:`MechanismData`) is what every kernel reads;
    ``num_dof`` is ``r``. Build it with :func:`compile_model`, once per model.
    """

    model: FourBarModel
    data: MechanismData
    num_dof: int

    @property
    def structured(self) -> bool:
        """The Woodbury solve (``data.G_inv`` an array) rather than the dense Cholesky: the
        model's type, which also chooses the solve in compiled code (``rhs_call``)."""
        return self.data.G_inv is not None

    @cached_property
    def fields(self) -> tuple:
        """``data`` as a plain tuple, for entry points called often from Python: Numba (0.68)
        writes a named tuple's field names into the type fingerprint of every call, 1.8 us
        for ``MechanismData`` against 0.4 us for the same values as a plain tuple. The entry
        names them again in compiled code (``MechanismData(*fields)``)."""
        return tuple(self.data)

    def torque_dynamics(self, t: float, x: np.ndarray, u: float, params: object = None
                        ) -> np.ndarray:
        """``x_dot`` for ``x = [phi, v]`` under crank torque ``u`` [N m] (eq. 4.67), (2 r,).

        Same contract as :meth:`FourBarModel.torque_dynamics`.
        """
        out = np.empty(2 * self.num_dof)
        rhs = _structured_torque_rhs if self.structured else _dense_torque_rhs
        status = rhs(np.asarray(x, dtype=float), float(u), self.fields, out)
        _check(status, x[0])
        return out

    def prescribed_dynamics(self, t: float, x: np.ndarray, u: tuple[float, float, float],
                            params: object = None) -> np.ndarray:
        """``x_dot`` for the elastic state ``x = [q, q_dot]`` under the crank motion ``u``."""
        out = np.empty(2 * (self.num_dof - 1))
        theta, rate, acc = (float(c) for c in u)
        status, _ = prescribed_rhs(np.asarray(x, dtype=float), theta, rate, acc, self.data, out)
        _check(status, theta)
        return out

    def prescribed_torque(self, t: float, x: np.ndarray, u: tuple[float, float, float],
                          params: object = None) -> float:
        """The crank torque [N m] of the prescribed motion ``u`` at the elastic state ``x``."""
        out = np.empty(2 * (self.num_dof - 1))
        theta, rate, acc = (float(c) for c in u)
        status, torque = prescribed_rhs(np.asarray(x, dtype=float), theta, rate, acc,
                                        self.data, out)
        _check(status, theta)
        return torque

    def coupled(self, phi: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(M'', rhs)`` of eq. (4.61) (no torque): as :meth:`FourBarModel.coupled`."""
        r = self.num_dof
        mass = np.zeros((r, r))
        rhs = np.zeros(r)
        status = coupled_terms(np.asarray(phi, dtype=float), np.asarray(v, dtype=float),
                               self.data, mass, rhs)
        _check(status, phi[0])
        return mass, rhs

    def noc(self, phi: np.ndarray) -> np.ndarray:
        """``N(phi)`` (N, r) (eq. 3.75), as :func:`flexmech.mechanisms.fourbar.noc.noc`."""
        layout = self.model.layout
        N = np.zeros((layout.size, self.num_dof))
        status = noc_matrix(np.asarray(phi, dtype=float), self.data, N)
        _check(status, phi[0])
        return N


def _scratch_shapes(L: int, r: int, nq_max: int) -> dict[int, tuple[int, ...]]:
    """The shape of each scratch view ``W_...`` of the mechanism's kernels, for ``L`` links
    (the link terms' own: :attr:`~flexmech.mechanisms.links.LinkTables.scratch`): allocated
    once per compiled model (a kernel call then allocates nothing). One model's kernels must
    not run concurrently."""
    ne, k = max(r - 1, 1), 11
    return {
        W_THETA: (L,),                  # frame angles theta_i
        W_ENDS: (L, 2),                 # r_i(a_i, q_i)
        W_R: (L, 2, 2),                 # R(theta_i)
        W_P3: (2,),                     # coupler origin
        W_N_DENSE: (L, 3, r),           # the dense rows [p_x, p_y, theta] of N
        W_J_INV: (2, 2),                # inverse loop Jacobian
        W_ER_R: (L, 2),                 # E R_i r_i
        W_R_Q_TOP: (L, nq_max),         # top rows -(Upsilon q) of dr/dq
        W_Z_DOT: (L, 3),                # dense-row velocities [p_dot, theta_dot]
        W_RR_DOT: (L, 2),               # d/dt (R r)
        W_RRQ_QDOT: (L, 2),             # (d/dt (R r_q)) q_dot
        W_NDOT_V: (L, 3),               # dense rows of N_dot v
        W_L: (r, k),                    # low-rank factor of the Woodbury solve
        W_G_INV_L: (r, k),
        W_COLUMN: (r,),
        W_G_INV_COLUMN: (r,),
        W_G_INV_B: (r,),
        W_CAPACITANCE: (k, k),
        W_CAPACITANCE_RHS: (k, 1),
        W_RHS: (r,),                    # right-hand side of eq. (4.61)
        W_L_COLS: (r, 10),              # low-rank columns of M''
        W_M_DD: (5, 5),                 # dense-row block of the Woodbury solve
        W_EMPTY: (0, 0),                # "not wanted" for optional outputs
        W_MASS: (r, r),                 # M''
        W_V_DOT: (r,),                  # accelerations
        W_PHI: (r,),                    # coordinates assembled from a prescribed motion
        W_V: (r,),                      # speeds assembled from a prescribed motion
        W_M0E: (ne,),                   # crank-elastic row of M''
        W_M_EE: (ne, ne),               # elastic block of M''
        W_B_E: (ne,),
        W_Q_DDOT: (ne,),
    }


def _check(status: int, theta2: float) -> None:
    if status == CANNOT_CLOSE:
        raise ModelError(f"the loop cannot close at crank angle theta2 = {float(theta2):.6g} "
                         "rad: B^2 - AC < 0 (eqs. 3.25-3.31)")
    if status == SINGULAR:
        raise ModelError(f"singular configuration at theta2 = {float(theta2):.6g} rad: coupler "
                         "and rocker are collinear (det J = 0, eq. 7.2), or the generalized mass "
                         "matrix is not positive definite")


def compile_model(model: FourBarModel, *, structured: bool | None = None) -> CompiledFourBar:
    """Extract the arrays of ``model`` once for the compiled kernels.

    Parameters
    ----------
    model : FourBarModel
    structured : bool, optional
        Force the Woodbury solve (``True``) or the dense Cholesky (``False``). Default: Woodbury
        when ``r >= STRUCTURED_MIN_DOF`` and no flexible link shortens. Forcing ``True`` with a
        shortening flexible link is an error (its ``M_qq`` is not constant).

    Notes
    -----
    ``data`` is a :class:`MechanismData`; its fields say what each holds.
    """
    fourbar = model.fourbar
    mechanism = model.mechanism
    if mechanism.loop != "fourbar":
        raise ModelError(f"compiled kinematics exist for the four-bar loop only, not "
                         f"{mechanism.loop!r}")
    links = tuple(member.model for member in mechanism.links)
    L = len(links)
    ends = link_ends(fourbar)
    own = link_tables(links, damping=model.include_damping)
    nq, short = own.ints[:, NQ], own.ints[:, SHORTENS] == 1
    nq_max = own.nq_max
    Ups = np.zeros((L, nq_max, nq_max))
    tip = np.zeros((L, nq_max))
    for i, end in enumerate(ends):
        n = nq[i]
        if end.shortening != short[i]:
            raise ModelError("link model and loop closure disagree on the shortening of link "
                             f"{i}; rebuild the FourBarModel")
        Ups[i, :n, :n] = end.Upsilon
        tip[i, :n] = end.tip
    r = model.num_dof
    can_structure = not any(s and n > 0 for s, n in zip(short, nq, strict=True))
    if structured is None:
        structured = can_structure and r >= STRUCTURED_MIN_DOF
    elif structured and not can_structure:
        raise ModelError("structured=True needs constant M_qq: no flexible link may shorten "
                         "(crank_shortening with a flexible crank, or chord_shortening)")
    Ginv = None
    if structured:
        Ginv = np.zeros((r, r))
        # G = diag(g0, Gamma_2, Gamma_3, Gamma_4); g0 is any positive number (it is subtracted
        # again in the rank-one column of L), chosen at the scale of the crank inertia.
        g0 = sum(link.mass for link in links) * fourbar.crank.length ** 2
        Ginv[0, 0] = 1.0 / g0
        start = 1
        for i in range(L):
            n = nq[i]
            if n:
                Ginv[start:start + n, start:start + n] = np.linalg.inv(links[i]._quad.Gamma)
            start += n
    memory, layout = packed(own.tables | {T_UPSILON: Ups, T_TIP: tip},
                             own.scratch | _scratch_shapes(L, r, nq_max))
    data = MechanismData(
        num_dof=r, branch=mechanism.branch,
        ground_length=float(np.linalg.norm(mechanism.ground_point("O4")
                                           - mechanism.ground_point("O2"))),
        num_links=L, link_ints=own.ints, link_floats=own.floats, interval=own.interval,
        G_inv=Ginv, memory=memory, layout=layout)
    return CompiledFourBar(model=model, data=data, num_dof=r)


# ============================================================================ kernels
#: The non-zero dense rows of N as (link, row of [p_x, p_y, theta]): crank angle, coupler
#: origin p3 (x, y), coupler angle, rocker angle. The ground pivots p2, p4 have zero rows.
_PAIR_LINK = np.array([0, 1, 1, 1, 2])
_PAIR_ROW = np.array([2, 0, 1, 2, 2])

# ---- loop closure (eqs. 3.9-3.10, 3.17-3.34) ----------------------------------------------------
@kernel(no_cpython_wrapper=True, forceinline=True)
def _end_r(i, q, off, n, short, length, Ups, tip, out):
    """``r_i(a_i, q) = [a - s, tip . q]`` (eqs. 3.9-3.10) into ``out`` (2,)."""
    s = 0.0
    if short:
        for a in range(n):
            acc = 0.0
            for b in range(n):
                acc += Ups[i, a, b] * q[off + b]
            s += q[off + a] * acc
        s *= 0.5
    u = 0.0
    for a in range(n):
        u += tip[i, a] * q[off + a]
    out[0] = length - s
    out[1] = u


@kernel(no_cpython_wrapper=True, inline="always")
def _kinematics(phi, data, theta, rr, R, p3):
    """Loop closure (eqs. 3.13-3.34): frame angles ``theta (3,)``, link ends ``rr (3, 2)``,
    rotations ``R (3, 2, 2)`` and the coupler origin ``p3 (2,)``. Returns a status."""
    ws, meta = data.memory, data.layout
    Ups, tip = _w3(ws, meta, T_UPSILON), _w2(ws, meta, T_TIP)
    branch = data.branch
    off = np.int64(1)  # not Literal[int](1): see "Compile time"
    for i in range(3):
        n = data.link_ints[i, NQ]
        tmp = rr[i]
        _end_r(i, phi, off, n, data.link_ints[i, SHORTENS] == 1, data.link_floats[i, LENGTH],
               Ups, tip, tmp)
        off += n
    theta2 = phi[0]
    c, s = math.cos(theta2), math.sin(theta2)
    p3[0] = c * rr[0, 0] - s * rr[0, 1]
    p3[1] = s * rr[0, 0] + c * rr[0, 1]
    a2p = math.hypot(p3[0], p3[1])
    psi2 = math.atan2(p3[1], p3[0])
    d = psi2 - theta2
    psi2 = theta2 + math.atan2(math.sin(d), math.cos(d))
    theta3, theta4, _, _ = erls_joint_angles(  # the plain path's own function
        data.ground_length, a2p, rr[1, 0], rr[2, 0], psi2, branch)
    if math.isnan(theta3) or math.isnan(theta4):
        return CANNOT_CLOSE
    theta[0], theta[1], theta[2] = theta2, theta3, theta4
    for i in range(3):
        c, s = math.cos(theta[i]), math.sin(theta[i])
        R[i, 0, 0] = c
        R[i, 0, 1] = -s
        R[i, 1, 0] = s
        R[i, 1, 1] = c
    return 0


# ---- NOC, eqs. 3.74-3.77, and its rate ----------------------------------------------------------
@kernel(no_cpython_wrapper=True, inline="always")
def _dense_rows(phi, data, theta, rr, R, Dn, Jinv, ERr, rq_top):
    """The dense rows of the NOC (eq. 3.75) per link: ``Dn (3, 3, r)`` = rows ``[p_x, p_y,
    theta]`` of ``N`` for crank, coupler, rocker. Also ``J^-1 (2, 2)``, ``E R_i r_i (3, 2)``
    and the top rows ``-(Upsilon q)`` of ``dr/dq`` (``rq_top (3, nq)``). Returns a status."""
    ws, meta = data.memory, data.layout
    Ups, tip = _w3(ws, meta, T_UPSILON), _w2(ws, meta, T_TIP)
    r = data.num_dof
    for i in range(3):
        # E R r = [-(R r)_y, (R r)_x]
        x = R[i, 0, 0] * rr[i, 0] + R[i, 0, 1] * rr[i, 1]
        y = R[i, 1, 0] * rr[i, 0] + R[i, 1, 1] * rr[i, 1]
        ERr[i, 0] = -y
        ERr[i, 1] = x
    off = 1
    for i in range(data.num_links):
        n = data.link_ints[i, NQ]
        for a in range(n):
            acc = 0.0
            if data.link_ints[i, SHORTENS] == 1:
                for b in range(n):
                    acc += Ups[i, a, b] * phi[off + b]
            rq_top[i, a] = -acc
        off += n
    J00, J10 = ERr[1, 0], ERr[1, 1]
    J01, J11 = -ERr[2, 0], -ERr[2, 1]
    det = J00 * J11 - J01 * J10
    scale = math.hypot(rr[1, 0], rr[1, 1]) * math.hypot(rr[2, 0], rr[2, 1])
    if abs(det) < 1e-12 * scale:
        return SINGULAR
    Jinv[0, 0] = J11 / det
    Jinv[0, 1] = -J01 / det
    Jinv[1, 0] = -J10 / det
    Jinv[1, 1] = J00 / det
    for i in range(3):
        for a in range(3):
            for b in range(r):
                Dn[i, a, b] = 0.0
    Dn[0, 2, 0] = 1.0
    # G (2, r): col 0 = E R0 r0; crank elastic R0 r_q0; coupler R1 r_q1; rocker -R2 r_q2.
    # Rows p3 of N: col 0 = E R0 r0, crank elastic = R0 r_q0 (eq. 3.70 at x = a2).
    Dn[1, 0, 0] = ERr[0, 0]
    Dn[1, 1, 0] = ERr[0, 1]
    G0 = ERr[0, 0]
    G1 = ERr[0, 1]
    Dn[1, 2, 0] = -(Jinv[0, 0] * G0 + Jinv[0, 1] * G1)
    Dn[2, 2, 0] = -(Jinv[1, 0] * G0 + Jinv[1, 1] * G1)
    off = 1
    for i in range(3):
        n = data.link_ints[i, NQ]
        sign = -1.0 if i == 2 else 1.0
        for a in range(n):
            gx = sign * (R[i, 0, 0] * rq_top[i, a] + R[i, 0, 1] * tip[i, a])
            gy = sign * (R[i, 1, 0] * rq_top[i, a] + R[i, 1, 1] * tip[i, a])
            if i == 0:
                Dn[1, 0, off + a] = gx
                Dn[1, 1, off + a] = gy
            Dn[1, 2, off + a] = -(Jinv[0, 0] * gx + Jinv[0, 1] * gy)
            Dn[2, 2, off + a] = -(Jinv[1, 0] * gx + Jinv[1, 1] * gy)
        off += n
    return 0


@kernel(no_cpython_wrapper=True, forceinline=True)
def _configure(phi, data):
    """Loop closure (:func:`_kinematics`) and the dense rows of the NOC (:func:`_dense_rows`) at
    ``phi``, into the workspace. Returns a status."""
    ws, meta = data.memory, data.layout
    theta = _w1(ws, meta, W_THETA)
    rr = _w2(ws, meta, W_ENDS)
    R = _w3(ws, meta, W_R)
    status = _kinematics(phi, data, theta, rr, R, _w1(ws, meta, W_P3))
    if status == 0:
        status = _dense_rows(phi, data, theta, rr, R, _w3(ws, meta, W_N_DENSE),
                             _w2(ws, meta, W_J_INV), _w2(ws, meta, W_ER_R),
                             _w2(ws, meta, W_R_Q_TOP))
    return status


@kernel(no_cpython_wrapper=True, inline="always")
def _configuration(phi, data):
    """:func:`_configure` at ``phi``: ``(status, theta, R, Dn, Jinv, ERr, rq_top)``, the arrays
    its views of the workspace, meaningful only when ``status`` is 0. The common start of
    every kernel that needs ``N``."""
    ws, meta = data.memory, data.layout
    return (_configure(phi, data), _w1(ws, meta, W_THETA), _w3(ws, meta, W_R),
            _w3(ws, meta, W_N_DENSE), _w2(ws, meta, W_J_INV), _w2(ws, meta, W_ER_R),
            _w2(ws, meta, W_R_Q_TOP))


@kernel
def noc_matrix(phi, data, N):
    """``N(phi)`` (N, r) of eq. (3.75) into ``N`` (zeroed by the caller). Returns a status."""
    phi, data, N = borrowed((phi, data, N))
    r = data.num_dof
    status, theta, R, Dn, Jinv, ERr, rq_top = _configuration(phi, data)
    if status != 0:
        return status
    row = 0
    off = 1
    for i in range(3):
        n = data.link_ints[i, NQ]
        for a in range(3):
            for b in range(r):
                N[row + a, b] = Dn[i, a, b]
        for a in range(n):
            N[row + 3 + a, off + a] = 1.0
        row += 3 + n
        off += n
    return 0


@kernel(no_cpython_wrapper=True, inline="always")
def _velocity_terms(v, data, R, Dn, Jinv, ERr, rq_top, zd, bias):
    """Dense-row velocities ``zd (3, 3)`` = ``[p_dot, theta_dot]`` of each link (``Z_dot = N v``)
    and ``bias (3, 3)`` = the dense rows of ``N_dot v`` (module notes), from the outputs of
    :func:`_kinematics` and :func:`_dense_rows` at the same ``phi``."""
    ws, meta = data.memory, data.layout
    Uq, tip = _w3(ws, meta, T_UPSILON), _w2(ws, meta, T_TIP)
    r = data.num_dof
    # Dense velocities [p_dot, theta_dot] of each link (Z_dot = N v).
    Rr_dot, Rrq_qd = _w2(ws, meta, W_RR_DOT), _w2(ws, meta, W_RRQ_QDOT)
    for i in range(3):
        for a in range(3):
            acc = 0.0
            for b in range(r):
                acc += Dn[i, a, b] * v[b]
            zd[i, a] = acc
    # N_dot v on the dense rows (module notes), per link, from x = R r_q q_dot:
    #   d/dt(R r)            = w E R r + R r_q q_dot
    #   (d/dt(R r_q)) q_dot  = w E R r_q q_dot + R r_q_rate q_dot,  r_q_rate = [-(Ups q_dot), 0]
    off = 1
    for i in range(3):
        n = data.link_ints[i, NQ]
        w = zd[i, 2]
        tq = 0.0
        bq = 0.0
        tqq = 0.0
        for a in range(n):
            tq += rq_top[i, a] * v[off + a]
            bq += tip[i, a] * v[off + a]
            if data.link_ints[i, SHORTENS] == 1:
                acc = 0.0
                for b in range(n):
                    acc += Uq[i, a, b] * v[off + b]
                tqq -= acc * v[off + a]
        x = R[i, 0, 0] * tq + R[i, 0, 1] * bq
        y = R[i, 1, 0] * tq + R[i, 1, 1] * bq
        Rr_dot[i, 0] = w * ERr[i, 0] + x
        Rr_dot[i, 1] = w * ERr[i, 1] + y
        Rrq_qd[i, 0] = -w * y + R[i, 0, 0] * tqq
        Rrq_qd[i, 1] = w * x + R[i, 1, 0] * tqq
        off += n
    w0 = v[0]
    for i in range(3):                # N_dot v on the dense rows of each link
        for a in range(3):
            bias[i, a] = 0.0
    # p3: E Rr_dot_0 v0 + Rrq_dot_0 q0_dot
    bias[1, 0] = -Rr_dot[0, 1] * w0 + Rrq_qd[0, 0]
    bias[1, 1] = Rr_dot[0, 0] * w0 + Rrq_qd[0, 1]
    # theta3, theta4: -J^-1 (J_dot [w3, w4] + G_dot v)
    w3, w4 = zd[1, 2], zd[2, 2]
    gx = (-Rr_dot[1, 1]) * w3 - (-Rr_dot[2, 1]) * w4 + bias[1, 0] \
        + Rrq_qd[1, 0] - Rrq_qd[2, 0]
    gy = Rr_dot[1, 0] * w3 - Rr_dot[2, 0] * w4 + bias[1, 1] + Rrq_qd[1, 1] - Rrq_qd[2, 1]
    bias[1, 2] = -(Jinv[0, 0] * gx + Jinv[0, 1] * gy)
    bias[2, 2] = -(Jinv[1, 0] * gx + Jinv[1, 1] * gy)


# ---- coupled equations (eqs. 4.61-4.65) ---------------------------------------------------------
@kernel(no_cpython_wrapper=True)
def _assemble(phi, v, data, mass_out, rhs_out, Lcols, Mdd_all, acc0, w_dense):
    """``M''`` and ``-N^T (M N_dot v + h + f)`` (eqs. 4.61-4.65) by link blocks.

    When ``Lcols`` has columns (structured solve), ``mass_out`` receives nothing and ``Lcols``
    ``(r, 10)`` / ``Mdd_all (5, 5)`` receive the low-rank factors of ``M'' - G + g0 e0 e0^T``
    instead (see :func:`_structured_solve`). When ``w_dense`` is ``(3, 3)`` (not the empty
    view), it receives the dense rows ``[f_x, f_y, moment]`` of crank, coupler, rocker of the
    decoupled forces ``w = M (N e0 acc0 + N_dot v) + h + f`` (eq. 4.46) of a motion with crank
    acceleration ``acc0`` and no elastic acceleration (:func:`rigid_motion_forces`): the same
    link terms, so the controller's reference needs one assembly, not two. Returns a status.
    """
    phi, v, data, mass_out, rhs_out = borrowed((phi, v, data, mass_out, rhs_out))
    Lcols, Mdd_all, w_dense = borrowed((Lcols, Mdd_all, w_dense))
    r = data.num_dof
    structured = Lcols.shape[1] > 0
    forces = w_dense.shape[0] > 0
    ws, meta = data.memory, data.layout
    status, theta, R, Dn, Jinv, ERr, rq_top = _configuration(phi, data)
    if status != 0:
        return status
    zd, bias = _w2(ws, meta, W_Z_DOT), _w2(ws, meta, W_NDOT_V)
    _velocity_terms(v, data, R, Dn, Jinv, ERr, rq_top, zd, bias)
    for a in range(r):
        rhs_out[a] = 0.0
        if not structured:
            for b in range(r):
                mass_out[a, b] = 0.0
    Mi, hi = _w2(ws, meta, W_M_LINK), _w1(ws, meta, W_H_LINK)
    off = np.int64(1)  # not Literal[int](1): see "Compile time"
    for i in range(data.num_links):
        n = data.link_ints[i, NQ]
        _link_terms(i, R[i, 0, 0], R[i, 1, 0], zd[i, 2], phi, v, off, data, Mi, hi)
        if forces:
            for a in range(3):
                force = hi[a]
                for b in range(3):
                    force += Mi[a, b] * (Dn[i, b, 0] * acc0 + bias[i, b])
                w_dense[i, a] = force
        # a_i = M_i (N_dot v)_i + h_i + f_i; the curvature rows of N_dot are zero.
        for a in range(3 + n):
            acc = hi[a]
            for b in range(3):
                acc += Mi[a, b] * bias[i, b]
            hi[a] = acc
        # rhs -= N_i^T a_i
        for b in range(r):
            acc = 0.0
            for a in range(3):
                acc += Dn[i, a, b] * hi[a]
            rhs_out[b] -= acc
        for a in range(n):
            rhs_out[off + a] -= hi[3 + a]
        if structured:
            # One (D^T row, P^T M_qd column) pair per non-zero dense row of N (_PAIRS).
            for j in range(5):
                if _PAIR_LINK[j] != i:
                    continue
                a = _PAIR_ROW[j]
                for b in range(r):
                    Lcols[b, j] = Dn[i, a, b]
                    Lcols[b, 5 + j] = 0.0
                for c in range(n):
                    Lcols[off + c, 5 + j] = Mi[3 + c, a]
                for jj in range(5):
                    if _PAIR_LINK[jj] == i:
                        Mdd_all[j, jj] = Mi[a, _PAIR_ROW[jj]]
        else:
            # Only the coupler has three non-zero dense rows; crank and rocker have their angle
            # row alone (their pivots are fixed), so a0 skips the zero rows.
            a0 = 0 if i == 1 else 2
            # mass += D^T T1 + (P^T M_qd D) + P^T M_qq P with T1 = M_dd D + M_dq P (rows
            # a0..2), a column of T1 at a time in three scalars: written to a workspace view
            # and read back, T1 cost a load and a store per product, which LLVM cannot keep in
            # registers (every view may alias another), and B5 at 5 nodes 1.20-1.38 against
            # 0.90-0.96 us this way (the same sums in the same order: results unchanged).
            for e in range(r):
                elastic = off <= e < off + n           # the M_dq P column of link i
                t0 = t1 = t2 = 0.0
                for a in range(a0, 3):
                    acc = 0.0
                    for c in range(a0, 3):
                        acc += Mi[a, c] * Dn[i, c, e]
                    if elastic:
                        acc += Mi[a, 3 + e - off]
                    if a == 0:
                        t0 = acc
                    elif a == 1:
                        t1 = acc
                    else:
                        t2 = acc
                if a0 == 0:
                    for b in range(r):
                        mass_out[b, e] += Dn[i, 0, b] * t0 + Dn[i, 1, b] * t1 + Dn[i, 2, b] * t2
                else:
                    for b in range(r):
                        mass_out[b, e] += Dn[i, 2, b] * t2
            for c in range(n):
                for e in range(r):
                    acc = 0.0
                    for a in range(a0, 3):
                        acc += Mi[3 + c, a] * Dn[i, a, e]
                    mass_out[off + c, e] += acc
                for d in range(n):
                    mass_out[off + c, off + d] += Mi[3 + c, 3 + d]
        off += n
    if not structured:
        for a in range(r):
            for b in range(a + 1, r):
                avg = 0.5 * (mass_out[a, b] + mass_out[b, a])
                mass_out[a, b] = avg
                mass_out[b, a] = avg
    return 0


@kernel(inline="always")
def coupled_terms(phi, v, data, mass_out, rhs_out):
    """``M''`` (r, r) and ``rhs`` (r,) of eq. (4.61) (dense assembly). Returns a status."""
    empty = _w2(data.memory, data.layout, W_EMPTY)
    return _assemble(phi, v, data, mass_out, rhs_out, empty, empty, 0.0, empty)


# ---- solves of M'' v_dot = b --------------------------------------------------------------------
@kernel(forceinline=True)
def cholesky_solve(A, b, n, out):
    """Solve ``A out = b`` for SPD ``A`` (leading ``n x n``) by Cholesky; ``A`` is overwritten
    by its factor. Returns False if ``A`` is not positive definite."""
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d -= A[j, k] * A[j, k]
        if d <= 0.0:
            return False
        d = math.sqrt(d)
        A[j, j] = d
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s / d
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= A[i, k] * out[k]
        out[i] = s / A[i, i]
    for i in range(n - 1, -1, -1):
        s = out[i]
        for k in range(i + 1, n):
            s -= A[k, i] * out[k]
        out[i] = s / A[i, i]
    return True


@kernel(no_cpython_wrapper=True)
def _lu_solve_small(A, b, n):
    """Gaussian elimination with partial pivoting on the small Woodbury capacitance; ``b``
    (n, m) is overwritten by the solution."""
    m = b.shape[1]
    for k in range(n):
        p = k
        big = abs(A[k, k])
        for i in range(k + 1, n):
            if abs(A[i, k]) > big:
                big = abs(A[i, k])
                p = i
        if p != k:
            for j in range(n):
                A[k, j], A[p, j] = A[p, j], A[k, j]
            for j in range(m):
                b[k, j], b[p, j] = b[p, j], b[k, j]
        for i in range(k + 1, n):
            f = A[i, k] / A[k, k]
            for j in range(k, n):
                A[i, j] -= f * A[k, j]
            for j in range(m):
                b[i, j] -= f * b[k, j]
    for k in range(n - 1, -1, -1):
        for j in range(m):
            s = b[k, j]
            for i in range(k + 1, n):
                s -= A[k, i] * b[i, j]
            b[k, j] = s / A[k, k]


@kernel(no_cpython_wrapper=True)
def _apply_Ginv(data, x, out):
    """``G^-1 x`` with the block-diagonal ``G^-1`` of the structured solve (O(sum nq^2))."""
    Ginv = data.G_inv
    out[0] = Ginv[0, 0] * x[0]
    off = 1
    for i in range(data.num_links):
        n = data.link_ints[i, NQ]
        for a in range(n):
            acc = 0.0
            for b in range(n):
                acc += Ginv[off + a, off + b] * x[off + b]
            out[off + a] = acc
        off += n


@kernel(no_cpython_wrapper=True)
def _structured_solve(data, Lcols, Mdd_all, b, out):
    """Solve ``M'' out = b`` with ``M'' = G + L C L^T`` by the Woodbury identity.

    ``L = [L_D (r, 5), L_Q (r, 5), e0]``: ``L_D`` the transposed non-zero dense rows of ``N``
    (crank angle, ``p3``, ``theta3``, ``theta4``), ``L_Q`` the matching ``P^T M_qd`` columns and
    ``e0`` the crank coordinate; ``C = [[M_dd, I, 0], [I, 0, 0], [0, 0, -g0]]``, so that
    ``L C L^T = L_D M_dd L_D^T + L_D L_Q^T + L_Q L_D^T - g0 e0 e0^T`` (module notes), and
    ``M''^-1 b = G^-1 b - G^-1 L (C^-1 + L^T G^-1 L)^-1 L^T G^-1 b`` with
    ``C^-1 = [[0, I, 0], [I, -M_dd, 0], [0, 0, -1/g0]]``.
    """
    data, Lcols, Mdd_all, b, out = borrowed((data, Lcols, Mdd_all, b, out))
    r = data.num_dof
    g0 = 1.0 / data.G_inv[0, 0]
    k = 11
    ws, meta = data.memory, data.layout
    L, GL = _w2(ws, meta, W_L), _w2(ws, meta, W_G_INV_L)
    col, res, Gb = _w1(ws, meta, W_COLUMN), _w1(ws, meta, W_G_INV_COLUMN), _w1(ws, meta, W_G_INV_B)
    cap, rhs = _w2(ws, meta, W_CAPACITANCE), _w2(ws, meta, W_CAPACITANCE_RHS)
    for a in range(r):
        for j in range(10):
            L[a, j] = Lcols[a, j]
    L[0, 10] = 1.0
    for j in range(k):
        for a in range(r):
            col[a] = L[a, j]
        _apply_Ginv(data, col, res)
        for a in range(r):
            GL[a, j] = res[a]
    _apply_Ginv(data, b, Gb)
    for a in range(k):
        for c in range(k):
            cap[a, c] = 0.0
    for a in range(5):
        cap[a, 5 + a] = 1.0
        cap[5 + a, a] = 1.0
        for c in range(5):
            cap[5 + a, 5 + c] = -Mdd_all[a, c]
    cap[10, 10] = -1.0 / g0
    for a in range(k):
        for c in range(k):
            acc = 0.0
            for e in range(r):
                acc += L[e, a] * GL[e, c]
            cap[a, c] += acc
    for a in range(k):
        acc = 0.0
        for e in range(r):
            acc += L[e, a] * Gb[e]
        rhs[a, 0] = acc
    _lu_solve_small(cap, rhs, k)
    for e in range(r):
        acc = Gb[e]
        for a in range(k):
            acc -= GL[e, a] * rhs[a, 0]
        out[e] = acc


@kernel(no_cpython_wrapper=True, inline="always")
def _dense_accelerations(phi, v, torque, data, out):
    """``v_dot`` under crank torque [N m] (eq. 4.61 solved by a dense Cholesky) into ``out``
    (r,). Status."""
    r = data.num_dof
    ws, meta = data.memory, data.layout
    rhs, mass, empty = _w1(ws, meta, W_RHS), _w2(ws, meta, W_MASS), _w2(ws, meta, W_EMPTY)
    status = _assemble(phi, v, data, mass, rhs, empty, empty, 0.0, empty)
    if status != 0:
        return status
    rhs[0] += torque
    if not cholesky_solve(mass, rhs, r, out):
        return SINGULAR
    return 0


@kernel(no_cpython_wrapper=True, inline="always")
def _structured_accelerations(phi, v, torque, data, out):
    """:func:`_dense_accelerations` by the Woodbury solve (:func:`_structured_solve`)."""
    ws, meta = data.memory, data.layout
    rhs, Lcols, Mdd = _w1(ws, meta, W_RHS), _w2(ws, meta, W_L_COLS), _w2(ws, meta, W_M_DD)
    empty = _w2(ws, meta, W_EMPTY)
    status = _assemble(phi, v, data, empty, rhs, Lcols, Mdd, 0.0, empty)
    if status != 0:
        return status
    rhs[0] += torque
    _structured_solve(data, Lcols, Mdd, rhs, out)
    return 0


# ---- right-hand sides of the integrators (eq. 4.67) ---------------------------------------------
@kernel(no_cpython_wrapper=True, inline="always")
def torque_rhs(x, torque, data, out, structured):
    """``x_dot = [v, v_dot]`` for ``x = [phi, v]`` (eq. 4.67) into ``out`` (2 r,). Status.

    ``structured``: the Woodbury solve (True, the model's ``G_inv`` is an array) or the dense
    Cholesky (False). It must be a constant where this is called, so that Numba drops the
    other solve before typing it: a dense model's code has no Woodbury solve in it (B6,
    ``bench/README.md``). Compiled code calls the four-bar's right-hand side through
    :func:`flexmech.integrators.dopri5.rhs_call` (``rhs=None``,
    :mod:`flexmech.mechanisms.fourbar.terms`), which passes the constant of the model's type."""
    r = data.num_dof
    x, data, out = borrowed((x, data, out))      # held by the caller for the call
    phi = x[:r]
    v = x[r:]
    acc = _w1(data.memory, data.layout, W_V_DOT)
    if structured:
        status = _structured_accelerations(phi, v, torque, data, acc)
    else:
        status = _dense_accelerations(phi, v, torque, data, acc)
    for a in range(r):
        out[a] = v[a]
        out[r + a] = acc[a]
    return status


@kernel
def _dense_torque_rhs(x, torque, fields, out):
    """:func:`torque_rhs` of a dense model from Python (:meth:`CompiledFourBar.torque_dynamics`;
    ``fields``: :attr:`CompiledFourBar.fields`)."""
    return torque_rhs(x, torque, MechanismData(*fields), out, False)


@kernel
def _structured_torque_rhs(x, torque, fields, out):
    """:func:`torque_rhs` of a model with the Woodbury solve from Python."""
    return torque_rhs(x, torque, MechanismData(*fields), out, True)


@kernel(inline="always")
def prescribed_rhs(x, theta2, rate, acc, data, out):
    """Elastic ``x_dot`` (``x = [q, q_dot]``) and the driving torque for a prescribed crank
    motion (as :meth:`FourBarModel.prescribed_accelerations`). Returns ``(status, torque)``."""
    x, data, out = borrowed((x, data, out))
    r = data.num_dof
    ne = r - 1
    ws, meta = data.memory, data.layout
    phi, v = _w1(ws, meta, W_PHI), _w1(ws, meta, W_V)
    phi[0] = theta2
    v[0] = rate
    for a in range(ne):
        phi[1 + a] = x[a]
        v[1 + a] = x[ne + a]
    mass, rhs, empty = _w2(ws, meta, W_MASS), _w1(ws, meta, W_RHS), _w2(ws, meta, W_EMPTY)
    status = _assemble(phi, v, data, mass, rhs, empty, empty, 0.0, empty)
    if status != 0:
        return status, math.nan
    m00 = mass[0, 0]
    m0e = _w1(ws, meta, W_M0E)
    Mee = _w2(ws, meta, W_M_EE)
    be = _w1(ws, meta, W_B_E)
    qdd = _w1(ws, meta, W_Q_DDOT)
    for a in range(ne):
        m0e[a] = mass[0, 1 + a]
    for a in range(ne):
        be[a] = rhs[1 + a] - mass[1 + a, 0] * acc
        for b in range(ne):
            Mee[a, b] = mass[1 + a, 1 + b]
    if ne and not cholesky_solve(Mee, be, ne, qdd):
        return SINGULAR, math.nan
    torque = m00 * acc - rhs[0]
    for a in range(ne):
        torque += m0e[a] * qdd[a]
        out[a] = x[ne + a]
        out[ne + a] = qdd[a]
    return 0, torque


# ---- terms of the NOC-LQG controller (eqs. 4.46, 6.3) -------------------------------------------
@kernel(no_cpython_wrapper=True)
def noc_crank_column_kernel(phi, data, col):
    """The crank column of ``N(phi)`` (eq. 3.75) on the dense rows: ``col (3, 3)`` = rows
    ``[p_x, p_y, theta]`` of crank, coupler, rocker (its curvature rows are zero). Status.

    A library of its own, not inlined into the NOC-LQG step. When it inlined the loop closure
    and the NOC, inlining it again in the step, and the step in the loop, cost 8.5 CPU-s of the
    cold closed loop; now that it calls :func:`_configure` it is small, and inlined it cost the
    loop as much as it saves (24.8 against 23.6 CPU-s, within the spread of one run each)."""
    phi, data, col = borrowed((phi, data, col))
    status, theta, R, Dn, Jinv, ERr, rq_top = _configuration(phi, data)
    if status != 0:
        return status
    for i in range(3):
        for a in range(3):
            col[i, a] = Dn[i, a, 0]
    return 0


@kernel
def noc_crank_column(phi, data, col):
    """:func:`noc_crank_column_kernel` from Python (compiled code calls that one)."""
    return noc_crank_column_kernel(phi, data, col)


@kernel(inline="always")
def rigid_motion_forces(theta2, rate, acc, data, w_dense, mass_out, rhs_out):
    """Decoupled forces ``w = M(Z) Z_ddot + h(Z, Z_dot)`` (eq. 4.46, ``f = 0``) of the rigid-body
    motion ``(theta2, rate, acc)`` with undeformed links, on the dense rows: ``w_dense (3, 3)`` =
    ``[f_x, f_y, moment]`` of crank, coupler, rocker (constraint forces included); and, from the
    same link terms, ``M'' (r, r)`` and ``rhs (r,)`` of eq. (4.61) at that undeformed state
    (:func:`coupled_terms`), which the linear Kalman predictor needs.

    Returns ``(status, torque)`` with ``torque = p^T N^T w`` [N m], the rigid inverse-dynamics
    torque (the constraint forces drop out, eq. 4.60). ``Z_ddot = N v_dot + N_dot v`` has no
    curvature components here (``q = q_dot = q_ddot = 0``), so the curvature rows of ``w`` do
    not enter ``N^T w`` through the crank column, whose curvature rows are zero; hence
    ``torque = (N^T w)_0 = M''_00 acc - rhs_0`` (row 0 of eq. 4.61 with ``v_dot = acc e0``).
    """
    r = data.num_dof
    ws, meta = data.memory, data.layout
    phi, v = _w1(ws, meta, W_PHI), _w1(ws, meta, W_V)
    for a in range(r):
        phi[a] = 0.0
        v[a] = 0.0
    phi[0] = theta2
    v[0] = rate
    empty = _w2(ws, meta, W_EMPTY)
    status = _assemble(phi, v, data, mass_out, rhs_out, empty, empty, acc, w_dense)
    if status != 0:
        return status, math.nan
    return 0, mass_out[0, 0] * acc - rhs_out[0]
