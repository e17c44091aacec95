"""Several occluders' trees walked in one call: a packet per pair of objects.

A :class:`objao.Scene` walks, for its receiving objects, the trees of many
occluding objects, one pair term each. A call of the walk per pair cost about
60 us of dispatch and 40 us of Python whatever the pair's work: a quarter of a
cached frame of the 31-object bench, a third of a full recompute of a 60-part
assembly as 60 objects. A forest joins the trees of several objects (their
node data fixed, each in its own frame) into one set of walk records, each
tree's nodes, elements and polygon fans shifted past the ones before. A walk
of the forest gives each packet one pair's receivers, moved into that
occluder's frame (:func:`placed_receivers`), and starts it at that tree's
root; a frame of a scene walks all its new pair terms in one call. A packet's cover depends
on its receivers and its root alone, so a pair's term is the same, bit for
bit, as a walk of that tree alone.
"""
from types import SimpleNamespace

import numpy as np

from .._numba import jit_parallel, prange
from .common import VIS_CELLS, _bent_arguments
from .lanes import ALL_PIECES
from .packets import LANES
from .records import Tree, elements_record, nodes_record, receivers_record, stack_size
from .walk import _walk_for, walk_settings
from ..kernels import cell_layout

__all__ = ["Forest", "forest_pair_cells", "placed_receivers"]


class Forest:
    """The walk records of several trees joined, and where each one's root is.

    Parameters
    ----------
    members : sequence of (Hierarchy, NodeData)
        Each tree and its fitted node data (kept as given: a forest is made for
        node data that does not change, such as a rigid object's own frame).
    """

    def __init__(self, members):
        members = list(members)
        nodes = np.cumsum([0] + [len(d.area) for _, d in members])
        elements = np.cumsum([0] + [len(d.tri_area) for _, d in members])
        fans = np.cumsum([0] + [len(d.fan_corners) for _, d in members])
        self.roots = nodes[:-1].astype(np.int64)

        def joined(get, shift=None, dtype=None):
            parts = [get(h, d) if shift is None else get(h, d) + shift[k]
                     for k, (h, d) in enumerate(members)]
            return np.ascontiguousarray(np.concatenate(parts), dtype=dtype)

        self.tree = Tree(joined(lambda h, d: h.child_start, nodes, np.int64),
                         joined(lambda h, d: h.child_count, dtype=np.int64),
                         joined(lambda h, d: h.tri_start, elements, np.int64),
                         joined(lambda h, d: h.tri_count, dtype=np.int64),
                         max(stack_size(h) for h, _ in members))
        # the members' node data joined, each index into the elements and fans
        # shifted past the members before it, as one tree's data would read
        data = SimpleNamespace(**{name: joined(lambda h, d, name=name: getattr(d, name))
                                  for name in _JOINED})
        data.fan_start = joined(lambda h, d: d.fan_start, fans, np.int64)
        data.fan_count = joined(lambda h, d: d.fan_count, dtype=np.int64)
        self.nodes = nodes_record(data)
        # polygon nodes opened as any other (a walk under a distance falloff)
        self.nodes_without_polygons = nodes_record(data, polygons=False)
        self.elements = elements_record(data)
        self.box = data.box


# the node data read by the walk's records, joined member after member as they are
_JOINED = ("area", "centre", "radius", "flat_normal", "sh_residual", "fan_corners", "tri",
           "tri_area", "tri_normal", "tri_centre", "tri_radius2", "box")


@jit_parallel
def _place(points, normals, tangents, offsets, rows, pose_of_row, poses, out_p, out_n, out_t):
    # one expression per coordinate, the same whatever rows are placed with it
    # (no fastmath: no contraction that a vector body and its remainder could
    # make differently), so that a receiver placed alone or among others lands
    # on the same numbers
    for i in prange(len(rows)):
        r = rows[i]
        m = poses[pose_of_row[i]]
        for k in range(3):
            out_p[i, k] = (m[k, 0] * points[r, 0] + m[k, 1] * points[r, 1]
                           + m[k, 2] * points[r, 2] + m[k, 3])
            out_n[i, k] = (m[k, 0] * normals[r, 0] + m[k, 1] * normals[r, 1]
                           + m[k, 2] * normals[r, 2])
            out_t[i, k] = (m[k, 0] * tangents[r, 0] + m[k, 1] * tangents[r, 1]
                           + m[k, 2] * tangents[r, 2])
        for k in range(3):
            out_p[i, k] = out_p[i, k] + offsets[r] * out_n[i, k]


