"""Results of long deterministic computations kept on disk, next to the compiled kernels: a
run repeated with the same inputs loads them instead of computing them again.

Two kinds are kept, both used by every closed loop of the four-bar:

* **NOC-LQG designs** (:func:`cached_design`; folder ``designs``). The preset's design (36
  scheduling angles, two Riccati equations each, and the quasi-static deflection at 72 crank
  angles by Newton's method on the NumPy model) took 0.6 s of a warm ``flexmech simulate
  --controller noc-lqg --duration 1.5`` of 2.9 s; loading it takes milliseconds.
* **Arrays** (:func:`cached_array`): the ETDRK4 operator table of a plant
  (:func:`flexmech.mechanisms.fourbar.terms.operator_table`; folder ``etdrk4-operators``),
  0.19 s of the 17-node truth plant's 72 angles in the same command.

How:

* **Key**: SHA-256 of the inputs, described exactly (:func:`_canonical`): a dataclass by its
  class and ``init`` fields (the design model's ``FourBar`` and damping, the options), an
  object with slots by its slots (the reference), arrays by dtype, shape and bytes (the
  measurement rows and deviations), numbers as they are; with the versions of NumPy and
  SciPy. An input it cannot describe (any other object) is not cached: the computation runs
  as without a cache. The folder is :func:`flexmech._environment.kernel_cache_dir`'s, one per
  version of flexmech's sources: a change of any source file, the computing code's included,
  starts an empty one.
* **Value**: arrays in an ``.npz`` read without pickle (for a design, every other ``init``
  field of the :class:`~flexmech.control.noc_lqg.NocLqgController` the design returned; the
  model, the reference and the options are the caller's own objects again). A file that
  cannot be read, or holds what the caller refuses, is computed again and replaced; files are
  written whole (a temporary file renamed), so parallel runs never read half of one.
* What is loaded is the computed value bit for bit: a design field by field, and so are its
  steps (``tests/io/test_cache.py``). The design's warning of slow sampling is not replayed:
  the closed loop states it itself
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


def cache_key(**inputs) -> str | None:
    """The cache key of ``inputs`` (with the NumPy and SciPy versions), or None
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
    stored = {f.name for f in dataclasses.fields(kind) if f.init} - set(kept)

    def rebuild(values: dict):
        if set(values) != stored:                  # another version of ``kind``
            return None
        try:
            return kind(**values, **kept)
        except (TypeError, ValueError):    # fields the class refuses (ConfigError is a ValueError)
            return None

    return _cached(design, lambda result: {name: getattr(result, name) for name in stored},
                   rebuild, folder="designs", inputs={**kept, **inputs})


def cached_array(compute: Callable[[], np.ndarray], *, folder: str, inputs: dict) -> np.ndarray:
    """``compute()``, or the array stored in ``folder`` for the same ``inputs`` (its key)."""
    return _cached(compute, lambda value: {"value": value},
                   lambda values: values["value"] if set(values) == {"value"} else None,
                   folder=folder, inputs=inputs)


def _cached(compute: Callable[[], T], encode: Callable[[T], dict],
            decode: Callable[[dict], T | None], *, folder: str, inputs: dict) -> T:
    """``compute()``, or ``decode`` of the arrays stored for ``inputs``; a computed value is
    stored as the arrays ``encode`` gives (None allowed)."""
    base = kernel_cache_dir()
    key = cache_key(**inputs)
    if key is None or base is None:
        return compute()
    path = os.path.join(base, folder, key + ".npz")
    values = _load(path)
    if values is not None:
        loaded = decode(values)
        if loaded is not None:
            return loaded
    result = compute()
    with contextlib.suppress(OSError):
        _store(path, encode(result))
    return result


def _store(path: str, values: dict) -> None:
    arrays = {}
    for name, value in values.items():
        arrays[name] = np.zeros(0) if value is None else np.asarray(value)
        arrays[name + ".none"] = np.array(value is None)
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


def _load(path: str) -> dict | None:
    """The values stored at ``path`` (a 0-d array as its item), or None (no file, or one that
    cannot be read)."""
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
    return values
