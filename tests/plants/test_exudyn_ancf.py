"""The Exudyn ANCF plants against references that are not flexmech's flexible model: rest,
the rigid four-bar's generalized inertia (RigidFourBar, checked in tests/mechanisms against a
Lagrange-multiplier formulation), the exact hub + clamped-free beam frequency (the
characteristic equation of tests/mechanisms/test_rotating_beam.py), the closed-form damping
mapping of a pinned-pinned link."""

import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

pytest.importorskip("exudyn")

from flexmech.errors import ConfigError  # noqa: E402
from flexmech.io.config import load_config  # noqa: E402
from flexmech.mechanisms.fourbar.geometry import from_config  # noqa: E402
from flexmech.mechanisms.fourbar.rigid import RigidFourBar  # noqa: E402
from flexmech.mechanisms.rotating_beam import from_config as beam_from_config  # noqa: E402
from flexmech.plants.exudyn_ancf import (  # noqa: E402
    FOURBAR_SECTION_THICKNESS,
    AncfOptions,
    ExudynFourBar,
    ExudynRotatingBeam,
    matched_bending_damping,
    stiffened,
)

# The exact hub-beam characteristic equation, derived in the rotating-beam model's tests.
sys.path.insert(0, str(Path(__file__).parents[1] / "mechanisms"))
from test_rotating_beam import exact_hub_beam_frequencies  # noqa: E402


@pytest.fixture(scope="module")
def fourbar():
    return from_config(load_config(preset="cho1995-fourbar"))


def test_undeformed_fourbar_at_rest_stays_at_rest(fourbar):
    plant = ExudynFourBar(fourbar, initial_angle=0.7)
    for _ in range(20):
        plant.advance(0.0, 0.005)
    assert plant.time == pytest.approx(0.1)
    # Round-off only: the assembled state is an exact equilibrium (no gravity, no load).
    assert abs(plant.crank_angle - 0.7) < 1e-12 and abs(plant.crank_rate) < 1e-9
    for link in plant.links:
        for x in np.linspace(0.0, plant.link_length(link), 5):
            assert abs(plant.curvature(link, x)) < 1e-9


def test_sample_by_sample_equals_one_long_advance(fourbar):
    # The solver state carries over between advances (module notes): 10 advances of 5 ms and
    # one of 50 ms take the same steps. They differ only where the modified Newton method
    # restarts at an advance (a fresh Jacobian): Newton stops within its tolerance, measured
    # 1.2e-9 relative in the angle; 1e-8.
    pieces = ExudynFourBar(fourbar, initial_angle=0.0, options=AncfOptions(elements=4))
    whole = ExudynFourBar(fourbar, initial_angle=0.0, options=AncfOptions(elements=4))
    for _ in range(10):
        pieces.advance(0.3, 0.005)
    whole.advance(0.3, 0.05)
    assert pieces.time == whole.time
    assert pieces.crank_angle == pytest.approx(whole.crank_angle, rel=1e-8)
    assert pieces.curvature("coupler", 0.3) == pytest.approx(whole.curvature("coupler", 0.3),
                                                             rel=1e-6)


@pytest.mark.parametrize("angle", [0.0, 1.5, 3.0, 4.5])
def test_stiff_links_move_as_the_rigid_fourbar(fourbar, angle):
    """Coupler and rocker 1e4 times stiffer in bending (EA kept: a thicker section) move as
    the rigid linkage under a small torque: the crank angle after 50 ms equals the rigid model
    integrated from rest (``I(theta) theta_dd + I'/2 theta_d^2 = tau``), whose t -> 0 limit is
    ``tau / I(theta_0)``. The generalized inertia I varies 20-fold over these angles."""
    factor, tau, t_end = 1e4, 0.01, 0.05
    plant = ExudynFourBar(stiffened(fourbar, factor), initial_angle=angle, options=AncfOptions(
        elements=4, time_step=1e-5, section_thickness=FOURBAR_SECTION_THICKNESS * factor**0.5))
    plant.advance(tau, t_end)
    rigid = RigidFourBar.from_fourbar(fourbar)
    solution = solve_ivp(lambda t, x: rigid.dynamics(t, x, tau), (0.0, t_end), [angle, 0.0],
                         rtol=1e-12, atol=1e-14)
    moved, expected = plant.crank_angle - angle, solution.y[0, -1] - angle
    # The mean acceleration 2 dtheta / t^2 against tau / I(theta_0): equal up to the small
    # change of I over the 0.4-6 mrad moved (the rigid integration above includes it).
    assert 2 * moved / t_end**2 == pytest.approx(tau / rigid.inertia_terms(angle)[0], rel=5e-3)
    # Measured 1e-4 to 2e-4: the stiffened links' residual vibration (amplitude ~ 2 / (w t)^2
    # of the rigid motion for an elastic frequency w) and the generalized-alpha error; 1e-3.
    assert moved == pytest.approx(expected, rel=1e-3)


