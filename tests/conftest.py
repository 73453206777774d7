"""The ``flexmech`` fixture of the whole suite: run the command line as a subprocess, as a user
would."""

import subprocess
import sys

import pytest


def _run(*args, check=True):
    result = subprocess.run([sys.executable, "-m", "flexmech", *args], capture_output=True,
                            text=True, timeout=300)
    if check and result.returncode != 0:
        raise AssertionError(f"exit {result.returncode}: {result.stderr}")
    return result


@pytest.fixture(scope="session")
def flexmech():
    """``flexmech(*args, check=True) -> CompletedProcess``; raises on a non-zero exit if check."""
    return _run
