"""How flexmech compiles its hot paths: :func:`kernel`, Numba's ``njit`` with options set on
each of flexmech's functions, and nothing else of Numba changed.

Options (Numba's public ``njit`` options, the same on every kernel unless its decorator says
otherwise):

* ``cache=True``, in flexmech's own folder (:func:`flexmech._environment.kernel_cache_dir`:
  one per version of flexmech's sources, private to the user, checked before use). The
  folder is handed to Numba while the kernel's dispatcher is created, which is when Numba
  fixes where a function is cached; Numba's setting is put back at once, so functions of
  other packages are cached where Numba would cache them. When no safe folder exists the
  kernels are compiled in every process (``cache=False``), as flexmech says once on stderr.
  Only entry points are cached, not a kernel that only compiled code calls
  (``no_cpython_wrapper=True``): an entry point's cached code holds its callees, linked in.
  A callee loaded from the cache that another process wrote, linked into a caller compiled
  afresh, crashed LLVM's JIT (segmentation fault in ``finalize_object``) when the two workers
  of the test suite shared one cache: reproduced with the folder they left, and gone with
  callees compiled into each caller.
* ``error_model="numpy"``: a division by zero gives ``inf``/``nan`` as in NumPy instead of
  raising; the kernels report failures by status codes and check for non-finite values
  themselves, and Numba then needs no zero test before each division.
* ``boundscheck=False``: the default, written out so that ``NUMBA_BOUNDSCHECK=1`` set for a
  user's own code does not slow flexmech's loops (set it on a kernel to debug one).

Callers add ``inline="always"``, ``fastmath=...`` or ``no_cpython_wrapper=True`` (a kernel that
only compiled code calls) in their own decorators.

:func:`c_view` and :func:`table_view` cut the workspace views the kernels work in. ``c_view`` is
an ``@intrinsic`` that fills the view's array structure from the base's (the target context's
``make_array`` and ``make_tuple``, the struct proxy's ``_getvalue`` as in Numba's extension
examples): ``base[a:b].reshape(shape)`` calls Numba's C reshape helper for every view, and the
closed loop of B1 (10 s, linear predictor, ETDRK4) took 219 ms that way against 110 ms with the
intrinsic, same numbers (one measurement each, machine under load).

What Numba as shipped costs against the former patched Numba (``bench/compiled_bench.py``, the
best of three alternated processes a version; ``bench/last_compiled_bench.txt``, a 2-core AMD
EPYC with AVX-512): the cold NOC-LQG ``flexmech simulate`` 1.51x the CPU seconds (13.9 against
9.2), the B1 closed loop 0.99x, a controller step called from Python 0.99x (RK4 predictor: 40
right-hand sides) and 0.97x (linear predictor), the right-hand side 0.98x at 5 and 9 nodes,
1.03x at 17 (dense) and 0.97x with the Woodbury solve. Numba's optimizer sees every workspace
view as possibly aliasing every other (they share one memory): a short intermediate kept in a
view is stored and reloaded around each use, so the kernels keep such values in scalars
(``_assemble``'s mass block, ``bench/README.md``). The patches skipped the optimization and
machine code of every callee on its own (compiled.py's module notes, "Compile time"), dropped
Numba's reference counting in the kernels (``_nrt=False`` is a private option; :func:`borrowed`
and :func:`c_view`'s borrowed views let Numba's refprune pass erase the counts instead) and
memoized the typing of each call's arguments.
"""

from __future__ import annotations

import sys
import threading

import numba
import numpy as np
from numba import njit, types
from numba.extending import intrinsic, register_jitable

from flexmech._environment import kernel_cache_dir, kernels_cached, say_once

#: ``@overload(..., jit_options=OVERLOAD_OPTIONS)``: an implementation chosen by type compiles
#: with the kernels' options (module notes); Numba caches no overload on disk by itself, so
#: ``cache`` is not among them.
OVERLOAD_OPTIONS = {"error_model": "numpy", "boundscheck": False}