def _free_vibration(model, *, sample: float, duration: float):
    """Root curvature [1/m] of the Exudyn hub-beam after a 40 ms, 0.01 N m hub torque pulse
    (about half the first period, so that the first mode dominates), sampled every ``sample``."""
    plant = ExudynRotatingBeam(model, options=AncfOptions(elements=8, time_step=5e-4))
    plant.advance(0.01, 0.04)
    times, values = [], []
    for _ in range(int(round(duration / sample))):
        plant.advance(0.0, sample)
        times.append(plant.time)
        values.append(plant.curvature("beam", 0.0))
    return np.asarray(times), np.asarray(values) - np.mean(values)


def test_rotating_beam_first_frequency_matches_exact_hub_beam_root():
    """Undamped free vibration: the root-curvature spectrum below the second mode peaks at the
    first root of the continuous hub + clamped-free beam problem (72.53 rad/s, Table 7.2)."""
    model = beam_from_config(load_config(preset="cho1995-rotating-beam-experiment"))
    undamped = replace(model, include_damping=False)
    first, second = exact_hub_beam_frequencies(undamped.beam, undamped.hub_inertia, 2)
    # Sampled at every solver step: undamped, the higher (and the axial) modes persist and
    # would alias into the band at a 200 Hz sampling.
    times, signal = _free_vibration(undamped, sample=5e-4, duration=2.0)
    pad = 64 * signal.size
    spectrum = np.abs(np.fft.rfft(signal * np.hanning(signal.size), pad))
    omega = 2 * np.pi * np.fft.rfftfreq(pad, 5e-4)
    band = omega < 0.5 * (first + second)
    peak = omega[np.argmax(np.where(band, spectrum, 0.0))]
    # The padded grid is 0.049 rad/s (0.07 %); 8 ANCF elements and the generalized-alpha
    # period error at w h = 0.036 (~1e-4) add less. Measured +0.024 % (16 elements and
    # h = 2.5e-4 s give the same grid point); 0.2 %.
    assert peak == pytest.approx(first, rel=2e-3)


def test_damping_mapping_is_the_pinned_pinned_closed_form(fourbar):
    # First mode sin(pi x / a): c int phi'^2 = d int phi''^2  =>  d = c (a / pi)^2. flexmech's
    # 17-node spline mode is that sine within ~1e-5; 1e-4.
    link = fourbar.coupler
    beam = type(link)(link.length, link.mass_per_length, True, 17, link.flexural_rigidity,
                      damping=0.01).beam("pinned-pinned")
    d = matched_bending_damping(beam.Gamma, beam.Omega, beam.Lambda, link.flexural_rigidity)
    assert d == pytest.approx(0.01 * (link.length / math.pi) ** 2, rel=1e-4)


def test_rotating_beam_damping_gives_flexmech_first_mode_decay():
    """Table 7.2's c = 0.0095 N s mapped to the ANCF's bendingDamping: the first mode's free
    vibration decays at flexmech's first-mode rate ``zeta w`` (the eigenvalue of its 5-node
    hub-beam model)."""
    from scipy.signal import butter, sosfiltfilt

    model = beam_from_config(load_config(preset="cho1995-rotating-beam-experiment"))
    eig = np.linalg.eigvals(model.state_space().A)
    lowest = eig[np.argmin(np.where(np.abs(eig.imag) > 1.0, np.abs(eig), np.inf))]
    T = 0.005
    times, signal = _free_vibration(model, sample=T, duration=2.0)
    # The first mode alone: a zero-phase band-pass around it, the filter's end transients
    # (0.2 s) left out, then the slope of the log of the per-period peaks.
    w1 = abs(lowest.imag)
    sos = butter(4, [0.5 * w1 / (2 * np.pi), 1.5 * w1 / (2 * np.pi)], btype="band", fs=1 / T,
                 output="sos")
    mode = sosfiltfilt(sos, signal)
    period = 2 * np.pi / w1
    starts = np.arange(times[0] + 0.2, times[-1] - 0.2 - period, period)
    peaks = np.array([np.max(np.abs(mode[(times >= a) & (times < a + period)])) for a in starts])
    rate = -np.polyfit(starts, np.log(peaks), 1)[0]
    # Sampled peaks miss the envelope by up to 1 - cos(w T / 2) = 3 %, at random phase, so
    # the fitted slope scatters by about 1 %; the generalized-alpha's own damping at
    # rho_inf = 0.9, w h = 0.036 is ~1e-3 of this rate. Measured -0.4 %; 3 %.
    assert rate == pytest.approx(-lowest.real, rel=0.03)


