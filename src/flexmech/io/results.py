"""Result files and result sets, written so that a reader sees complete results or none.

One file (:func:`atomic_path`, :func:`write_json`, ...): written to a temporary file in the
target folder, then renamed onto its name; a replaced file keeps its mode, a symbolic link in
its place is replaced by the file (its target is not touched).

A command's result set (``fourbar.nc``, ``fourbar.csv``, ``config.toml``, ``summary.json``)
goes through an :class:`OutputFolder` (:func:`output_folder`), which guarantees:

* **One run at a time.** The folder is locked (``fcntl.flock`` on the folder itself, so no
  lock file is left behind) for the whole command, before anything is computed. A second run
  into the same folder fails at once with exit 2, naming the pid of the run that holds it.
* **All or nothing.** The whole set is written into a hidden staging folder inside it,
  ``DIR/.flexmech-<pid>-XXXXXXXX.tmp/``; only once every file is complete are the files renamed
  into ``DIR`` (``os.replace``, atomic per file), with SIGINT and SIGTERM held back for those few
  renames. So when the command has exited -- normally, by an error, a full disk, Ctrl-C or
  SIGTERM -- ``DIR`` holds flexmech's previous set of those files or the complete new one, never
  a mix. A process killed outright (SIGKILL, power cut) during the renames leaves the staging
  folder with a ``COMMIT`` mark; the next flexmech run into ``DIR`` completes those renames
  first. Readers that open the files *while* a run is renaming them may see a mix: the
  guarantee is for readers that open the set after the run.
* **Nothing left behind.** A failed run removes its staging folder (and a folder it created,
  if still empty). Staging folders and single-file temporaries (``.NAME.XXXXXXXX.tmp``) that a
  killed run left are removed by the next run into the folder, once it holds the lock (so they
  cannot belong to a live run) and only if they are older than that lock.
* **A full disk is a message.** No space left (``ENOSPC``), a file size limit (``EFBIG``,
  ``ulimit -f``) or a quota (``EDQUOT``) while writing is an :class:`~flexmech.errors.OutputError`
  naming the folder and the fix (exit 2); the folder keeps its previous results.
"""

from __future__ import annotations

import contextlib
import csv
import errno
import io
import json
import os
import re
import shutil
import signal
import tempfile
import threading
import time
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from flexmech._faults import test_hook
from flexmech.errors import ConfigError, OutputError, field_error

#: errno values meaning "the device or a limit has no room for the file".
NO_SPACE = frozenset({errno.ENOSPC, errno.EFBIG, getattr(errno, "EDQUOT", errno.ENOSPC)})
#: The staging folder of a result set, and the mark of a set being renamed into place.
STAGING = re.compile(r"^\.flexmech-(\d+)-[A-Za-z0-9_]+\.tmp$")
COMMIT = "COMMIT"
#: A single-file temporary of :func:`atomic_path` (``tempfile.mkstemp`` names).
FILE_TEMPORARY = re.compile(r"^\..+\.[a-z0-9_]{8}\.tmp$")


