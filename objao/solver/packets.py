"""Packets of neighbouring receivers that share one walk of the tree.

Receivers are sorted along a Morton (Z-order) curve of their positions and cut
into runs of ``LANES``: neighbours on the curve are neighbours in space, so
their walks open nearly the same nodes (measured on the bunny at eps 8: a
16-lane packet visits 97 nodes per receiver where each receiver alone visits
999). A packet may mix normals (two sides of a thin plate); every lane still
makes its own decisions, so the mix costs time, never accuracy.
"""
import numpy as np

__all__ = ["LANES", "morton_order", "packet_starts"]

# receivers per packet: the lane loops run over this many receivers, so it is
# a multiple of the widest SIMD register's float64 lanes (8 on AVX-512)
LANES = 16


def _spread_bits(x):
    """Insert two zero bits between each of the low 10 bits of ``x``."""
    x = x.astype(np.uint64) & 0x3FF
    x = (x | (x << 16)) & 0x030000FF
    x = (x | (x << 8)) & 0x0300F00F
    x = (x | (x << 4)) & 0x030C30C3
    x = (x | (x << 2)) & 0x09249249
    return x


def morton_order(points):
    """Receiver indices sorted along the Z-order curve of their positions
    (10 bits per axis over the points' bounding box); stable, so equal codes
    keep the caller's order."""
    points = np.asarray(points, dtype=np.float64)
    if len(points) == 0:
        return np.zeros(0, dtype=np.int64)
    lo = points.min(axis=0)
    extent = float((points.max(axis=0) - lo).max()) or 1.0
    q = np.clip(((points - lo) / extent * 1023.0).astype(np.int64), 0, 1023)
    code = _spread_bits(q[:, 0]) | (_spread_bits(q[:, 1]) << 1) | (_spread_bits(q[:, 2]) << 2)
    return np.argsort(code, kind="stable").astype(np.int64)


def packet_starts(count, lanes=LANES):
    """Offsets of the packets of ``count`` sorted receivers: ``[0, L, 2L, ..., count]``."""
    return np.append(np.arange(0, count, lanes, dtype=np.int64), np.int64(count))
