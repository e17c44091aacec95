"""The one place where numba's compilation settings live.

Every kernel in objao is decorated with one of the helpers below, so that
fastmath, caching and threading are chosen here and nowhere else.

* ``fastmath`` is off: the kernels are branchy geometry with ``atan2`` and
  divisions near zero, where reassociation buys little and can turn a clamped
  value into a NaN.
* Serial kernels are cached on disk (``cache=True``) so that a second process
  does not pay the compile time again.
* Parallel kernels are cached too; numba supports caching ``parallel=True``
  functions, and each parallel loop writes only into its own receiver's slot,
  so the result does not depend on the thread count or schedule.
"""
import numba

FASTMATH = False
CACHE = True

__all__ = ["jit_serial", "jit_parallel", "prange", "FASTMATH", "CACHE"]

prange = numba.prange


def jit_serial(func=None, *, nogil=False):
    """Compile a serial kernel (inlined helpers and small loops)."""
    def wrap(f):
        return numba.njit(cache=CACHE, fastmath=FASTMATH, nogil=nogil)(f)
    return wrap(func) if func is not None else wrap


def jit_parallel(func):
    """Compile a kernel whose outer ``prange`` loop runs over receivers."""
    return numba.njit(cache=CACHE, fastmath=FASTMATH, parallel=True)(func)
