"""Controller designs kept on disk, next to the compiled kernels: a run repeated with the same
design model and controller settings loads its NOC-LQG design instead of solving it again.

The NOC-LQG design of the preset (36 scheduling angles, two Riccati equations each, and the
quasi-static deflection at 72 crank angles by Newton's method on the NumPy model) takes
0.6 s of a warm ``flexmech simulate --controller noc-lqg --duration 1.5`` of 2.9 s; loading
it takes milliseconds.

* **Key**: SHA-256 of the design's inputs, described exactly (:func:`_canonical`): a
  dataclass by its class and ``init`` fields (the design model's ``FourBar`` and damping, the
  options), an object with slots by its slots (the reference), arrays by dtype, shape and
  bytes (the measurement rows and deviations), numbers as they are; with the versions of
  NumPy and SciPy. An input it cannot describe (any other object) is not cached: the design
  runs as without a cache. The folder is :func:`flexmech._environment.kernel_cache_dir`'s,
  one per version of flexmech's sources: a change of any source file, the design code's
  included, starts an empty one.
* **Value**: every other ``init`` field of the
  :class:`~flexmech.control.noc_lqg.NocLqgController` the design returned, in an ``.npz``
  read without pickle; the model, the reference and the options are the caller's own
  objects again. A file that cannot be read is designed again and replaced; files are written
  whole (a temporary file renamed), so parallel runs never read half of one.
* The loaded controller is the computed one field by field and bit by bit, and so are its
  steps (``tests/experiments/test_design_cache.py``). The design's warning of slow sampling is
  not replayed: the closed loop states it itself
  (:func:`~flexmech.control.fourbar_sampling.check_loop_sampling`) and silences the design's.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import os
import pickle
import tempfile
import zipfile
from collections.abc import Callable
from typing import TypeVar

import numpy as np

from flexmech._environment import kernel_cache_dir

T = TypeVar("T")

class _Unkeyable(TypeError):
    """An input the key cannot describe exactly."""


def _canonical(value):
    """``value`` as nested tuples of plain values that determine it: a dataclass by its class
    and ``init`` fields (its other fields are derived from them), an object with
    ``__slots__`` by its slots, arrays by dtype, shape and bytes."""
    if value is None or isinstance(value, (bool, int, float, complex, str, bytes)):
        return value
    if isinstance(value, np.generic):
        return (value.dtype.str, value.item())
    if isinstance(value, np.ndarray):
        return ("ndarray", value.dtype.str, value.shape, np.ascontiguousarray(value).tobytes())
    if isinstance(value, (tuple, list)):
        return (type(value).__name__, tuple(_canonical(v) for v in value))
    kind = f"{type(value).__module__}.{type(value).__qualname__}"
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return (kind, tuple((f.name, _canonical(getattr(value, f.name)))
                            for f in dataclasses.fields(value) if f.init))
    if not hasattr(value, "__dict__"):       # every attribute in slots, of the class or a base
        slots = [name for cls in type(value).__mro__ for name in cls.__dict__.get("__slots__", ())]
        if slots:
            return (kind, tuple((name, _canonical(getattr(value, name))) for name in slots))
    raise _Unkeyable(kind)


def design_key(**inputs) -> str | None:
    """The cache key of a design from ``inputs`` (with the NumPy and SciPy versions), or None
    when an input is not a value the key can describe (:func:`_canonical`)."""
    import scipy

    try:
        canonical = _canonical((np.__version__, scipy.__version__, sorted(inputs.items())))
    except _Unkeyable:
        return None
    return hashlib.sha256(pickle.dumps(canonical, protocol=5)).hexdigest()


def cached_design(design: Callable[[], T], kind: type[T], *, kept: dict, inputs: dict) -> T:
    """``design()``, or the ``kind`` (a dataclass) stored for the same design inputs.

    ``kept``: the inputs that are also fields of ``kind`` holding the caller's objects (the
    model, the reference, the options), given back as they are; ``inputs``: the other
    arguments of the design. Both make the key; every other ``init`` field of ``kind`` is
    stored. A computed design is stored.
    """
    folder = kernel_cache_dir()
    key = design_key(**kept, **inputs)
    if key is None or folder is None:
        return design()
    path = os.path.join(folder, "designs", key + ".npz")
    loaded = _load(path, kind, kept)
    if loaded is not None:
        return loaded
    result = design()
    with contextlib.suppress(OSError):
        _store(path, result, kept)
    return result


def _store(path: str, result, kept: dict) -> None:
    arrays = {}
    for f in dataclasses.fields(result):
        if not f.init or f.name in kept:
            continue
        value = getattr(result, f.name)
        arrays[f.name] = np.zeros(0) if value is None else np.asarray(value)
        arrays[f.name + ".none"] = np.array(value is None)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=os.path.dirname(path), suffix=".tmp")
    try:
        with os.fdopen(handle, "wb") as out:
            np.savez(out, **arrays)
        os.replace(temporary, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.remove(temporary)
        raise


def _load(path: str, kind: type, kept: dict):
    """The ``kind`` stored at ``path`` with the ``kept`` fields, or None (no file, a file that
    cannot be read, or one of another version of ``kind``)."""
    try:
        with np.load(path, allow_pickle=False) as stored:
            values = {}
            for name in stored.files:
                if name.endswith(".none"):
                    continue
                value = stored[name]
                if bool(stored[name + ".none"]):
                    values[name] = None
                else:
                    values[name] = value.item() if value.ndim == 0 else value
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        return None
    expected = {f.name for f in dataclasses.fields(kind) if f.init} - set(kept)
    if set(values) != expected:
        return None
    try:
        return kind(**values, **kept)
    except (TypeError, ValueError):    # fields the class refuses (ConfigError is a ValueError)
        return None
