"""Cubic-spline discretization with nodal curvatures as coordinates (Sec. 2.4).

On each interval ``x_r <= x <= x_{r+1}`` the deflection is the cubic of eq. (2.33) with the
coefficients (2.34)-(2.37) written in terms of nodal displacements ``u_r`` and curvatures
``u''_r``. Slope continuity at the interior nodes gives the ``n - 2`` equations (2.39); the
boundary conditions close the system, and the displacements follow from the curvatures,
``u = T u''`` (eqs. 2.47, 2.59). The generalized coordinates ``q`` are curvatures, which strain
gauges measure directly:

* pinned-pinned: ``q = [u''_2 .. u''_{n-1}]``, ``u_1 = u_n = u''_1 = u''_n = 0`` (eqs. 2.40-2.47);
* clamped-free: ``q = [u''_1 .. u''_{n-1}]``, ``u_1 = u'_1 = 0`` (eqs. 2.48-2.49) and at the free
  end ``u''_n = 0``.

Correction to the thesis (free end). Eqs. (2.50)-(2.53) as printed impose zero *shear* on the
last interval, ``u''_n = u''_{n-1}``. That contradicts the thesis itself twice: its matrix
``A_c`` (eq. 2.55), whose last row ``[.. alpha_{n-2}, 2 alpha'_{n-2}]`` is what slope continuity
at node ``n-1`` gives only when ``u''_n = 0``, and its published LQ gain (eq. 5.35). With
``u''_n = 0`` (zero bending moment, the natural spline end) the Table 5.1 gain is reproduced to
0.02 % per entry; with the printed zero-shear condition the fifth entry is 118.4 instead of 64.43
(tests/beams/test_splines.py::test_free_end_condition_matches_published_gain). The moment
condition is also the physically sound one: a cubic spline has only one free parameter per end
and the free end's natural condition of lowest order is the moment. The zero-shear condition is
kept as ``free_end="zero-shear"`` so the discrepancy can be reproduced.

Matrices (Sec. 4.3.3, Tables 4.1-4.2), each ``int_0^L w(x) Phi^(a)(x)^T Phi^(b)(x) dx`` with the
row vector of shape functions ``Phi(x) = s_r(x)^T Delta_r`` (eq. 2.65), evaluated by
Gauss-Legendre quadrature exact for the polynomial degree involved:

* ``Gamma = int m Phi^T Phi`` (mass, eq. 4.91),
* ``Omega = int EI Phi''^T Phi''`` (stiffness, eq. 4.92),
* ``Lambda`` (damping, ``D = 1/2 q_dot^T Lambda q_dot``): ``int c Phi'^T Phi'`` for the thesis'
  slope-rate model ``D = 1/2 int c u_xt^2`` (eqs. 4.3, 4.29), ``eta Omega`` for Kelvin-Voigt,
  ``Gamma Phi diag(2 zeta omega) Phi^T Gamma`` for modal damping (:mod:`flexmech.beams.damping`),
* ``Upsilon = int Phi'^T Phi'`` (axial shortening ``s = 1/2 q^T Upsilon q``, eqs. 3.5-3.9),
* ``Theta = Phi(L)^T Phi(L)`` (squared end deflection ``u(L)^2 = q^T Theta q``, eq. 3.10).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from flexmech.beams.damping import modal_damping_matrix
from flexmech.beams.properties import BeamProperties, check_boundary
from flexmech.errors import ConfigError, field_error
from flexmech.limits import MAX_SPLINE_NODES

FREE_END_CONDITIONS = ("zero-moment", "zero-shear")
_FEWER_NODES = ("the lowest frequencies have converged to 1e-9 by 100 nodes (flexmech beam "
                "--nodes 100); use fewer")


def node_positions(length: float, nodes: int | Sequence[float]) -> np.ndarray:
    """Node abscissae [m]: ``nodes`` equally spaced points on [0, L], or the given positions.

    Given positions must start at 0, end at ``length`` and increase strictly.
    """
    if isinstance(nodes, (int, np.integer)) and not isinstance(nodes, bool):
        if nodes < 3:
            raise ConfigError(field_error("nodes", "must be an integer >= 3", nodes,
                                          "a cubic spline needs at least three supporting points"))
        if nodes > MAX_SPLINE_NODES:
            raise ConfigError(field_error("nodes", f"must be at most {MAX_SPLINE_NODES} "
                                          "(flexmech.limits)", nodes, _FEWER_NODES))
        return np.linspace(0.0, length, int(nodes))
    if len(nodes) > MAX_SPLINE_NODES:
        raise ConfigError(field_error("nodes", f"must hold at most {MAX_SPLINE_NODES} positions "
                                      "(flexmech.limits)", len(nodes), _FEWER_NODES))
    try:
        x = np.asarray(nodes, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(field_error("nodes", "must be a count or a list of positions [m]",
                                      nodes)) from None
    problems = []
    if x.ndim != 1 or x.size < 3:
        problems.append(field_error("nodes", "must hold at least 3 positions", list(np.ravel(x))))
    elif not np.all(np.isfinite(x)):
        problems.append(field_error("nodes", "must be finite", x.tolist()))
    else:
        if abs(x[0]) > 1e-12 * length or abs(x[-1] - length) > 1e-12 * length:
            problems.append(field_error("nodes", f"must start at 0 and end at the length {length}",
                                        x.tolist()))
        if np.any(np.diff(x) <= 0):
            problems.append(field_error("nodes", "must increase strictly", x.tolist()))
    if problems:
        raise ConfigError(problems)
    x = x.copy()
    x[0], x[-1] = 0.0, float(length)
    return x


@dataclass(frozen=True)
class CubicSplineBeam:
    """A beam discretized by cubic splines whose coordinates are nodal curvatures.

    Parameters
    ----------
    properties : BeamProperties
        Length, mass per length, flexural rigidity, damping model and its parameter.
    boundary : {"clamped-free", "pinned-pinned"}
        End conditions; the clamped end (or the first pin) is at ``x = 0``.
    nodes : int or sequence of float
        Number of equally spaced supporting points (>= 3), or their abscissae [m].
    free_end : {"zero-moment", "zero-shear"}
        Clamped-free only: the free-end condition. ``"zero-moment"`` (``u''_n = 0``) is the one
        that reproduces the thesis' results; see the module docstring.
    quadrature_points : int
        Gauss points per interval; 6 is exact for integrands up to degree 11.
    """

    properties: BeamProperties
    boundary: str = "clamped-free"
    nodes: int | tuple[float, ...] = 5
    free_end: str = "zero-moment"
    quadrature_points: int = 6
    x: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        check_boundary(self.boundary)
        if self.free_end not in FREE_END_CONDITIONS:
            raise ConfigError(field_error("free_end", f"must be one of {FREE_END_CONDITIONS}",
                                          self.free_end))
        nodes = self.nodes if isinstance(self.nodes, int) else tuple(float(v) for v in self.nodes)
        object.__setattr__(self, "nodes", nodes)
        object.__setattr__(self, "x", node_positions(self.properties.length, nodes))

    # ------------------------------------------------------------------ sizes and maps
    @property
    def num_nodes(self) -> int:
        return int(self.x.size)

    @property
    def num_coordinates(self) -> int:
        """Number of curvature coordinates: n - 1 (clamped-free) or n - 2 (pinned-pinned)."""
        return self.num_nodes - (1 if self.boundary == "clamped-free" else 2)

    @property
    def coordinate_nodes(self) -> np.ndarray:
        """Indices (0-based) of the nodes whose curvatures are the coordinates."""
        if self.boundary == "clamped-free":
            return np.arange(self.num_nodes - 1)
        return np.arange(1, self.num_nodes - 1)

    @cached_property
    def _nodal_maps(self) -> tuple[np.ndarray, np.ndarray]:
        """(U, K): nodal displacements ``U q`` and nodal curvatures ``K q``, each (n, nq)."""
        x = self.x
        n = x.size
        h = np.diff(x)
        nq = self.num_coordinates
        K = np.zeros((n, nq))
        K[self.coordinate_nodes, np.arange(nq)] = 1.0
        # Unknown displacements: u_2..u_n (clamped-free) or u_2..u_{n-1} (pinned-pinned).
        unknown = np.arange(1, n) if self.boundary == "clamped-free" else np.arange(1, n - 1)
        col = {node: j for j, node in enumerate(unknown)}
        extra_k = self.boundary == "clamped-free" and self.free_end == "zero-shear"
        # Rows: equations linear in (unknown u, [u''_n if zero-shear]) = -(terms in q).
        nun = unknown.size + (1 if extra_k else 0)
        lhs = np.zeros((nun, nun))
        rhs = np.zeros((nun, nq))

        def add_curvature(row: int, node: int, coef: float) -> None:
            if extra_k and node == n - 1:
                lhs[row, -1] += coef
            else:
                rhs[row] -= coef * K[node]

        def add_displacement(row: int, node: int, coef: float) -> None:
            if node in col:
                lhs[row, col[node]] += coef

        row = 0
        if self.boundary == "clamped-free":
            # Eq. (2.49): zero slope at x = 0 with u_1 = 0.
            add_curvature(row, 0, 2 * h[0])
            add_curvature(row, 1, h[0])
            add_displacement(row, 1, -6 / h[0])
            row += 1
        for r in range(1, n - 1):
            # Eq. (2.39): slope continuity at interior node r.
            add_curvature(row, r - 1, h[r - 1])
            add_curvature(row, r, 2 * (h[r - 1] + h[r]))
            add_curvature(row, r + 1, h[r])
            add_displacement(row, r - 1, -6 / h[r - 1])
            add_displacement(row, r, 6 * (1 / h[r - 1] + 1 / h[r]))
            add_displacement(row, r + 1, -6 / h[r])
            row += 1
        if extra_k:
            # Printed eq. (2.53): u''_n = u''_{n-1} (zero shear on the last interval).
            lhs[row, -1] = 1.0
            rhs[row] = K[n - 2]
        solution = np.linalg.solve(lhs, rhs)
        U = np.zeros((n, nq))
        U[unknown] = solution[: unknown.size]
        if extra_k:
            K[n - 1] = solution[-1]
        return U, K

    @property
    def nodal_displacement(self) -> np.ndarray:
        """(n, nq) map from curvatures to the displacements at every node [m per 1/m]."""
        return self._nodal_maps[0]

    @property
    def nodal_curvature(self) -> np.ndarray:
        """(n, nq) map from coordinates to the curvature at every node (identity rows + ends)."""
        return self._nodal_maps[1]

    @property
    def T(self) -> np.ndarray:
        """Curvature-to-displacement matrix of eqs. (2.47) / (2.59).

        Maps ``q`` to ``[u_2..u_n]`` (clamped-free) or ``[u_2..u_{n-1}]`` (pinned-pinned).
        """
        U = self.nodal_displacement
        return U[1:] if self.boundary == "clamped-free" else U[1:-1]

    @cached_property
    def Delta(self) -> np.ndarray:
        """(n-1, 4, nq): ``u(x) = s_r(x)^T Delta_r q`` on interval r (eqs. 2.62-2.66)."""
        U, K = self._nodal_maps
        h = np.diff(self.x)[:, None]
        A = (K[1:] - K[:-1]) / (6 * h)                      # eq. (2.34)
        B = K[:-1] / 2                                       # eq. (2.35)
        C = (U[1:] - U[:-1]) / h - h * (K[1:] + 2 * K[:-1]) / 6  # eq. (2.36)
        D = U[:-1]                                           # eq. (2.37)
        return np.stack([A, B, C, D], axis=1)

    # ------------------------------------------------------------------ shape functions
    def interval_of(self, x: np.ndarray) -> np.ndarray:
        """Index r of the interval [x_r, x_{r+1}] holding each position (last interval closed)."""
        return np.clip(np.searchsorted(self.x, x, side="right") - 1, 0, self.num_nodes - 2)

    def shape(self, x: float | np.ndarray, derivative: int = 0) -> np.ndarray:
        """Shape functions ``Phi^(d)(x)``, shape (..., nq): ``u^(d)(x) = Phi^(d)(x) q``.

        ``derivative`` 0 gives deflection [m per coordinate], 1 slope, 2 curvature, 3 its rate.
        """
        xa = np.asarray(x, dtype=float)
        r = self.interval_of(xa)
        xi = xa - self.x[r]
        one, zero = np.ones_like(xi), np.zeros_like(xi)
        basis = {
            0: (xi**3, xi**2, xi, one),
            1: (3 * xi**2, 2 * xi, one, zero),
            2: (6 * xi, 2 * one, zero, zero),
            3: (6 * one, zero, zero, zero),
        }[derivative]
        s = np.stack(basis, axis=-1)                  # (..., 4)
        return np.einsum("...k,...kq->...q", s, self.Delta[r])

    @cached_property
    def _quadrature(self) -> tuple[np.ndarray, np.ndarray]:
        g, w = np.polynomial.legendre.leggauss(self.quadrature_points)
        a, b = self.x[:-1, None], self.x[1:, None]
        points = (a + b) / 2 + (b - a) / 2 * g
        weights = (b - a) / 2 * w
        return points.ravel(), weights.ravel()

    def integrate(self, left: int, right: int,
                  weight: Callable[[np.ndarray], np.ndarray] | None = None,
                  upper: float | None = None) -> np.ndarray:
        """``int_0^upper w(x) Phi^(left)(x)^T Phi^(right)(x) dx``, an (nq, nq) matrix.

        ``upper`` defaults to the length; a partial upper limit gives e.g. the shortening
        ``s(x) = 1/2 q^T (int_0^x Phi'^T Phi') q`` of eq. (4.10).
        """
        points, weights = self._quadrature_to(upper)
        wx = weights if weight is None else weights * weight(points)
        return (self.shape(points, left) * wx[:, None]).T @ self.shape(points, right)

    def integrate_vector(self, derivative: int,
                         weight: Callable[[np.ndarray], np.ndarray] | None = None) -> np.ndarray:
        """``int_0^L w(x) Phi^(d)(x) dx``, an (nq,) vector (e.g. ``gamma = int m x Phi``)."""
        points, weights = self._quadrature
        wx = weights if weight is None else weights * weight(points)
        return wx @ self.shape(points, derivative)

    def _quadrature_to(self, upper: float | None) -> tuple[np.ndarray, np.ndarray]:
        if upper is None or upper >= self.x[-1]:
            return self._quadrature
        g, w = np.polynomial.legendre.leggauss(self.quadrature_points)
        edges = np.concatenate([self.x[self.x < upper], [upper]])
        a, b = edges[:-1, None], edges[1:, None]
        return ((a + b) / 2 + (b - a) / 2 * g).ravel(), ((b - a) / 2 * w).ravel()

    # ------------------------------------------------------------------ matrices
    @cached_property
    def Gamma(self) -> np.ndarray:
        """Mass matrix ``int m Phi^T Phi dx`` (eq. 4.91) [kg m^2 ... per curvature^2]."""
        return _sym(self.integrate(0, 0, self.properties.mass_at))

    @cached_property
    def Omega(self) -> np.ndarray:
        """Stiffness matrix ``int EI Phi''^T Phi'' dx`` (eq. 4.92)."""
        return _sym(self.integrate(2, 2, self.properties.rigidity_at))

    @cached_property
    def Lambda(self) -> np.ndarray:
        """Damping matrix of the beam's ``damping_model``, :meth:`damping_matrix` with ``Gamma``."""
        return self.damping_matrix()

    def damping_matrix(self, mass: np.ndarray | None = None) -> np.ndarray:
        """``Lambda`` with ``D = 1/2 q_dot^T Lambda q_dot`` for ``properties.damping_model``, (nq, nq).

        * ``"slope-rate"``: ``int c Phi'^T Phi' dx`` from ``D = 1/2 int c u_xt^2`` (eqs. 4.3, 4.29);
        * ``"kelvin-voigt"``: ``eta Omega`` from ``D = 1/2 int eta EI u_xxt^2``;
        * ``"modal"``: ``M Phi diag(2 zeta omega_k) Phi^T M`` on the modes of ``(Omega, M)``.

        ``mass`` is the ``M`` of the modal model (default ``Gamma``; a link passes its ``Gamma``
        with its joint masses); the other models do not read it.
        """
        props = self.properties
        if props.damping_model == "kelvin-voigt":
            return props.kelvin_voigt_time * self.Omega
        if props.damping_model == "modal":
            return modal_damping_matrix(self.Gamma if mass is None else mass, self.Omega,
                                        props.modal_damping_ratio)
        return _sym(self.integrate(1, 1, props.damping_at))

    @cached_property
    def Upsilon(self) -> np.ndarray:
        """Shortening matrix ``int_0^L Phi'^T Phi' dx``: end shortening ``s = q^T Upsilon q / 2``
        (eqs. 3.8-3.9)."""
        return _sym(self.integrate(1, 1))

    @cached_property
    def Theta(self) -> np.ndarray:
        """``Phi(L)^T Phi(L)``: squared end deflection ``u(L)^2 = q^T Theta q`` (eq. 3.10)."""
        tip = self.shape(self.properties.length)
        return np.outer(tip, tip)

    def shortening_matrix(self, x: float) -> np.ndarray:
        """``int_0^x Phi'^T Phi' dx``: shortening at ``x`` is ``q^T (.) q / 2`` (eq. 4.10)."""
        return self.shortening_matrices(np.array([float(x)]))[0]

    def shortening_matrices(self, xs: np.ndarray) -> np.ndarray:
        """:meth:`shortening_matrix` at every position of ``xs`` (in ``[0, L]``), (K, nq, nq).

        ``S(x)`` is the sum of the whole intervals left of ``x`` (prefix sums) and the part
        ``[x_r, x]`` of its own, each by the Gauss rule of :meth:`integrate`, which is exact
        here: ``Phi'`` is quadratic on an interval. For the 96 points of a 17-node link this
        takes 0.9 ms, where an :meth:`integrate` for each point took 31 ms (the same matrices
        to 1.1e-15 relative), twice in a warm closed-loop command of ~1.4 s (the truth plant's
        two shortening links)."""
        xs = np.asarray(xs, dtype=float)
        g, w = np.polynomial.legendre.leggauss(self.quadrature_points)

        def gram(a: np.ndarray, b: np.ndarray) -> np.ndarray:
            """``int_a^b Phi'^T Phi'`` over parts of one interval each, (len(a), nq, nq)."""
            points = (a + b)[:, None] / 2 + (b - a)[:, None] / 2 * g
            slope = self.shape(points, 1)                               # (n, G, nq)
            return np.einsum("ng,nga,ngb->nab", (b - a)[:, None] / 2 * w, slope, slope)

        whole = gram(self.x[:-1], self.x[1:])
        prefix = np.concatenate([np.zeros((1,) + whole.shape[1:]), np.cumsum(whole, axis=0)])
        r = self.interval_of(xs)
        return _sym(prefix[r] + gram(self.x[r], xs))

    def frequencies(self) -> np.ndarray:
        """Elastic natural frequencies of the beam alone [rad/s], ascending (Gamma, Omega)."""
        return natural_frequencies(self.Gamma, self.Omega)


