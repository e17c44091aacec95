"""The one place where numba's compilation settings live.

Every kernel in objao is decorated with one of the helpers below, so that
fastmath, caching and threading are chosen here and nowhere else.

* ``fastmath`` is off: the kernels are branchy geometry with ``atan2`` and
  divisions near zero, where reassociation buys little and can turn a clamped
  value into a NaN.
* Image kernels (per-pixel screen-space loops, no clamped divisions) may ask
  for ``IMAGE_FASTMATH``: reassociation, contraction, reciprocals and fast
  library calls, but *not* the no-NaN / no-inf assumptions, because those
  kernels test for infinite background depth. Measured on the HBAO march:
  13-17 % faster, results equal to 1e-15.
* Serial kernels are cached on disk (``cache=True``) so that a second process
  does not pay the compile time again.
* Parallel kernels are cached too; numba supports caching ``parallel=True``
  functions, and each parallel loop writes only into its own receiver's slot,
  so the result does not depend on the thread count or schedule.
"""
import numba

FASTMATH = False
IMAGE_FASTMATH = frozenset({"nsz", "arcp", "contract", "afn", "reassoc"})
CACHE = True

__all__ = ["jit_serial", "jit_parallel", "prange", "FASTMATH", "IMAGE_FASTMATH", "CACHE"]

prange = numba.prange


def jit_serial(func=None, *, nogil=False):
    """Compile a serial kernel (inlined helpers and small loops)."""
    def wrap(f):
        return numba.njit(cache=CACHE, fastmath=FASTMATH, nogil=nogil)(f)
    return wrap(func) if func is not None else wrap


def jit_parallel(func=None, *, image=False):
    """Compile a kernel whose outer ``prange`` loop runs over receivers
    (or, with ``image=True``, over the rows of a picture)."""
    def wrap(f):
        fastmath = set(IMAGE_FASTMATH) if image else FASTMATH
        return numba.njit(cache=CACHE, fastmath=fastmath, parallel=True)(f)
    return wrap(func) if func is not None else wrap
