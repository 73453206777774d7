"""flexmech's chord-shortening four-bar against an independent nonlinear finite-element model
(issue 4, item 5, must-show: within 10 % in midspan-curvature amplitude with >= 9 nodes).

Reference: Exudyn (optional dependency, the ``bench`` extra) with geometrically nonlinear ANCF
cable elements for coupler and rocker, a rigid crank with prescribed rotation and the preset's
joint masses; the model is built by ``bench/exudyn_fourbar.py`` from the same preset, so the
two models share every number. Skipped when Exudyn is not installed.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

pytest.importorskip("exudyn")

from flexmech.mechanisms.fourbar.dynamics import CrankTrajectory  # noqa: E402
from flexmech.mechanisms.spinning_beam import SpinUpProfile  # noqa: E402

BENCH = Path(__file__).resolve().parents[3] / "bench" / "exudyn_fourbar.py"


def _bench_module():
    spec = importlib.util.spec_from_file_location("exudyn_fourbar", BENCH)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module      # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_chord_shortening_matches_the_ancf_model_within_10_percent():
    """Spin-up to 8 rad/s in 0.25 s, then 0.25 s at speed (a third of a turn), Table 7.1.

    Amplitude = max |midspan curvature| of coupler and rocker for t >= 0.25 s. The Exudyn
    reference must itself be converged well inside the 10 % band: 8 and 16 elements per link
    (step 2.5e-4 s) agree to < 2 % (the bench script shows < 1 % between 16 and 32 elements
    and between steps 2.5e-4 and 1.25e-4 s). flexmech: 9 nodes per flexible link, chord
    shortening on, DOP853 at rtol 1e-6 (integration error ~1e-7 relative, see
    test_fourbar_dynamics.py). The 10 % tolerance is the issue's acceptance criterion."""
    bench = _bench_module()
    spin_up, duration = 0.25, 0.5
    fourbar, config = bench.fourbar_from_preset(nodes=9, chord_shortening=True)
    crank = CrankTrajectory(SpinUpProfile(8.0, spin_up), config["drive"]["initial_angle"])
    fine = bench.simulate_exudyn(fourbar, crank, duration=duration, elements=16, step=2.5e-4,
                                 sample_step=5e-4)
    coarse = bench.simulate_exudyn(fourbar, crank, duration=duration, elements=8, step=2.5e-4,
                                   sample_step=5e-4)
    ours = bench.simulate_flexmech(fourbar, crank, duration=duration, sample_step=5e-4)
    reference = fine.amplitudes(spin_up)
    assert coarse.amplitudes(spin_up) == pytest.approx(reference, rel=0.02)
    assert ours.amplitudes(spin_up) == pytest.approx(reference, rel=0.10)


def test_exudyn_model_has_the_closed_form_pinned_pinned_frequencies():
    """The reference model itself, at rest with the crank held by its drive constraint: with A
    and O4 fixed and inextensible links the triangle A-B-O4 fixes B, so coupler and rocker
    vibrate as independent pinned-pinned Euler-Bernoulli beams, omega_n = (n pi / a)^2
    sqrt(EI / m) (closed form). This checks the lengths, masses per length, EI and pins that
    the Exudyn model takes from the preset. Tolerance 0.5 %: the finite EA of the links lets B
    move a little (measured: first modes 0.05 % and second modes 0.25 % low with EA = 6.39e6 N,
    both < 1e-5 with EA x 100); the 8 cubic elements per link add < 1e-5."""
    import math

    import numpy as np

    bench = _bench_module()
    fourbar, config = bench.fourbar_from_preset()
    crank = CrankTrajectory(SpinUpProfile(8.0, 1.0), config["drive"]["initial_angle"])
    model = bench.build_exudyn(fourbar, crank, elements=8)
    values, _ = model.mbs.ComputeODE2Eigenvalues()
    omegas = np.sqrt(np.abs(values))
    omegas = omegas[omegas > 1.0][:4]            # drop the numerically zero ones
    expected = sorted((n * math.pi / link.length) ** 2
                      * math.sqrt(link.flexural_rigidity / link.mass_per_length)
                      for link in (fourbar.coupler, fourbar.rocker) for n in (1, 2))
    assert omegas == pytest.approx(expected, rel=5e-3)
