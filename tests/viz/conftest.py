"""A small recorded run for the viewer's tests: ``flexmech simulate`` as a user runs it."""

import pytest


@pytest.fixture(scope="session")
def result_folder(tmp_path_factory, flexmech):
    """0.3 s of the open-loop four-bar spinning up to 6 rad/s (plain backend: no kernels to
    compile; about 4 CPU-s)."""
    out = tmp_path_factory.mktemp("run") / "run"
    flexmech("simulate", "--backend", "plain", "--duration", "0.3", "--spin-up-time", "0.2",
             "--crank-speed", "6", "--out", str(out), "--quiet")
    return out

