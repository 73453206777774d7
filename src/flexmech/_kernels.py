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

One optimization per entry point. Numba compiles a kernel's callees first, each into a module
of its own that it optimizes with LLVM's module passes (inlining among them) and emits as
machine code; the caller then links copies of those modules into its own and runs the module
passes over the whole again. Each level of the call tree re-optimizes everything below it,
and the optimized copies are thrown away: only the entry point's machine code runs. So the
library of a flexmech function that calls other flexmech kernels and is compiled as somebody's
callee (:class:`_LinkedOnceLibrary`: its ``numba:compile`` event arrives while another is
open, and the library is that function's own) skips the module passes; Numba's per-function
passes still run, and its caller's module passes cover its code. Leaf kernels keep theirs:
they are cheap (a module of one function), and optimized once more inside their caller they
run faster: skipping them made the chord-shortening right-hand side at 17 nodes 80-90 us
against 60-67 us (``_link_quadrature``'s loops), and keeping them costs no measurable compile
time. Measurements: ``bench/README.md``, "third session" (the cold NOC-LQG
``flexmech simulate``: module passes 7.0 -> 0.7 s, machine code 6.9 -> 3.1 s; the loop no
slower). The price: a kernel first compiled as a callee and later called from Python runs its
own callees as calls, not inlined; ``dopri5`` over 1 s of the four-bar from Python 13.3-13.5
ms that way against 13.1-18.0 ms compiled for Python first, no difference to measure (third
session, before ``dopri5`` became a thin Python entry, below). Results
are the same but for kernels compiled with ``fastmath`` reassociation (the controller's
``_matvec_add``), whose last bits may depend on which caller compiled them first. Functions
of other packages, and Numba's internal helpers, are optimized as Numba does.

No runtime unrolling. LLVM's loop unroller also unrolls loops whose trip count is known only at
run time, by 2-8 with a remainder loop behind (``*.epil``, ``*.prol``), when the CPU's cost
model allows it (it does on this machine's x86-64 CPU). flexmech's loops run over a link's
3-31 coordinates or a 3 x 3 block, where the remainder often does all the work, and the
copies are machine code to emit. So every loop of a flexmech function carries LLVM's
``llvm.loop.unroll.runtime.disable`` (:func:`_without_runtime_unrolling` marks its backward
branches in the IR text Numba parses; loops of constant trip count are still unrolled in
full), wherever its code is linked; other code is optimized as LLVM decides. Measured with
the process-wide option ``-unroll-runtime=false`` set around flexmech's modules, which the
marks replaced after review (the option cannot be unset, and left runtime unrolling forced
on for later code): the cold NOC-LQG ``flexmech simulate`` executed 5.7 % fewer instructions
(cachegrind, 46.32 -> 43.70 G; the marks instead of the option +1.0 %), and the code is
faster: the closed loop of B1 over 10 s 19.0 against 22.2-22.7 ms (linear predictor, ETDRK4)
and 30.2-30.8 against 36.2-37.5 ms (ETDRK4 predictor), the RK4 predictor's step 46-57 against
58-65 us, the right-hand side from 3 to 33 nodes equal or faster (``bench/README.md``, sixth
session); with the marks, 19.0-19.3 and 30.7-31.7 ms.

Machine code on demand. Numba also emits machine code for every library it finalizes, and
writes that object code to its disk cache, although a kernel compiled without a CPython
wrapper can only run inside a caller that links its IR (and emits it again, as part of its
own). Such a flexmech kernel's library (:func:`_deferrable`; not one with recursive calls,
which Numba resolves at run time) is finalized without machine code: the execution engine
never sees it, its disk cache holds its IR (Numba's bitcode format; loaded, it is deferred
again), and the environment Numba sets for it waits in :data:`_DEFERRED_ENVS` until a module
defining its global (its first caller, which carries a copy) is emitted. Asking for the
address of one of its functions (Numba does for a C wrapper, and for a first-class function
at call time, from any thread) emits it then, under Numba's compiler lock, as Numba would
have. ``NUMBA_DUMP_OPTIMIZED`` and ``NUMBA_DUMP_ASSEMBLY`` skip a library until it is
emitted. A kernel with a CPython wrapper is emitted as before, so the kernels Python calls
(``dopri5``, ``etdrk4``, ``noc_lqg_step``, ``reference_rows``) are thin wrappers of the
``*_kernel`` functions that compiled code calls. Measured on the cold NOC-LQG
``flexmech simulate``: 20 of its 30 libraries deferred (the ten emitted: the loop,
``cholesky_solve``, Numba's own helpers); "Finalize object" 4.9 -> 1.6 s; the command
17.3-19.2 -> 12.7-14.9 s (medians, interleaved; ``bench/README.md``).

No C wrappers (``no_cfunc_wrapper=True``). Numba also lowers, for every function it
compiles, a C-callable wrapper that only a first-class function value (a ``FunctionType``
argument) calls; flexmech passes its kernels to each other as dispatchers, whose calls are
resolved at compile time. Without the wrappers the cold NOC-LQG ``flexmech simulate``
executes 3.1 % fewer instructions (cachegrind, 64.83 -> 62.82 G; wall time too noisy for
it, ``bench/README.md``). A kernel cannot be a first-class function value.

Resolved once. Numba types every ``a[i]``, ``a[i] = x`` and ``x * y`` by trying the templates
registered for the operator in turn, with and without literal argument types (~10 tries a
resolution in the cold NOC-LQG command, each hashing the 22 compiler flags), at every call
site and again at lowering, although the answer depends only on the
function type, the typing context, the argument types, the flags and the target. While a
flexmech function is typed, :func:`_memoized_get_call_type` keeps that answer, with the
implementation key the resolution records for lowering, and gives back a copy (4,425 of
4,737 resolutions of the cold NOC-LQG command). Only ``types.Function`` (built-in functions
and operators) is memoized, never a failed resolution. A template registered later for the
same function makes a new function type (Numba's ``augment``), so it is never hidden; but
the few templates that answer by resolving another function (Numba's ``bool`` through
``operator.truth``, ``np.ravel`` through the array method) keep their first answer if only
that other function gains an overload later in the process (none of them is in flexmech's
kernels). Measured: the cold NOC-LQG ``flexmech simulate`` 56.65 -> 49.78 G instructions
(cachegrind, -12.1 %; 62.82 -> 55.65 G before the solve was chosen by type). A function
compiled for another package is typed as Numba types it; what flexmech's own compile types
in place (its ``inline="always"`` callees and overloads, Numba's helpers compiled while it
is lowered) goes through the memo too.

``CALLEES_OPTIMIZED_ONCE`` says whether the rules are installed: only on the Numba versions it
was checked against (:data:`_CHECKED_NUMBA`); elsewhere Numba is left as it is, and compiling
is only slower.

:func:`c_view` cuts the kernels' workspace views: Numba's ``reshape`` calls a C helper
(``numba_attempt_nocopy_reshape``) for every view, ~17 ns, and one NOC-LQG step cut ~30
views (~0.5 us of the second session's 3.3 us step); the view built in place costs ~1 ns.
"""

from __future__ import annotations

import functools
import re
import weakref

import llvmlite.binding as ll
import numba
from numba import njit, types
from numba.core import cgutils, event
from numba.core.codegen import CPUCodeLibrary, JITCodeLibrary, JITCPUCodegen, RuntimeLinker
from numba.core.compiler_lock import global_compiler_lock
from numba.core.registry import cpu_target
from numba.core.target_extension import get_local_target
from numba.core.targetconfig import ConfigStack
from numba.extending import intrinsic
from numba.np.arrayobj import make_array, populate_array

#: ``@kernel`` / ``@kernel(no_cpython_wrapper=True, inline="always", ...)``: ``njit`` with
#: ``cache=True, _nrt=False, no_cfunc_wrapper=True`` (module notes).
kernel = functools.partial(njit, cache=True, _nrt=False, no_cfunc_wrapper=True)
#: ``@overload(..., jit_options=OVERLOAD_OPTIONS)``: an implementation chosen by type compiles
#: like a kernel, without reference counting or a C wrapper (Numba's defaults for overloads
#: have both; not cached on disk, as Numba caches no overload on its own).
OVERLOAD_OPTIONS = {"_nrt": False, "no_cfunc_wrapper": True}


#: Numba versions (major, minor) whose ``CPUCodeLibrary._optimize_final_module`` only
#: optimizes (refcount pruning and LLVM passes, nothing the code needs to run) and whose
#: ``numba:compile`` events carry the dispatcher, under the global compiler lock.
_CHECKED_NUMBA = ((0, 68),)
#: The installed Numba's (major, minor).
_NUMBA_VERSION = tuple(int(part) for part in numba.__version__.split(".")[:2] if part.isdigit())


class _CompileStack(event.Listener):
    """The dispatchers Numba is compiling, innermost last: a kernel called by another one is
    compiled while its caller's typing runs, inside the caller's ``numba:compile`` event (the
    end event fires on errors too)."""

    def __init__(self) -> None:
        self.dispatchers: list = []

    def on_start(self, ev) -> None:
        self.dispatchers.append(ev.data.get("dispatcher"))

    def on_end(self, ev) -> None:
        if self.dispatchers and self.dispatchers[-1] is ev.data.get("dispatcher"):
            self.dispatchers.pop()

    @property
    def nested(self) -> bool:
        """True while the innermost compile is for a caller that is being compiled."""
        return len(self.dispatchers) >= 2

    def _innermost(self):
        """The Python function of the innermost compile, if it is one of flexmech's."""
        func = getattr(self.dispatchers[-1], "py_func", None) if self.dispatchers else None
        module = getattr(func, "__module__", None)
        return func if isinstance(module, str) and module.partition(".")[0] == "flexmech" else None

    @property
    def in_flexmech(self) -> bool:
        """True while a flexmech function is compiled (its own code, not a callee's)."""
        return self._innermost() is not None

    def flexmech(self, library_name: str) -> bool:
        """True while a flexmech function is compiled into its own library ``library_name``
        (Numba names it after the function's qualified name)."""
        return getattr(self._innermost(), "__qualname__", None) == library_name


_COMPILES = _CompileStack()
#: The code libraries of flexmech's own functions compiled in this process.
_FLEXMECH_LIBRARIES: weakref.WeakSet = weakref.WeakSet()


#: Mangled-name prefixes (Numba's Itanium mangling, ``funcdesc``): flexmech's own functions,
#: and the CPython wrappers that make a function callable from Python.
_OWN_PREFIX, _CPYTHON_PREFIX = "_ZN8flexmech", "_ZN7cpython"
#: ``env_name -> Environment`` that Numba set while its global had no machine code
#: (:class:`_LinkedOnceLibrary`); set when a module defining it is emitted.
_DEFERRED_ENVS: dict = {}


def _deferrable(module) -> bool:
    """Whether the finalized ``module`` defines flexmech functions that nothing but compiled
    code linking its IR can call (it has no CPython wrapper) and needs no symbol fixed at run
    time (Numba's placeholders for recursive calls, ``RuntimeLinker.PREFIX``)."""
    if any(gv.name.startswith(RuntimeLinker.PREFIX) for gv in module.global_variables):
        return False
    own = False
    for fn in module.functions:
        if fn.is_declaration:
            continue
        if fn.name.startswith(_CPYTHON_PREFIX):
            return False
        own = own or (fn.name.startswith(_OWN_PREFIX) and fn.linkage == ll.Linkage.external)
    return own


def _set_env(codegen, env_name: str, env) -> None:
    """Numba's ``set_env``, deferred while ``env_name`` has no machine code (Numba would write
    through a null address then)."""
    if codegen._engine.is_symbol_defined(env_name):
        JITCPUCodegen.set_env(codegen, env_name, env)
    else:
        _DEFERRED_ENVS[env_name] = env


def _set_deferred_envs(codegen) -> None:
    """Set the deferred environments whose globals now have machine code: a deferred kernel's
    callers carry copies of its environment global, and the engine binds the kernel, and
    every later copy, to the first definition it loads (as it did when Numba emitted the
    kernel first)."""
    for name in [name for name in _DEFERRED_ENVS if codegen._engine.is_symbol_defined(name)]:
        JITCPUCodegen.set_env(codegen, name, _DEFERRED_ENVS.pop(name))


#: LLVM IR text: a block label at the start of a line, and the targets of a branch.
_LABEL = re.compile(r'^"?([-\w$.]+)"?:')
_TARGET = re.compile(r'label %"?([-\w$.]+)"?')
#: First metadata number of the loop IDs added by :func:`_without_runtime_unrolling` (far above
#: the few that Numba numbers itself).
_LOOP_MD = 1 << 20


def _without_runtime_unrolling(ir: str) -> str:
    """The LLVM IR text ``ir`` with every backward branch (a branch to a block above it in its
    function: Numba lays out a loop's body after its header) marked with a loop ID carrying
    ``llvm.loop.unroll.runtime.disable`` (module notes, "No runtime unrolling"). LLVM ignores
    the mark on a branch that is not a loop's latch."""
    lines, loops = [], []
    seen: set = set()
    for line in ir.splitlines():
        if line.startswith("define "):
            seen = set()
        label = _LABEL.match(line)
        if label:
            seen.add(label.group(1))
        elif line.lstrip().startswith("br ") and any(t in seen for t in _TARGET.findall(line)):
            loop = _LOOP_MD + 1 + len(loops)
            line += f", !llvm.loop !{loop}"
            loops.append(f"!{loop} = distinct !{{!{loop}, !{_LOOP_MD}}}")
        lines.append(line)
    if loops:
        lines += [f'!{_LOOP_MD} = !{{!"llvm.loop.unroll.runtime.disable"}}', *loops]
    return "\n".join(lines) + "\n"


class _LinkedOnceLibrary(JITCodeLibrary):
    """Numba's code library, except that the loops of flexmech's own functions are not
    unrolled by run-time trip counts, that the module passes are skipped for a flexmech
    kernel that calls other flexmech kernels and is compiled as a callee, and that a flexmech
    kernel without a CPython wrapper gets machine code only when something asks for it
    (module notes, "No runtime unrolling", "One optimization per entry point", "Machine code
    on demand")."""

    #: Finalized without machine code (:func:`_deferrable`).
    _deferred = False

    def add_ir_module(self, ir_module) -> None:
        if not _COMPILES.flexmech(self.name):
            return super().add_ir_module(ir_module)
        # Numba's add_ir_module, with the loops marked in the IR text it parses.
        self._raise_if_finalized()
        ll_module = ll.parse_assembly(
            _without_runtime_unrolling(cgutils.normalize_ir_text(str(ir_module))))
        ll_module.name = ir_module.name
        ll_module.verify()
        self.add_llvm_module(ll_module)

    def _optimize_final_module(self) -> None:
        own = _COMPILES.flexmech(self.name)
        if own:
            _FLEXMECH_LIBRARIES.add(self)
        if not (own and _COMPILES.nested
                and any(lib in _FLEXMECH_LIBRARIES for lib in self._linking_libraries)):
            super()._optimize_final_module()

    def _finalize_final_module(self) -> None:
        if not _deferrable(self._final_module):
            super()._finalize_final_module()
            _set_deferred_envs(self._codegen)
            return
        # What Numba's finalization records for the cache and the linker, without handing
        # the module to the execution engine.
        self._finalize_dynamic_globals()
        self._verify_declare_only_symbols()
        self._deferred = self._finalized = True

    def _emit(self) -> None:
        """The machine code Numba would have emitted at finalization (under Numba's compiler
        lock: the address of a first-class function is asked for at call time, from any
        thread)."""
        with global_compiler_lock:
            if self._deferred:
                self._dynamic_globals = []        # recorded again by Numba's finalization
                super()._finalize_final_module()
                self._deferred = False
                _set_deferred_envs(self._codegen)

    def get_pointer_to_function(self, name: str) -> int:
        if self._deferred and name in {fn.name for fn in self._final_module.functions
                                       if not fn.is_declaration}:
            self._emit()
        return super().get_pointer_to_function(name)

    def _get_compiled_object(self):
        self._emit()
        return super()._get_compiled_object()

    def serialize_using_object_code(self):
        # The disk cache of a deferred library holds its IR, which is all that its callers
        # link; loaded, it is deferred again (``_unserialize`` finalizes it).
        if self._deferred:
            return self.serialize_using_bitcode()
        return super().serialize_using_object_code()


#: ``(function type, typing context, argument types, keywords, flags, target) -> (signature,
#: implementation key)``: Numba's resolutions of calls of built-in functions and operators
#: made while flexmech code was typed (:func:`_memoized_get_call_type`).
_RESOLVED: dict = {}


def _memoized_get_call_type(get_call_type):
    """``types.Function.get_call_type`` remembering its answers for flexmech's code (module
    notes, "Resolved once")."""

    @functools.wraps(get_call_type)
    def resolve(self, context, args, kws):
        if type(self) is not types.Function or not _COMPILES.in_flexmech:
            return get_call_type(self, context, args, kws)
        try:
            key = (self, context, tuple(args), tuple(kws.items()), ConfigStack.top_or_none(),
                   get_local_target(context))
            sig, impl_key = _RESOLVED[key]
        except KeyError:
            sig = get_call_type(self, context, args, kws)
            _RESOLVED[key] = sig.replace(), self._impl_keys[sig.args]
            return sig
        except TypeError:                      # an argument type that cannot be hashed
            return get_call_type(self, context, args, kws)
        # What the resolution leaves behind: the implementation that lowering looks up. A copy
        # of the signature, as a resolution makes a new one (Numba's parfors set the return
        # type of the one they get).
        self._impl_keys[sig.args] = impl_key
        return sig.replace()

    return resolve


def _optimize_callees_once() -> bool:
    """Install :class:`_LinkedOnceLibrary` as the CPU target's library class and the memoized
    call resolution; False (and Numba left as it is) on a Numba not in :data:`_CHECKED_NUMBA`,
    or one that does not build its libraries or resolve calls the way this is written for."""
    codegen = cpu_target.target_context.codegen()
    if codegen._library_class.__module__ == __name__:          # installed by an earlier import
        return True
    if (_NUMBA_VERSION not in _CHECKED_NUMBA or type(codegen) is not JITCPUCodegen
            or codegen._library_class is not JITCodeLibrary
            or not {"add_ir_module", "add_llvm_module", "_optimize_final_module",
                    "_finalize_final_module"} <= vars(CPUCodeLibrary).keys()
            or "get_call_type" in vars(types.Function)):
        return False
    event.register("numba:compile", _COMPILES)
    codegen._library_class = _LinkedOnceLibrary
    codegen.set_env = functools.partial(_set_env, codegen)
    types.Function.get_call_type = _memoized_get_call_type(types.BaseFunction.get_call_type)
    return True


CALLEES_OPTIMIZED_ONCE = _optimize_callees_once()


def _view(context, builder, base_type, base, start, dims, view_type):
    """LLVM of the C-contiguous ``view_type`` array of shape ``dims`` (intp values) starting at
    element ``start`` of the 1-D ``base``; a reference to ``base`` under the Numba runtime."""
    ary = make_array(base_type)(context, builder, base)
    out = make_array(view_type)(context, builder)
    strides, stride = [], ary.itemsize
    for dim in reversed(dims):
        strides.insert(0, stride)
        stride = builder.mul(stride, dim)
    populate_array(out, data=builder.gep(ary.data, [start]), shape=dims, strides=strides,
                   itemsize=ary.itemsize, meminfo=ary.meminfo, parent=ary.parent)
    value = out._getvalue()
    if context.enable_nrt:
        context.nrt.incref(builder, view_type, value)
    return value


def _contiguous_1d(base) -> bool:
    return isinstance(base, types.Array) and base.ndim == 1 and base.layout == "C"


@intrinsic
def c_view(typingctx, base, offset, shape):
    """``base[offset:offset + prod(shape)].reshape(shape)`` for a contiguous 1-D ``base``,
    built in place (module notes). No bounds check: the caller's layout guarantees the range
    (``compile_model``'s workspace table). The view shares ``base``'s memory and, under the
    Numba runtime, holds a reference to it like any view."""
    if not (_contiguous_1d(base) and isinstance(offset, types.Integer)
            and isinstance(shape, types.UniTuple) and isinstance(shape.dtype, types.Integer)):
        return None
    ndim = len(shape)
    view = base.copy(ndim=ndim, layout="C")        # keeps dtype, readonly, aligned

    def codegen(context, builder, signature, args):
        dims = [context.cast(builder, d, shape.dtype, types.intp)
                for d in cgutils.unpack_tuple(builder, args[2], ndim)]
        start = context.cast(builder, args[1], offset, types.intp)
        return _view(context, builder, base, args[0], start, dims, view)

    return view(base, offset, shape), codegen


def table_view(ndim: int):
    """An intrinsic ``view(base, table, j)``: ``c_view(base, table[j, 0], (table[j, 1], ...,
    table[j, ndim]))``, the ``ndim``-D view that row ``j`` of an integer table describes
    (offset, then shape; ``compile_model``'s workspace table). ``j`` must be a row of the
    table (checked only under ``NUMBA_BOUNDSCHECK``); the view's range is not checked, as in
    :func:`c_view`. The same view as
    :func:`c_view`, without a helper function that Numba would inline at every call site
    (a view cannot be returned from a kernel compiled without the runtime)."""

    @intrinsic
    def view(typingctx, base, table, row):
        if not (_contiguous_1d(base) and isinstance(table, types.Array) and table.ndim == 2
                and isinstance(table.dtype, types.Integer) and isinstance(row, types.Integer)):
            return None
        view_type = base.copy(ndim=ndim, layout="C")

        def codegen(context, builder, signature, args):
            tbl = make_array(table)(context, builder, args[1])
            shape, strides = (cgutils.unpack_tuple(builder, tbl.shape),
                              cgutils.unpack_tuple(builder, tbl.strides))
            j = context.cast(builder, args[2], row, types.intp)

            def entry(k):
                ptr = cgutils.get_item_pointer2(context, builder, tbl.data, shape, strides,
                                                table.layout, [j, context.get_constant(types.intp, k)],
                                                boundscheck=context.enable_boundscheck)
                return context.cast(builder, builder.load(ptr), table.dtype, types.intp)

            dims = [entry(k) for k in range(1, ndim + 1)]
            return _view(context, builder, base, args[0], entry(0), dims, view_type)

        return view_type(base, table, row), codegen

    return view
