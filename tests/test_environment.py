"""flexmech's process defaults (src/flexmech/_environment.py): one BLAS thread, Numba's
optimization level 1 and a Numba cache per version of the sources, set on import unless the user
set them. Reference: the environment a fresh interpreter sees."""

import os
import subprocess
import sys

SCRIPT = ("import flexmech, os; print(os.environ.get('OPENBLAS_NUM_THREADS'), "
          "os.environ.get('NUMBA_OPT'))")
CACHE_SCRIPT = "import flexmech, os; print(os.environ['NUMBA_CACHE_DIR'])"


def _run(env, script=SCRIPT, cwd=None):
    """What a fresh interpreter with environment ``env`` prints for ``script``."""
    return subprocess.run([sys.executable, "-c", script], env=env, cwd=cwd, capture_output=True,
                          text=True, check=True).stdout.strip()


def _environment(*unset, **values):
    """This process's environment without the variables ``unset``, with ``values`` set."""
    return dict({k: v for k, v in os.environ.items() if k not in unset}, **values)


def test_import_sets_the_defaults_unless_the_user_chose():
    env = _environment("OPENBLAS_NUM_THREADS", "NUMBA_OPT")
    assert _run(env) == "1 1"
    assert _run(dict(env, OPENBLAS_NUM_THREADS="3", NUMBA_OPT="3")) == "3 3"


def test_numba_cache_follows_the_sources(tmp_path):
    env = _environment("NUMBA_CACHE_DIR", XDG_CACHE_HOME=str(tmp_path))
    out = _run(env, CACHE_SCRIPT)
    parent, stamp = os.path.split(out)
    assert parent == str(tmp_path / "flexmech" / "numba") and len(stamp) == 16
    assert os.path.isdir(out)
    assert _run(dict(env, NUMBA_CACHE_DIR=str(tmp_path / "mine")), CACHE_SCRIPT) == str(tmp_path / "mine")


def test_source_stamp_follows_module_content_not_bytecode_or_dates(tmp_path):
    from flexmech._environment import source_stamp

    (tmp_path / "sub").mkdir()
    (tmp_path / "a.py").write_text("x = 1\n")
    (tmp_path / "sub" / "b.py").write_text("y = 2\n")
    first = source_stamp(str(tmp_path))
    (tmp_path / "__pycache__").mkdir()
    (tmp_path / "__pycache__" / "c.py").write_text("cached = True\n")   # pruned folder
    (tmp_path / "notes.txt").write_text("not a module")
    os.utime(tmp_path / "a.py", (1e9, 1e9))                               # a checkout
    assert source_stamp(str(tmp_path)) == first
    (tmp_path / "sub" / "b.py").write_text("y = 20\n")                  # an edit elsewhere
    assert source_stamp(str(tmp_path)) != first


def test_numba_imported_first_still_gets_the_cache_folder(tmp_path):
    env = _environment("NUMBA_CACHE_DIR", XDG_CACHE_HOME=str(tmp_path))
    script = ("import numba, flexmech, os; from numba.core import config; "
              "print(config.CACHE_DIR == os.environ['NUMBA_CACHE_DIR'], int(config.OPT))")
    assert _run(env, script) == "True 1"


def test_a_relative_xdg_cache_home_is_ignored(tmp_path):
    env = _environment("NUMBA_CACHE_DIR", XDG_CACHE_HOME="relative/cache")
    out = _run(env, CACHE_SCRIPT, cwd=tmp_path)
    assert os.path.isabs(out) and not (tmp_path / "relative").exists()


# A kernel without a Python wrapper is cached without machine code (flexmech._kernels, "Machine
# code on demand"); a later process loads it and links it into a new caller. Reference: the
# closed form of _end_r (eqs. 3.9-3.10) for q = (1, 2), Upsilon and tip all ones: a - q.U.q / 2
# = 1 - 4.5, tip . q = 3.
DEFERRED_CACHE_SCRIPT = """
import numpy as np
from numba import njit
from flexmech._kernels import CALLEES_OPTIMIZED_ONCE
from flexmech.mechanisms.fourbar.compiled import _end_r

@njit
def caller(q):
    out = np.zeros(2)
    _end_r(0, q, 0, 2, True, 1.0, np.ones((1, 2, 2)), np.ones((1, 2)), out)
    return out[0], out[1]

value = caller(np.array([1.0, 2.0]))
(result,) = _end_r.overloads.values()
print(value, sum(_end_r.stats.cache_hits.values()),
      getattr(result.library, "_deferred", False) == CALLEES_OPTIMIZED_ONCE)
"""


def test_a_kernel_cached_without_machine_code_links_into_a_new_caller(tmp_path):
    env = _environment(NUMBA_CACHE_DIR=str(tmp_path))
    assert _run(env, DEFERRED_CACHE_SCRIPT) == "(-3.5, 3.0) 0 True"      # compiled and cached
    assert _run(env, DEFERRED_CACHE_SCRIPT) == "(-3.5, 3.0) 1 True"      # loaded from the cache