def _new_file_mode() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def _mode_for(path: Path) -> int:
    """The mode a file written onto ``path`` gets: the replaced file's, else a new file's."""
    try:
        return os.stat(path).st_mode & 0o7777
    except FileNotFoundError:
        return _new_file_mode()


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` if the block succeeds."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        # mkstemp creates the file 0600: a replaced file keeps its mode, a new one gets the
        # permissions of any new file (0666 less the umask).
        os.chmod(tmp, _mode_for(path))
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def no_space_error(exc: OSError, what: str, folder: str | Path) -> OutputError:
    """The one-line error for a write that found no room (``exc.errno`` in :data:`NO_SPACE`)."""
    return OutputError(f"{what}: no space left on the device or file size limit reached while "
                       f"writing into {folder} ({os.strerror(exc.errno)}); nothing was written "
                       "and the folder keeps its previous results; free some space, raise the "
                       "limit (ulimit -f, quota) or choose another folder")


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """SIGINT and SIGTERM held back for a few renames, then delivered to the handlers that were
    in place (the main thread only: Python runs its signal handlers there). A signal mask
    would not do: a process-directed signal goes to any thread not blocking it (BLAS threads)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []
    held = (signal.SIGINT, signal.SIGTERM)
    previous = {signum: signal.signal(signum, lambda signum, frame: pending.append(signum))
                for signum in held}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, signal.SIG_DFL if handler is None else handler)
        if pending:
            signal.raise_signal(pending[0])


def _commit(staged: Path, folder: Path, names: Sequence[str]) -> None:
    """Rename the complete files ``names`` from ``staged`` into ``folder``, marking ``staged``
    first so that a run killed among the renames is completed by the next (:func:`_recover`)."""
    os.close(os.open(staged / COMMIT, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
    with _signals_held():
        for name in names:
            os.replace(staged / name, folder / name)


def _roll_forward(staged: Path, folder: Path) -> None:
    for entry in sorted(staged.iterdir()):
        if entry.name != COMMIT and entry.is_file():
            os.replace(entry, folder / entry.name)


def _recover(folder: Path, locked_at: float) -> None:
    """Complete or remove what killed runs left in ``folder`` (module notes). Called with the
    lock held: no live flexmech run owns these; only those older than the lock are touched."""
    for entry in folder.iterdir():
        try:
            info = entry.lstat()
        except FileNotFoundError:
            continue
        if info.st_mtime > locked_at:
            continue
        if STAGING.match(entry.name) and entry.is_dir() and not entry.is_symlink():
            for staged in entry.iterdir():
                if staged.is_dir() and (staged / COMMIT).exists():
                    _roll_forward(staged, folder)
            shutil.rmtree(entry, ignore_errors=True)
        elif FILE_TEMPORARY.match(entry.name) and entry.is_file() and not entry.is_symlink():
            with contextlib.suppress(FileNotFoundError):
                entry.unlink()


class OutputFolder:
    """An output folder this process holds (from :func:`output_folder`): locked, cleaned of
    what killed runs left, with a staging folder for its result sets."""

    def __init__(self, path: Path, option: str, staging: Path):
        self.path = path
        self.option = option
        self.staging = staging

    def __fspath__(self) -> str:
        return os.fspath(self.path)

    @contextlib.contextmanager
    def result_set(self, names: Sequence[str]) -> Iterator[Path]:
        """Yield an empty folder for the block to write the files ``names`` into; when the block
        succeeds, they replace ``path / name`` together (module notes), each keeping the mode of
        the file it replaces. When it fails nothing in ``path`` changes; a full disk raises
        :class:`~flexmech.errors.OutputError`."""
        staged = None
        committing = False
        try:
            staged = Path(tempfile.mkdtemp(prefix="set-", dir=self.staging))
            yield staged
            missing = [name for name in names if not (staged / name).is_file()]
            if missing:
                raise RuntimeError(f"result set: {missing} were not written")
            for name in names:
                os.chmod(staged / name, _mode_for(self.path / name))
            test_hook("write")
            committing = True
            _commit(staged, self.path, names)
            committing = False
        except OSError as exc:
            if exc.errno in NO_SPACE and not committing:
                raise no_space_error(exc, self.option, self.path) from None
            raise
        finally:
            if staged is not None and not committing:   # a failed commit stays, marked
                shutil.rmtree(staged, ignore_errors=True)


def _holders(folder: Path) -> list[int]:
    pids = []
    with contextlib.suppress(OSError):
        for entry in folder.iterdir():
            match = STAGING.match(entry.name)
            if match:
                pids.append(int(match.group(1)))
    return sorted(set(pids))


@contextlib.contextmanager
def output_folder(path: str | Path | None, option: str = "--out") -> Iterator[OutputFolder | None]:
    """Check, create if missing and lock the output folder ``path`` for a command's whole run
    (module notes); ``None`` (no output) yields ``None``.

    Raises
    ------
    ConfigError
        As :func:`check_output_folder`, or when another flexmech run holds the folder.
    OutputError
        No room to create the folder.
    """
    folder = check_output_folder(path, option)
    if folder is None:
        yield None
        return
    missing = []
    parent = folder
    while not parent.exists():
        missing.append(parent)
        parent = parent.parent
    created: list[Path] = []
    failed = True
    fd = None
    try:
        try:
            for directory in reversed(missing):
                directory.mkdir()
                created.append(directory)
            fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
            _lock(fd, folder, option, path)
            _recover(folder, time.time())
            staging = Path(tempfile.mkdtemp(prefix=f".flexmech-{os.getpid()}-", suffix=".tmp",
                                            dir=folder))
        except OSError as exc:
            if exc.errno in NO_SPACE:
                raise no_space_error(exc, option, folder) from None
            raise
        try:
            yield OutputFolder(folder, option, staging)
            failed = False
        finally:
            shutil.rmtree(staging, ignore_errors=True)
    finally:
        if fd is not None:
            os.close(fd)                       # releases the lock
        if failed:
            for directory in reversed(created):
                with contextlib.suppress(OSError):
                    directory.rmdir()          # only if still empty


def _lock(fd: int, folder: Path, option: str, path: str | Path) -> None:
    try:
        import fcntl
    except ImportError:                        # no flock (Windows): one run at a time is
        return                                 # the user's to keep
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        pids = _holders(folder)
        who = f" (pid {', '.join(map(str, pids))})" if pids else ""
        raise ConfigError(field_error(option, f"is in use by another flexmech run{who}",
                                      str(path), "wait for that run to finish, or choose "
                                      "another folder")) from None


def check_output_folder(path: str | Path | None, option: str = "--out") -> Path | None:
    """Refuse an output folder that cannot receive results, before anything is computed.

    The folder may exist (its result files are replaced) or be created; it must not be a file,
    lie under a file, be a dangling link, or be unwritable. ``None`` (no output) passes.

    Raises
    ------
    ConfigError
        Naming ``option``, the rule and the value.
    """
    if path is None:
        return None
    text = str(path)
    if not text.strip():
        raise ConfigError(field_error(option, "must name a folder", text,
                                      "e.g. --out results, or leave the option out"))
    folder = Path(text)
    if folder.is_symlink() and not folder.exists():
        raise ConfigError(field_error(option, "must not be a dangling symbolic link", text))
    if folder.exists() and not folder.is_dir():
        raise ConfigError(field_error(option, "must be a folder, not a file", text,
                                      "choose a new folder name"))
    existing = folder
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise ConfigError(field_error(option, f"must not lie under the file {existing}", text))
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ConfigError(field_error(option, f"must be writable ({existing} is not)", text,
                                      "choose a folder you can write to"))
    return folder


def write_text(path: str | Path, text: str) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def write_bytes(path: str | Path, data: bytes | memoryview) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def to_jsonable(value: Any) -> Any:
    """NumPy scalars/arrays and tuples to plain JSON types; non-finite floats to None."""
    if isinstance(value, Mapping):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if np.isfinite(value) else None
    if isinstance(value, (np.bool_,)):
        return bool(value)
    if isinstance(value, Path):
        return str(value)
    return value


def dumps_json(data: Any) -> str:
    return json.dumps(to_jsonable(data), indent=2)


def write_json(path: str | Path, data: Any) -> Path:
    return write_text(path, dumps_json(data) + "\n")


def write_csv(path: str | Path, columns: Mapping[str, np.ndarray],
              units: Mapping[str, str] | None = None) -> Path:
    """Columns of equal length to CSV; the header carries units as ``name [unit]``."""
    names = list(columns)
    arrays = [np.asarray(columns[name]).ravel() for name in names]
    lengths = {a.size for a in arrays}
    if len(lengths) > 1:
        sizes = {n: a.size for n, a in zip(names, arrays, strict=True)}
        raise ValueError(f"CSV columns differ in length: {sizes}")
    units = units or {}
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow([f"{n} [{units[n]}]" if n in units else n for n in names])
    for row in zip(*arrays, strict=True):
        writer.writerow([repr(float(v)) if isinstance(v, (float, np.floating)) else v
                         for v in row])
    return write_text(path, buffer.getvalue())


def write_figure(path: str | Path, figure, *, dpi: int = 120) -> Path:
    with atomic_path(path) as tmp:
        figure.savefig(tmp, format=Path(path).suffix.lstrip(".") or "png", dpi=dpi,
                       bbox_inches="tight")
    return Path(path)


def write_netcdf(path: str | Path, variables: Mapping[str, tuple],
                 coords: Mapping[str, tuple] | None = None,
                 attrs: Mapping[str, Any] | None = None) -> Path:
    """Variables and coordinates in xarray's tuple form, ``{name: (dims, values, attrs)}``, to
    NetCDF4 (HDF5 with netCDF's conventions), atomically.

    The file is what ``xarray.Dataset(variables, coords=coords, attrs=attrs).to_netcdf(path,
    engine="h5netcdf")`` writes (``tests/io/test_results.py`` compares the two): the same
    dimensions in the same order, the variables in xarray's order (data, then coordinates),
    ``_FillValue = NaN`` on floating-point variables, no chunking or compression. Values are
    integer or floating-point arrays, every coordinate is a dimension coordinate (its one
    dimension is its name) and every attribute a string, a number or a 1-d array of numbers,
    which is what flexmech writes; anything else (a boolean, which netCDF has no type for) is
    refused with a ``ValueError`` before the file is opened. Read it with
    ``xarray.open_dataset(path, engine="h5netcdf")``.

    Written with h5py, the HDF5 library h5netcdf itself writes through, by netCDF4's rules as
    h5netcdf applies them (:func:`_write_netcdf4`): h5netcdf looks every HDF5 object up by its
    path each time it touches it, 4.5 ms a variable, so the 88 variables of a closed loop's
    ``fourbar.nc`` took 0.44 s of a 1.9 s warm ``flexmech simulate`` (0.12 s this way). Nor are
    xarray and pandas imported: 0.34 s more (issue 6, B6).
    """
    import h5py

    entries = [(name, *_as_variable(name, spec)) for name, spec in variables.items()]
    for name, spec in (coords or {}).items():
        entries.append((name, *_as_variable(name, spec)))
        if entries[-1][1] != (name,):
            raise ValueError(f"NetCDF coordinate {name!r}: must be a dimension coordinate, with "
                             f"the one dimension ({name!r},), got {entries[-1][1]}; pass it "
                             "as a variable instead")
    sizes: dict[str, int] = {}
    for name, dims, values, _ in entries:
        for dim, size in zip(dims, values.shape, strict=True):
            if sizes.setdefault(dim, size) != size:
                raise ValueError(f"NetCDF variable {name!r}: dimension {dim!r} has size {size}, "
                                 f"another variable gives it {sizes[dim]}")
    for owner, owned in [("the file", attrs or {})] + [(f"variable {name!r}", var_attrs)
                                                       for name, _, _, var_attrs in entries]:
        for key, value in owned.items():
            kind = np.asarray(value).dtype.kind
            if kind not in "iufSU" or (np.ndim(value) > 1):
                raise ValueError(f"NetCDF attribute {key!r} of {owner}: must be a string, a "
                                 f"number or a 1-d array of numbers, got {value!r}; convert it "
                                 "(e.g. bool to int)")
    for name, dims, _, _ in entries:
        if name in sizes and dims != (name,):
            raise ValueError(f"NetCDF variable {name!r}: named like a dimension but not its "
                             f"coordinate (dimensions {dims}); rename the variable")
    # Built in memory, then written as plain bytes: HDF5 writing straight to a file that
    # runs out of room (ENOSPC, ``ulimit -f``) fails in its cleanup and crashes the process.
    image = io.BytesIO()
    with h5py.File(image, "w", track_order=True) as f:
        _write_netcdf4(f, sizes, entries, attrs or {})
    write_bytes(path, image.getbuffer())
    return Path(path)


#: The ``NAME`` of a dimension scale that is not a variable (netCDF-C's ``DIM_WITHOUT_VARIABLE``
#: followed by the size in ten characters).
_NOT_A_VARIABLE = "This is a netCDF dimension but not a netCDF variable.{:10d}"


def _write_netcdf4(f, sizes: Mapping[str, int], entries, attrs: Mapping[str, Any]) -> None:
    """The objects of a netCDF4 file in the open ``h5py.File`` ``f``, as h5netcdf creates them.

    * Each dimension is an HDF5 *dimension scale* numbered by ``_Netcdf4Dimid`` in the order of
      ``sizes``: the dimension's coordinate variable, or else a ``>f4`` dataset of its size
      named by :data:`_NOT_A_VARIABLE`. Those are created first, then the variables in order.
    * Every variable's axes are attached to their scales (``DIMENSION_LIST``) and listed by
      dimension number in ``_Netcdf4Coordinates``; a floating-point one gets the HDF5 fill
      value and the ``_FillValue`` attribute NaN.
    * Groups and datasets track the creation order of their links and attributes, which
      netCDF-C needs to read them in order; the root's ``_NCProperties`` names the writer.
    """
    import h5py

    dimid = {dim: np.int32(i) for i, dim in enumerate(sizes)}
    for key, value in attrs.items():
        f.attrs[key] = _attribute(value)
    scales = {}
    for dim, size in sizes.items():
        if not any(name == dim for name, *_ in entries):
            scale = f.create_dataset(dim, (size,), dtype=">f4", track_order=True)
            scale.attrs["_Netcdf4Dimid"] = dimid[dim]
            scale.make_scale(_NOT_A_VARIABLE.format(size))
            scales[dim] = scale
    datasets = []
    for name, dims, values, var_attrs in entries:
        floating = np.issubdtype(values.dtype, np.floating)
        fill = values.dtype.type(np.nan) if floating else None
        ds = f.create_dataset(name, data=values, fillvalue=fill, track_order=True)
        if name in sizes:                           # a dimension coordinate: its own scale
            ds.attrs["_Netcdf4Dimid"] = dimid[name]
            ds.make_scale(name)
            scales[name] = ds
        else:
            datasets.append((ds, dims))
        ds.attrs["_Netcdf4Coordinates"] = np.array([dimid[d] for d in dims], dtype=np.int32)
        if floating:
            ds.attrs["_FillValue"] = np.atleast_1d(fill)
        for key, value in var_attrs.items():
            ds.attrs[key] = _attribute(value)
    for ds, dims in datasets:                       # once every scale exists
        for axis, dim in enumerate(dims):
            ds.dims[axis].attach_scale(scales[dim])
    properties = (f"version=2,flexmech={_version()},hdf5={h5py.version.hdf5_version},"
                  f"h5py={h5py.__version__}")
    f.attrs["_NCProperties"] = np.array(properties, dtype=h5py.string_dtype("ascii",
                                                                             len(properties)))


def _attribute(value):
    """An attribute value as netCDF stores it: a number as a one-element array."""
    if np.isscalar(value) and np.asarray(value).dtype.kind not in "SU":
        return np.atleast_1d(value)
    return value


def _version() -> str:
    from flexmech import __version__

    return __version__


def _as_variable(name: str, spec: tuple) -> tuple[tuple[str, ...], np.ndarray, Mapping]:
    dims, values, *rest = spec
    dims = (dims,) if isinstance(dims, str) else tuple(dims)
    values = np.asarray(values)
    if values.ndim != len(dims):
        raise ValueError(f"NetCDF variable {name!r}: {values.ndim}-d values for dimensions {dims}")
    if values.dtype.kind not in "iuf":
        raise ValueError(f"NetCDF variable {name!r}: values must be integer or floating point, "
                         f"got dtype {values.dtype}; convert them (e.g. bool to int8) first")
    return dims, values, (rest[0] if rest else {})
