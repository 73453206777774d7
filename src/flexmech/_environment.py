"""Process defaults flexmech sets unless the user chose otherwise; imported first by
``flexmech/__init__``, so that they are in place before NumPy and Numba read them (no effect
if either was imported first; then set the variables in the environment).

``OPENBLAS_NUM_THREADS=1`` / ``MKL_NUM_THREADS=1``: flexmech's matrices are small
(n <= ~130): a threaded BLAS only adds synchronisation, and when the cores are shared (pytest
workers, parameter sweeps, several runs at once) its spinning threads make small kernels
10-100 times slower. Measured on the 2-core CI machine under load: ``scipy.linalg.expm`` of a
28x28 matrix 0.05 ms with one thread against 7.8 ms with two, ``solve_discrete_are`` 3.0 ms
against 16.9 ms; tests/control on two pytest workers 13.4 s against 19.5 s.

``NUMBA_OPT=1``: Numba re-optimizes every callee's code again in each caller, so the kernels'
first compilation is dominated by LLVM's optimization passes. Measured on the first
``flexmech simulate --controller noc-lqg --backend compiled`` in a fresh cache (load ~1):
44.9 s at Numba's default level 3, 32.8 s at 1 (30.3 s at 0); the compiled closed loop then
runs 2 s in 0.107 s at level 1 against 0.131 s at 3 (nonlinear predictor) and 0.061 against
0.056 s (linear), the four-bar right-hand side 2.96 against 3.28 us: the loops are scalar
code that level 1 already optimizes. Level 0 runs 20 times slower.

``NUMBA_CACHE_DIR=<user cache>/flexmech/numba/<stamp>``, ``<stamp>`` a hash of the path, size
and modification time of every module of the package: Numba checks only the file of a cached
kernel, yet a kernel's cached machine code contains every kernel it calls, from other files too.
Edit ``mechanisms/fourbar/compiled.py`` and the cached closed loop of
``simulation/compiled_loop.py`` would still run the old right-hand side (it did, once, while
measuring issue 6). With the stamp, any edit, install or upgrade starts a new cache.
``$XDG_CACHE_HOME`` (default ``~/.cache``) holds it; it is not set if that cannot be written.
Old stamps are not pruned: ``rm -rf ~/.cache/flexmech/numba`` clears them.
"""

import hashlib
import os


def source_stamp(package: str) -> str:
    """16 hex digits that change with the path, size or modification time of any ``.py`` file
    under ``package`` (``__pycache__`` excluded)."""
    stamp = hashlib.sha256()
    for folder, dirs, files in sorted(os.walk(package)):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        for name in sorted(files):
            if name.endswith(".py"):
                path = os.path.join(folder, name)
                info = os.stat(path)
                stamp.update(f"{path}|{info.st_size}|{info.st_mtime_ns}\n".encode())
    return stamp.hexdigest()[:16]


def _numba_cache_dir() -> str | None:
    root = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    path = os.path.join(root, "flexmech", "numba",
                        source_stamp(os.path.dirname(os.path.abspath(__file__))))
    try:
        os.makedirs(path, exist_ok=True)
    except OSError:
        return None
    return path if os.access(path, os.W_OK) else None


for _variable, _value in (("OPENBLAS_NUM_THREADS", "1"), ("MKL_NUM_THREADS", "1"),
                          ("NUMBA_OPT", "1")):
    os.environ.setdefault(_variable, _value)
if "NUMBA_CACHE_DIR" not in os.environ and (_cache := _numba_cache_dir()) is not None:
    os.environ["NUMBA_CACHE_DIR"] = _cache
