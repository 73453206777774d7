"""The quasi-static deflection at a constant crank speed against the forced response of an
open-loop run (an independent computation: the compiled prescribed-crank simulation of eq. 4.67
with 2 % modal damping, after the start-up vibration has decayed).

The forced response exceeds the quasi-static one by the dynamic amplification of a turn's
harmonics, (f / f_1)^2 for harmonic f against the 13.5 Hz first mode: 2-3 % of the midspan RMS
at the thesis' speed (measured 0.00634 / 0.00587 1/m against 0.00620 / 0.00572), hence 5 %.
"""

import numpy as np
import pytest

from flexmech.io.config import load_config
from flexmech.mechanisms.fourbar.dynamics import CrankTrajectory, FourBarModel
from flexmech.mechanisms.fourbar.geometry import from_config
from flexmech.mechanisms.spinning_beam import SpinUpProfile
from flexmech.simulation.open_loop import simulate

SPEED = 2.4166
DAMPED = ['coupler.damping_model="modal"', "coupler.modal_damping_ratio=0.02",
          'rocker.damping_model="modal"', "rocker.modal_damping_ratio=0.02"]


def test_quasi_static_deflection_is_the_forced_response():
    model = FourBarModel(from_config(load_config(preset="cho1995-fourbar", overrides=DAMPED)))
    crank = CrankTrajectory(SpinUpProfile(SPEED, 1.0), 0.0)
    time = np.arange(0.0, 10.0, 0.005)
    response = simulate(model, drive="prescribed", crank=crank, duration=10.0,
                        output_times=time, backend="compiled", integrator="etdrk4", substeps=2)
    turn = time >= 10.0 - 2 * np.pi / SPEED                 # the last full turn
    static = np.array([np.concatenate([[a], model.quasi_static_deflection(a, SPEED)])
                       for a in response.phi[turn, 0]])
    for forced, quasi in zip(model.nodal_curvatures(response.phi[turn]),
                             model.nodal_curvatures(static), strict=True):
        mid = forced.shape[1] // 2
        rms = np.sqrt(np.mean(forced[:, mid] ** 2))
        assert np.sqrt(np.mean(quasi[:, mid] ** 2)) == pytest.approx(rms, rel=0.05)
        assert np.sqrt(np.mean((forced[:, mid] - quasi[:, mid]) ** 2)) < 0.1 * rms


def test_quasi_static_deflection_solves_the_equilibrium():
    model = FourBarModel(from_config(load_config(preset="cho1995-fourbar")))
    q = model.quasi_static_deflection(1.0, SPEED)
    zero = np.zeros_like(q)
    acceleration = model.prescribed_accelerations((1.0, SPEED, 0.0), q, zero)[0]
    # against the accelerations the elastic forces of q alone would cause (K q / M ~ w1^2 q)
    scale = np.max(np.abs(model.prescribed_accelerations((1.0, 0.0, 0.0), q, zero)[0]))
    assert np.max(np.abs(acceleration)) < 1e-9 * scale
    # inertia loads are quadratic in the speed; the deflection nearly so (the geometric
    # stiffening of the axial loads is a higher-order effect)
    assert model.quasi_static_deflection(1.0, 2 * SPEED) == pytest.approx(4 * q, rel=0.02)
