"""The occluder tree's topology, built once per mesh topology.

Build (:func:`build_hierarchy`, Python and numpy, once per mesh topology):

* Level 1 comes from quadric decimation with fast-simplification: the mesh is
  decimated to about a quarter of its triangles, and the collapse history
  (``return_collapses=True``) maps every fine vertex to the vertex it was
  collapsed into. The fine vertices that share a survivor form one cluster,
  and each triangle joins the cluster of its first corner. Decimating the
  decimated mesh again gives level 2, and so on: each cluster's parent is the
  cluster its survivor collapses into. Edge collapses merge only neighbouring
  vertices along the surface, so clusters are compact surface patches that
  follow the shape (a property a spatial split lacks: it cuts across thin
  walls and mixes the two sides of a plate into one node).
* Decimation stops helping at the top: disconnected parts shrink to a few
  triangles each and cannot merge, because an edge collapse never joins two
  components. There a spatial median split takes over and builds a binary
  tree over the remaining clusters up to a single root; it also takes over
  where a level would reduce the node count by less than 1.5x.
* The tree is stored as flat arrays in breadth-first order (children of a
  node are contiguous) and triangles are permuted so that each bottom
  cluster's triangles are contiguous too.

The fine-to-coarse vertex map is resolved from the collapse pairs directly
(union-find); ``fast_simplification.replay_simplification`` returns the same
map but renumbers and deletes points one by one in Python, which costs seconds
on the 134k-vertex case. A test checks that the two agree.

The per-frame geometry of the nodes is :mod:`objao.hierarchy.refit`'s.
"""
import numpy as np

from ..geometry import closed_triangle_mask

__all__ = ["Hierarchy", "build_hierarchy", "collapse_map"]


def collapse_map(vertex_count, collapses):
    """Survivor of every vertex after a sequence of edge collapses.

    ``collapses[i] = (keep, removed)``; chains (a vertex collapsed into one
    that is later collapsed itself) are followed to the end.
    """
    parent = np.arange(vertex_count, dtype=np.int64)
    if len(collapses):
        c = np.asarray(collapses, dtype=np.int64)
        parent[c[:, 1]] = c[:, 0]
    while True:
        nxt = parent[parent]
        if np.array_equal(nxt, parent):
            return parent
        parent = nxt


class Hierarchy:
    """Topology of the occluder tree (no positions): flat arrays, breadth-first.

    Attributes
    ----------
    tri_order : (F,) int64
        Triangle permutation; bottom node ``k`` owns triangles
        ``tri_order[tri_start[k] : tri_start[k] + tri_count[k]]``.
    child_start, child_count : (N,) int64
        Children of node ``k`` are ``child_start[k] ...`` (``child_count`` 0 for
        bottom nodes).
    tri_start, tri_count : (N,) int64
        Triangles of bottom nodes (``tri_count`` 0 for inner nodes).
    level : (N,) int64
        0 for bottom nodes, increasing upward (spatial-split nodes included).
    decimation_level : (N,) int64
        The decimation level a node came from (0 for bottom clusters), -1 for
        nodes of the spatial split; the nodes of each decimation level
        partition the triangles.
    tri_closed : (F,) float64
        1 for triangles of closed parts, 0 otherwise, in ``tri_order``; the
        inside test counts closed parts only, since an open surface has no
        inside.
    faces : (F, 3) int64
        The mesh's faces in the caller's order.
    """

    def __init__(self, faces, vertex_count, tri_order, child_start, child_count,
                 tri_start, tri_count, level, decimated_levels, decimation_level, tri_closed):
        self.faces = faces
        self.vertex_count = vertex_count
        self.tri_order = tri_order
        self.child_start = child_start
        self.child_count = child_count
        self.tri_start = tri_start
        self.tri_count = tri_count
        self.level = level
        self.decimated_levels = decimated_levels
        self.decimation_level = decimation_level
        self.tri_closed = tri_closed

    @property
    def node_count(self):
        return len(self.child_start)

    def __repr__(self):
        return (f"Hierarchy({len(self.faces)} triangles, {self.node_count} nodes, "
                f"{self.decimated_levels} decimated levels, depth {int(self.level.max()) + 1})")


def _decimation_levels(vertices, faces, reduction, top_nodes):
    """Cluster labels per level from repeated decimation.

    ``labels[0][t]`` is triangle t's level-1 cluster and ``labels[k][j]`` the
    level-(k+1) cluster of level-k cluster j. Each node has a head vertex in
    the current coarse mesh; a node's parent is the cluster its head vertex
    collapses into at the next decimation.
    """
    import fast_simplification  # its C++ core keeps global state: call from one thread

    points = np.ascontiguousarray(vertices, dtype=np.float64)
    tris = np.ascontiguousarray(faces, dtype=np.int64)
    head = tris[:, 0].copy()  # triangles join the cluster of their first corner
    node_count = len(faces)
    labels = []
    while node_count > top_nodes and len(tris) >= 8:
        _, _, collapses = fast_simplification.simplify(
            points, tris, target_reduction=reduction, return_collapses=True)
        survivor = collapse_map(len(points), collapses)
        keep, dense = np.unique(survivor, return_inverse=True)
        used, compact = np.unique(dense[head], return_inverse=True)
        if len(used) * 1.5 > node_count:
            break  # decimation stalled (many small parts): the spatial split takes over
        labels.append(compact.astype(np.int64))
        coarse = dense[tris]
        ok = ((coarse[:, 0] != coarse[:, 1]) & (coarse[:, 1] != coarse[:, 2])
              & (coarse[:, 0] != coarse[:, 2]))
        points = np.ascontiguousarray(points[keep])
        tris = np.ascontiguousarray(coarse[ok])
        head = used  # node j of the new level is headed by coarse vertex used[j]
        node_count = len(used)
    return labels