def test_bad_options_and_inputs_are_config_errors(fourbar):
    with pytest.raises(ConfigError, match=r"`plant.exudyn.elements` must be an even"):
        AncfOptions(elements=3)
    with pytest.raises(ConfigError, match=r"time_step.*spectral_radius|spectral_radius"):
        AncfOptions(time_step=-1.0, spectral_radius=1.0)
    plant = ExudynFourBar(fourbar, initial_angle=0.0, options=AncfOptions(elements=2))
    with pytest.raises(ConfigError, match=r"`duration` must be a positive whole number"):
        plant.advance(0.0, 1.2345e-4)
    with pytest.raises(ConfigError, match=r"`link` must be one of"):
        plant.curvature("crank", 0.0)
    with pytest.raises(ConfigError, match=r"`x` must lie in"):
        plant.curvature("coupler", 2.0)
    flexible_crank = replace(fourbar, crank=replace(fourbar.crank, flexible=True))
    with pytest.raises(ConfigError, match=r"`mechanism` must have a rigid crank"):
        ExudynFourBar(flexible_crank, initial_angle=0.0)


def test_missing_exudyn_is_a_config_error_naming_the_install(monkeypatch, fourbar):
    monkeypatch.setitem(sys.modules, "exudyn", None)       # import exudyn -> ImportError
    with pytest.raises(ConfigError, match=r"pip install exudyn"):
        ExudynFourBar(fourbar, initial_angle=0.0)


def test_prescribed_crank_reproduces_the_bench_model(fourbar):
    """With ``crank_motion`` the plant is bench/exudyn_fourbar.py's prescribed-crank model
    (built there separately, solved there by one SolveDynamic call): same midspan curvatures
    and axial forces, so the bench can build its model here."""
    import importlib.util

    from flexmech.mechanisms.fourbar.dynamics import CrankTrajectory
    from flexmech.mechanisms.spinning_beam import SpinUpProfile

    path = Path(__file__).parents[2] / "bench" / "exudyn_fourbar.py"
    spec = importlib.util.spec_from_file_location("exudyn_fourbar_bench", path)
    bench = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = bench          # its dataclasses look their module up
    try:
        spec.loader.exec_module(bench)
    finally:
        del sys.modules[spec.name]
    crank = CrankTrajectory(SpinUpProfile(8.0, 0.1), 0.0)
    run = bench.simulate_exudyn(fourbar, crank, duration=0.1, elements=8, step=5e-4,
                                sample_step=5e-3)
    plant = ExudynFourBar(fourbar, initial_angle=0.0, options=AncfOptions(elements=8),
                          crank_motion=crank)
    coupler, rocker, axial = [0.0], [0.0], [0.0]
    for _ in range(20):
        plant.advance(0.0, 5e-3)
        assert plant.crank_angle == pytest.approx(crank(plant.time)[0], abs=1e-10)
        coupler.append(plant.curvature("coupler", fourbar.coupler.length / 2))
        rocker.append(plant.curvature("rocker", fourbar.rocker.length / 2))
        axial.append(plant.axial_force("coupler", fourbar.coupler.length / 2))
    # Same equations and steps; the two differ by the Newton tolerance (fresh Jacobians at
    # each advance): measured 3e-9 (curvature) and 2e-8 (axial force) of the amplitude; 1e-6.
    scale = np.max(np.abs(run.coupler))
    np.testing.assert_allclose(coupler, run.coupler, atol=1e-6 * scale)
    np.testing.assert_allclose(rocker, run.rocker, atol=1e-6 * scale)
    np.testing.assert_allclose(axial, run.coupler_axial, atol=1e-6 * np.max(np.abs(axial)))
    with pytest.raises(ConfigError, match=r"`torque` must be 0 when the crank motion"):
        plant.advance(0.1, 5e-3)
