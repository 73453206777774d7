"""`flexmech._kernels`: `c_view` and `table_view` against NumPy's own slice-and-reshape (the reference),
the callee optimization rule against the LLVM IR Numba keeps, machine code on demand against
the execution engine's symbols and plain Numba's results, and the remembered call resolutions
against Numba's own."""

import ctypes
import gc
import re
import sys
import threading
import types as types_module
import weakref

import numba
import numpy as np
import pytest
from numba import njit
from numba.core.errors import TypingError
from numba.core.targetconfig import ConfigStack

from flexmech._kernels import (
    _CHECKED_NUMBA,
    _COMPILES,
    _DEFERRED_ENVS,
    _NUMBA_VERSION,
    _RESOLVED,
    CALLEES_OPTIMIZED_ONCE,
    c_view,
    kernel,
    table_view,
)

_t1, _t2, _t3 = (table_view(ndim) for ndim in (1, 2, 3))


@njit
def _view_2d(base, offset, rows, cols):
    return c_view(base, offset, (rows, cols))


@njit
def _view_3d(base, offset, a, b, c):
    return c_view(base, offset, (a, b, c))


@kernel
def _fill(view):
    """``view[i, j] = 10 i + j`` (the writes the memory tests look for)."""
    for i in range(view.shape[0]):
        for j in range(view.shape[1]):
            view[i, j] = 10 * i + j
    return 0


@kernel
def _fill_through_view(base, offset, rows, cols):
    return _fill(c_view(base, offset, (rows, cols)))


def test_views_match_numpy_slice_and_reshape():
    base = np.arange(60.0)
    np.testing.assert_array_equal(_view_2d(base, 7, 3, 4), base[7:19].reshape(3, 4))
    view = _view_3d(base, 5, 2, 3, 4)
    np.testing.assert_array_equal(view, base[5:29].reshape(2, 3, 4))
    assert view.flags["C_CONTIGUOUS"]
    assert view.strides == (96, 32, 8)


def test_views_share_the_memory_of_their_base():
    base = np.zeros(30)
    assert _fill_through_view(base, 4, 2, 3) == 0          # a kernel without the runtime
    np.testing.assert_array_equal(base[4:10], [0, 1, 2, 10, 11, 12])
    assert not base[:4].any() and not base[10:].any()


def test_a_view_returned_to_python_holds_exactly_one_reference_to_its_base():
    base = np.arange(12.0)
    alive = weakref.ref(base)
    view = _view_2d(base, 2, 2, 5)
    del base
    gc.collect()
    assert alive() is not None                   # the view keeps its base
    np.testing.assert_array_equal(view, np.arange(2.0, 12.0).reshape(2, 5))
    del view
    gc.collect()
    assert alive() is None                       # and releases it (no reference leaked)


def test_views_keep_the_base_read_only_and_take_any_integer_type():
    base = np.arange(8.0)
    base.flags.writeable = False
    view = _view_2d(base, np.int32(2), np.int32(2), np.int32(3))
    assert not view.flags.writeable
    np.testing.assert_array_equal(view, [[2, 3, 4], [5, 6, 7]])


@njit
def _table_views(base, table):
    return _t1(base, table, 0), _t2(base, table, 1), _t3(base, table, 2)


@kernel
def _fill_through_table_view(base, table, j):
    return _fill(_t2(base, table, j))


def test_table_views_are_the_views_their_rows_describe():
    base = np.arange(60.0)
    for dtype in (np.int64, np.int32):
        table = np.array([[3, 5, 0, 0], [8, 3, 4, 0], [20, 2, 3, 4]], dtype=dtype)
        one, two, three = _table_views(base, table)
        np.testing.assert_array_equal(one, base[3:8])
        np.testing.assert_array_equal(two, base[8:20].reshape(3, 4))
        np.testing.assert_array_equal(three, base[20:44].reshape(2, 3, 4))
        assert three.strides == (96, 32, 8) and all(np.shares_memory(v, base) for v in (one, two, three))
    work = np.zeros(30)
    table = np.array([[0, 0, 0, 0], [4, 2, 3, 0]])
    assert _fill_through_table_view(work, table, 1) == 0          # compiled without the runtime
    np.testing.assert_array_equal(work[4:10].reshape(2, 3), [[0, 1, 2], [10, 11, 12]])
    assert not work[:4].any() and not work[10:].any()


