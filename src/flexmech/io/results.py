"""Result files, written atomically: a temporary file in the target folder, then a rename.

A reader never sees a half-written file and a failed run leaves no partial output behind.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np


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
        try:
            mode = os.stat(path).st_mode & 0o7777
        except FileNotFoundError:
            umask = os.umask(0)
            os.umask(umask)
            mode = 0o666 & ~umask
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def check_output_folder(path: str | Path | None, option: str = "--out") -> Path | None:
    """Refuse an output folder that cannot receive results, before anything is computed.

    The folder may exist (its result files are replaced) or be created; it must not be a file,
    lie under a file, be a dangling link, or be unwritable. ``None`` (no output) passes.

    Raises
    ------
    ConfigError
        Naming ``option``, the rule and the value.
    """
    from flexmech.errors import ConfigError, field_error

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
    NetCDF4 through h5netcdf, atomically.

    The file is what ``xarray.Dataset(variables, coords=coords, attrs=attrs).to_netcdf(path,
    engine="h5netcdf")`` writes (``tests/io/test_results.py`` compares the two): the same
    dimensions in the same order, the variables in xarray's order (data, then coordinates),
    ``_FillValue = NaN`` on floating-point variables, no chunking or compression. Values are
    integer or floating-point arrays and every coordinate is a dimension coordinate (its one
    dimension is its name), which is what flexmech writes; anything else is refused with a
    ``ValueError`` before the file is opened. Written without importing xarray and pandas:
    their import was 0.34 s of a 1.5 s warm ``flexmech simulate`` (issue 6, B6). Read it with
    ``xarray.open_dataset(path, engine="h5netcdf")``.
    """
    import h5netcdf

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
    with atomic_path(path) as tmp:
        with h5netcdf.File(tmp, "w") as f:
            f.dimensions = sizes
            for key, value in (attrs or {}).items():
                f.attrs[key] = value
            for name, dims, values, var_attrs in entries:
                floating = np.issubdtype(values.dtype, np.floating)
                var = f.create_variable(name, dims, values.dtype, data=values,
                                        fillvalue=values.dtype.type(np.nan) if floating else None)
                for key, value in var_attrs.items():
                    var.attrs[key] = value
    return Path(path)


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
