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
