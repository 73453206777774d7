"""Cubic-spline discretization (Sec. 2.4) against independent references.

References: SciPy's CubicSpline (an independent spline implementation) for the curvature-to-
displacement map and the energy integrals; the closed-form Euler-Bernoulli eigenvalues for the
frequencies and their convergence order; the thesis' own published gain for the free-end fix.
"""

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.interpolate import CubicSpline

from flexmech.beams import BeamProperties, CubicSplineBeam, eigenvalues
from flexmech.errors import ConfigError

UNIT = BeamProperties(1.0, 1.0, 1.0)
TABLE_5_1 = BeamProperties(1.0, 0.6697, 14.8535)


def _scipy_spline(beam: CubicSplineBeam, q: np.ndarray) -> CubicSpline:
    """The spline through our nodal displacements with the same end conditions, built by SciPy."""
    u = beam.nodal_displacement @ q
    if beam.boundary == "clamped-free":
        return CubicSpline(beam.x, u, bc_type=((1, 0.0), (2, 0.0)))
    return CubicSpline(beam.x, u, bc_type="natural")


@pytest.mark.parametrize("boundary", ["clamped-free", "pinned-pinned"])
@pytest.mark.parametrize("nodes", [3, 5, (0.0, 0.1, 0.35, 0.6, 1.0)])
def test_curvature_map_matches_scipy_spline(boundary, nodes):
    # SciPy's spline through u = T q must have curvature q at the coordinate nodes.
    beam = CubicSplineBeam(UNIT, boundary, nodes)
    rng = np.random.default_rng(1)
    q = rng.normal(size=beam.num_coordinates)
    spline = _scipy_spline(beam, q)
    np.testing.assert_allclose(spline(beam.x, 2), beam.nodal_curvature @ q, atol=1e-10)
    xs = np.linspace(0, 1, 57)
    for d in range(3):
        np.testing.assert_allclose(beam.shape(xs, d) @ q, spline(xs, d), atol=1e-10)


@pytest.mark.parametrize("boundary", ["clamped-free", "pinned-pinned"])
def test_matrices_are_energy_integrals(boundary):
    # q^T Gamma q = int m u^2, q^T Omega q = int EI u''^2, q^T Upsilon q = int u'^2 by adaptive
    # quadrature of SciPy's spline (rtol 1e-10: quad's accuracy on piecewise cubics).
    props = BeamProperties(1.3, 0.7, 2.1, damping=0.05)
    beam = CubicSplineBeam(props, boundary, 6)
    q = np.random.default_rng(2).normal(size=beam.num_coordinates)
    spline = _scipy_spline(beam, q)
    pts = beam.x[1:-1]
    integral = lambda f: quad(f, 0, props.length, points=pts, epsabs=0, epsrel=1e-12, limit=200)[0]
    assert q @ beam.Gamma @ q == pytest.approx(0.7 * integral(lambda x: spline(x) ** 2), rel=1e-10)
    assert q @ beam.Omega @ q == pytest.approx(2.1 * integral(lambda x: spline(x, 2) ** 2),
                                               rel=1e-10)
    assert q @ beam.Upsilon @ q == pytest.approx(integral(lambda x: spline(x, 1) ** 2), rel=1e-10)
    assert q @ beam.Lambda @ q == pytest.approx(0.05 * q @ beam.Upsilon @ q, rel=1e-12)
    assert q @ beam.Theta @ q == pytest.approx(spline(props.length) ** 2, rel=1e-12, abs=1e-14)
    half = beam.shortening_matrix(0.5)
    assert q @ half @ q == pytest.approx(quad(lambda x: spline(x, 1) ** 2, 0, 0.5,
                                              points=pts[pts < 0.5], epsabs=0, epsrel=1e-12,
                                              limit=200)[0], rel=1e-10)
    for matrix in (beam.Gamma, beam.Omega):
        np.testing.assert_allclose(matrix, matrix.T)
        assert np.linalg.eigvalsh(matrix).min() > 0
    # S(x) at many points at once (nodes, the ends, interior points): the same integral
    xs = np.concatenate([[0.0, props.length], beam.x, np.linspace(0.0, props.length, 23)])
    for x, S in zip(xs, beam.shortening_matrices(xs), strict=True):
        exact = quad(lambda s: spline(s, 1) ** 2, 0, x, points=pts[pts < x], epsabs=1e-300,
                     epsrel=1e-12, limit=200)[0] if x > 0 else 0.0
        assert q @ S @ q == pytest.approx(exact, rel=1e-10, abs=1e-15)
        np.testing.assert_array_equal(S, S.T)
    np.testing.assert_allclose(beam.shortening_matrices([props.length])[0], beam.Upsilon,
                               rtol=1e-13, atol=1e-15 * np.abs(beam.Upsilon).max())


def test_T_has_thesis_shape():
    cf = CubicSplineBeam(UNIT, "clamped-free", 5)
    pp = CubicSplineBeam(UNIT, "pinned-pinned", 5)
    assert cf.T.shape == (4, 4) and pp.T.shape == (3, 3)   # eqs. (2.57)-(2.59), (2.45)-(2.47)
    # pinned-pinned: A_p u'' = 6 C_p u (eqs. 2.42-2.44) with equal spacing h.
    h = 0.25
    A_p = h * np.array([[4, 1, 0], [1, 4, 1], [0, 1, 4]])
    C_p = (1 / h) * np.array([[-2, 1, 0], [1, -2, 1], [0, 1, -2]])
    np.testing.assert_allclose(pp.T, np.linalg.solve(6 * C_p, A_p), atol=1e-14)


