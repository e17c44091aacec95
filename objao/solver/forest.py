"""Several occluders' trees walked in one call: a packet per pair of objects.

A :class:`objao.Scene` walks, for each receiving object, the trees of many
occluding objects, one pair term each. A call of the walk per pair cost about
60 us of dispatch and 40 us of Python whatever the pair's work: a quarter of a
cached frame of the 31-object bench, a third of a full recompute of a 60-part
assembly as 60 objects. A forest joins the trees of several objects (their
node data fixed, each in its own frame) into one set of walk records, each
tree's nodes, elements and polygon fans shifted past the ones before. A walk
of the forest gives each packet one pair's receivers, moved into that
occluder's frame, and starts it at that tree's root. A packet's cover depends
on its receivers and its root alone, so a pair's term is the same, bit for
bit, as a walk of that tree alone.
"""
from types import SimpleNamespace

import numpy as np

from .common import VIS_CELLS, _bent_arguments
from .lanes import ALL_PIECES
from .packets import packet_starts
from .records import Tree, elements_record, nodes_record, receivers_record, stack_size
from .walk import _walk_for, walk_settings
from ..kernels import cell_layout

__all__ = ["Forest", "forest_cells"]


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


def forest_cells(forest, trees, points, normals, tangents, order, *, opening_eps, rings,
                 sectors, splat, max_distance=0.0, falloff_mode=0, cull_hidden=False,
                 zone=0.1, element_eps=None):
    """Each tree's unsaturated cover of the same receivers' cells, in one walk.

    Parameters
    ----------
    forest : Forest
    trees : (K,) int
        The forest's trees walked, one pair term each.
    points, normals, tangents : (K, R, 3) float64
        The receivers as each tree sees them (in its frame).
    order : (R,) int
        The receivers' packet order (the same for every tree).
    opening_eps, rings, sectors, splat, max_distance, falloff_mode, cull_hidden, zone, element_eps
        As for :func:`objao.solver.hierarchy_occlusion`.

    Returns
    -------
    (K, R, rings * sectors) float32
        What a walk of tree ``trees[k]`` alone gives as ``cells_out``, bit for bit.
    """
    trees = np.asarray(trees, dtype=np.int64)
    k_count, n = len(trees), int(points.shape[1])
    ncells = rings * sectors
    cells = np.zeros((k_count, n, ncells), dtype=np.float32)
    if k_count == 0 or n == 0:
        return cells
    order = np.asarray(order, dtype=np.int64)
    bounds = packet_starts(n)
    # the trees' packets interleaved (packet j of every tree, then j + 1): the
    # threads take equal runs of packets, and a run of one tree's packets
    # alone left one thread the near trees (the floor of the box of balls
    # against its 35 objects: 45 ms as one run per tree, 36 ms as a call each)
    shift = (np.arange(k_count, dtype=np.int64) * n)[:, None]
    slots = np.concatenate([(shift + order[None, bounds[j]:bounds[j + 1]]).ravel()
                            for j in range(len(bounds) - 1)])
    sizes = np.repeat(np.diff(bounds), k_count)
    packets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    roots = np.tile(forest.roots[trees], len(bounds) - 1)
    recv = receivers_record(points.reshape(-1, 3), normals.reshape(-1, 3),
                            tangents.reshape(-1, 3), slots, packets, None, roots)
    settings = walk_settings(opening_eps, zone, max_distance, falloff_mode, VIS_CELLS, False,
                             cull_hidden, ALL_PIECES, splat, element_eps)
    total = k_count * n
    directions, bent = _bent_arguments(None, total, VIS_CELLS, rings, sectors)
    nodes = forest.nodes if int(falloff_mode) == 0 else forest.nodes_without_polygons
    _walk_for(0)(forest.tree, nodes, forest.elements, recv, settings, cell_layout(rings, sectors),
                 np.zeros(total), np.zeros(total, dtype=np.int64),
                 np.zeros(len(packets) - 1, dtype=np.int64), np.zeros(total, dtype=np.int64),
                 directions, bent, cells.reshape(total, ncells), forest.box)
    return cells

