"""Per-link dynamics (Sec. 4.2) against references that are not the model's own output.

References used here:
* brute-force kinematics written in this file: rho(x) = p + R(theta) [x - s, u] from the beam's
  shape functions, with s(x) integrated by an independent trapezoid rule on a fine grid and
  velocities by the complex-step derivative of rho along z_dot;
* Lagrange's equations obtained by numerically differentiating that brute-force kinetic energy;
* closed-form rigid-body inertia (m a, m a^2 / 2, m a^2 / 3, point masses);
* invariants of the free, unforced, undamped link: energy, linear and angular momentum.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flexmech.beams import BeamProperties, CubicSplineBeam
from flexmech.errors import ConfigError
from flexmech.mechanisms.links import LinkModel

PROPS = BeamProperties(length=0.6, mass_per_length=0.4, flexural_rigidity=3.0, damping=0.0)
CASES = [("clamped-free", True), ("clamped-free", False),
         ("pinned-pinned", True), ("pinned-pinned", False)]


def make_link(boundary: str, shortening: bool, nodes: int = 5) -> LinkModel:
    beam = CubicSplineBeam(PROPS, boundary, nodes)
    return LinkModel(PROPS.length, beam, PROPS.mass_per_length, axial_shortening=shortening,
                     proximal_mass=0.03, distal_mass=0.05)


def random_state(link: LinkModel, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    nz = link.num_coordinates
    z = rng.normal(size=nz)
    zdot = rng.normal(size=nz)
    # Curvatures of a few 1/m: tip deflections ~ 0.1-0.3 L, a large but meaningful deformation.
    z[3:] *= 2.0
    zdot[3:] *= 5.0
    return z, zdot


# ---------------------------------------------------------------- brute-force kinematics
def brute_positions(link: LinkModel, z: np.ndarray, x: np.ndarray) -> np.ndarray:
    """rho at the grid ``x``: shortening by the cumulative trapezoid rule of u'^2 / 2."""
    p, theta, q = z[:2], z[2], z[3:]
    beam = link.beam
    u = beam.shape(x) @ q
    if link.axial_shortening:
        slope2 = (beam.shape(x, 1) @ q) ** 2
        s = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(x) * (slope2[1:] + slope2[:-1]))]) / 2
    else:
        s = np.zeros_like(x)
    c, sn = np.cos(theta), np.sin(theta)
    local = np.stack([x - s, u], axis=1)
    return p + local @ np.array([[c, -sn], [sn, c]]).T


def brute_velocities(link: LinkModel, z: np.ndarray, zdot: np.ndarray,
                     x: np.ndarray) -> np.ndarray:
    """rho_dot at the grid ``x`` by the complex-step derivative of ``brute_positions``."""
    step = 1e-30
    return brute_positions(link, z + 1j * step * zdot, x).imag / step


def brute_kinetic_energy(link: LinkModel, z: np.ndarray, zdot: np.ndarray,
                         grid: int = 4001) -> float:
    """1/2 int m |rho_dot|^2 dx + point masses, rho_dot = d rho(z + e zdot)/de at e = 0.

    The derivative is a complex step, exact to rounding (no subtractive cancellation), so the
    energy can itself be differentiated numerically in the Lagrange test below.
    """
    x = np.linspace(0.0, link.length, grid)
    v = brute_velocities(link, z, zdot, x)
    speed2 = np.sum(v**2, axis=1)
    line = link.mass_per_length * np.sum(0.5 * np.diff(x) * (speed2[1:] + speed2[:-1]))
    return 0.5 * (line + link.proximal_mass * speed2[0] + link.distal_mass * speed2[-1])


@pytest.mark.parametrize(("boundary", "shortening"), CASES)
def test_mass_matrix_symmetric_positive_definite(boundary, shortening):
    link = make_link(boundary, shortening)
    for seed in range(5):
        z, _ = random_state(link, seed)
        M = link.mass_matrix(z)
        assert M.shape == (link.num_coordinates,) * 2
        np.testing.assert_array_equal(M, M.T)
        # Cholesky succeeds only for positive-definite matrices.
        np.linalg.cholesky(M)