#: Shown once, on a terminal only, when the kernels are about to be compiled into an empty
#: cache (the first run of a version of flexmech).
COMPILING_NOTICE = ("flexmech: compiling its kernels (first run of this version: 13-35 CPU-seconds "
                    "for the compiled closed loop; cached afterwards)...")

#: Held while ``numba.config.CACHE_DIR`` points at flexmech's folder (:func:`kernel`).
_CACHE_DIR_LOCK = threading.Lock()


def _announce_first_compile() -> None:
    if not kernels_cached() and sys.stderr is not None and sys.stderr.isatty():
        say_once(COMPILING_NOTICE)


def kernel(function=None, /, **options):
    """``numba.njit`` with flexmech's kernel options (module notes): ``@kernel`` or
    ``@kernel(inline="always", ...)``; keyword ``options`` are Numba's and override the
    defaults."""
    if function is None:
        return lambda function: kernel(function, **options)
    folder = kernel_cache_dir()
    _announce_first_compile()
    # Only entry points are cached (module notes): a kernel that only compiled code calls is
    # compiled into each entry point that calls it, never loaded from the cache on its own.
    entry = not options.get("no_cpython_wrapper", False)
    options = {"cache": folder is not None and entry, **OVERLOAD_OPTIONS, **options}
    if not options["cache"]:
        return njit(**options)(function)
    # Numba's locator reads the folder when the dispatcher enables caching, inside njit.
    with _CACHE_DIR_LOCK:
        previous = numba.config.CACHE_DIR
        numba.config.CACHE_DIR = folder
        try:
            return njit(**options)(function)
        finally:
            numba.config.CACHE_DIR = previous


def _contiguous_1d(base) -> bool:
    return isinstance(base, types.Array) and base.ndim == 1 and base.layout == "C"


@intrinsic
def c_view(typingctx, base, offset, shape):
    """``base[offset:offset + prod(shape)].reshape(shape)`` for a contiguous 1-D ``base``: the
    C-contiguous view of shape ``shape`` (a tuple of integers) starting at element ``offset``,
    sharing ``base``'s memory, :func:`borrowed` (compiled code only): it holds no reference, so
    it must not outlive the caller's hold on ``base`` (never return it to Python or store it).
    A range beyond ``base`` is not checked: the caller's layout guarantees it
    (``compile_model``'s workspace table). Built in place, as ``reshape`` builds its result
    but without the call to Numba's C helper that checks whether a copy is needed (module
    notes)."""
    if not (_contiguous_1d(base) and isinstance(offset, types.Integer)
            and isinstance(shape, types.UniTuple) and isinstance(shape.dtype, types.Integer)):
        return None
    ndim = len(shape)
    view = base.copy(ndim=ndim, layout="C")        # keeps dtype, readonly, aligned
    extents = types.UniTuple(types.intp, ndim)

    def codegen(context, builder, signature, args):
        ary = context.make_array(base)(context, builder, args[0])
        dims = [context.cast(builder, builder.extract_value(args[2], k), shape.dtype, types.intp)
                for k in range(ndim)]
        strides, stride = [], ary.itemsize
        for dim in reversed(dims):
            strides.insert(0, stride)
            stride = builder.mul(stride, dim)
        nitems = dims[0]
        for dim in dims[1:]:
            nitems = builder.mul(nitems, dim)
        out = context.make_array(view)(context, builder)
        out.nitems, out.itemsize = nitems, ary.itemsize
        out.data = builder.gep(ary.data, [context.cast(builder, args[1], offset, types.intp)])
        out.shape = context.make_tuple(builder, extents, dims)
        out.strides = context.make_tuple(builder, extents, strides)
        return _borrowed_value(context, builder, view, out._getvalue())

    return view(base, offset, shape), codegen


def _borrowed_value(context, builder, typ, value):
    if isinstance(typ, types.Array):
        ary = context.make_array(typ)(context, builder, value)
        ary.meminfo = context.get_constant_null(types.MemInfoPointer(typ.dtype))
        ary.parent = context.get_constant_null(types.pyobject)
        return ary._getvalue()
    if isinstance(typ, types.BaseTuple):
        for k, member in enumerate(typ):
            item = _borrowed_value(context, builder, member, builder.extract_value(value, k))
            value = builder.insert_value(value, item, k)
    return value