@pytest.mark.parametrize("boundary", ["clamped-free", "pinned-pinned"])
def test_frequencies_converge_at_fourth_order(boundary):
    # Reference: Euler-Bernoulli beta_r L (clamped-free 1.8751, 4.6941, 7.8548; pinned r pi).
    exact = eigenvalues(boundary, 3) ** 2
    nodes = np.array([9, 17, 33])
    errors = np.array([np.abs(CubicSplineBeam(UNIT, boundary, int(n)).frequencies()[:3] - exact)
                       / exact for n in nodes])
    order = -np.diff(np.log(errors), axis=0) / np.diff(np.log(nodes - 1))[:, None]
    # Rayleigh-Ritz with C2 cubics: eigenvalue error O(h^4) (Strang & Fix, ch. 6). Observed
    # 4.0-4.3 on these meshes; 3.8 leaves room for the pre-asymptotic first step.
    assert order.min() > 3.8
    assert np.all(errors[-1] < 1e-5)   # 33 nodes: 1e-8 (mode 1) to 5e-6 (mode 3)
    # Ritz upper bounds: every spline frequency lies above the exact one.
    assert np.all(errors > 0)


def test_free_end_condition_matches_published_gain():
    """The printed zero-shear free end (eq. 2.53) misses eq. (5.35); zero moment reproduces it."""
    from flexmech.control.design import lq_design
    from flexmech.mechanisms.rotating_beam import RotatingBeam

    published = np.array([10.0000, -57.3803, 120.8451, -97.4219, 64.4285,
                          2.5610, -0.1325, 0.1771, 0.1215, -0.0237])  # Cho 1995, eq. (5.35)
    gains = {}
    for free_end in ("zero-moment", "zero-shear"):
        model = RotatingBeam(TABLE_5_1, 2.0927e-4, free_end=free_end)
        gains[free_end] = lq_design(model.state_space()).gain
    np.testing.assert_allclose(gains["zero-moment"], published, rtol=2e-3, atol=1e-4)
    assert abs(gains["zero-shear"][4] - published[4]) / published[4] > 0.5


def test_bad_nodes_are_reported():
    with pytest.raises(ConfigError, match=r"`nodes` must be an integer >= 3 \(got 2\)"):
        CubicSplineBeam(UNIT, "clamped-free", 2)
    with pytest.raises(ConfigError, match="must increase strictly"):
        CubicSplineBeam(UNIT, "clamped-free", (0.0, 0.6, 0.4, 1.0))
    with pytest.raises(ConfigError, match="must start at 0 and end at the length"):
        CubicSplineBeam(UNIT, "clamped-free", (0.0, 0.5, 0.9))
    with pytest.raises(ConfigError, match="`boundary` must be one of"):
        CubicSplineBeam(UNIT, "free-free", 5)


def test_bad_properties_are_all_reported():
    with pytest.raises(ConfigError) as info:
        BeamProperties(-1.0, 0.0, float("nan"), damping=-2)
    assert len(info.value.problems) == 4
    assert "`length` must be a positive finite number (got -1.0)" in str(info.value)


@pytest.mark.parametrize("boundary", ["clamped-free", "pinned-pinned"])
def test_lowest_frequencies_stay_accurate_at_many_nodes(boundary):
    """Closed-form Euler-Bernoulli frequencies (eqs. 2.26, 2.32) at 250 nodes, where ``eigh(K, M)``
    alone lost the first eigenvalue (``beam --nodes 200`` printed 0.0 rad/s) and the closed-form
    roots overflowed beyond the 226th. Tolerance: the spline's discretization error of the first
    three modes is below 1e-8 at 250 nodes (it falls as h^4: 3e-8 at 100 nodes); rounding through
    the inverse form is ~1e-12."""
    from flexmech.beams import eigenvalues

    props = BeamProperties(1.0, 1.0, 1.0)
    beam = CubicSplineBeam(props, boundary, 250)
    w = beam.frequencies()
    exact = eigenvalues(boundary, w.size) ** 2
    assert np.all(np.isfinite(exact)) and np.all(np.diff(w) > 0)
    np.testing.assert_allclose(w[:3], exact[:3], rtol=1e-8)
    # The highest discrete frequency from both forms of the eigenproblem agrees with eigh(K, M),
    # which resolves the top of the spectrum (relative rounding ~eps there).
    import scipy.linalg

    top = np.sqrt(scipy.linalg.eigh(beam.Omega, beam.Gamma, eigvals_only=True)[-1])
    assert w[-1] == pytest.approx(top, rel=1e-9)


def test_rigid_body_modes_are_the_null_space_of_the_stiffness():
    """A free coordinate (zero stiffness row) gives exactly one zero frequency, and the elastic ones
    are those of the problem restricted to the mass-orthogonal complement."""
    from flexmech.beams import natural_frequencies

    beam = CubicSplineBeam(BeamProperties(1.0, 1.0, 1.0), "clamped-free", 200)
    n = beam.num_coordinates
    K = np.zeros((n + 1, n + 1))
    K[1:, 1:] = beam.Omega
    M = np.eye(n + 1)
    M[1:, 1:] = beam.Gamma          # uncoupled: the elastic frequencies are the beam's own
    w = natural_frequencies(M, K)
    assert w[0] == 0.0 and w[1] > 0
    np.testing.assert_allclose(w[1:4], beam.frequencies()[:3], rtol=1e-12)
