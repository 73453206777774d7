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
"""

from __future__ import annotations

import functools

from numba import njit

#: ``@kernel`` / ``@kernel(no_cpython_wrapper=True, inline="always", ...)``: ``njit`` with
#: ``cache=True, _nrt=False`` (module notes).
kernel = functools.partial(njit, cache=True, _nrt=False)
