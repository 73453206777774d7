"""Process defaults flexmech sets unless the user chose otherwise; imported first by
``flexmech/__init__``, so that they are in place before NumPy and Numba read them. If NumPy
was imported first, the BLAS threads are already fixed (set the variables in the environment);
if Numba was, its configuration is reloaded here, before flexmech defines its kernels.

``OPENBLAS_NUM_THREADS=1`` / ``MKL_NUM_THREADS=1``: flexmech's matrices are small
(n <= ~130): a threaded BLAS only adds synchronisation, and when the cores are shared (pytest
workers, parameter sweeps, several runs at once) its spinning threads make small kernels
10-100 times slower. Measured on the 2-core CI machine under load: ``scipy.linalg.expm`` of a
28x28 matrix 0.05 ms with one thread against 7.8 ms with two, ``solve_discrete_are`` 3.0 ms
against 16.9 ms; tests/control on two pytest workers 13.4 s against 19.5 s.

``NUMBA_OPT=1``: the level of LLVM's per-function passes and of the entry points' module
passes. The loops are scalar code that level 1 already optimizes, and higher levels cost
compile time. Measured on the first ``flexmech simulate --controller noc-lqg --backend
compiled`` in a fresh cache: before callees skipped the module passes (``flexmech._kernels``,
"One optimization per entry point"), 44.9 s at Numba's default level 3 against 32.8 s at 1
(30.3 s at 0), with the compiled closed loop then running 2 s in 0.107 s at level 1 against
0.131 s at 3 (nonlinear predictor), 0.061 against 0.056 s (linear) and the four-bar right-hand
side in 2.96 against 3.28 us; level 0 runs 20 times slower. Since then (before the workspace
views became intrinsics), 15.1-16.5 s at level 1, 16.1-16.3 s at 2 and 17.7-18.7 s at 3.

``NUMBA_CACHE_DIR=<user cache>/flexmech/numba/<stamp>``, ``<stamp>`` a hash of the path and
content of every module of the package (~1 ms): Numba checks only the file of a cached kernel,
yet a kernel's cached machine code contains every kernel it calls, from other files too. Edit
``mechanisms/fourbar/compiled.py`` and the cached closed loop of ``simulation/compiled_loop.py``
would still run the old right-hand side (it did, once, while measuring issue 6). With the
stamp, any edit, install or upgrade starts a new cache. All modules count, not only those that
import Numba: kernels also compile plain functions of other modules (``spinning_beam.spin_up``
in ``simulation/integrators.py``). The folder is
``$XDG_CACHE_HOME`` (default ``~/.cache``), else the temporary folder if that cannot be
written. Old stamps are not pruned: ``rm -rf
~/.cache/flexmech/numba`` clears them.
"""

import hashlib
import os
import sys
import tempfile


def source_stamp(package: str) -> str:
    """16 hex digits of the path (relative to ``package``) and content of every ``.py`` file
    under ``package`` (``__pycache__`` skipped)."""
    paths = []
    for folder, dirs, files in os.walk(package):
        dirs[:] = [d for d in dirs if d != "__pycache__"]
        paths += [os.path.join(folder, name) for name in files if name.endswith(".py")]
    stamp = hashlib.sha256()
    for path in sorted(paths):
        with open(path, "rb") as f:
            stamp.update(os.path.relpath(path, package).encode() + b"\0" + f.read() + b"\0")
    return stamp.hexdigest()[:16]


def _numba_cache_dir() -> str | None:
    stamp = source_stamp(os.path.dirname(os.path.abspath(__file__)))
    user = str(os.getuid()) if hasattr(os, "getuid") else "user"
    roots = (os.environ.get("XDG_CACHE_HOME", ""), os.path.join(os.path.expanduser("~"), ".cache"),
             os.path.join(tempfile.gettempdir(), f"flexmech-{user}"))
    for root in roots:
        if not os.path.isabs(root):          # unset, or relative (the XDG rule: ignore it)
            continue
        path = os.path.join(root, "flexmech", "numba", stamp)
        try:
            os.makedirs(path, exist_ok=True)
        except OSError:
            continue
        if os.access(path, os.W_OK):
            return path
    return None


for _variable, _value in (("OPENBLAS_NUM_THREADS", "1"), ("MKL_NUM_THREADS", "1"),
                          ("NUMBA_OPT", "1")):
    os.environ.setdefault(_variable, _value)
if "NUMBA_CACHE_DIR" not in os.environ and (_cache := _numba_cache_dir()) is not None:
    os.environ["NUMBA_CACHE_DIR"] = _cache
if "numba.core.config" in sys.modules:   # Numba was imported first: it reads the variables now
    sys.modules["numba.core.config"].reload_config()