@pytest.mark.parametrize(("boundary", "shortening"), CASES)
def test_kinetic_energy_matches_brute_force_quadrature(boundary, shortening):
    # Reference: the trapezoid rule on 4001 points (error ~ (L/4000)^2 relative, ~1e-7) of
    # |rho_dot|^2 from complex-step velocities (exact to rounding); tolerance 1e-6.
    link = make_link(boundary, shortening)
    for seed in range(3):
        z, zdot = random_state(link, seed)
        reference = brute_kinetic_energy(link, z, zdot)
        assert link.kinetic_energy(z, zdot) == pytest.approx(reference, rel=1e-6)


@pytest.mark.parametrize(("boundary", "shortening"), CASES)
def test_point_positions_match_brute_force(boundary, shortening):
    link = make_link(boundary, shortening)
    z, _ = random_state(link, 7)
    x = np.linspace(0.0, link.length, 4001)
    brute = brute_positions(link, z, x)
    for i in (0, 1234, 2999, 4000):
        # Trapezoid shortening error ~1e-8 m at this grid; 1e-7 m tolerance.
        np.testing.assert_allclose(link.point_position(x[i], z), brute[i], atol=1e-7)
    np.testing.assert_allclose(link.distal_joint(z), brute[-1], atol=1e-7)


@pytest.mark.parametrize(("boundary", "shortening"), CASES)
def test_equations_of_motion_equal_lagrange_of_brute_force_energy(boundary, shortening):
    """M zddot + h = d/dt dT/dzdot - dT/dz, the right side from numerical differentiation.

    T is the model's quadratic form only through ``kinetic_energy``; to make the reference
    independent we differentiate the brute-force energy (own quadrature, own kinematics).
    Along the path z(t) = z0 + t zdot0 + t^2/2 zddot0 the Lagrange expression at t = 0 is
    d/dt[dT/dzdot(z(t), zdot(t))] - dT/dz with zdot(t) = zdot0 + t zddot0.
    """
    link = make_link(boundary, shortening, nodes=4)
    nz = link.num_coordinates
    rng = np.random.default_rng(11)
    z, zdot = random_state(link, 3)
    zddot = rng.normal(size=nz)
    grid = 801  # keeps the nested differences affordable; same rule on every evaluation

    def T(a, b):
        return brute_kinetic_energy(link, a, b, grid)

    e = np.eye(nz)
    d = 1e-4  # central differences: truncation ~d^2 ~ 1e-8, rounding ~1e-16 / d^2 ~ 1e-8

    def dT_dzdot(a, b):
        return np.array([(T(a, b + d * k) - T(a, b - d * k)) / (2 * d) for k in e])

    dT_dz = np.array([(T(z + d * k, zdot) - T(z - d * k, zdot)) / (2 * d) for k in e])
    ddt = (dT_dzdot(z + d * zdot + d * d / 2 * zddot, zdot + d * zddot)
           - dT_dzdot(z - d * zdot + d * d / 2 * zddot, zdot - d * zddot)) / (2 * d)
    reference = ddt - dT_dz
    model = link.mass_matrix(z) @ zddot + link.velocity_forces(z, zdot)
    # Both sides share the trapezoid-rule bias of the brute-force energy (1e-6 relative at
    # 801 points) only on the reference side; 1e-4 of the largest entry covers it and the
    # finite differences, while a missing coupling term changes entries by O(1).
    scale = np.max(np.abs(reference))
    np.testing.assert_allclose(model, reference, atol=1e-4 * scale)


def test_velocity_forces_equal_mdot_zdot_minus_dT_dz_of_the_mass_matrix():
    # Second, sharper check (rounding-level): h = Mdot zdot - 1/2 zdot^T dM/dz zdot with the
    # derivatives of M taken numerically; reference independent of the J^T Jdot route.
    link = make_link("clamped-free", True, nodes=6)
    z, zdot = random_state(link, 5)
    nz = link.num_coordinates
    d = 1e-5
    dM = [(link.mass_matrix(z + d * k) - link.mass_matrix(z - d * k)) / (2 * d) for k in np.eye(nz)]
    Mdot = sum(zdot[i] * dM[i] for i in range(nz))
    dT_dz = np.array([0.5 * zdot @ dM[i] @ zdot for i in range(nz)])
    reference = Mdot @ zdot - dT_dz
    np.testing.assert_allclose(link.velocity_forces(z, zdot), reference,
                               atol=1e-8 * np.max(np.abs(reference)))