# One optimization per entry point (flexmech._kernels module notes). Reference: the LLVM IR
# Numba keeps for each dispatcher. A callee's module passes are what inline its own callees;
# without them the call instruction stays in the callee's module, and the caller's module
# passes inline both.
def _probe(name: str, module: str, body, **options):
    body.__name__ = body.__qualname__ = name
    body.__module__ = module
    return njit(body, **options)


def _calls(dispatcher, callee: str) -> bool:
    """Whether a call instruction to ``callee`` is left in the dispatcher's final module."""
    (ir,) = dispatcher.inspect_llvm().values()
    return re.search(rf"\bcall\b[^\n]*{callee}", ir) is not None


@pytest.mark.skipif(numba.config.OPT == 0, reason="LLVM does not inline at level 0")
def test_a_flexmech_callee_is_optimized_by_its_caller_only():
    checked = _NUMBA_VERSION in _CHECKED_NUMBA
    assert CALLEES_OPTIMIZED_ONCE == checked      # installed exactly on the Numba it was checked on
    if not checked:
        pytest.skip(f"the callee rule is not installed on Numba {numba.__version__}")
    leaf = _probe("probe_leaf", "flexmech.probe", lambda x: 3.0 * x + 1.0)
    middle = _probe("probe_middle", "flexmech.probe", lambda x: leaf(x) + 2.0)
    top = _probe("probe_top", "flexmech.probe", lambda x: 0.5 * middle(x))
    outside = _probe("probe_outside", "user_module", lambda x: leaf(x) - 1.0)
    user_top = _probe("probe_user_top", "user_module", lambda x: outside(x))
    assert top(1.0) == 3.0 and user_top(1.0) == 3.0
    assert _calls(middle, "probe_leaf")           # compiled for `top`: no module passes
    assert not _calls(top, "probe_middle") and not _calls(top, "probe_leaf")
    assert not _calls(outside, "probe_leaf")      # not flexmech's: Numba's behaviour kept
    assert middle(1.0) == 6.0                     # still callable from Python


def _remainder_loops(dispatcher) -> int:
    """Blocks of the remainder loops LLVM's runtime unrolling leaves (``*.epil*``, ``*.prol*``)."""
    (ir,) = dispatcher.inspect_llvm().values()
    return len(re.findall(r"^[\w.]*(?:epil|prol)[\w.]*:", ir, flags=re.MULTILINE))


def _forward_substitution(A, b, n, out):
    for i in range(n):
        acc = b[i]
        for k in range(i):
            acc -= A[i, k] * out[k]
        out[i] = acc / A[i, i]
    return 0


@pytest.mark.skipif(numba.config.OPT == 0, reason="LLVM does not unroll at level 0")
def test_flexmech_loops_are_not_unrolled_by_runtime_trip_counts():
    """Module notes, "No runtime unrolling". Reference: the LLVM IR Numba keeps, where LLVM
    names the remainder loops of runtime unrolling ``*.epil*`` / ``*.prol*``: none in
    flexmech's function, and the same function of another package keeps its marks-free IR."""
    _skip_unless_installed()
    args = (np.eye(4), np.ones(4), 4, np.empty(4))
    own, user = (_probe(name, module, types_module.FunctionType(
        _forward_substitution.__code__, globals())) for name, module in (
            ("probe_unrolled", "flexmech.probe"), ("probe_user_unrolled", "user_module")))
    assert own(*args) == 0 and user(*args) == 0
    assert _remainder_loops(own) == 0
    ((own_ir,), (user_ir,)) = (d.inspect_llvm().values() for d in (own, user))
    assert "llvm.loop.unroll.runtime.disable" in own_ir
    assert "llvm.loop.unroll.runtime.disable" not in user_ir


