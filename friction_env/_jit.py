"""One numba decorator for the whole compiled core.

``error_model="numpy"`` drops Python's zero-division checks from the hot loops (the core
guards its own denominators); the fast-math flags allow contraction and reassociation
but *not* ``nnan``/``ninf``, because the road tables use +inf padding and the core checks
finiteness.
"""

import numba as nb

FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}


def jit(fn=None, **kw):
    opts = dict(cache=True, error_model="numpy", fastmath=FASTMATH)
    opts.update(kw)
    if fn is None:
        return lambda f: nb.njit(**opts)(f)
    return nb.njit(**opts)(fn)