# ---------------------------------------------------------------- rigid link closed forms
def test_rigid_link_mass_matrix_is_closed_form():
    m, a, m0, m1 = 0.7, 0.45, 0.12, 0.2
    link = LinkModel(a, None, m, proximal_mass=m0, distal_mass=m1)
    theta = 0.83
    M = link.mass_matrix(np.array([0.1, -0.2, theta]))
    total = m * a + m0 + m1
    first = m * a**2 / 2 + m1 * a            # int m x dx + m1 a
    second = m * a**3 / 3 + m1 * a**2        # int m x^2 dx + m1 a^2
    c, s = np.cos(theta), np.sin(theta)
    expected = np.array([[total, 0.0, -first * s],
                         [0.0, total, first * c],
                         [-first * s, first * c, second]])
    np.testing.assert_allclose(M, expected, rtol=1e-14, atol=1e-15)
    assert link.num_coordinates == 3 and link.num_elastic == 0
    np.testing.assert_allclose(link.distal_joint(np.array([0.1, -0.2, theta])),
                               [0.1 + a * c, -0.2 + a * s], rtol=1e-14)


def test_rigid_link_velocity_forces_are_centripetal():
    # h_p = -omega^2 (first moment) [cos, sin]: the centripetal force of the centre of mass.
    m, a = 0.7, 0.45
    link = LinkModel(a, None, m, distal_mass=0.2)
    theta, omega = -0.4, 2.5
    h = link.velocity_forces(np.array([0.0, 0.0, theta]), np.array([1.0, -3.0, omega]))
    first = m * a**2 / 2 + 0.2 * a
    np.testing.assert_allclose(h, [-omega**2 * first * np.cos(theta),
                                   -omega**2 * first * np.sin(theta), 0.0], atol=1e-13)


def test_flexible_link_with_zero_deformation_has_rigid_inertia():
    # q = 0: the theta/p blocks equal the rigid closed forms; M_theta,q = int m x Phi + m1 L Phi(L).
    link = make_link("clamped-free", True)
    z = np.zeros(link.num_coordinates)
    M = link.mass_matrix(z)
    m, a = PROPS.mass_per_length, PROPS.length
    assert M[2, 2] == pytest.approx(m * a**3 / 3 + 0.05 * a**2, rel=1e-13)
    assert M[0, 0] == pytest.approx(m * a + 0.08, rel=1e-13)
    x = np.linspace(0, a, 20001)
    integrand = m * x[:, None] * link.beam.shape(x)
    coupling = np.sum(0.5 * np.diff(x)[:, None] * (integrand[1:] + integrand[:-1]), axis=0)
    coupling += 0.05 * a * link.beam.shape(a)
    np.testing.assert_allclose(M[2, 3:], coupling, rtol=1e-7)


# ---------------------------------------------------------------- invariants
@pytest.mark.parametrize(("boundary", "shortening"), [("clamped-free", True),
                                                      ("pinned-pinned", True),
                                                      ("pinned-pinned", False)])