def test_backward_branches_are_marked_and_nothing_else():
    from flexmech._kernels import _without_runtime_unrolling

    ir = "\n".join(['define void @f() {', 'entry:', '  br label %"B0"', 'B0:',
                    '  br i1 %".1", label %"B2", label %"B0", !prof !0', 'B2:',
                    '  br label %"B4"', 'B4:', '  ret void', '}', '!0 = !{}'])
    marked = _without_runtime_unrolling(ir).splitlines()
    assert marked[4] == '  br i1 %".1", label %"B2", label %"B0", !prof !0, !llvm.loop !1048577'
    assert [line for line in marked if "llvm.loop !" in line] == [marked[4]]
    assert marked[-2:] == ['!1048576 = !{!"llvm.loop.unroll.runtime.disable"}',
                           '!1048577 = distinct !{!1048577, !1048576}']


# Machine code on demand (module notes). Reference: the symbols Numba's execution engine has
# machine code for, the kernel's own C wrapper called through ctypes, and plain Numba's results.
def _skip_unless_installed():
    if not CALLEES_OPTIMIZED_ONCE:
        pytest.skip(f"the rules are not installed on Numba {numba.__version__}")


def test_a_flexmech_kernel_without_a_python_wrapper_gets_machine_code_on_demand():
    _skip_unless_installed()
    leaf = _probe("probe_deferred_leaf", "flexmech.probe", lambda x: 3.0 * x + 1.0,
                  no_cpython_wrapper=True)
    top = _probe("probe_deferred_top", "flexmech.probe", lambda x: 0.5 * leaf(x))
    outside = _probe("probe_user_leaf", "user_module", lambda x: x - 1.0, no_cpython_wrapper=True)
    user_top = _probe("probe_user_caller", "user_module", lambda x: outside(x) + leaf(x))
    assert top(1.0) == 2.0 and user_top(1.0) == 4.0
    (deferred,), (numbas,), (wrapped,) = (f.overloads.values() for f in (leaf, outside, top))
    engine = deferred.library.codegen._engine
    assert deferred.library._deferred
    if numba.config.OPT > 0:        # at level 0 the callers keep linked copies of the leaf
        assert not engine.is_symbol_defined(deferred.fndesc.mangled_name)
    assert not numbas.library._deferred and engine.is_symbol_defined(numbas.fndesc.mangled_name)
    assert not wrapped.library._deferred                 # callable from Python: compiled now
    address = deferred.library.get_pointer_to_function(deferred.fndesc.llvm_cfunc_wrapper_name)
    assert address and not deferred.library._deferred
    assert ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_double)(address)(2.0) == 7.0


def test_a_deferred_kernel_finds_its_environment_in_its_caller(capfd):
    # print() goes through the kernel's environment (Numba: "missing Environment" without it).
    _skip_unless_installed()
    namespace: dict = {}
    exec("def probe_printing_leaf(x):\n    print('leaf', x)\n    return 3.0 * x\n", namespace)
    body = namespace["probe_printing_leaf"]
    leaf = _probe("probe_printing_leaf", "flexmech.probe", body, no_cpython_wrapper=True)
    top = _probe("probe_printing_top", "user_module", lambda x: leaf(x) + 1.0)
    assert top(2.0) == 7.0
    assert "leaf 2.0" in capfd.readouterr().out
    (deferred,) = leaf.overloads.values()
    assert deferred.library._deferred and deferred.fndesc.env_name not in _DEFERRED_ENVS


def test_mutually_recursive_kernels_are_emitted_as_numba_emits_them(monkeypatch):
    # Numba resolves the recursive calls at run time (RuntimeLinker): such kernels keep
    # their machine code. Reference: the parity of n.
    _skip_unless_installed()
    module = types_module.ModuleType("flexmech.probe_recursion")
    monkeypatch.setitem(sys.modules, module.__name__, module)
    exec("from numba import njit\n"
         "@njit(no_cpython_wrapper=True)\n"
         "def even(n):\n    return 1 if n == 0 else odd(n - 1)\n"
         "@njit(no_cpython_wrapper=True)\n"
         "def odd(n):\n    return 0 if n == 0 else even(n - 1)\n", module.__dict__)
    caller = _probe("probe_parity", "user_module", lambda n: module.even(n) + 0)
    assert (caller(7), caller(8)) == (0, 1)


