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
        # mkstemp creates the file 0600; give the result the permissions of any new file.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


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


def write_netcdf(path: str | Path, dataset) -> Path:
    """An ``xarray.Dataset`` to NetCDF4 (h5netcdf engine), atomically."""
    with atomic_path(path) as tmp:
        dataset.to_netcdf(tmp, engine="h5netcdf")
    return Path(path)
