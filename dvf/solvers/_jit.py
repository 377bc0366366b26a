"""Compilation settings shared by every solver's numba kernels."""

from numba import njit
from numba.core import cgutils, types
from numba.extending import intrinsic

#: njit options for every kernel function: cached, no Python error checks on division
JIT = dict(cache=True, error_model="numpy", nogil=True)


def jit(fn):
    """A kernel function called, not inlined. It is compiled once per distinct argument
    types: a literal ``0`` or an int32 index where another call passes an int64 makes a
    second copy, so calls between kernel functions pass ``np.int64`` indices. (That, a
    loop for a slice copy and one call in place of a third inlined event queue took the
    exact solver's first compilation from 108 s to 73 s; ``scripts/bench_compile.py``
    lists what compiles more than once.)"""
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
