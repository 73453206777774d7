"""Where flexmech caches its compiled kernels, and the settings of flexmech's own command.

Nothing here runs when flexmech is imported: the cache folder is chosen when the first kernel
is defined (:func:`flexmech._kernels.kernel`), and :func:`command_settings` applies only
inside the ``flexmech`` command, while it works.

The cache folder (:func:`kernel_cache_dir`) is ``<root>/<stamp>``, ``<stamp>`` a hash of the
path and content of every module of the package (:func:`source_stamp`, ~1 ms). Numba checks
only the file of a cached kernel, yet a kernel's cached machine code contains every kernel it
calls, from other files too: edit ``mechanisms/fourbar/compiled.py`` and the cached closed
loop of ``simulation/compiled_loop.py`` would still run the old right-hand side. With the
stamp, any edit, install or upgrade starts a new folder. All modules count, not only those
that use Numba: kernels also compile plain functions of other modules. ``<root>`` is, in
order:

1. ``$NUMBA_CACHE_DIR/flexmech`` if the user set Numba's cache folder (Numba's setting);
   ignored, as flexmech says, when it names something that is not a folder (Numba would
   then cache inside the installed package);
2. ``$XDG_CACHE_HOME/flexmech/numba`` (default ``~/.cache/flexmech/numba``);
3. ``<temporary folder>/flexmech-<uid>/numba``, when the home cache cannot be written.

Every folder flexmech makes there is made with mode 0700, and a folder is used only if it is
a real folder (not a link) owned by the user and writable by nobody else: Numba unpickles
what it finds in its cache, so a folder another local user can write is a way to run code as
this user. A folder that fails the check is refused, as flexmech says once on stderr, and
the next is tried; with none left, the kernels are compiled in every process and not cached.

Before the folder is used, the cache indexes Numba left there are read as Numba reads them,
and an entry that cannot be read (an empty or truncated index or data file, e.g. from a disk
that filled up) is deleted, so that Numba compiles that kernel again instead of failing on
every run; flexmech says so once. Old stamps are not pruned: ``rm -rf ~/.cache/flexmech``
clears them.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import pickle
import pickletools
import stat
import sys
import tempfile

#: Messages already shown in this process (:func:`say_once`).
_SAID: set = set()


def say_once(message: str) -> None:
    """Print ``message`` on stderr, once per process."""
    if message not in _SAID:
        _SAID.add(message)
        print(message, file=sys.stderr)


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


class UnsafeFolder(OSError):
    """A cache folder that another user could write (or that is not a plain folder)."""


def _private_folder(path: str) -> None:
    """Make ``path`` (mode 0700) unless it exists; raise :class:`UnsafeFolder` unless it is
    a folder, not a link, owned by this user and writable by nobody else."""
    try:
        os.mkdir(path, 0o700)
    except FileExistsError:
        pass
    info = os.lstat(path)
    if not stat.S_ISDIR(info.st_mode):
        raise UnsafeFolder(f"{path} is not a folder")
    if hasattr(os, "getuid") and info.st_uid != os.getuid():
        raise UnsafeFolder(f"{path} belongs to user id {info.st_uid}, not to this user")
    if info.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        raise UnsafeFolder(f"{path} can be written by other users "
                           f"(mode {stat.S_IMODE(info.st_mode):04o})")


def _usable(base: str, parts: tuple[str, ...]) -> str | None:
    """``base/parts...`` with every folder of ``parts`` private (:func:`_private_folder`) and
    the last one writable; None if it cannot be made or written (an unsafe folder is refused
    aloud)."""
    path = base
    try:
        os.makedirs(base, mode=0o700, exist_ok=True)
        for part in parts:
            path = os.path.join(path, part)
            _private_folder(path)
        tempfile.TemporaryFile(dir=path).close()
    except UnsafeFolder as exc:
        say_once(f"flexmech: not caching compiled kernels in {path}: {exc}")
        return None
    except OSError:
        return None
    return path


def _cache_candidates(stamp: str) -> list[tuple[str, tuple[str, ...]]]:
    """``(base, parts)`` of the folders to try, in order (module notes)."""
    import numba

    candidates = []
    user = numba.config.CACHE_DIR
    if user:
        if os.path.exists(user) and not os.path.isdir(user):
            say_once(f"flexmech: NUMBA_CACHE_DIR={user} is not a folder; flexmech caches its "
                     "kernels in its default folder instead")
        else:
            candidates.append((user, ("flexmech", stamp)))
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    homes = [xdg] if os.path.isabs(xdg) else []           # a relative one is ignored (XDG)
    homes.append(os.path.join(os.path.expanduser("~"), ".cache"))
    candidates += [(home, ("flexmech", "numba", stamp)) for home in homes]
    user_id = str(os.getuid()) if hasattr(os, "getuid") else "user"
    candidates.append((tempfile.gettempdir(), (f"flexmech-{user_id}", "numba", stamp)))
    return candidates


def _readable_index(path: str, version: str) -> bool:
    """Whether Numba can read the cache index ``path`` (its ``_load_index``: the Numba version,
    then ``(source stamp, {key: data file})``) and the data files it names end as a pickle
    ends. An index of another Numba version is left to Numba (it skips the rest).

    The index is checked opcode by opcode (:func:`pickletools.genops`), never unpickled: its
    keys name flexmech's own Numba types, and unpickling them would import the module that
    defines them while this process is still choosing its cache folder (every index naming
    such a type was then taken for unreadable and its kernels compiled again in every run).
    """
    try:
        with open(path, "rb") as f:
            if pickle.load(f) != version:
                return True
            data_files = [arg for _, arg, _ in pickletools.genops(f)
                          if isinstance(arg, str) and arg.endswith(".nbc")]
        for name in data_files:
            data = os.path.join(os.path.dirname(path), name)
            if os.path.exists(data):
                with open(data, "rb") as f:
                    f.seek(-1, os.SEEK_END)
                    if f.read(1) != pickle.STOP:
                        return False
        return True
    except Exception:          # anything a damaged file raises while parsed makes it unreadable
        return False


def _discard_unreadable(folder: str) -> int:
    """Delete the cache indexes under ``folder`` that Numba could not read, with their data
    files (Numba names them ``<index stem>.<n>.nbc``); the number deleted."""
    import numba

    discarded = 0
    for where, _, files in os.walk(folder):
        for name in files:
            if name.endswith(".nbi") and not _readable_index(os.path.join(where, name),
                                                              numba.__version__):
                stem = name[:-len(".nbi")] + "."
                for other in files:
                    if other == name or (other.startswith(stem) and other.endswith(".nbc")):
                        with contextlib.suppress(FileNotFoundError):
                            os.remove(os.path.join(where, other))
                discarded += 1
    return discarded


def _has_index(folder: str) -> bool:
    return any(name.endswith(".nbi") for _, _, files in os.walk(folder) for name in files)


@functools.cache
def kernel_cache_dir() -> str | None:
    """The folder flexmech's kernels are cached in (module notes), checked and cleaned of
    unreadable entries once per process; None when no safe folder can be written."""
    stamp = source_stamp(os.path.dirname(os.path.abspath(__file__)))
    for base, parts in _cache_candidates(stamp):
        folder = _usable(base, parts)
        if folder is not None:
            discarded = _discard_unreadable(folder)
            if discarded:
                say_once(f"flexmech: discarded {discarded} unreadable compiled-kernel cache "
                         f"entr{'y' if discarded == 1 else 'ies'} in {folder}; compiling them again")
            _CACHED[folder] = _has_index(folder)
            return folder
    say_once("flexmech: no private folder to cache compiled kernels in; they are compiled "
             "again in every process")
    return None


#: folder -> whether it held a cache index when it was chosen (:func:`kernels_cached`).
_CACHED: dict = {}


def kernels_cached() -> bool:
    """Whether flexmech's cache folder held compiled kernels when this process chose it."""
    folder = kernel_cache_dir()
    return folder is not None and _CACHED.get(folder, False)