def _spatial_tree(centres, ids, parent, next_id, leaf_limit=2):
    """Binary median split over ``ids``; writes parent links, returns the root id."""
    stack = [(ids, None)]
    root = None
    while stack:
        group, par = stack.pop()
        if len(group) == 1 and par is not None:
            parent[group[0]] = par
            continue
        node = next_id[0]
        next_id[0] += 1
        parent.append(-1) if node >= len(parent) else None
        if par is None:
            root = node
        else:
            parent[node] = par
        if len(group) <= leaf_limit:
            for g in group:
                parent[g] = node
            continue
        c = centres[group]
        axis = int(np.argmax(np.ptp(c, axis=0)))
        order = group[np.argsort(c[:, axis], kind="stable")]
        half = len(order) // 2
        stack.append((order[half:], node))
        stack.append((order[:half], node))
    return root


def build_hierarchy(vertices, faces, *, reduction=0.75, top_nodes=16):
    """Build the occluder tree of a mesh (once per topology).

    Parameters
    ----------
    vertices : (V, 3) float
        Rest positions (used for decimation and the spatial split only; the
        tree stays valid for any later positions of the same topology).
    faces : (F, 3) int
    reduction : float
        Fraction of triangles each decimation level removes (0.75: a quarter
        of the triangles remain, so a node has about four children).
    top_nodes : int
        Decimation stops at this many clusters; a spatial split joins them.

    Returns
    -------
    Hierarchy
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    # decimate in a frame centred on the mesh and of unit size, so that the tree
    # does not depend on where the mesh is or how large (quadric errors lose
    # their precision at large offsets)
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    size = float(np.linalg.norm(hi - lo)) or 1.0
    unit = (vertices - 0.5 * (lo + hi)) / size
    n_tri = len(faces)
    tri_centre = unit[faces].mean(axis=1)
    labels = _decimation_levels(unit, faces, reduction, top_nodes)

    # nodes: bottom clusters first (level 0), then each decimated level
    parent = []
    level = []
    offsets = []
    if labels:
        bottom = labels[0]
        n_bottom = int(bottom.max()) + 1
    else:
        # too small to decimate: every triangle is its own bottom node
        bottom = np.arange(n_tri)
        n_bottom = n_tri
    offsets.append(0)
    level += [0] * n_bottom
    count = n_bottom
    parent = [-1] * n_bottom
    prev_offset, prev_count = 0, n_bottom
    for k, lab in enumerate(labels[1:], start=1):
        n_here = int(lab.max()) + 1
        off = count
        for j in range(prev_count):
            parent[prev_offset + j] = off + int(lab[j])
        parent += [-1] * n_here
        level += [k] * n_here
        prev_offset, prev_count = off, n_here
        count += n_here

    # node centres at rest, for the spatial split of the top
    node_centre = np.zeros((count, 3))
    weight = np.zeros(count)
    np.add.at(node_centre, bottom, tri_centre)
    np.add.at(weight, bottom, 1.0)
    for k in range(count):
        if parent[k] >= 0:
            node_centre[parent[k]] += node_centre[k]
            weight[parent[k]] += weight[k]
    node_centre /= np.maximum(weight, 1)[:, None]

    tops = np.array([k for k in range(count) if parent[k] < 0], dtype=np.int64)
    if len(tops) == 1:
        root = int(tops[0])
    else:
        next_id = [count]
        root = _spatial_tree(node_centre, tops, parent, next_id)
        level += [-1] * (next_id[0] - count)
        count = next_id[0]
    parent = np.asarray(parent, dtype=np.int64)
    level = np.asarray(level, dtype=np.int64)

    # breadth-first layout from the root, children contiguous
    children = [[] for _ in range(count)]
    for k in np.argsort(parent, kind="stable"):
        if parent[k] >= 0:
            children[parent[k]].append(int(k))
    order = [root]
    head = 0
    while head < len(order):
        order.extend(children[order[head]])
        head += 1
    new_id = np.empty(count, dtype=np.int64)
    new_id[np.asarray(order)] = np.arange(count)
    child_start = np.zeros(count, dtype=np.int64)
    child_count = np.zeros(count, dtype=np.int64)
    for old in order:
        ch = children[old]
        if ch:
            child_start[new_id[old]] = new_id[ch[0]]
            child_count[new_id[old]] = len(ch)
    # a spatial-split node's level is one above its highest child
    lvl = level[np.asarray(order)]
    for k in range(count - 1, -1, -1):
        if child_count[k]:
            top = lvl[child_start[k]:child_start[k] + child_count[k]].max()
            lvl[k] = max(lvl[k], top + 1)

    # bottom nodes own contiguous runs of triangles
    bottom_new = new_id[bottom]
    tri_order = np.argsort(bottom_new, kind="stable")
    counts = np.bincount(bottom_new, minlength=count)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    tri_start = np.where(child_count == 0, starts, 0).astype(np.int64)
    tri_count = np.where(child_count == 0, counts, 0).astype(np.int64)
    return Hierarchy(faces, len(vertices), tri_order.astype(np.int64), child_start, child_count,
                     tri_start, tri_count, lvl.astype(np.int64), len(labels),
                     level[np.asarray(order)],
                     closed_triangle_mask(vertices, faces)[tri_order].astype(np.float64))