def _sym(matrix: np.ndarray) -> np.ndarray:
    """The symmetric part of a matrix, or of each of a stack of them."""
    return 0.5 * (matrix + np.swapaxes(matrix, -1, -2))


def natural_frequencies(mass: np.ndarray, stiffness: np.ndarray) -> np.ndarray:
    """Square roots of the generalized eigenvalues of (stiffness, mass) [rad/s], ascending.

    Rigid-body modes (the null space of ``stiffness``: its eigenvalues below ``n eps`` times
    its largest) are returned as 0. The elastic problem on the mass-orthogonal complement of
    that null space is solved twice: in the inverse form ``M y = mu K y``, ``lambda = 1 / mu``,
    which factors the well-conditioned ``K`` and keeps the *lowest* eigenvalues to a relative
    accuracy of ~``eps lambda / lambda_min``, and in the direct form ``K y = lambda M y``, which
    factors ``M`` and keeps the *highest* to ~``eps lambda_max / lambda``. Each eigenvalue is
    taken from the form that resolves it (below / above the geometric mean of the extremes), so
    none loses more than ~``eps sqrt(lambda_max / lambda_min)``.

    The direct form alone is what ``eigh(K, M)`` gives: with curvature coordinates ``M`` is
    ill-conditioned (``cond ~ n^4``: 4e10 at 200 nodes), and the lowest eigenvalue of a
    200-node clamped-free beam comes out with a relative error of 2e-8 (1.7e-4 at 1600 nodes);
    a rigid-body threshold relative to the largest eigenvalue then also took the true first
    eigenvalue for zero beyond ~185 nodes. Checked against the closed-form clamped-free and
    pinned-pinned frequencies (tests/beams/test_splines.py).
    """
    import scipy.linalg

    K = 0.5 * (stiffness + stiffness.T)
    M = 0.5 * (mass + mass.T)
    n = K.shape[0]
    k_eig, k_vec = scipy.linalg.eigh(K)
    null = np.abs(k_eig) <= n * np.finfo(float).eps * max(float(np.max(np.abs(k_eig))), 1e-300)
    rigid = int(np.count_nonzero(null))
    if rigid:
        if rigid == n:
            return np.zeros(n)
        Z = scipy.linalg.null_space(k_vec[:, null].T @ M)   # mass-orthogonal to the null space
        K, M = _sym(Z.T @ K @ Z), _sym(Z.T @ M @ Z)
    direct = scipy.linalg.eigh(K, M, eigvals_only=True)
    inverse = np.sort(1.0 / scipy.linalg.eigh(M, K, eigvals_only=True))
    low, high = inverse[0], direct[-1]
    split = np.sqrt(low * high) if low > 0 and high > 0 else np.inf
    eig = np.where(inverse <= split, inverse, direct)
    return np.concatenate([np.zeros(rigid), np.sqrt(np.clip(np.sort(eig), 0.0, None))])
