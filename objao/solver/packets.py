"""Packets of neighbouring receivers that share one walk of the tree.

Receivers are sorted along a Morton (Z-order) curve of their positions and cut
into runs of ``LANES``: neighbours on the curve are neighbours in space, so
their walks open nearly the same nodes (measured on the bunny at eps 8: a
16-lane packet visits 97 nodes per receiver where each receiver alone visits
999). A packet may mix normals (two sides of a thin plate); every lane still
makes its own decisions, so the mix costs time, never accuracy.
"""
import numpy as np
from numba.cpython.unsafe.numbers import trailing_zeros
from numba.extending import overload

from .._numba import jit_serial

__all__ = ["LANES", "morton_order", "order_of_subset", "packet_starts", "lowest_lane"]

# receivers per packet: the lane loops run over this many receivers, so it is
# a multiple of the widest SIMD register's float64 lanes (8 on AVX-512)
LANES = 16


def lowest_lane(mask):
    """The lowest lane in ``mask`` (an integer with bit ``l`` set for lane
    ``l``; not 0). A loop over a packet's active lanes takes them from a mask
    this way, one lowest bit at a time, instead of testing each of the 16
    lanes: which lanes have work at a node is close to random at a packet's
    edge, and a branch per lane is then mispredicted often (a call of the
    far-field log on the elephant's own lanes, a quarter of them active:
    96-152 -> 74-81 ns; docs/results/active_lanes_from_a_mask_2026-12-25.py)."""
    return (int(mask) & -int(mask)).bit_length() - 1


@overload(lowest_lane)
def _lowest_lane_compiled(mask):
    """In compiled code: the count of trailing zero bits (one instruction)."""
    def lowest(mask):
        return trailing_zeros(mask)
    return lowest


@jit_serial(inline=True)
def _spread_bits(x):
    """Insert two zero bits between each of the low 10 bits of ``x``."""
    x = np.uint64(x) & np.uint64(0x3FF)
    x = (x | (x << np.uint64(16))) & np.uint64(0x030000FF)
    x = (x | (x << np.uint64(8))) & np.uint64(0x0300F00F)
    x = (x | (x << np.uint64(4))) & np.uint64(0x030C30C3)
    x = (x | (x << np.uint64(2))) & np.uint64(0x09249249)
    return x


@jit_serial
def _morton_codes(points):
    """Each point's Morton code over the points' bounding box (10 bits per axis)."""
    n = points.shape[0]
    lo = np.empty(3)
    hi = np.empty(3)
    for k in range(3):
        lo[k] = points[0, k]
        hi[k] = points[0, k]
    for i in range(1, n):
        for k in range(3):
            lo[k] = min(lo[k], points[i, k])
            hi[k] = max(hi[k], points[i, k])
    extent = max(hi[0] - lo[0], max(hi[1] - lo[1], hi[2] - lo[2]))
    if extent == 0.0:
        extent = 1.0
    code = np.empty(n, dtype=np.uint64)
    for i in range(n):
        c = np.uint64(0)
        for k in range(3):
            q = min(max(int((points[i, k] - lo[k]) / extent * 1023.0), 0), 1023)
            c |= _spread_bits(q) << np.uint64(k)
        code[i] = c
    return code


def morton_order(points):
    """Receiver indices sorted along the Z-order curve of their positions
    (10 bits per axis over the points' bounding box); stable, so equal codes
    keep the caller's order. The codes come from one compiled loop: as numpy
    expressions they cost about 90 us a call however few the points, which
    was most of the walk of a small object's receivers in a :class:`Scene`."""
    points = np.ascontiguousarray(points, dtype=np.float64)
    if len(points) == 0:
        return np.zeros(0, dtype=np.int64)
    return np.argsort(_morton_codes(points), kind="stable").astype(np.int64)


def order_of_subset(order, subset, count):
    """The packet order of the points ``subset`` (ascending indices into
    ``count`` points) that keeps them in ``order``'s sequence: a walk of some
    of the points packs them as the walk of all of them did, without sorting
    them again."""
    position = np.full(count, -1, dtype=np.int64)
    position[subset] = np.arange(len(subset), dtype=np.int64)
    kept = position[order]
    return kept[kept >= 0]


def packet_starts(count, lanes=LANES):
    """Offsets of the packets of ``count`` sorted receivers: ``[0, L, 2L, ..., count]``."""
    return np.append(np.arange(0, count, lanes, dtype=np.int64), np.int64(count))
