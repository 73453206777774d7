"""``flexmech animate`` and ``flexmech report`` as a user runs them."""

import json
import os

import numpy as np
import pytest
from PIL import Image

from flexmech.mechanisms.fourbar.kinematics import configuration
from flexmech.viz.animation import ffmpeg_executable
from flexmech.viz.recorded import read_result
from flexmech.viz.shapes import coordinates_of_run


def test_recorded_coordinates_rebuild_the_recorded_joint_angles(result_folder):
    # theta3 and theta4 were written by the simulator; the viewer rebuilds them from theta2
    # and the recorded nodal curvatures alone (through the file round trip).
    run = read_result(result_folder)
    phi = coordinates_of_run(run)
    rebuilt = np.array([configuration(run.fourbar, row).theta for row in phi])
    np.testing.assert_allclose(rebuilt[:, 1], run.series["theta3"][0], atol=1e-12)
    np.testing.assert_allclose(rebuilt[:, 2], run.series["theta4"][0], atol=1e-12)
    assert np.max(np.abs(phi[:, 1:])) > 1e-4           # the links did bend


def test_animate_writes_a_gif_with_the_frames_it_reports(result_folder, flexmech, tmp_path):
    out = tmp_path / "motion.gif"
    data = json.loads(flexmech("animate", str(result_folder), "-o", str(out), "--fps", "20",
                          "--exaggeration", "40", "--json").stdout)
    assert data["frames"] == 7 and data["exaggeration"] == 40       # 0.3 s at 20 fps: 0..0.3
    assert data["max_closure_gap_m"] < 1e-12
    with Image.open(out) as gif:
        assert gif.n_frames == data["frames"] and gif.size == (800, 560)
    assert not list(tmp_path.glob(".*.tmp*"))


def test_animate_html_is_self_contained(result_folder, flexmech, tmp_path):
    out = tmp_path / "motion.html"
    flexmech("animate", str(result_folder), "-o", str(out), "--max-frames", "3")
    page = out.read_text()
    assert 'id="mechanism"' in page and "Plotly.newPlot" in page and "Pause" in page
    assert "src=\"http" not in page and "<link" not in page      # nothing fetched at view time


@pytest.mark.skipif(ffmpeg_executable() is None, reason="no ffmpeg (pip install imageio-ffmpeg)")
def test_animate_mp4(result_folder, flexmech, tmp_path):
    out = tmp_path / "motion.mp4"
    flexmech("animate", str(result_folder), "-o", str(out), "--max-frames", "4", "--dpi", "40")
    assert out.read_bytes()[4:8] == b"ftyp"          # an ISO media file


def test_report_is_one_offline_page(result_folder, flexmech, tmp_path):
    out = tmp_path / "report.html"
    data = json.loads(flexmech("report", str(result_folder), "-o", str(out), "--json").stdout)
    page = out.read_text()
    assert data["bytes"] == len(page.encode())
    assert "src=\"http" not in page and "<link" not in page    # nothing fetched at view time
    assert "plotly" in page.lower() and 'id="mechanism"' in page and "Play" in page
    assert "flexmech simulate --backend plain" in page          # the provenance
    assert "max_loop_residual_m" in page and "[coupler]" in page


@pytest.mark.parametrize("command", ["animate", "report"])
def test_bad_input_exits_2_naming_the_path(result_folder, flexmech, tmp_path, command):
    missing = tmp_path / "nothing"
    r = flexmech(command, str(missing), "-o", str(tmp_path / "x.html"), check=False)
    assert r.returncode == 2 and str(missing) in r.stderr and "flexmech simulate --out" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    partial = tmp_path / "partial"
    partial.mkdir()
    (partial / "config.toml").write_text("model = 'fourbar'\n")
    r = flexmech(command, str(partial), "-o", str(tmp_path / "x.html"), check=False)
    assert r.returncode == 2 and "missing summary.json, fourbar.nc" in r.stderr
    r = flexmech(command, str(result_folder), "-o", str(tmp_path / "x.txt"), check=False)
    assert r.returncode == 2 and "`-o` must end in" in r.stderr
    if os.geteuid() != 0:                                  # root writes anywhere
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        r = flexmech(command, str(result_folder), "-o", str(locked / "x.html"), check=False)
        assert r.returncode == 2 and "must be writable" in r.stderr
    r = flexmech(command, str(result_folder), "-o", str(result_folder / "config.toml" / "x.html"),
            check=False)
    assert r.returncode == 2 and "must be a folder, not a file" in r.stderr
    assert not (tmp_path / "x.html").exists()