@intrinsic
def borrowed(typingctx, value):
    """``value`` with each array in it (itself, or the members of a tuple or named tuple, nested)
    replaced by the same view holding no reference to its memory (compiled code only).

    Numba counts references to arrays: every view or slice of an array, and every array a
    kernel passes to another, takes a reference and drops it again, each a call into Numba's
    runtime (around which LLVM must also save the registers it holds). Numba's own LLVM pass
    (``refprune``, on by default) erases the count operations on a reference it can see to be
    null. Kernels therefore borrow the arrays they are given, on entry (``x, data, out =
    borrowed((x, data, out))``): every view and slice cut from them then counts nothing, and
    the calls leave the machine code (the right-hand side's ``_assemble`` had 179 of them
    among its 233 calls; none now). That is safe because the caller holds the arrays for the
    whole call; a borrowed array must not outlive the call: never return it, or store it where
    Python can see it. Measured, interleaved runs (``bench/README.md``): the controller step
    with the RK4 predictor 87-96 -> 70-73 us, the right-hand side at 5 nodes 2.05-2.41 ->
    1.75-1.93 us."""
    def codegen(context, builder, signature, args):
        return _borrowed_value(context, builder, value, args[0])

    return value(value), codegen


@register_jitable
def _view1(base, table, j):
    return c_view(base, table[j, 0], (table[j, 1],))


@register_jitable
def _view2(base, table, j):
    return c_view(base, table[j, 0], (table[j, 1], table[j, 2]))


@register_jitable
def _view3(base, table, j):
    return c_view(base, table[j, 0], (table[j, 1], table[j, 2], table[j, 3]))


@register_jitable
def _view4(base, table, j):
    return c_view(base, table[j, 0], (table[j, 1], table[j, 2], table[j, 3], table[j, 4]))


def packed(tables: dict[int, np.ndarray], scratch: dict[int, tuple[int, ...]]
           ) -> tuple[np.ndarray, np.ndarray]:
    """One flat float array holding ``tables`` (row -> array) then zeros of the ``scratch``
    shapes (row -> shape), and its layout ``(rows, 6)``: offset, shape (up to 4 axes, zero
    padded), number of axes, a row each, every row named once; :func:`table_view` cuts the
    views. A kernel's data are one such array rather than an array each: Numba passes every
    member of every array of a named tuple to a kernel, and types each array of it at every call
    from Python (:class:`flexmech.mechanisms.fourbar.compiled.MechanismData`,
    :class:`flexmech.control.compiled_noc_lqg.ControllerData`)."""
    shapes = {row: np.shape(table) for row, table in tables.items()} | scratch
    if sorted(shapes) != list(range(len(shapes))) or len(shapes) != len(tables) + len(scratch):
        raise AssertionError("the rows of the layout must be named once each, 0 to n - 1")
    layout = np.zeros((len(shapes), 6), dtype=np.int64)
    offset = 0
    for row in sorted(shapes):
        shape = shapes[row]
        layout[row, 0] = offset
        layout[row, 1:1 + len(shape)] = shape
        layout[row, 5] = len(shape)
        offset += int(np.prod(shape))
    memory = np.zeros(offset)
    for row, table in tables.items():
        start = layout[row, 0]
        memory[start:start + np.size(table)] = np.ravel(table)
    return memory, layout


def table_view(ndim: int):
    """A compiled function ``view(base, table, j)``: ``c_view(base, table[j, 0], (table[j, 1],
    ..., table[j, ndim]))``, the ``ndim``-D view (1 to 4) that row ``j`` of an integer table
    describes (offset, then shape; ``compile_model``'s workspace table)."""
    views = {1: _view1, 2: _view2, 3: _view3, 4: _view4}
    if ndim not in views:
        raise ValueError(f"table_view: `ndim` must be 1, 2, 3 or 4, got {ndim!r}")
    return views[ndim]
