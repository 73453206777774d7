"""Spin-up benchmark and centrifugal stiffening of the crank-link model.

References:
* Kane, Ryan and Banerjee, J. Guidance, Control, and Dynamics 10(2), 1987, 139-151, Fig. 4
  (and the independent models that reproduce it, e.g. the ANCF and geometrically exact
  beam results in the flexible-multibody literature): minimum tip deflection about -0.400 m near
  t = 6.95 s for Omega_s = 4 rad/s, T_s = 15 s; a few millimetres after the spin-up.
* The rotating-beam eigenproblem EI u'''' - (N u')' - m Omega^2 u + m u_tt = 0 with the
  centrifugal load N(x) = m Omega^2 (L^2 - x^2) / 2, solved in this file by a Rayleigh-Ritz
  polynomial basis: an independent model of the stiffening that the link model obtains from
  the axial shortening. (Its flapwise values sqrt(omega^2 + Omega^2) are the classical
  3.6816 / 4.1373 at nondimensional Omega = 1 / 2 tabulated for uniform rotating cantilevers.)
* The closed form of the linear model's divergence: past the first clamped-free frequency
  omega_1 = 1.87510^2 sqrt(EI / (m L^4)) a constant spin Omega makes the first mode grow like
  exp(sqrt(Omega^2 - omega_1^2) t).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexmech.beams import BeamProperties
from flexmech.errors import ConfigError
from flexmech.io.config import load_config
from flexmech.mechanisms.spinning_beam import (
    KANE_1987_BEAM,
    SpinningBeam,
    SpinUpProfile,
    from_config,
    simulate_spinup,
)

BETA1_L = 1.8751040687119611  # first root of cos(bL) cosh(bL) = -1


def test_profile_is_smooth_and_matches_its_derivatives():
    profile = SpinUpProfile(4.0, 15.0)
    # Central differences of the angle and rate give the rate and acceleration (h^2 ~ 1e-8).
    for t in (0.3, 4.0, 7.5, 14.2, 15.0 + 1e-3, 22.0):
        h = 1e-4
        a = [profile(t + k * h) for k in (-1, 0, 1)]
        assert (a[2][0] - a[0][0]) / (2 * h) == pytest.approx(a[1][1], rel=1e-7, abs=1e-9)
        assert (a[2][1] - a[0][1]) / (2 * h) == pytest.approx(a[1][2], rel=1e-6, abs=1e-8)
    # Continuous at T_s: angle Omega_s T_s / 2, rate Omega_s, acceleration 0.
    before, after = profile(15.0 - 1e-9), profile(15.0)
    np.testing.assert_allclose(before, after, atol=1e-8)
    assert after == pytest.approx((30.0, 4.0, 0.0))
    assert profile(0.0) == (0.0, 0.0, 0.0)


def test_linearized_spin_frequencies_match_an_independent_ritz_model():
    """Steady spin, small motion: the shortening terms give exactly the centrifugal stiffness.

    The model's in-plane frequencies come from a finite-difference linearization of its own
    equations at q = 0, theta_dot = Omega; the reference is a Ritz model written here with the
    axial load N(x) put in by hand. Tolerance 2e-4: the spline (9 nodes) and Ritz (8 terms)
    discretization errors of the first two frequencies are ~1e-5.
    """
    props = BeamProperties(1.0, 1.0, 1.0)  # nondimensional: Omega in units of sqrt(EI/(m L^4))
    model = SpinningBeam(props, nodes=9)
    nq = model.num_elastic
    x0 = np.zeros(2 * nq)
    for Omega in (1.0, 2.0, 5.0):
        d = 1e-7
        A = np.column_stack([(model.dynamics(0.0, x0 + d * e, (0.0, Omega, 0.0))
                              - model.dynamics(0.0, x0 - d * e, (0.0, Omega, 0.0))) / (2 * d)
                             for e in np.eye(2 * nq)])
        freq = np.sort(np.abs(np.linalg.eigvals(A).imag))[::2][:2]
        reference = ritz_inplane_frequencies(Omega, terms=8)[:2]
        np.testing.assert_allclose(freq, reference, rtol=2e-4)
    flap = np.sqrt(ritz_inplane_frequencies(1.0, 8)[0] ** 2 + 1.0)
    assert flap == pytest.approx(3.6816, abs=2e-4)


def ritz_inplane_frequencies(Omega: float, terms: int) -> np.ndarray:
    """In-plane bending frequencies of a uniform cantilever (m = EI = L = 1) spinning at Omega.

    Basis u = sum c_k x^(k+1), k = 1..terms (clamped root). Stiffness int u''^2 + int N u'^2
    - Omega^2 int u^2 with N = Omega^2 (1 - x^2)/2; mass int u^2. Integrals exact (monomials).
    """
    k = np.arange(2, terms + 2, dtype=float)  # exponents
    a, b = np.meshgrid(k, k, indexing="ij")
    mass = 1.0 / (a + b + 1)
    bending = a * (a - 1) * b * (b - 1) / (a + b - 3)
    # int (1 - x^2)/2 * a b x^(a+b-2) = a b / 2 (1/(a+b-1) - 1/(a+b+1))
    geometric = a * b / 2 * (1 / (a + b - 1) - 1 / (a + b + 1))
    stiffness = bending + Omega**2 * geometric - Omega**2 * mass
    import scipy.linalg

    eig = scipy.linalg.eigh(stiffness, mass, eigvals_only=True)
    return np.sqrt(np.sort(eig))


def test_spinup_with_stiffening_matches_published_minimum_and_converges_in_nodes():
    """Min tip deflection within 1 % of -0.400 m at 6.95 s; successive node counts converge.

    Duration 8 s covers the minimum. Measured (rtol 1e-8): 3 nodes -0.400718, 5 nodes
    -0.400764, 9 nodes -0.400768 m; the differences fall by ~10x per halving of the interval
    (order > 3), asserted as > 4x (at least second order) to leave room for the integrator.
    """
    profile = SpinUpProfile(4.0, 15.0)
    minima, times = [], []
    for nodes in (3, 5, 9):
        result = simulate_spinup(SpinningBeam(KANE_1987_BEAM, nodes), profile, 8.0)
        assert result.status == 0
        minima.append(result.min_tip_deflection)
        times.append(result.time_of_min)
    for value, t in zip(minima, times, strict=True):
        assert value == pytest.approx(-0.400, rel=0.01)
        assert t == pytest.approx(6.95, abs=0.05)  # output sampled every 0.01 s
    first, second = abs(minima[1] - minima[0]), abs(minima[2] - minima[1])
    assert second < first / 4
    assert second < 1e-5  # converged to 1e-5 m, 2.5e-5 relative


def test_spinup_returns_to_millimetres_after_spin_up():
    result = simulate_spinup(SpinningBeam(KANE_1987_BEAM, 4), SpinUpProfile(4.0, 15.0), 25.0)
    assert result.status == 0
    after = np.abs(result.tip_deflection[result.time >= 16.0])
    # Reference: "a few millimetres" after the spin-up (measured 3 mm amplitude at 4 nodes).
    assert after.max() < 0.01
    assert result.min_tip_deflection == pytest.approx(-0.400, rel=0.01)


def test_linear_model_grows_without_bound_at_the_closed_form_rate():
    """stiffening=False, Omega_s = 4 rad/s > omega_1 = 3.7977 rad/s: exponential growth.

    Growth rate from the closed form sqrt(Omega_s^2 - omega_1^2) = 1.2559 1/s (omega_1 from
    the Euler-Bernoulli root, not from the model). 2 % tolerance: the 4-node spline's omega_1
    is 0.03 % high (rate -0.9 %), and the stable modes' oscillations are still present.
    """
    beam = KANE_1987_BEAM
    omega_1 = BETA1_L**2 * beam.frequency_scale
    assert omega_1 == pytest.approx(3.7977, abs=1e-4)
    result = simulate_spinup(SpinningBeam(beam, 4, stiffening=False), SpinUpProfile(4.0, 15.0),
                             26.0)
    tip = np.abs(result.tip_deflection)
    t = result.time
    late = (t >= 18.0) & (t <= 26.0)
    slope = np.polyfit(t[late], np.log(tip[late]), 1)[0]
    assert slope == pytest.approx(math.sqrt(4.0**2 - omega_1**2), rel=0.02)
    assert tip[-1] > 1e3 * 0.4  # far beyond the stiffened model's 0.4 m and still growing
    # The stiffened model at the same resolution stays bounded over the same time.
    stiff = simulate_spinup(SpinningBeam(beam, 4), SpinUpProfile(4.0, 15.0), 26.0)
    assert np.max(np.abs(stiff.tip_deflection)) < 0.41


def test_divergence_event_stops_the_linear_model():
    result = simulate_spinup(SpinningBeam(KANE_1987_BEAM, 3, stiffening=False),
                             SpinUpProfile(4.0, 15.0), 40.0, divergence_limit=100.0)
    assert result.diverged and result.status == 1
    assert "exceeded 100 m" in result.message
    assert abs(result.tip_deflection[-1]) == pytest.approx(100.0, rel=1e-6)
    assert result.time[-1] < 40.0


def test_hub_torque_equals_rigid_inertia_for_a_stiff_beam():
    # EI scaled up 1e4: the beam is nearly rigid, tau -> (m L^3 / 3) theta_ddot (reference:
    # rigid-body closed form); the elastic correction is O(1/EI), 1e-3 relative here.
    props = BeamProperties(10.0, 1.2, 1.4e8)
    result = simulate_spinup(SpinningBeam(props, 4, hub_inertia=2.0), SpinUpProfile(4.0, 15.0),
                             3.0, method="Radau")
    profile = SpinUpProfile(4.0, 15.0)
    alpha = np.array([profile(t)[2] for t in result.time])
    rigid = (1.2 * 10.0**3 / 3 + 2.0) * alpha
    mid = result.time > 1.0
    np.testing.assert_allclose(result.hub_torque[mid], rigid[mid], rtol=1e-3)


def test_config_errors_are_reported_together():
    config = load_config(model="spinning-beam", overrides=[
        "beam.length=-1", "discretization.nodes=2", "manoeuvre.spin_up_time=0",
        "integrator.method=\"Euler\"", "hub.inertia=-3"])
    with pytest.raises(ConfigError) as info:
        from_config(config)
    text = str(info.value)
    for part in ("`beam.length` must be a positive finite number",
                 "`discretization.nodes` must be an integer >= 3",
                 "`manoeuvre.spin_up_time` must be a positive finite number",
                 "`integrator.method` must be one of", "`hub.inertia` must be a non-negative"):
        assert part in text
    assert len(info.value.problems) == 5
    with pytest.raises(ConfigError, match="`duration` must be a positive finite number"):
        simulate_spinup(SpinningBeam(), SpinUpProfile(4.0), -1.0)


def test_thesis_nodal_shortening_converges_only_at_first_order():
    """The printed eq. (4.11) (s held at its left-node value) under-stiffens the beam.

    Reference: the exact-shortening 9-node minimum (converged to 1e-5 m above). Measured
    errors of the nodal variant: 3 nodes 0.125 m, 5 nodes 0.050 m, 9 nodes 0.019 m: a factor
    ~2.6 per halving of the interval (first order), against > 10 for the exact profile.
    """
    profile = SpinUpProfile(4.0, 15.0)
    exact = simulate_spinup(SpinningBeam(KANE_1987_BEAM, 9), profile, 10.0).min_tip_deflection
    errors = []
    for nodes in (3, 5, 9):
        model = SpinningBeam(KANE_1987_BEAM, nodes, shortening_profile="nodal")
        errors.append(abs(simulate_spinup(model, profile, 10.0).min_tip_deflection - exact))
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(1.8 < r < 4.0 for r in ratios)
    assert errors[1] > 0.1 * abs(exact)   # 5 nodes (the thesis' Table 7.1 count): > 10 % off
