"""Normal modes (Sec. 2.3) against closed forms and tabulated eigenvalues."""

import numpy as np
import pytest

from flexmech.beams import BeamProperties, NormalModeBeam, eigenvalues

PROPS = BeamProperties(1.0, 0.6697, 14.8535)


def test_eigenvalues_match_tables():
    # Clamped-free roots of cos z cosh z = -1 as tabulated (Blevins, Formulas for natural
    # frequency and mode shape, Table 8-1): 1.87510407, 4.69409113, 7.85475744, 10.99554073.
    np.testing.assert_allclose(eigenvalues("clamped-free", 4),
                               [1.87510407, 4.69409113, 7.85475744, 10.99554073], atol=1e-8)
    # Large-order asymptote (2r - 1) pi / 2 to within e^{-z}.
    z = eigenvalues("clamped-free", 20)[-1]
    assert z == pytest.approx((2 * 20 - 1) * np.pi / 2, abs=1e-12)
    np.testing.assert_allclose(eigenvalues("pinned-pinned", 3), np.pi * np.arange(1, 4))


@pytest.mark.parametrize("boundary", ["clamped-free", "pinned-pinned"])
def test_modes_are_mass_normalized_and_orthogonal(boundary):
    beam = NormalModeBeam(PROPS, boundary, 10)
    G = beam.integrate(0, 0, PROPS.mass_at)   # eq. (2.28)
    K = beam.integrate(2, 2, PROPS.rigidity_at)   # eq. (2.29)
    np.testing.assert_allclose(G, np.eye(10), atol=1e-10)
    np.testing.assert_allclose(K, np.diag(beam.frequencies() ** 2),
                               atol=1e-10 * beam.frequencies()[-1] ** 2)


def test_boundary_conditions_hold():
    L = PROPS.length
    cf = NormalModeBeam(PROPS, "clamped-free", 12)
    scale = np.abs(cf.shape(0.0, 2))
    for d, x in ((0, 0.0), (1, 0.0), (2, L), (3, L)):
        assert np.all(np.abs(cf.shape(x, d)) < 1e-9 * scale * (cf.beta_L / L) ** (d - 2) + 1e-12)
    pp = NormalModeBeam(PROPS, "pinned-pinned", 5)
    for d, x in ((0, 0.0), (0, L), (2, 0.0), (2, L)):
        assert np.all(np.abs(pp.shape(x, d)) < 1e-9 * np.abs(pp.shape(0.0, 1)).max() * 10)


def test_frequencies_closed_form():
    # eq. (2.27): omega_r = (r pi)^2 sqrt(EI / (m L^4)) for pinned-pinned
    beam = NormalModeBeam(PROPS, "pinned-pinned", 3)
    np.testing.assert_allclose(beam.frequencies(),
                               (np.pi * np.arange(1, 4)) ** 2 * np.sqrt(14.8535 / 0.6697))


def test_clamped_free_shapes_stay_finite_and_orthonormal_past_the_226th_mode():
    """cosh(beta_L) overflows beyond the 226th clamped-free mode; the shapes are written with
    e^-beta_L only. Reference: the mass-orthonormality of eq. (2.24) and int EI Y''^2 = w^2,
    by Gauss-Legendre quadrature fine enough for the 300th mode's wavelength."""
    import numpy as np

    from flexmech.beams import BeamProperties, NormalModeBeam

    p = BeamProperties(length=1.0, mass_per_length=0.6697, flexural_rigidity=14.8535)
    beam = NormalModeBeam(p, modes=300)
    g, w = np.polynomial.legendre.leggauss(12)
    edges = np.linspace(0.0, 1.0, 3001)
    half = (edges[1:, None] - edges[:-1, None]) / 2
    x = ((edges[:-1, None] + edges[1:, None]) / 2 + half * g).ravel()
    weights = (half * w).ravel()
    Y, Y2 = beam.shape(x), beam.shape(x, 2)
    mass = (Y * weights[:, None]).T @ Y * p.mass_per_length
    stiffness = np.diag((Y2 * weights[:, None]).T @ Y2) * p.flexural_rigidity
    assert np.all(np.isfinite(beam.Lambda))
    assert np.max(np.abs(mass - np.eye(300))) < 1e-11
    assert np.max(np.abs(stiffness / np.asarray(beam.frequencies()) ** 2 - 1)) < 1e-11
