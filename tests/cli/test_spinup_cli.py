"""``flexmech spinup`` as a subprocess, and the ``spinup`` study's files.

Reference values: Kane, Ryan and Banerjee (1987), Fig. 4 — minimum tip deflection about
-0.400 m near t = 6.95 s for Omega_s = 4 rad/s, T_s = 15 s; the linear model diverges once the
spin exceeds the first bending frequency 3.80 rad/s.
"""

from __future__ import annotations

import json

import numpy as np
import pytest


def test_spinup_json_contract_and_published_minimum(flexmech):
    out = json.loads(flexmech("spinup", "--omega-s", "4", "--nodes", "3", "--duration", "8",
                              "--json").stdout)
    assert {"min_tip_deflection_m", "time_of_min_s", "final_tip_deflection_m"} <= set(out)
    assert out["min_tip_deflection_m"] == pytest.approx(-0.400, rel=0.01)
    assert out["time_of_min_s"] == pytest.approx(6.95, abs=0.05)
    assert out["stiffening"] is True and out["nodes"] == 3 and out["diverged"] is False
    assert out["first_bending_frequency_rad_s"] == pytest.approx(3.80, abs=0.01)


def test_spinup_without_stiffening_diverges(flexmech):
    """The linear model diverges (Kane et al. 1987): the library says so in its result, the
    command fails with exit 2 naming the time and the quantity, as every diverged run does."""
    from flexmech.io.config import load_config
    from flexmech.mechanisms.spinning_beam import from_config

    config = load_config(preset="kane1987-spinup", overrides=[
        "manoeuvre.omega_s=4.0", "discretization.stiffening=false",
        "discretization.nodes=3",
        "manoeuvre.duration=30.0"])
    result = from_config(config).run()
    assert result.diverged and result.time[-1] < 30.0
    assert abs(result.final_tip_deflection) > 100.0
    failed = flexmech("spinup", "--omega-s", "4", "--no-stiffening", "--nodes", "3",
                      "--duration", "30", "--json", check=False)
    assert failed.returncode == 2 and failed.stdout == ""
    assert "tip deflection exceeded" in failed.stderr and "at t = " in failed.stderr


def test_spinup_text_output_and_spin_up_time_option(flexmech):
    # A slow spin-up (T_s = 30 s) to 2 rad/s, below the first bending frequency: a small lag.
    text = flexmech("spinup", "--omega-s", "2", "--spin-up-time", "30", "--nodes", "3",
                    "--duration", "5").stdout
    assert "min tip deflection" in text and "T_s = 30 s" in text


@pytest.mark.parametrize("args, message", [
    (["spinup", "--nodes", "2"], "`discretization.nodes` must be an integer >= 3 (got 2)"),
    (["spinup", "--spin-up-time", "0"], "`manoeuvre.spin_up_time` must be a positive finite"),
    (["spinup", "--duration", "-1"], "`manoeuvre.duration` must be a positive finite number"),
    (["spinup", "--set", "beam.flexural_rigidity=-5"],
     "`beam.flexural_rigidity` must be a positive finite number"),
])
def test_bad_input_exits_2_with_one_line(flexmech, args, message):
    result = flexmech(*args, check=False)
    assert result.returncode == 2
    assert message in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_spinup_study_writes_png_csv_json(tmp_path, monkeypatch):
    import flexmech.studies.spinup as study_module
    from flexmech.io.config import load_config
    from flexmech.studies import write_study

    monkeypatch.setattr(study_module, "CONVERGENCE_NODES", (3, 4))
    config = load_config(model="spinning-beam", overrides=["discretization.nodes=3",
                                                           "manoeuvre.duration=18.0"])
    data = study_module.compute(config)
    figure = study_module.plot(data)
    paths = write_study(study_module.STUDY, data, figure, tmp_path)
    names = sorted(p.name for p in paths)
    assert names == ["spinup-convergence.csv", "spinup-series.csv", "spinup.json", "spinup.png"]
    summary = json.loads((tmp_path / "spinup.json").read_text())
    assert summary["stiffened"]["min_tip_deflection_m"] == pytest.approx(-0.400, rel=0.01)
    assert summary["linear"]["max_abs_tip_deflection_m"] > 1.0
    header = (tmp_path / "spinup-series.csv").read_text().splitlines()[0]
    assert "tip_deflection_stiffened [m]" in header and "tip_deflection_linear [m]" in header
    series = data.tables["series"]
    # The two models agree while the spin is slow (t < 2 s: deflections ~ cm, the shortening
    # terms are second order) and part once the rate nears the first bending frequency.
    early = series["time"] < 2.0
    np.testing.assert_allclose(series["tip_deflection_linear"][early],
                               series["tip_deflection_stiffened"][early], atol=2e-3)
    assert [line.get_label() for line in figure.axes[0].get_lines()][:2] == [
        "with stiffening (shortening)", "linear (no shortening)"]
