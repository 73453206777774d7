"""flexmech's one-BLAS-thread default (src/flexmech/_blas.py): set on import, before NumPy
loads, unless the user set it. Reference: the environment a fresh interpreter sees."""

import os
import subprocess
import sys

SCRIPT = "import flexmech, os; print(os.environ.get('OPENBLAS_NUM_THREADS'))"


def _run(env):
    return subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True,
                          text=True, check=True).stdout.strip()


def test_import_sets_one_blas_thread_unless_the_user_chose():
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    assert _run(env) == "1"
    assert _run(dict(env, OPENBLAS_NUM_THREADS="3")) == "3"