def test_first_calls_from_threads_all_get_the_address_of_a_deferred_kernel():
    # A first-class function's address is asked for at call time, outside Numba's compile
    # lock; two threads at a time race for the emission of each of 16 deferred leaves.
    _skip_unless_installed()
    def shifted(i):
        return lambda x: x + i

    leaves = [_probe(f"probe_threaded_leaf_{i}", "flexmech.probe", shifted(i),
                     no_cpython_wrapper=True) for i in range(16)]
    signature = numba.types.float64(numba.types.float64)
    apply = njit(numba.types.float64(numba.types.FunctionType(signature), numba.types.float64))(
        lambda f, x: f(x))
    for leaf in leaves:
        leaf.compile(signature)
        assert next(iter(leaf.overloads.values())).library._deferred
    results, errors, barrier = {}, [], threading.Barrier(8)

    def first_call(i):
        barrier.wait()
        try:
            results[threading.get_ident()] = (i, apply(leaves[i], 3.0))
        except Exception as error:                      # reported below
            errors.append(repr(error))

    for round_ in range(2):
        threads = [threading.Thread(target=first_call, args=(8 * round_ + j // 2,))
                   for j in range(8)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
    assert errors == []
    assert all(value == 3.0 + i for i, value in results.values())


def test_a_failed_compile_leaves_no_dispatcher_on_the_stack():
    bad = _probe("probe_bad", "flexmech.probe", lambda x: x.no_such_attribute)
    caller = _probe("probe_bad_caller", "flexmech.probe", lambda x: bad(x) + 1.0)
    with pytest.raises(TypingError):
        caller(1.0)
    assert _COMPILES.dispatchers == []


def test_functions_without_a_module_name_compile_as_numba_compiles_them():
    # exec with globals that have no __name__ gives __module__ None (so do Numba's own
    # structref constructors); the rule must leave such callees alone, not fail on them.
    namespace: dict = {}
    exec("def probe_anonymous(x):\n    return 2.0 * x\n", namespace)
    anonymous = njit(namespace["probe_anonymous"])
    assert anonymous.py_func.__module__ is None
    caller = _probe("probe_anonymous_caller", "flexmech.probe", lambda x: anonymous(x) + 1.0)
    assert caller(1.0) == 3.0 and _COMPILES.dispatchers == []


# Resolved once (module notes). Reference: Numba's own resolution of the same call, made again
# by the method the memo wraps, and NumPy's arithmetic.
def _resolutions_of(operator_name: str) -> dict:
    return {key: value for key, value in _RESOLVED.items()
            if getattr(key[0].typing_key, "__name__", None) == operator_name}


def test_resolutions_made_for_flexmech_code_are_numbas_and_are_given_back():
    _skip_unless_installed()
    a = np.linspace(0.5, 2.0, 7).astype(np.float32)            # a type nothing else uses
    probe = _probe("probe_resolved", "flexmech.probe",
                   lambda a, i: a[i] * np.float32(2.0) + a[i + 1] * a[i + 2])
    assert probe(a, 1) == pytest.approx(a[1] * 2.0 + a[2] * a[3], rel=1e-6)
    float32_getitems = {key: value for key, value in _resolutions_of("getitem").items()
                        if key[2][0] == numba.types.float32[::1]}
    assert float32_getitems
    for (fnty, context, args, kws, flags, _target), (sig, impl_key) in float32_getitems.items():
        with ConfigStack().enter(flags):
            reference = numba.types.BaseFunction.get_call_type(fnty, context, args, dict(kws))
        assert reference == sig and fnty._impl_keys[reference.args] == impl_key
    # Given back: a copy of the signature (Numba's parfors set the return type of the one they
    # get), and the implementation key restored for lowering.
    key, (sig, impl_key) = next(iter(float32_getitems.items()))
    fnty, context, args, kws, flags, _target = key
    key[0]._impl_keys[sig.args] = None
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(_COMPILES, "dispatchers", [probe])
        with ConfigStack().enter(flags):
            given = fnty.get_call_type(context, args, dict(kws))
    assert given == sig and given is not sig
    assert fnty._impl_keys[sig.args] == impl_key


def test_other_packages_code_is_typed_as_numba_types_it():
    _skip_unless_installed()
    before = dict(_RESOLVED)
    user = _probe("probe_user_resolution", "user_module",
                  lambda a, i: a[i] * np.int16(3) + a[i + 1])
    assert user(np.arange(5, dtype=np.int16), 1) == 5
    assert _RESOLVED == before
