"""Loop transfer, sensitivity and closed-loop responses against python-control."""

import numpy as np

import control as ct
from flexmech.beams import BeamProperties
from flexmech.control.design import lq_design
from flexmech.control.frequency import (
    bands_where,
    closed_loop_response,
    loop_response,
    transfer_response,
)
from flexmech.mechanisms.rotating_beam import RotatingBeam

OMEGA = np.logspace(0, 4, 300)


def _design(method):
    model = RotatingBeam(BeamProperties(1.0, 0.6697, 14.8535), 2.0927e-4, method)
    return lq_design(model.state_space())


def test_transfer_matches_python_control():
    plant = _design("spline").plant
    sys = ct.ss(plant.A, plant.B, plant.output("tip_angle")[None, :], 0)
    reference = sys(1j * OMEGA).ravel()
    np.testing.assert_allclose(transfer_response(plant.A, plant.B, plant.output("tip_angle"),
                                                 OMEGA), reference, rtol=1e-8)


def test_sensitivity_properties():
    for method in ("spline", "modes"):
        design = _design(method)
        loop = loop_response(design.plant.A, design.plant.B, design.gain, OMEGA)
        np.testing.assert_allclose(loop.sensitivity + loop.complementary, 1.0)  # S + T = 1
        # Kalman's return-difference inequality for LQ: |1 + L(jw)| >= 1, so |S| <= 1.
        assert np.abs(loop.sensitivity).max() <= 1 + 1e-9


def test_closed_loop_normalized_dc_gain():
    design = _design("spline")
    p = design.plant
    H = closed_loop_response(p.A, p.B, p.output("tip_angle"), design.gain, np.array([1e-6, 1.0]))
    assert abs(H[0] - 1.0) < 1e-6   # eq. (5.32): unit DC gain


def test_bands_where():
    w = np.arange(6.0)
    assert bands_where(w, np.array([0, 1, 1, 0, 1, 1], bool)) == [(1.0, 2.0), (4.0, 5.0)]
    assert bands_where(w, np.zeros(6, bool)) == []
