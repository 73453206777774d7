"""The rotating-beam spillover study (Sec. 7.4.2) on plants richer than the design model.

Every number here is a spectral radius of the sampled loop of plant and compensator
(closed_loop_spectral_radius, itself checked against the separation principle, a closed form and
the running loop in tests/control/test_digital.py) or a run of that loop.
"""

import numpy as np
import pytest

from flexmech.io.config import load_config
from flexmech.studies import ch7_rotating_beam as study


@pytest.fixture(scope="module")
def config():
    return load_config(preset=study.EXPERIMENT)


def test_earlier_design_diverges_on_a_richer_plant(config):
    # The root-gauge design with W = 1e-4 is stable on its own 5-node model but not on 9- or
    # 17-node plants: observation spillover, not a numerical artefact.
    assert study.spectral_radius(config, study.EARLIER, plant_nodes=5) < 1
    for nodes in (9, 17):
        assert study.spectral_radius(config, study.EARLIER, plant_nodes=nodes) > 1.4


def test_chosen_design_is_stable_on_plants_up_to_33_nodes(config):
    radii = [study.spectral_radius(config, study.CHOSEN, plant_nodes=nodes)
             for nodes in (5, 9, 13, 17, 25, 33)]
    assert max(radii) < 1


def test_each_of_the_two_changes_is_needed(config):
    # Undo one change at a time: back to the root gauge, or back to W = 1e-4.
    from dataclasses import replace

    assert study.spectral_radius(config, replace(study.CHOSEN, gauge_position=0.0)) > 1
    assert study.spectral_radius(config, replace(study.CHOSEN, process_noise=1e-4)) > 1


def test_boundary_an_undamped_plant_is_unstable(config):
    # Where the claim fails: without structural damping the unmodelled modes are not
    # stabilized (rho > 1) on any plant with 9 or more nodes.
    for nodes in (9, 17, 33):
        assert study.spectral_radius(config, study.CHOSEN, plant_nodes=nodes,
                                     slope_damping_scale=0.0) > 1
    # Kelvin-Voigt damping, growing with frequency, restores stability even at eta = 1e-6 s.
    assert study.spectral_radius(config, study.CHOSEN, slope_damping_scale=0.0,
                                 kelvin_voigt=1e-6) < 1


def test_damped_plant_matches_the_model_and_kelvin_voigt_damping_ratio(config):
    # scale 1, eta 0 reproduces the model's own A; Kelvin-Voigt alone gives modal damping
    # ratios eta w / 2 (D = eta K is proportional: the undamped modes stay the modes).
    model = study.beam_model(config, 9, 0.1)
    np.testing.assert_allclose(study.damped_plant(model).A, model.state_space().A, rtol=1e-12,
                               atol=1e-12 * np.abs(model.state_space().A).max())
    eta = 1e-5
    lam = np.linalg.eigvals(study.damped_plant(model, slope_damping_scale=0.0,
                                               kelvin_voigt=eta).A)
    lam = lam[lam.imag > 1]
    w = np.abs(lam)
    np.testing.assert_allclose(np.sort(-lam.real / w), np.sort(eta * w / 2), rtol=1e-8)
    with pytest.raises(study.ConfigError, match="`kelvin_voigt` must be a finite number"):
        study.damped_plant(model, kelvin_voigt=-1.0)


def test_zoh_advance_matches_an_adaptive_integrator(config):
    # Exact ZOH step against LSODA (rtol 1e-10) over 20 held samples of the 17-node plant.
    from scipy.integrate import solve_ivp

    plant = study.beam_model(config, study.PLANT_NODES, 0.1).state_space()
    advance = study.zoh_advance(plant, 0.002)
    rng = np.random.default_rng(0)
    x = np.zeros(plant.num_states)
    x_ref = x.copy()
    for k in range(20):
        u = rng.normal(size=1)
        x = advance(k * 0.002, (k + 1) * 0.002, x, u)[0]
        x_ref = solve_ivp(lambda t, z, u=u: plant.A @ z + plant.B @ u, (0, 0.002), x_ref,
                          method="LSODA", rtol=1e-10, atol=1e-13).y[:, -1]
    # LSODA's tolerance 1e-10 relative, accumulated over 20 steps
    np.testing.assert_allclose(x, x_ref, rtol=1e-7, atol=1e-7 * np.abs(x_ref).max())


def test_cycloidal_move_on_the_17_node_plant(config):
    summary = study.reduced_measurement_run(config).summary
    assert summary["plant_nodes"] == 17 and summary["model_nodes"] == 5
    assert summary["observable"] and summary["controllable"]
    assert summary["closed_loop_spectral_radius"] < 1
    # the hub reaches 1 rad within the encoder's resolution (2 pi / 4096 = 1.5e-3 rad)
    assert abs(summary["final_hub_error_rad"]) < 2 * np.pi / 4096
    # tip vibration decays to 5 % of its peak within 0.5 s of the end of the move
    assert summary["tip_decay_time_to_5_percent_s"] < 0.5
    table = summary["spillover_table"]
    assert table[0]["stable"] is False and table[2]["stable"] is True
    boundary = summary["stability_boundary"]
    assert all(row["stable"] for row in boundary if row["slope_damping_scale"] >= 0.5)


def test_only_a_slower_filter_alone_rescues_the_earlier_design(config):
    # The docstring's claim about the earlier design, checked row by row: the stable rows are
    # the design model itself (5-node plant) and process noise W <= 1e-9.
    stable = [(row["choice"], row["value"])
              for row in study.spillover_table(config, study.EARLIER)[3:] if row["stable"]]
    assert stable[:2] == [("root gauge, Kalman process noise W", 1e-9),
                          ("root gauge, Kalman process noise W", 1e-10)]
    assert stable[2:] == [("Kalman process noise W [(N m)^2 s]", 1e-10),
                          ("Kalman process noise W [(N m)^2 s]", 1e-9), ("plant nodes", 5)]


def test_cycloidal_move_on_the_exudyn_beam_agrees_with_the_17_node_plant(config):
    """The same compensator on Exudyn's ANCF beam (an independent nonlinear FE formulation;
    8 elements here, 16 in the study): stable, and the move's peak tip deflection and the hub
    tracking error agree with the 17-node spline plant's (2.93 cm, 6.5e-3 rad at 16 elements,
    within 0.1 % and 1 %). 2 s: the move and one second of decay."""
    pytest.importorskip("exudyn")
    spline = study.reduced_measurement_run(config).summary
    ancf = study.exudyn_run(config, duration=2.0, elements=8).summary
    assert ancf["max_abs_tip_deflection_m"] == pytest.approx(spline["max_abs_tip_deflection_m"],
                                                             rel=0.02)
    assert ancf["tip_decay_time_to_5_percent_s"] < 0.5
    assert abs(ancf["final_hub_error_rad"]) < 0.01