def test_free_link_conserves_energy_and_momenta(boundary, shortening):
    """Unforced, undamped free link: T + V, int m rho_dot and int m rho x rho_dot constant.

    The model's energy and momenta are checked against brute force in the tests above and
    below; here the motion must keep them constant. Integrator tolerance 1e-11 relative; the
    drifts are asserted at 1e-8 of the initial values, above the integrator error and far
    below the O(1e-2) change a wrong or missing coupling term produces within 0.5 s.
    """
    link = make_link(boundary, shortening, nodes=4)
    nz = link.num_coordinates
    rng = np.random.default_rng(2)
    z0 = np.concatenate([[0.05, -0.02, 0.3], 0.8 * rng.normal(size=nz - 3)])
    zdot0 = np.concatenate([[0.2, 0.1, 3.0], 4.0 * rng.normal(size=nz - 3)])

    def rhs(t, y):
        return np.concatenate([y[nz:], link.accelerations(y[:nz], y[nz:])])

    sol = solve_ivp(rhs, (0.0, 0.5), np.concatenate([z0, zdot0]), method="DOP853",
                    rtol=1e-11, atol=1e-13, dense_output=True)
    assert sol.success

    def invariants(y):
        z, zdot = y[:nz], y[nz:]
        energy = link.kinetic_energy(z, zdot) + link.potential_energy(z)
        return energy, link.linear_momentum(z, zdot), link.angular_momentum(z, zdot)

    e0, p0, h0 = invariants(sol.y[:, 0])
    pscale = np.linalg.norm(p0)
    for t in np.linspace(0.1, 0.5, 5):
        y = sol.sol(t)
        e, p, h = invariants(y)
        assert e == pytest.approx(e0, rel=1e-8)
        np.testing.assert_allclose(p, p0, atol=1e-8 * pscale)
        assert h == pytest.approx(h0, rel=1e-8)
    # The motion is not trivial: the elastic energy exchanges with the kinetic energy.
    potentials = [link.potential_energy(sol.sol(t)[:nz]) for t in np.linspace(0, 0.5, 11)]
    assert max(potentials) - min(potentials) > 0.05 * e0


def test_model_momenta_agree_with_brute_force():
    link = make_link("pinned-pinned", True)
    z, zdot = random_state(link, 9)
    x = np.linspace(0.0, link.length, 4001)
    w = np.full(x.size, link.mass_per_length * (x[1] - x[0]))
    w[[0, -1]] /= 2
    w[0] += link.proximal_mass
    w[-1] += link.distal_mass
    rho = brute_positions(link, z, x)
    v = brute_velocities(link, z, zdot, x)
    np.testing.assert_allclose(link.linear_momentum(z, zdot), w @ v, rtol=1e-6)
    angular = w @ (rho[:, 0] * v[:, 1] - rho[:, 1] * v[:, 0])
    assert link.angular_momentum(z, zdot) == pytest.approx(angular, rel=1e-6)


def test_distal_jacobian_and_bias_match_finite_differences():
    link = make_link("clamped-free", True)
    z, zdot = random_state(link, 4)
    d = 1e-6
    J = np.column_stack([(link.distal_joint(z + d * k) - link.distal_joint(z - d * k)) / (2 * d)
                         for k in np.eye(link.num_coordinates)])
    np.testing.assert_allclose(link.distal_jacobian(z), J, atol=1e-8)
    # Second derivative of rho(L) along z(t) = z + t zdot: equals J_dot zdot.
    d = 1e-4
    acc = (link.distal_joint(z + d * zdot) - 2 * link.distal_joint(z)
           + link.distal_joint(z - d * zdot)) / d**2
    np.testing.assert_allclose(link.distal_bias_acceleration(z, zdot), acc,
                               atol=1e-5 * np.max(np.abs(acc)))


def test_elastic_forces_potential_and_dissipation():
    props = BeamProperties(0.6, 0.4, 3.0, damping=0.02)
    beam = CubicSplineBeam(props, "pinned-pinned", 6)
    link = LinkModel(0.6, beam, 0.4)
    rng = np.random.default_rng(1)
    z = rng.normal(size=link.num_coordinates)
    zdot = rng.normal(size=link.num_coordinates)
    f = link.elastic_forces(z, zdot)
    np.testing.assert_array_equal(f[:3], 0.0)
    np.testing.assert_allclose(f[3:], beam.Omega @ z[3:] + beam.Lambda @ zdot[3:])
    # V = 1/2 int EI u''^2: the curvature is linear between nodes; Simpson's rule is exact.
    x = np.linspace(0, 0.6, 5 * 200 + 1)
    k2 = (beam.shape(x, 2) @ z[3:]) ** 2
    simpson = (x[1] - x[0]) / 3 * (k2[0] + k2[-1] + 4 * k2[1:-1:2].sum() + 2 * k2[2:-1:2].sum())
    assert link.potential_energy(z) == pytest.approx(0.5 * 3.0 * simpson, rel=1e-12)
    slope_rate2 = (beam.shape(x, 1) @ zdot[3:]) ** 2
    simpson = (x[1] - x[0]) / 3 * (slope_rate2[0] + slope_rate2[-1]
                                   + 4 * slope_rate2[1:-1:2].sum() + 2 * slope_rate2[2:-1:2].sum())
    assert link.dissipation(zdot) == pytest.approx(0.5 * 0.02 * simpson, rel=1e-8)


