"""How flexmech compiles its hot paths: :func:`kernel`, Numba's ``njit`` cached on disk and
without the Numba runtime's reference counting (``_nrt=False``).

Why (measured, issue 6, B5; 5-node four-bar, 2-core EPYC): Numba increments and decrements an
atomic reference count whenever an array is taken from the model's data tuple or a view is cut
from a workspace, and its pruning pass cannot remove the pairs that span calls and loops
(numba/numba#2345, #2350). The kernels take ~25 arrays from their arguments per right-hand
side, so that bookkeeping was a third of the right-hand side: 2.80 us with it, 1.90 us without;
the closed NOC-LQG loop of B1 (10 s, ETDRK4) 58.1 -> 45.7 ms with the linear predictor.

The rule that makes it safe: a kernel compiled this way never allocates an array (Numba then
refuses to compile it) and never returns one, or a view of one (its caller would release a
reference the kernel never took). Every kernel here works in memory its caller owns -- the
workspaces built by ``compile_model`` and the loops' Python wrappers -- and returns status codes
and numbers. ``inline="always"`` helpers that return views are inlined into their caller's
code and follow the caller's setting. Allocating code (the open-loop driver
``compiled_open_loop._run``) keeps ``njit(cache=True)``.

:func:`c_view` cuts the kernels' workspace views: Numba's ``reshape`` calls a C helper
(``numba_attempt_nocopy_reshape``) for every view, ~17 ns, and one NOC-LQG step cuts ~30
views (~0.5 us of a 3.3 us step); the view built in place costs ~1 ns.
"""

from __future__ import annotations

import functools

from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic
from numba.np.arrayobj import make_array, populate_array

#: ``@kernel`` / ``@kernel(no_cpython_wrapper=True, inline="always", ...)``: ``njit`` with
#: ``cache=True, _nrt=False`` (module notes).
kernel = functools.partial(njit, cache=True, _nrt=False)


@intrinsic
def c_view(typingctx, base, offset, shape):
    """``base[offset:offset + prod(shape)].reshape(shape)`` for a contiguous 1-D ``base``,
    built in place (module notes). No bounds check: the caller's layout guarantees the range
    (``compile_model``'s workspace table). The view shares ``base``'s memory and, under the
    Numba runtime, holds a reference to it like any view."""
    if not (isinstance(base, types.Array) and base.ndim == 1 and base.layout == "C"
            and isinstance(offset, types.Integer)
            and isinstance(shape, types.UniTuple) and isinstance(shape.dtype, types.Integer)):
        return None
    ndim = len(shape)
    view = base.copy(ndim=ndim, layout="C")        # keeps dtype, readonly, aligned

    def codegen(context, builder, signature, args):
        ary = make_array(base)(context, builder, args[0])
        out = make_array(view)(context, builder)
        dims = [context.cast(builder, d, shape.dtype, types.intp)
                for d in cgutils.unpack_tuple(builder, args[2], ndim)]
        strides, stride = [], ary.itemsize
        for dim in reversed(dims):
            strides.insert(0, stride)
            stride = builder.mul(stride, dim)
        start = context.cast(builder, args[1], offset, types.intp)
        populate_array(out, data=builder.gep(ary.data, [start]), shape=dims, strides=strides,
                       itemsize=ary.itemsize, meminfo=ary.meminfo, parent=ary.parent)
        value = out._getvalue()
        if context.enable_nrt:
            context.nrt.incref(builder, view, value)
        return value

    return view(base, offset, shape), codegen
