"""Sums kept in fixed point, so that a term can be taken out of them again exactly.

A :class:`objao.Scene` adds many pair terms per receiver and keeps the sum
between frames. A frame in which three of thirty objects moved changes a few
terms of each sum; in floating point, taking the old term out and putting the
new one in would leave the sum off by rounding from one added afresh, which
would differ with the order of the frames, and a cached frame would no longer
equal a full recompute bit for bit. Each term is rounded to a multiple of
:data:`QUANTUM` (2^-32, far below what a float32 term resolves near 1) and
summed as int64, where addition is exact and does not depend on order.
"""
import numpy as np

from .._numba import jit_parallel, jit_serial, prange

__all__ = ["QUANTUM", "LIMIT", "add_quantized", "add_quantized_at", "nonzero_cells",
           "dequantized", "saturated_occlusion"]

#: The step of a kept sum: terms are rounded to multiples of it.
QUANTUM = 2.0 ** -32
#: A term's magnitude is clamped here before rounding; a cell's capacity is
#: at most 1, so a cell with any term this large is full either way, and
#: 2^31 such terms still fit in an int64.
LIMIT = 2.0 ** 20


@jit_serial(inline=True)
def _quanta(value):
    """``value`` clamped to +-LIMIT and rounded to a whole number of quanta."""
    v = min(max(np.float64(value), -LIMIT), LIMIT)
    return np.int64(np.floor(v / QUANTUM + 0.5))


@jit_serial(inline=True)
def _add_row(total, values, rows, sign, i):
    r = rows[i]
    for c in range(values.shape[1]):
        total[r, c] += sign * _quanta(values[i, c])


@jit_serial
def _add_serial(total, values, rows, sign):
    for i in range(values.shape[0]):
        _add_row(total, values, rows, sign, i)


@jit_parallel
def _add_parallel(total, values, rows, sign):
    for i in prange(values.shape[0]):
        _add_row(total, values, rows, sign, i)


# a parallel loop costs about 10 us to start, more than a small object's sum
#: Values from which a sum is added in parallel.
PARALLEL_FROM = 1 << 16


def add_quantized(total, values, rows=None, sign=1):
    """``total[rows[i]] += sign * round(values[i] / QUANTUM)`` (int64, in place).

    Parameters
    ----------
    total : (N, C) int64
    values : (K, C) float
    rows : (K,) int, optional
        Distinct rows of ``total`` (default: all of them, ``K == N``).
    sign : {1, -1}
    """
    values = np.asarray(values)
    if values.ndim == 1:
        total, values = total.reshape(-1, 1), values.reshape(-1, 1)
    rows = (np.arange(len(values), dtype=np.int64) if rows is None
            else np.ascontiguousarray(rows, dtype=np.int64))
    if len(rows):
        add = _add_parallel if values.size >= PARALLEL_FROM else _add_serial
        add(total, np.ascontiguousarray(values), rows, np.int64(sign))


@jit_serial
def _add_at(total, values, index, sign):
    for i in range(values.shape[0]):
        total[index[i]] += sign * _quanta(values[i])


def add_quantized_at(total, values, index, sign=1):
    """``total.flat[index[i]] += sign * round(values[i] / QUANTUM)``: a term
    kept as its nonzero entries (:func:`nonzero_cells`), the same sum as
    :func:`add_quantized` of it whole (its zeros add nothing).

    Parameters
    ----------
    total : int64 array, C-contiguous
    values : (K,) float
    index : (K,) int, distinct flat indices into ``total``
    sign : {1, -1}
    """
    if len(index):
        _add_at(total.reshape(-1), np.ascontiguousarray(values),
                np.ascontiguousarray(index, dtype=np.int64), np.int64(sign))


@jit_serial
def _nonzero(cells, rows, index, values):
    k = 0
    ncells = cells.shape[1]
    for i in range(cells.shape[0]):
        base = rows[i] * ncells
        for c in range(ncells):
            v = cells[i, c]
            if v != 0.0:
                index[k] = base + c
                values[k] = v
                k += 1
    return k


def nonzero_cells(cells, rows):
    """The nonzero entries of ``cells`` (K, C), the rows ``rows`` of an
    (N, C) array: their flat indices in it and their values. A pair term is
    mostly zeros (a far object fills a few of a receiver's cells, and none of a
    receiver facing away): 1.8-4.2 % of the entries of the 31-object bench's
    and the scenes of parts' pair terms are not."""
    cells = np.ascontiguousarray(cells)
    index = np.empty(cells.size, dtype=np.int64)
    values = np.empty(cells.size, dtype=cells.dtype)
    k = _nonzero(cells, np.ascontiguousarray(rows, dtype=np.int64), index, values)
    return index[:k].copy(), values[:k].copy()


def dequantized(total):
    """A kept sum as float64."""
    return total * QUANTUM


@jit_serial
def _saturated(total, capacity, out):
    for v in range(total.shape[0]):
        occlusion = 0.0
        for c in range(total.shape[1]):
            occlusion += min(total[v, c] * QUANTUM, capacity[c])
        out[v] = occlusion


def saturated_occlusion(total, capacity):
    """Each receiver's occlusion from a kept sum of cell covers: every cell's
    cover counts up to its capacity, ``sum_c min(cover_c, capacity_c)``, in
    one pass (the same as the numpy expression to rounding, without its two
    (V, C) float64 temporaries, which were most of a small object's AO)."""
    out = np.empty(len(total))
    if len(total):
        _saturated(total, np.ascontiguousarray(capacity, dtype=np.float64), out)
    return out