def test_shortening_gives_the_chord_of_an_arc():
    # A pinned-pinned link bent into a shallow shape: its chord shortens by 1/2 int u'^2,
    # recomputed here by the trapezoid rule, and the distal joint stays on the frame axis.
    link = make_link("pinned-pinned", True)
    z = np.concatenate([[0.0, 0.0, 0.0], np.full(link.num_elastic, -0.5)])
    x = np.linspace(0, link.length, 20001)
    slope2 = (link.beam.shape(x, 1) @ z[3:]) ** 2
    s = 0.5 * np.sum(0.5 * np.diff(x) * (slope2[1:] + slope2[:-1]))
    end = link.distal_joint(z)
    assert end[0] == pytest.approx(link.length - s, rel=1e-10)
    assert abs(end[1]) < 1e-15
    assert s > 0


def test_invalid_parameters_report_every_problem():
    beam = CubicSplineBeam(PROPS, "clamped-free", 5)
    with pytest.raises(ConfigError) as info:
        LinkModel(0.5, beam, 0.3, proximal_mass=-1.0, distal_mass=float("nan"))
    text = str(info.value)
    assert len(info.value.problems) == 4
    for name in ("`length` must equal the beam's length 0.6",
                 "`mass_per_length` must equal the beam's mass_per_length 0.4",
                 "`proximal_mass`", "`distal_mass`"):
        assert name in text
    with pytest.raises(ConfigError, match="`axial_shortening` needs a flexible link"):
        LinkModel(0.5, None, 0.3, axial_shortening=True)
    with pytest.raises(ConfigError, match="`length` must be a positive finite number"):
        LinkModel(-1.0, None, 0.3)
    with pytest.raises(ValueError, match=r"`z` must have shape \(7,\)"):
        make_link("clamped-free", True).mass_matrix(np.zeros(3))


def test_nodal_shortening_profile_is_the_thesis_piecewise_constant_s():
    # Reference: the brute-force energy with s(x) replaced on each interval by its value at
    # the interval's left node (eq. 4.11); s at the nodes by the trapezoid rule on a grid that
    # contains the nodes, each interval integrated on its own (the integrand jumps at nodes).
    beam = CubicSplineBeam(PROPS, "clamped-free", 4)
    link = LinkModel(PROPS.length, beam, PROPS.mass_per_length, axial_shortening=True,
                     distal_mass=0.05, shortening_profile="nodal")
    z, zdot = random_state(link, 8)
    per = 1000
    x = np.linspace(0.0, link.length, 3 * per + 1)   # nodes at indices 0, 1000, 2000, 3000

    def segment_positions(zz, r):
        q = zz[3:]
        slope2 = (beam.shape(x, 1) @ q) ** 2
        s = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(x) * (slope2[1:] + slope2[:-1]))]) / 2
        xs = x[per * r: per * (r + 1) + 1]
        c, sn = np.cos(zz[2]), np.sin(zz[2])
        local = np.stack([xs - s[per * r], beam.shape(xs) @ q], axis=1)
        return xs, zz[:2] + local @ np.array([[c, -sn], [sn, c]]).T

    line = 0.0
    for r in range(3):
        xs, _ = segment_positions(z, r)
        v = segment_positions(z + 1e-30j * zdot, r)[1].imag / 1e-30
        speed2 = np.sum(v**2, axis=1)
        line += np.sum(0.5 * np.diff(xs) * (speed2[1:] + speed2[:-1]))
    # The distal mass sits at x = L with the exact s(L) (a node: both profiles agree there).
    tip = (link.distal_joint(z + 1e-7 * zdot) - link.distal_joint(z - 1e-7 * zdot)) / 2e-7
    reference = 0.5 * (PROPS.mass_per_length * line + 0.05 * tip @ tip)
    assert link.kinetic_energy(z, zdot) == pytest.approx(reference, rel=1e-6)
    exact = LinkModel(PROPS.length, beam, PROPS.mass_per_length, axial_shortening=True,
                      distal_mass=0.05)
    assert abs(exact.kinetic_energy(z, zdot) - reference) > 1e-4 * reference
    np.testing.assert_allclose(link.distal_joint(z), exact.distal_joint(z), rtol=1e-14)
    with pytest.raises(ConfigError, match="`shortening_profile` must be one of"):
        LinkModel(PROPS.length, beam, PROPS.mass_per_length, shortening_profile="linear")


