"""The progress line: on a terminal only, never under ``--json``/``--quiet``; the demo prints
each study's lines as the study finishes."""

import os
import pty
import select
import subprocess
import sys
import time

import pytest

from flexmech import _progress
from flexmech.cli.common import PROGRESS_DELAY_S, ProgressLine

ERASE = b"\r\x1b[K"


def _on_terminal(*args: str, timeout: float = 240.0) -> tuple[int, bytes]:
    """Run ``flexmech *args`` with stdout and stderr on a pseudo-terminal; (exit code, output)."""
    controller, terminal = pty.openpty()
    process = subprocess.Popen([sys.executable, "-m", "flexmech", *args], stdin=subprocess.DEVNULL,
                               stdout=terminal, stderr=terminal, close_fds=True)
    os.close(terminal)
    output = bytearray()
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        ready, _, _ = select.select([controller], [], [], 0.5)
        if ready:
            try:
                chunk = os.read(controller, 65536)
            except OSError:                      # the terminal closed: the process ended
                break
            if not chunk:
                break
            output += chunk
        elif process.poll() is not None:
            break
    os.close(controller)
    return process.wait(timeout=30), bytes(output)


def test_a_study_shows_a_progress_line_on_a_terminal(tmp_path):
    code, output = _on_terminal("study", "fig5.3", "--out", str(tmp_path / "a"))
    assert code == 0
    assert ERASE + b"flexmech study: fig5.3: computing" in output
    assert output.rstrip().endswith(b".json")            # the line is erased, then the result


def test_no_progress_line_with_quiet(tmp_path):
    code, output = _on_terminal("study", "fig5.3", "--out", str(tmp_path / "b"), "--quiet")
    assert code == 0 and ERASE not in output and b"computing" not in output
    assert b"wrote" in output


@pytest.mark.parametrize(("json", "quiet", "tty", "enabled"),
                         [(False, False, True, True), (True, False, True, False),
                          (False, True, True, False), (False, False, False, False)])
def test_the_line_is_silent_under_json_quiet_or_without_a_terminal(monkeypatch, json, quiet,
                                                                   tty, enabled):
    import argparse

    fake = _Terminal(tty)
    monkeypatch.setattr(sys, "stderr", fake)
    with ProgressLine(argparse.Namespace(json=json, quiet=quiet), "flexmech x") as line:
        line.show("step one")
    assert line.enabled is enabled
    assert ("step one" in fake.text) is enabled


def test_demo_prints_each_study_as_it_finishes(tmp_path):
    """The first study's lines reach stdout while the second is still being computed."""
    process = subprocess.Popen([sys.executable, "-m", "flexmech", "demo", "--out",
                                str(tmp_path / "d"), "--only", "fig5.3", "fig5.6"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = process.stdout.readline()
    still_running = process.poll() is None
    rest, errors = process.communicate(timeout=240)
    assert process.returncode == 0, errors
    assert first.startswith("[1/2] fig5.3: ") and still_running
    assert "[2/2] fig5.6: " in rest and "zeta spline / modes (Fig. 5.6)" in rest
    assert "output folder" in rest.splitlines()[-1]


class _Terminal:
    """A stand-in stderr that says whether it is a terminal and keeps what is written."""

    def __init__(self, tty: bool = True):
        self.text = ""
        self.tty = tty

    def isatty(self):
        return self.tty

    def write(self, text):
        self.text += text

    def flush(self):
        pass


def test_line_appears_only_after_the_delay_and_shows_library_reports(monkeypatch):
    """A run shorter than PROGRESS_DELAY_S draws nothing; a longer one draws the label, the
    library's latest report and the elapsed time, then erases the line."""
    import argparse

    fake = _Terminal()
    monkeypatch.setattr(sys, "stderr", fake)
    args = argparse.Namespace(json=False, quiet=False)
    with ProgressLine(args, "flexmech x") as line, _progress.listening(line.set):
        _progress.report("quick")
    assert fake.text == ""
    with ProgressLine(args, "flexmech x") as line, _progress.listening(line.set):
        _progress.report("closed loop: t = 1.00 of 5 s")
        time.sleep(PROGRESS_DELAY_S + 0.6)
    assert "flexmech x: closed loop: t = 1.00 of 5 s [2 s]" in fake.text
    assert fake.text.endswith("\r\x1b[K")
    assert not _progress.active()                        # nothing left listening
