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
* ``error_model="numpy"``: a float division by zero gives inf or NaN instead
  of raising ZeroDivisionError. The Python error model puts a test and a
  branch to an exception behind every division, which keeps LLVM from turning
  the walk's loops over a packet's lanes into SIMD code; no kernel divides by
  a value that can be zero without guarding the result (the guards are the
  kernels' own, e.g. ``d2 <= 0``), so results are unchanged.
* Serial kernels are cached on disk (``cache=True``) so that a second process
  does not pay the compile time again.
* Parallel kernels are cached too; numba supports caching ``parallel=True``
  functions, and each parallel loop writes only into its own receiver's slot,
  so the result does not depend on the thread count or schedule.
"""
import numba

FASTMATH = False
ERROR_MODEL = "numpy"
IMAGE_FASTMATH = frozenset({"nsz", "arcp", "contract", "afn", "reassoc"})
CACHE = True

__all__ = ["jit_serial", "jit_parallel", "prange", "FASTMATH", "IMAGE_FASTMATH", "CACHE",
           "ERROR_MODEL"]

prange = numba.prange


def jit_serial(func=None, *, nogil=False, inline=False):
    """Compile a serial kernel (inlined helpers and small loops).

    ``inline=True``: the function is inlined into its callers by numba itself
    (``inline="always"``), for small kernels called inside the loops over a
    packet's lanes: LLVM's own inliner leaves a call there when the callee is
    large (the clipped-triangle edge term with its arctangent), and a loop
    with a call in it stays scalar.
    """
    def wrap(f):
        return numba.njit(cache=CACHE, fastmath=FASTMATH, nogil=nogil,
                          error_model=ERROR_MODEL, inline="always" if inline else "never")(f)
    return wrap(func) if func is not None else wrap


def jit_parallel(func=None, *, image=False):
    """Compile a kernel whose outer ``prange`` loop runs over receivers
    (or, with ``image=True``, over the rows of a picture)."""
    def wrap(f):
        fastmath = set(IMAGE_FASTMATH) if image else FASTMATH
        return numba.njit(cache=CACHE, fastmath=fastmath, parallel=True,
                          error_model=ERROR_MODEL)(f)
    return wrap(func) if func is not None else wrap