# ---------------------------------------------------------------------------- damping models
def _damped_link(boundary: str, **damping) -> LinkModel:
    props = BeamProperties(0.6, 0.4, 3.0, **damping)
    return LinkModel(0.6, CubicSplineBeam(props, boundary, 6), 0.4, proximal_mass=0.03,
                     distal_mass=0.05)


@pytest.mark.parametrize("boundary", ["clamped-free", "pinned-pinned"])
def test_modal_damping_is_on_the_links_own_modes(boundary):
    # The modes of the link with its joint masses: (stiffness, M_qq) with M_qq read from the
    # mass matrix at q = 0 (checked above against the brute-force kinetic energy). Every one
    # decays with the ratio 0.02: Phi^T Lambda Phi = diag(2 zeta omega) to rounding.
    import scipy.linalg

    link = _damped_link(boundary, damping_model="modal", modal_damping_ratio=0.02)
    Mqq = link.mass_matrix(np.zeros(link.num_coordinates))[3:, 3:]
    eig, Phi = scipy.linalg.eigh(link.stiffness, Mqq)
    np.testing.assert_allclose(Phi.T @ link.damping @ Phi, np.diag(0.04 * np.sqrt(eig)),
                               atol=1e-12 * np.sqrt(eig.max()))
    beam_only = link.beam.Lambda                 # the beam's modes, without the joint masses
    if boundary == "clamped-free":               # the tip mass moves: the modes differ
        assert not np.allclose(beam_only, link.damping, rtol=1e-3)
    else:                                        # Phi(0) = Phi(L) = 0: the masses do not enter
        np.testing.assert_allclose(beam_only, link.damping, rtol=1e-10, atol=1e-14)


def test_slope_rate_and_kelvin_voigt_link_damping_are_the_beams():
    slope = _damped_link("clamped-free", damping=0.02)
    np.testing.assert_allclose(slope.damping, 0.02 * slope.beam.Upsilon, rtol=1e-14)
    kv = _damped_link("clamped-free", damping_model="kelvin-voigt", kelvin_voigt_time=1e-4)
    np.testing.assert_allclose(kv.damping, 1e-4 * kv.stiffness, rtol=1e-15)
    rng = np.random.default_rng(3)
    zdot = rng.normal(size=kv.num_coordinates)
    # D = 1/2 int eta EI u_xxt^2: eta times the strain energy of the velocity field
    assert kv.dissipation(zdot) == pytest.approx(1e-4 * kv.potential_energy(zdot), rel=1e-14)


