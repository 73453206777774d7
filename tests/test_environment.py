"""flexmech's process defaults (src/flexmech/_environment.py): one BLAS thread and Numba's
optimization level 1, set on import unless the user set them. Reference: the environment a
fresh interpreter sees."""

import os
import subprocess
import sys

SCRIPT = ("import flexmech, os; print(os.environ.get('OPENBLAS_NUM_THREADS'), "
          "os.environ.get('NUMBA_OPT'))")


def _run(env):
    return subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True,
                          text=True, check=True).stdout.strip()


def test_import_sets_the_defaults_unless_the_user_chose():
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "NUMBA_OPT")}
    assert _run(env) == "1 1"
    assert _run(dict(env, OPENBLAS_NUM_THREADS="3", NUMBA_OPT="3")) == "3 3"
