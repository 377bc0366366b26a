"""Compilation settings shared by every solver's numba kernels."""

from llvmlite import ir
from numba import njit
from numba.core import cgutils, types
from numba.extending import intrinsic

#: njit options for every kernel function: cached, no Python error checks on division
JIT = dict(cache=True, error_model="numpy", nogil=True)


def jit(fn):
    """A kernel function called, not inlined. It is compiled once per distinct argument
    types: a literal ``0`` or an int32 index where another call passes an int64 makes a
    second copy, so calls between kernel functions pass ``np.int64`` indices
    (``scripts/bench_compile.py`` lists what compiles more than once)."""
    return njit(**JIT)(fn)


def jit_inline(fn):
    """Helpers on the per-event path: inlined at numba level (measured faster
    than leaving them to LLVM, which cannot inline across numba libraries)."""
    return njit(inline="always", **JIT)(fn)


@intrinsic
def unmanaged(typingctx, arr):
    """View of ``arr`` without a reference-counted owner (numba intrinsic).

    Numba counts references on every array a compiled function binds, with an
    atomic add and subtract on the owner; in an event loop that calls a few
    functions per event this dominated the run time. A view whose owner
    pointer is NULL makes those operations no-ops. Only valid while the
    original array is alive: :func:`dvf.solvers.event._run.run_batch` makes
    such views of its arguments, which its Python caller holds for the call.
    """
    if not isinstance(arr, types.Array):
        return None

    def codegen(context, builder, signature, args):
        view = cgutils.create_struct_proxy(arr)(context, builder, value=args[0])
        view.meminfo = cgutils.get_null_value(view.meminfo.type)
        view.parent = cgutils.get_null_value(view.parent.type)
        return view._getvalue()

    return arr(arr), codegen


@intrinsic
def prefetch(typingctx, arr, row, col):
    """Ask the caches for the line holding ``arr[row, col]`` (a 2-D array) ahead of its use:
    LLVM's prefetch hint, which never faults and changes nothing else. The exact solver
    issues it for the next event's layer as soon as the queue names it (``_run.advance``)."""
    def codegen(context, builder, signature, args):
        aryty = signature.args[0]
        ary = context.make_array(aryty)(context, builder, args[0])
        idx = [context.cast(builder, v, t, types.intp)
               for v, t in zip(args[1:], signature.args[1:])]
        ptr = cgutils.get_item_pointer(context, builder, aryty, ary, idx, wraparound=False)
        i8p = ir.IntType(8).as_pointer()
        i32 = ir.IntType(32)
        fn = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32]),
            "llvm.prefetch.p0")
        # a read (0), kept in every cache level (3), of data (1)
        builder.call(fn, [builder.bitcast(ptr, i8p), ir.Constant(i32, 0), ir.Constant(i32, 3),
                          ir.Constant(i32, 1)])
        return context.get_dummy_value()

    if not (isinstance(arr, types.Array) and arr.ndim == 2):
        return None
    return types.void(arr, row, col), codegen