@contextlib.contextmanager
def command_settings():
    """The settings of the ``flexmech`` command, around its work and lifted after it.

    * One BLAS thread. flexmech's matrices are small (n <= ~130): a threaded BLAS only adds
      synchronisation, and when the cores are shared (parameter sweeps, several runs at once)
      its spinning threads make small kernels 10-100 times slower. Measured on a 2-core
      machine under load: ``scipy.linalg.expm`` of a 28x28 matrix 0.05 ms with one thread
      against 7.8 ms with two, ``solve_discrete_are`` 3.0 ms against 16.9 ms. SciPy's BLAS is
      loaded first, so that the limit (threadpoolctl's) covers it as well as NumPy's.
    * ``NUMBA_OPT=1`` unless the environment sets it: the level of LLVM's passes for the
      kernels the command compiles (Numba reads its environment again at each compile). The
      kernels are scalar loops that level 1 already optimizes; level 3 costs compile time
      (measured in ``bench/README.md``). Kernels compiled in a library user's process keep
      Numba's level.
    """
    import scipy.linalg  # noqa: F401  (loads SciPy's BLAS, so that the limit reaches it)
    from threadpoolctl import threadpool_limits

    opt_set = "NUMBA_OPT" not in os.environ
    if opt_set:
        os.environ["NUMBA_OPT"] = "1"
    try:
        with threadpool_limits(limits=1, user_api="blas"):
            yield
    finally:
        if opt_set:
            os.environ.pop("NUMBA_OPT", None)