def placed_receivers(points, normals, tangents, offsets, rows, pose_of_row, poses):
    """Receivers moved into their occluders' frames and pushed off along their normals.

    Row ``i`` is receiver ``rows[i]`` under pose ``poses[pose_of_row[i]]``
    (3 x 4: a rotation and a shift): its point ``R x + s + offset R n``, its
    normal and tangent ``R n``, ``R t``. A receiver's numbers do not depend on
    the other rows placed with it.

    Returns
    -------
    points, normals, tangents : (len(rows), 3) float64
    """
    rows = np.ascontiguousarray(rows, dtype=np.int64)
    n = len(rows)
    out = tuple(np.empty((n, 3)) for _ in range(3))
    if n:
        _place(np.ascontiguousarray(points, dtype=np.float64),
               np.ascontiguousarray(normals, dtype=np.float64),
               np.ascontiguousarray(tangents, dtype=np.float64),
               np.ascontiguousarray(offsets, dtype=np.float64), rows,
               np.ascontiguousarray(pose_of_row, dtype=np.int64),
               np.ascontiguousarray(poses, dtype=np.float64), *out)
    return out


def forest_pair_cells(forest, trees, points, normals, tangents, counts, *, opening_eps, rings,
                      sectors, splat, max_distance=0.0, falloff_mode=0, cull_hidden=False,
                      zone=0.1, element_eps=None):
    """Each pair's unsaturated cover of its own receivers' cells, in one walk.

    Pair ``p`` walks tree ``trees[p]`` from the ``counts[p]`` receivers that
    follow those of the pairs before it, in their packet order (each run of
    :data:`LANES` is a packet). The pairs need not share receivers: a
    scene's frame walks every receiving object's new terms together.

    Parameters
    ----------
    forest : Forest
    trees : (P,) int
    points, normals, tangents : (sum(counts), 3) float64
        The receivers as their pair's tree sees them (:func:`placed_receivers`).
    counts : (P,) int

    Returns
    -------
    (sum(counts), rings * sectors) float32
        Row ``i``: what a walk of its pair's tree alone gives that receiver, bit for bit.
    """
    trees = np.asarray(trees, dtype=np.int64)
    counts = np.asarray(counts, dtype=np.int64)
    total = int(counts.sum())
    ncells = rings * sectors
    # every row is a lane of one packet, and the walk writes all its cells
    cells = np.empty((total, ncells), dtype=np.float32)
    if total == 0:
        return cells
    first_row = np.concatenate([[0], np.cumsum(counts)[:-1]])
    per_pair = (counts + LANES - 1) // LANES
    pair = np.repeat(np.arange(len(counts)), per_pair)
    rank = np.arange(len(pair)) - np.repeat(np.cumsum(per_pair) - per_pair, per_pair)
    # packets interleaved, packet j of every pair before packet j + 1: the
    # threads take equal runs of packets, and a run of one tree's packets
    # alone left one thread the near trees (the floor of the box of balls
    # against its 35 objects: 45 ms as one run per tree, 36 ms as a call each)
    take = np.lexsort((pair, rank))
    pair, rank = pair[take], rank[take]
    start = first_row[pair] + rank * LANES
    sizes = np.minimum(LANES, counts[pair] - rank * LANES)
    packets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    slots = np.repeat(start - packets[:-1], sizes) + np.arange(total, dtype=np.int64)
    recv = receivers_record(points, normals, tangents, slots, packets, None,
                            forest.roots[trees[pair]])
    settings = walk_settings(opening_eps, zone, max_distance, falloff_mode, VIS_CELLS, False,
                             cull_hidden, ALL_PIECES, splat, element_eps)
    directions, bent = _bent_arguments(None, total, VIS_CELLS, rings, sectors)
    nodes = forest.nodes if int(falloff_mode) == 0 else forest.nodes_without_polygons
    walk = _walk_for(0, settings.cull_hidden)
    walk(forest.tree, nodes, forest.elements, recv, settings, cell_layout(rings, sectors),
         np.zeros(total), np.zeros(total, dtype=np.int64),
         np.zeros(len(packets) - 1, dtype=np.int64), np.zeros(total, dtype=np.int64),
         directions, bent, cells, forest.box)
    return cells
