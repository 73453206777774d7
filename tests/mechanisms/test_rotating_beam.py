"""Rotating flexible beam (Sec. 4.3) against the exact hub-beam frequencies and eq. (5.35)."""

import numpy as np
import pytest
from scipy.interpolate import CubicSpline
from scipy.optimize import brentq

from flexmech.beams import BeamProperties
from flexmech.control.design import lq_design
from flexmech.errors import ConfigError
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


# ---------------------------------------------------------------------------- damping models
def _elastic_decay(model: RotatingBeam, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies |s| and ratios -Re s / |s| of the lowest ``count`` oscillatory eigenvalues."""
    s = np.linalg.eigvals(model.state_space().A)
    s = s[s.imag > 1e-6]
    s = s[np.argsort(np.abs(s))][:count]
    return np.abs(s), -s.real / np.abs(s)


@pytest.mark.parametrize("model, parameter", [("kelvin-voigt", 2e-4), ("modal", 0.01)])
def test_damping_models_reach_the_clamped_free_closed_forms_with_a_heavy_hub(model, parameter):
    # A hub 1e6 times the beam's inertia holds the root: the system is the clamped-free beam,
    # omega_k = (beta_k L)^2 sqrt(EI / (m L^4)), beta_k L = 1.87510, 4.69409, 7.85476 (Blevins
    # Table 8-1), and Kelvin-Voigt gives zeta_k = eta omega_k / 2, modal zeta_k = zeta (both keep
    # the undamped modes; tests/beams/test_damping.py). 17 nodes: the O(h^4) spline error is
    # 5.4e-5 on mode 3 (measured; the beam alone gives the same), the hub's residual motion
    # ~ I_b / I_h = 1e-6: 1e-4 relative.
    field = {"kelvin-voigt": "kelvin_voigt_time", "modal": "modal_damping_ratio"}[model]
    props = BeamProperties(1.0, 0.6613, 14.7719, damping_model=model, **{field: parameter})
    rotating = RotatingBeam(props, 1e6 * props.inertia_about_root, "spline", nodes=17)
    omega = np.array([1.87510407, 4.69409113, 7.85475744]) ** 2 * props.frequency_scale
    expected = parameter * omega / 2 if model == "kelvin-voigt" else np.full(3, parameter)
    frequencies, zeta = _elastic_decay(rotating, 3)
    np.testing.assert_allclose(frequencies, omega, rtol=1e-4)
    np.testing.assert_allclose(zeta, expected, rtol=1e-4)
    C = rotating.damping_matrix
    assert not np.any(C[0]) and not np.any(C[:, 0])       # the hub angle is not damped


def test_experiment_preset_with_kelvin_voigt_damping():
    overrides = ["beam.damping_model=kelvin-voigt", "beam.kelvin_voigt_time=2.4179e-4",
                 "beam.damping=0.0"]
    model = from_config(load_config(preset="cho1995-rotating-beam-experiment",
                                    overrides=overrides))
    np.testing.assert_allclose(model.damping_matrix[1:, 1:], 2.4179e-4 * model.discretized.Omega,
                               rtol=1e-15)
    # The slope-rate default is what the preset ran before the other models existed.
    default = from_config(load_config(preset="cho1995-rotating-beam-experiment"))
    np.testing.assert_allclose(default.damping_matrix[1:, 1:],
                               0.0095 * default.discretized.Upsilon, rtol=1e-14)


def test_experiment_preset_refuses_an_ignored_damping_coefficient():
    # Switching the model and leaving Table 7.2's c in place would silently drop c: refused.
    config = load_config(preset="cho1995-rotating-beam-experiment",
                         overrides=["beam.damping_model=kelvin-voigt",
                                    "beam.kelvin_voigt_time=2.4179e-4"])
    with pytest.raises(ConfigError, match=r"`beam.damping` is read only with damping_model = "
                       r"'slope-rate', not 'kelvin-voigt' \(got 0.0095\); set damping_model = "
                       r"'slope-rate', or damping = 0"):
        from_config(config)
    config = load_config(preset="cho1995-rotating-beam", overrides=[
        "beam.damping_model=modal", "beam.modal_damping_ratio=5.0", "discretization.nodes=2"])
    with pytest.raises(ConfigError) as info:
        from_config(config)
    assert len(info.value.problems) == 2
    assert "`beam.modal_damping_ratio` must be a fraction in [0, 1) (got 5.0)" in str(info.value)
