"""The numba settings of every dvf kernel: one decorator each for called and inlined
functions, the cache's source stamp, and two intrinsics the exact solver needs.

Every compiled function of dvf is made with :func:`jit` or :func:`jit_inline` and
cached on disk (``__pycache__`` beside its source, where writable). Numba keys a
cached function on a stamp of its own file; a kernel also inlines functions from
the other kernel files of its folder (``_*.py``), from this module and from
:mod:`dvf.observables`, so dvf's functions are stamped with a digest of all of those
(:class:`KernelCacheLocator`). Editing any of them makes numba's own index see a
stale entry and compile anew; nothing is deleted, and adding a folder or another
solver's file changes no other folder's stamp.
"""

import hashlib
import os
import signal
import sys
import threading
from pathlib import Path

from llvmlite import ir
from numba import njit
from numba.core import caching, cgutils, types
from numba.extending import intrinsic

PACKAGE = Path(__file__).resolve().parent
#: files every kernel may inline, whatever its folder
SHARED_SOURCES = (PACKAGE / "jit.py", PACKAGE / "observables.py")


def kernel_sources(py_file):
    """The sources a function of ``py_file`` may inline: its own file, the kernel files
    (``_name.py``, never ``__init__.py``) of its folder and :data:`SHARED_SOURCES`."""
    own = Path(py_file).resolve()
    folder = sorted(p for p in own.parent.glob("_*.py") if not p.name.startswith("__"))
    return sorted({own, *folder, *SHARED_SOURCES})


def source_digest(py_file):
    """SHA-256 of :func:`kernel_sources` of ``py_file`` (names and contents)."""
    h = hashlib.sha256()
    for path in kernel_sources(py_file):
        h.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


#: numba's locators of caches beside the source and in NUMBA_CACHE_DIR (``_``-prefixed
#: before numba 0.61)
IN_TREE = getattr(caching, "InTreeCacheLocator", None) or caching._InTreeCacheLocator
USER_DIR = getattr(caching, "UserProvidedCacheLocator", None) or caching._UserProvidedCacheLocator


def _stamped(base):
    """``base``, numba's locator, for dvf's own files only and stamped with
    :func:`source_digest` instead of the one file's hash (numba recompiles a function
    whose stamp changed and overwrites its entry)."""

    class Stamped(base):
        def get_source_stamp(self):
            return source_digest(self._py_file)

        @classmethod
        def from_function(cls, py_func, py_file):
            try:
                inside = Path(py_file).resolve().is_relative_to(PACKAGE)
            except OSError:
                return None
            if not inside:
                return None
            if base is IN_TREE and not os.access(Path(py_file).parent, os.W_OK):
                return None  # a read-only install: numba's other locators decide
            return super().from_function(py_func, py_file)

    Stamped.__name__ = Stamped.__qualname__ = f"Stamped{base.__name__.lstrip('_')}"
    return Stamped


#: dvf's kernels cached in NUMBA_CACHE_DIR where it is set (numba's own rule), else
#: beside their sources
KernelDirLocator = _stamped(USER_DIR)
KernelCacheLocator = _stamped(IN_TREE)

#: numba's cache machinery (``CacheImpl``; ``_CacheImpl`` before numba 0.61)
CACHE_IMPL = getattr(caching, "CacheImpl", None) or caching._CacheImpl
if KernelCacheLocator not in CACHE_IMPL._locator_classes:
    # numba's list of locators, asked in order: these answer for dvf's files only
    CACHE_IMPL._locator_classes[:0] = [KernelDirLocator, KernelCacheLocator]

#: njit options for every kernel function: cached, no Python error checks on division
JIT = dict(cache=True, error_model="numpy", nogil=True)


def cached(dispatcher):
    """Whether ``dispatcher`` is compiled in this process or has a current copy in the
    cache (False: its next call compiles it; True where numba's cache cannot be read)."""
    if dispatcher.overloads:
        return True
    try:
        return bool(dispatcher._cache._cache_file._load_index())  # numba's index, stamped
    except (AttributeError, OSError, EOFError, ValueError):
        return True


def load(dispatcher, *args):
    """Make ``dispatcher`` ready for arguments like ``args`` (compiled, or loaded from the
    cache) without running it, so that a timing that follows leaves the loading out.

    In the main thread, Ctrl-C while numba compiles is held until the compilation ends
    and then raised as KeyboardInterrupt: numba cannot be stopped in the middle (an
    interrupt raised inside its compiler can leave the kernel unusable, and the run ends
    in "RuntimeError: no compiled object yet"). A second Ctrl-C raises at once."""
    from numba import typeof

    signature = tuple(typeof(a) for a in args)
    previous = signal.getsignal(signal.SIGINT) \
        if threading.current_thread() is threading.main_thread() else None
    if not callable(previous):  # another thread, or Ctrl-C ignored or not Python's
        dispatcher.compile(signature)
        return
    held = []

    def hold(signum, frame):
        if held:
            raise KeyboardInterrupt
        held.append(signum)
        sys.stderr.write("\ndvf: stopping once the kernel being compiled is done (up to about "
                         "a minute; Ctrl-C again to stop now)\n")

    signal.signal(signal.SIGINT, hold)
    try:
        dispatcher.compile(signature)
    finally:
        signal.signal(signal.SIGINT, previous)
    if held:
        raise KeyboardInterrupt


def jit(fn):
    """A kernel function called, not inlined. It is compiled once per distinct argument
    types: a literal ``0`` or an int32 index where another call passes an int64 makes a
    second copy, as does a literal ``True`` or ``False`` (each its own type) where another
    passes a bool, so calls between kernel functions pass ``np.int64`` indices and
    ``np.bool_`` flags (``scripts/bench_compile.py`` lists what compiles more than once)."""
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
