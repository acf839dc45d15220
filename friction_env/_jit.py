"""One numba decorator for the whole compiled core.

``error_model="numpy"`` drops Python's zero-division checks from the hot loops (the core
guards its own denominators); the fast-math flags allow contraction and reassociation
but *not* ``nnan``/``ninf``, because the road tables use +inf padding and the core checks
finiteness.

Cache: numba's on-disk cache is keyed on each function's own file, so a cached caller is not
recompiled when a callee in another module changes (a stale-cache trap we hit during
development). Unless ``NUMBA_CACHE_DIR`` is set, the cache therefore lives in a directory named
after a hash of every source file of the package: any source change gives a fresh cache.
"""

from __future__ import annotations

import hashlib
import os
import pathlib

import numba as nb
from numba.core import cgutils, types
from numba.extending import intrinsic

FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}


def _source_hash() -> str:
    h = hashlib.sha1()
    root = pathlib.Path(__file__).resolve().parent
    for p in sorted(root.rglob("*.py")):
        h.update(str(p.relative_to(root)).encode())
        h.update(p.read_bytes())
    h.update(nb.__version__.encode())
    return h.hexdigest()[:16]


if not os.environ.get("NUMBA_CACHE_DIR"):
    _base = pathlib.Path(os.environ.get("XDG_CACHE_HOME", pathlib.Path.home() / ".cache"))
    nb.config.CACHE_DIR = str(_base / "friction_env" / f"numba-{_source_hash()}")  # type: ignore[attr-defined]


def jit(fn=None, **kw):
    opts = dict(cache=True, error_model="numpy", fastmath=FASTMATH)
    opts.update(kw)
    if fn is None:
        return lambda f: nb.njit(**opts)(f)
    return nb.njit(**opts)(fn)


@intrinsic
def borrow(typingctx, arr):
    """A view of ``arr`` (same data, shape and strides) without its memory-info pointer: numba's
    reference counting on it becomes a null check instead of an atomic add.

    numba increfs every array argument of a compiled callee on entry and decrefs it on every exit;
    in the truth's RK4 step (four right-hand sides, ~14 arrays each) those atomics cost about a
    third of the step; borrowing removes that cost and gives the same numbers bit for bit. A
    hot kernel borrows the arrays once at its top and passes the borrowed views down. Only valid
    while the original array is alive: borrow only the current function's *arguments* (or views
    of them) — the caller holds those for the whole call — never a local array, which numba may
    release after its last use; a borrowed view must never be returned or stored beyond the call."""
    if not isinstance(arr, types.Array):
        return None
    sig = arr(arr)

    def codegen(context, builder, signature, args):
        src = context.make_array(arr)(context, builder, value=args[0])
        dst = context.make_array(arr)(context, builder)
        dst.meminfo = cgutils.get_null_value(dst.meminfo.type)
        dst.parent = src.parent
        dst.nitems = src.nitems
        dst.itemsize = src.itemsize
        dst.data = src.data
        dst.shape = src.shape
        dst.strides = src.strides
        return dst._getvalue()

    return sig, codegen


#: NUMBA_DISABLE_JIT=1 (the mutation tier, debugging): every kernel runs as Python
JIT_DISABLED = bool(getattr(nb.config, "DISABLE_JIT", False))


def _same(arr):
    """Without the JIT there is no reference count to skip: :func:`borrow` is the array itself."""
    return arr


if JIT_DISABLED:
    borrow = _same  # type: ignore[assignment]  # noqa: F811


def compiled_call(kernel, *args):
    """Run ``kernel(*args)`` (compiling it) and return its compiled entry for these argument types: a
    fast path that skips the dispatcher's typing of the arguments on every later call (for a caller
    whose argument types never change); without the JIT the kernel itself."""
    kernel(*args)
    if JIT_DISABLED:
        return kernel
    return kernel.overloads[tuple(kernel.typeof_pyval(a) for a in args)].entry_point
