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
* numba's inliner (``inline="always"``) deep-copies a callee's IR block by
  block, each block with a memo of its own, so that every block copies the
  callee's whole scope (all its variables) again: for the nested lane kernels
  (the exact term's four edge terms, each with its arctangent) that copying
  was about a fifth of a new user's first call. :func:`share_inline_copies`
  makes the blocks of one inlining of an objao function share one memo (one
  copy of the scope, as the callee's own IR has; numba requires one scope per
  function IR anyway). The compiled code is the same: AO bit for bit on six
  meshes at two knobs, and ``tests/test_numba_settings.py`` compares a kernel
  compiled both ways. ``OBJAO_NUMBA_SHARED_COPIES=0`` leaves numba as it is.
"""
import copy
import os
import threading

import numba

FASTMATH = False
ERROR_MODEL = "numpy"
IMAGE_FASTMATH = frozenset({"nsz", "arcp", "contract", "afn", "reassoc"})
CACHE = True

__all__ = ["jit_serial", "jit_parallel", "prange", "FASTMATH", "IMAGE_FASTMATH", "CACHE",
           "ERROR_MODEL", "share_inline_copies", "SHARED_COPIES_VARIABLE"]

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


SHARED_COPIES_VARIABLE = "OBJAO_NUMBA_SHARED_COPIES"
_copy_memos = threading.local()


class _SharedMemoCopy:
    """``copy`` as numba's inliner sees it: ``deepcopy`` of a block without a
    memo, in an objao inlining, takes the memo of the blocks of the same scope
    (one function's IR: the inliner copies the callee, then that copy, each
    block by block); everything else is :mod:`copy`'s own."""

    def __getattr__(self, name):
        return getattr(copy, name)

    @staticmethod
    def deepcopy(x, memo=None):
        stack = getattr(_copy_memos, "stack", None)
        scope = getattr(x, "scope", None)
        if memo is None and stack and stack[-1] is not None and scope is not None:
            # the scope is held beside its memo, so that its id stays its own
            memo = stack[-1].setdefault(id(scope), (scope, {}))[1]
        return copy.deepcopy(x, memo)


def _objao_callee(callee_ir):
    func = getattr(getattr(callee_ir, "func_id", None), "func", None)
    return getattr(func, "__module__", "").split(".")[0] == __name__.split(".")[0]


def share_inline_copies():
    """Let the inlining of objao's ``inline=True`` kernels copy each callee's
    IR once, not once per block (see the module's notes). Other libraries'
    inlining is left as numba does it. Does nothing (returns False) where
    numba's inliner is not laid out as this expects or where
    ``OBJAO_NUMBA_SHARED_COPIES=0``; returns True where it is in place."""
    if os.environ.get(SHARED_COPIES_VARIABLE, "1") == "0":
        return False
    try:
        from numba.core import inline_closurecall as inliner
        worker = inliner.InlineWorker
        original = worker.inline_ir
    except (ImportError, AttributeError):
        return False
    if getattr(original, "_objao_shared_copies", False):
        return True
    if getattr(inliner, "copy", None) is not copy:
        return False

    def inline_ir(self, caller_ir, block, i, callee_ir, *args, **kwargs):
        stack = getattr(_copy_memos, "stack", None)
        if stack is None:
            stack = _copy_memos.stack = []
        # None for another library's callee: an inlining nested in ours then
        # copies as numba does
        stack.append({} if _objao_callee(callee_ir) else None)
        try:
            return original(self, caller_ir, block, i, callee_ir, *args, **kwargs)
        finally:
            stack.pop()

    inline_ir._objao_shared_copies = True
    inline_ir.__wrapped__ = original
    inliner.copy = _SharedMemoCopy()
    worker.inline_ir = inline_ir
    return True


share_inline_copies()
