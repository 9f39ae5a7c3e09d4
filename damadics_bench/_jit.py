"""numba's ``njit`` with the package's options, in one place.

The physics is written once as plain Python functions decorated with :func:`njit`; the simulation kernel calls the
compiled versions, tests may call them directly, and ``NUMBA_DISABLE_JIT=1`` turns them back into plain Python.
"""

from __future__ import annotations

import numba


def njit(fn=None, **options):
    opts = {"cache": True, "fastmath": False, "error_model": "numpy"}
    opts.update(options)
    if fn is None:
        return lambda f: numba.njit(**opts)(f)
    return numba.njit(**opts)(fn)
