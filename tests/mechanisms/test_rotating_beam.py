"""Rotating flexible beam (Sec. 4.3) against the exact hub-beam frequencies and eq. (5.35)."""

import numpy as np
import pytest
from scipy.interpolate import CubicSpline
from scipy.optimize import brentq

from flexmech.beams import BeamProperties
from flexmech.control.design import lq_design
from flexmech.io.config import load_config
from flexmech.mechanisms.rotating_beam import RotatingBeam, from_config

TABLE_5_1 = BeamProperties(1.0, 0.6697, 14.8535)
HUB = 2.0927e-4
# Cho 1995, eq. (5.35): Table 5.1, 5 nodes, Q = diag(100 1, 0.1 1), r = 1.
PUBLISHED_GAIN = np.array([10.0000, -57.3803, 120.8451, -97.4219, 64.4285,
                           2.5610, -0.1325, 0.1771, 0.1215, -0.0237])


def exact_hub_beam_frequencies(props: BeamProperties, hub_inertia: float, count: int):
    """Roots of the continuous hub + clamped-free beam problem, derived in the test.

    Absolute deflection w = x theta + u, EI w'''' + m w_tt = 0, w(0) = 0, w'(0) = theta,
    hub equation I_h theta_tt = EI w''(0), free end w''(L) = w'''(L) = 0. With
    W = a cosh bx + b sinh bx + c cos bx + d sin bx and omega^2 = EI b^4 / m the four conditions
    are a homogeneous 4x4 system whose determinant vanishes at the eigenvalues.
    """
    m, EI, L = props.mass_per_length, props.flexural_rigidity, props.length

    def det(beta):
        bl = beta * L
        ch, sh, c, s = np.cosh(bl), np.sinh(bl), np.cos(bl), np.sin(bl)
        rows = np.array([
            [1, 0, 1, 0],                                        # W(0) = 0
            [2, hub_inertia * beta**3 / m, 0, hub_inertia * beta**3 / m],  # hub equation
            [ch, sh, -c, -s],                                    # W''(L) = 0 (/beta^2)
            [sh, ch, s, -c],                                     # W'''(L) = 0 (/beta^3)
        ])
        return np.linalg.det(rows) / ch

    grid = np.linspace(0.5, (count + 1.5) * np.pi / L, 4000)
    values = [det(b) for b in grid]
    roots = [brentq(det, grid[i], grid[i + 1], xtol=1e-14)
             for i in range(len(grid) - 1) if values[i] * values[i + 1] < 0]
    return np.sqrt(EI / m) * np.array(roots[:count]) ** 2


def test_spline_gain_reproduces_eq_5_35():
    # Must-show of issue 2: within 2 % per entry, 0.001 absolute for entries below 0.03.
    gain = lq_design(RotatingBeam(TABLE_5_1, HUB).state_space()).gain
    small = np.abs(PUBLISHED_GAIN) < 0.03
    assert np.all(np.abs(gain[small] - PUBLISHED_GAIN[small]) < 1e-3)
    np.testing.assert_allclose(gain[~small], PUBLISHED_GAIN[~small], rtol=0.02)
    # Observed agreement is far tighter (0.04 % max): a regression guard at 0.1 %.
    np.testing.assert_allclose(gain, PUBLISHED_GAIN, rtol=1e-3, atol=1e-4)


def test_both_discretizations_converge_to_exact_hub_beam_frequencies():
    exact = exact_hub_beam_frequencies(TABLE_5_1, HUB, 3)
    # sanity: with a tiny hub the first frequency is near the pinned-free beam's
    # (beta L = 3.9266, Blevins Table 8-1): 3.9266^2 sqrt(EI/m) = 72.6 rad/s.
    assert exact[0] == pytest.approx(3.9266**2 * np.sqrt(14.8535 / 0.6697), rel=0.01)
    spline = RotatingBeam(TABLE_5_1, HUB, "spline", nodes=33).frequencies()[:3]
    modes = RotatingBeam(TABLE_5_1, HUB, "modes", modes=24).frequencies()[:3]
    np.testing.assert_allclose(spline, exact, rtol=1e-5)   # O(h^4): 7e-6 for mode 3 at h = 1/32
    np.testing.assert_allclose(modes, exact, rtol=1e-3)    # clamped modes converge algebraically
    coarse = RotatingBeam(TABLE_5_1, HUB, "spline", nodes=5).frequencies()[:3]
    assert np.all(coarse > exact)                          # Ritz upper bounds


@pytest.mark.parametrize("method", ["spline", "modes"])
def test_state_space_structure(method):
    model = RotatingBeam(BeamProperties(1.0, 0.6697, 14.8535, damping=0.0095), HUB, method,
                         strain_gauges=(0.0, 0.5))
    M = model.mass_matrix
    np.testing.assert_allclose(M, M.T)
    assert np.linalg.eigvalsh(M).min() > 0
    # I_t = I_h + m L^3 / 3 (eq. 4.75)
    assert M[0, 0] == pytest.approx(HUB + 0.6697 / 3)
    plant = model.state_space()
    n = model.num_elastic + 1
    assert plant.A.shape == (2 * n, 2 * n)
    assert plant.state_names[0] == "theta" and plant.state_names[n] == "theta_dot"
    # a rigid rotation theta = 1 with no deformation reads tip angle 1 (eq. 4.68)
    x = np.zeros(2 * n)
    x[0] = 1.0
    assert plant.output("tip_angle") @ x == pytest.approx(1.0)
    assert plant.output("curvature@0.5") @ x == 0.0
    # damping makes every elastic mode decay: eigenvalues strictly left except the rigid pair
    eig = np.sort(np.linalg.eigvals(plant.A).real)
    assert np.sum(np.abs(eig) < 1e-8) == 2 and np.all(eig[:-2] < 0)
    sys = plant.to_control()
    assert sys.nstates == 2 * n and sys.output_labels[0] == "tip_angle"


def test_tip_output_matches_static_deflection():
    # A static curvature field: tip deflection from the shapes equals u(L) of the spline.
    model = RotatingBeam(TABLE_5_1, HUB)
    beam = model.discretized
    q = np.array([0.1, 0.05, 0.02, 0.0])
    # Reference: SciPy's spline through the nodal displacements with the clamped-free end
    # conditions (not the shape functions the output row is built from).
    u = beam.nodal_displacement @ q
    u_tip = float(CubicSpline(beam.x, u, bc_type=((1, 0.0), (2, 0.0)))(1.0))
    x = np.concatenate([[0.0], q, np.zeros(5)])
    assert model.state_space().output("tip_angle") @ x == pytest.approx(u_tip / 1.0)


def test_experiment_preset_builds():
    model = from_config(load_config(preset="cho1995-rotating-beam-experiment"))
    assert model.beam.damping == 0.0095 and model.strain_gauges == (0.0,)
    # Reference: the exact hub + beam root derived above (72.53 rad/s); 5 spline nodes sit
    # 0.13 % above it (a Ritz upper bound, order-4 convergence): 0.5 % as the bound.
    exact = exact_hub_beam_frequencies(model.beam, model.hub_inertia, 1)[0]
    assert exact <= model.frequencies()[0] <= 1.005 * exact