def test_fourbar_links_take_the_damping_fields_from_the_config():
    from flexmech.io.config import load_config
    from flexmech.mechanisms.fourbar.geometry import from_config

    config = load_config(preset="cho1995-fourbar", overrides=[
        "coupler.damping_model=kelvin-voigt", "coupler.kelvin_voigt_time=1.175e-4",
        "rocker.damping_model=modal", "rocker.modal_damping_ratio=0.005"])
    import scipy.linalg

    from flexmech.mechanisms.fourbar.dynamics import FourBarModel

    fourbar = from_config(config)
    # the LinkModels the dynamics (and the compiled kernels, which read link.damping) use
    crank, coupler, rocker = FourBarModel(fourbar).links
    assert crank.num_elastic == 0
    np.testing.assert_allclose(coupler.damping, 1.175e-4 * coupler.stiffness, rtol=1e-15)
    Mqq = rocker.mass_matrix(np.zeros(rocker.num_coordinates))[3:, 3:]
    eig, Phi = scipy.linalg.eigh(rocker.stiffness, Mqq)
    np.testing.assert_allclose(Phi.T @ rocker.damping @ Phi, np.diag(0.01 * np.sqrt(eig)),
                               atol=1e-12 * np.sqrt(eig.max()))
    default = from_config(load_config(preset="cho1995-fourbar"))
    assert all(link.damping_model == "slope-rate" for link in default.links)


def test_fourbar_reports_every_damping_problem_at_once():
    from flexmech.io.config import load_config
    from flexmech.mechanisms.fourbar.geometry import from_config

    config = load_config(preset="cho1995-fourbar", overrides=[
        "coupler.damping_model=viscous", "coupler.kelvin_voigt_time=-1e-4",
        "rocker.modal_damping_ratio=0.005", "crank.damping=-0.1"])
    with pytest.raises(ConfigError) as info:
        from_config(config)
    text = str(info.value)
    assert len(info.value.problems) == 4
    assert "`coupler.damping_model` must be one of ('slope-rate', 'kelvin-voigt', 'modal') " \
        "(got 'viscous')" in text
    assert "`coupler.kelvin_voigt_time` must be a non-negative finite number [s] (got -0.0001)" \
        in text
    assert "`rocker.modal_damping_ratio` is read only with damping_model = 'modal', not " \
        "'slope-rate' (got 0.005); set damping_model = 'modal', or modal_damping_ratio = 0" in text
    assert "`crank.damping` must be a non-negative finite number [N s] (got -0.1)" in text


@pytest.mark.parametrize("damping", [dict(damping_model="kelvin-voigt", kelvin_voigt_time=1.175e-4),
                                     dict(damping_model="modal", modal_damping_ratio=0.005)])
def test_compiled_fourbar_integrates_the_links_damping_model(damping):
    # The compiled kernels read LinkModel.damping as Lambda; with either new model they must
    # agree with the NumPy path to the 1e-12 of tests/mechanisms/fourbar/test_compiled.py (the
    # same sums in another order). The damping force is 1e-4..1e-3 of the right-hand side here,
    # so a kernel that dropped or replaced Lambda would miss by far more than that.
    import dataclasses

    from flexmech.io.config import load_config
    from flexmech.mechanisms.fourbar.compiled import compile_model
    from flexmech.mechanisms.fourbar.dynamics import FourBarModel
    from flexmech.mechanisms.fourbar.geometry import from_config

    fourbar = from_config(load_config(preset="cho1995-fourbar"))
    fourbar = dataclasses.replace(fourbar, **{
        name: dataclasses.replace(getattr(fourbar, name), **damping)
        for name in ("coupler", "rocker")})
    model = FourBarModel(fourbar)
    fast = compile_model(model)
    rng = np.random.default_rng(7)
    r = model.num_dof
    for _ in range(3):
        phi = np.concatenate([[rng.uniform(0, 2 * np.pi)], 0.2 * rng.standard_normal(r - 1)])
        v = np.concatenate([[rng.uniform(-5, 5)], rng.standard_normal(r - 1)])
        plain = model.coupled(phi, v)
        mass, rhs = fast.coupled(phi, v)
        damping_force = model.elastic_damping @ v[1:]
        assert np.max(np.abs(damping_force)) > 1e-5 * np.max(np.abs(plain.rhs))
        np.testing.assert_allclose(mass, plain.mass, rtol=0, atol=1e-12 * np.abs(plain.mass).max())
        np.testing.assert_allclose(rhs, plain.rhs, rtol=0, atol=1e-12 * np.abs(plain.rhs).max())
