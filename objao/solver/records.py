"""The walks' inputs as a few typed records instead of long lists of arrays.

Each record is a namedtuple of arrays and scalars; numba takes namedtuples as
they are, so a kernel reads ``tree.child_start[node]`` and its signature names
four things instead of thirty-five. They are made here, from the hierarchy,
its refitted node data and the receivers; the cells' layout is
:func:`objao.kernels.cell_layout`'s.
"""
from collections import namedtuple

import numpy as np


__all__ = ["Tree", "Nodes", "Elements", "Receivers", "WalkSettings", "tree_record",
           "nodes_record", "elements_record", "receivers_record"]

Tree = namedtuple("Tree", "child_start child_count tri_start tri_count stack_size")
Tree.__doc__ = """The tree's shape (breadth-first; children contiguous) and the
walk stack's size: a depth-first walk holds at most one node's children per
level below the root."""

Nodes = namedtuple("Nodes", "area centre radius flat_normal sh_residual weight piece_mask "
                   "fan_start fan_count fan_corners")
Nodes.__doc__ = """Per-frame far-field data of every node (see
:func:`objao.kernels.node_projected_area`) and a factor on its contribution
(1, or the first pass's accessibility for Bunnell's second pass), and which
rigid pieces' occluders it holds (a bit each, bit 63 for occluders riding
none; empty when the walk takes every occluder alike), and the fan triangles
of polygon nodes (:mod:`objao.hierarchy.planar`): each node's first and count
(0: no polygon), and their corners."""

Elements = namedtuple("Elements", "corners area normal centre radius2 weight piece")
Elements.__doc__ = """The occluder triangles in tree order: corners ``(F, 3, 3)``,
area, unit normal, centre, squared bound around the centre, a factor, and the
rigid piece each rides (-1: none; empty when the walk takes every occluder alike)."""

Receivers = namedtuple("Receivers", "points normals tangents order packets piece root")
Receivers.__doc__ = """Receiver points, unit normals and tangents (``(0, 3)``: a
frame from the normal alone), the Morton order and packet offsets into it, the
rigid piece each receiver rides (-1: none; empty: no pieces), and the node each
packet's walk starts from (0, the root, but in a forest of several trees,
:mod:`objao.solver.forest`)."""

WalkSettings = namedtuple("WalkSettings",
                          "opening_eps zone max_distance falloff_mode visibility two_sided "
                          "cull_hidden piece_mode splat_from element_eps")
WalkSettings.__doc__ = """The walk's scalar settings; ``splat_from``: the plain sum
from which a receiver's far-field deposits are splatted
(:data:`objao.kernels.SPLAT_FROM` for a tree of one part, else inf);
``element_eps``: the opening threshold of opened clusters' triangles
(:func:`objao.kernels.auto_element_eps`)."""

def stack_size(hierarchy):
    """The stack every walk of this tree allocates per packet: a depth-first
    walk holds at most one node's children per level below the root."""
    h = hierarchy
    return int((h.level.max() + 2) * (h.child_count.max() + 1) + 1)


def tree_record(hierarchy):
    h = hierarchy
    return Tree(h.child_start, h.child_count, h.tri_start, h.tri_count, stack_size(h))


def _weights(values, count):
    if values is None:
        return np.ones(count)
    return np.ascontiguousarray(values, dtype=np.float64)


_NO_PIECES = np.zeros(0, dtype=np.int64)


def _pieces(values):
    return _NO_PIECES if values is None else np.ascontiguousarray(values, dtype=np.int64)


def nodes_record(data, node_weight=None, piece_mask=None, polygons=True):
    d = data
    n = len(d.area)
    if polygons:
        fans = (d.fan_start, d.fan_count, d.fan_corners)
    else:
        fans = (np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64), np.zeros((0, 3, 3)))
    return Nodes(d.area, d.centre, d.radius, d.flat_normal, d.sh_residual,
                 _weights(node_weight, n), _pieces(piece_mask), *fans)


def elements_record(data, tri_weight=None, tri_piece=None):
    d = data
    return Elements(d.tri, d.tri_area, d.tri_normal, d.tri_centre, d.tri_radius2,
                    _weights(tri_weight, len(d.tri_area)), _pieces(tri_piece))


def receivers_record(points, normals, tangents, order, packets, piece=None, root=None):
    tangents = (np.zeros((0, 3)) if tangents is None
                else np.ascontiguousarray(tangents, dtype=np.float64))
    packets = np.ascontiguousarray(packets, dtype=np.int64)
    root = (np.zeros(len(packets) - 1, dtype=np.int64) if root is None
            else np.ascontiguousarray(root, dtype=np.int64))
    return Receivers(np.ascontiguousarray(points, dtype=np.float64),
                     np.ascontiguousarray(normals, dtype=np.float64), tangents,
                     np.ascontiguousarray(order, dtype=np.int64), packets, _pieces(piece), root)
