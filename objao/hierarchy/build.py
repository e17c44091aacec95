"""The occluder tree's topology, built once per mesh topology.

Build (:func:`build_hierarchy`: numpy, a numba median split and numba
decimation; no Python loop over nodes):

* **Parts.** The mesh's parts (connected components after welding coincident
  vertices, :func:`objao.geometry.mesh_parts`) each get a subtree of their
  own, rooted at one node, and a binary median split of the parts' centres
  joins those roots. A part is thus one node with its bound, area and SH,
  and can be culled or skipped whole (the winding-number walk skips a closed
  part at any receiver outside its bound).
* **Decimation inside big parts.** Parts of at least ``DECIMATE_MIN_FACES``
  faces are clustered by quadric edge collapses
  (:mod:`objao.hierarchy.decimation`: rounds of greedy matching by default,
  or fast-simplification's collapse history): about a quarter of the
  vertices remain, the fine vertices merged into one form a cluster, and
  each triangle joins the cluster of its first corner. Decimating the
  decimated mesh again gives the next level, each cluster's parent being the
  cluster it is merged into. Edge collapses merge only neighbouring
  vertices along the surface, so clusters are compact surface patches that
  follow the shape (a spatial split cuts across thin walls and mixes the two
  sides of a plate into one node).
  Measured: a binary median split over single triangles visits as many nodes
  with a larger error (bunny MAE 0.0088 against 0.0073, elephant 0.0081
  against 0.0061), and with bottom clusters of 16 elements still rocker-arm
  0.0067 against 0.0059 and elephant 0.0071 against 0.0061. The parts that
  decimate are decimated in one call (edge collapses never join two parts);
  one call per part was measured worse (nested shells 0.0121 -> 0.0124, box
  of balls 0.0118 -> 0.0123). Where decimation stops (``top_nodes`` clusters,
  or a level that reduces the clusters by less than 1.5x) a median split joins
  each part's remaining clusters into its root.
* **A median split where a part is small or will not simplify.** Small parts
  and parts whose decimation stalls at once get a median split of their
  elements (:mod:`objao.hierarchy.split`): measured better on the assemblies
  (box of balls MAE 0.0118 -> 0.0114, assembly-60 0.0103 -> 0.0098), worse
  for big parts, even CAD ones (featuretype 0.0105 -> 0.0112).
* **Flat convex faces as polygon nodes.** A CAD face cut into many
  triangles in one plane, whose union is a convex polygon of at most 8
  corners (:mod:`objao.hierarchy.planar`: a box's side, a plate), is taken out
  of decimation and median-split in a subtree of its own; its root is a
  polygon node, which the walk takes as one exact clipped polygon instead of
  opening it (stacked plates: 4342 lane visits per receiver -> 95 and 83 fan
  triangles; the box of balls 2883 -> 856 and 44).
* **Bounded bottom clusters.** No bottom cluster holds more than
  ``leaf_size`` (median split) or ``cluster_size`` (decimated) elements: a
  decimated cluster with more (a fan of many triangles around one first
  corner, a flat face collapsed into one vertex) is median-split below
  itself, so no input leaves a huge leaf.
* **Elements.** The tree's leaves hold occluder elements, each a face and the
  barycentric coordinates of its corners (:mod:`objao.hierarchy.elements`):
  the faces themselves by default, or (``aspect=``) with thin faces cut into
  compact pieces, so that a receiver evaluates the few exact pieces near it
  instead of whole slivers. Off by default: with today's walk the pieces cost
  MAE on the stacked scenes at the same knob (the README gives the numbers).
* The tree is stored as flat arrays in breadth-first order (children of a
  node are contiguous) and elements are permuted so that each bottom
  cluster's elements are contiguous too.

The per-frame geometry of the nodes is :mod:`objao.hierarchy.refit`'s.
"""
import numpy as np

from .._numba import jit_serial
from ..geometry import mesh_parts, parts_closed
from .decimation import collapse_map, decimation_levels, dense_labels
from .elements import element_centres, occluder_elements, vertex_spacing
from .planar import MAX_CORNERS, planar_regions, polygon_fans
from .split import split_groups

__all__ = ["Hierarchy", "build_hierarchy", "collapse_map", "LEAF_SIZE", "CLUSTER_SIZE"]

# most elements per bottom cluster of a median split (leaves of 16 to 32
# elements), and per decimated cluster (one with more is median-split below
# itself). 32 against 16, every part median-split, MAE at the default knob:
# gearbox 0.0186 / 0.0190, assembly-60 0.0094 / 0.0103, box of balls 0.0111 /
# 0.0124, stacked plates 0.0235 / 0.0245, nested shells 0.0117 / 0.0123 (16
# visits 10-45 % fewer nodes); decimated clusters were never above 32 on the
# shared meshes but featuretype's 414
LEAF_SIZE = 32
CLUSTER_SIZE = 32
# thin faces cut into pieces (off by default, aspect=inf): right triangles (the
# halves of a face at its altitude) with a long leg over ASPECT times the short
# one are cut across, no piece shorter than MIN_PIECE vertex spacings
ASPECT = np.inf
MIN_PIECE = 0.5
# faces with an edge longer than this many vertex spacings are halved first
SPLIT_EDGE = np.inf
# the cut never makes more than this many elements per face on average:
# where it would, the shortest piece grows until it does not
MAX_ELEMENTS_PER_FACE = 8.0
# a part decimates when it has at least this many faces; smaller ones get a
# median split. Measured (MAE at the default knob): a median split for
# smaller parts is better on every assembly (box of balls 0.0118 -> 0.0114,
# assembly-60 0.0103 -> 0.0098), for bigger ones worse, even thin-faced
# ones (featuretype 0.0105 -> 0.0112, the gearbox 0.0183 -> 0.0188, though
# with 40 % fewer visits there); but the thin-faced ones cost less time at
# matched MAE split (DECIMATE_MAX_THIN_AREA)
DECIMATE_MIN_FACES = 512
# nor when more than this share of its area is in cut faces (with aspect=):
# pieces in decimated clusters made the gearbox's walk 2x slower
DECIMATE_MAX_CUT_AREA = 0.1
# nor when more than this share of its area is in thin faces (longest edge^2
# over area above THIN_FACE): a CAD part's fans and strips. Decimated, its
# clusters are as long as its slivers. Median split instead, eps 8, one
# thread: the gearbox's 8 big parts (22-100 % of their area thin; the other
# meshes' parts 0-3 %, featuretype 31 %) walk 1.77 -> 1.39 s and build 0.18
# -> 0.03 s for MAE 0.01449 -> 0.01483; featuretype builds 0.076 -> 0.004 s
# (its walk the same) for 0.01207 -> 0.01221
DECIMATE_MAX_THIN_AREA = 0.15
THIN_FACE = 20.0


def _thin_area(longest, face_area, face_part, n_parts):
    """Each part's area in thin faces (longest edge squared, ``longest``, over
    area above :data:`THIN_FACE`; zero-area faces hold none)."""
    thin = longest > THIN_FACE * face_area
    return np.bincount(face_part, weights=np.where(thin, face_area, 0.0), minlength=n_parts)


class Hierarchy:
    """Topology of the occluder tree (no positions): flat arrays, breadth-first.

    The tree's leaves hold occluder elements: faces, or compact pieces of long
    faces (see :mod:`objao.hierarchy.elements`).

    Attributes
    ----------
    tri_order : (E,) int64
        The face of each element, in tree order; bottom node ``k`` owns
        elements ``tri_start[k] : tri_start[k] + tri_count[k]``. Where no face
        is split, a permutation of the faces.
    tri_bary : (E, 3, 3) or (0, 3, 3) float64
        Barycentric coordinates of each element's corners in its face
        (``tri_bary[i, c]``: corner ``c``), in tree order; the identity for a
        whole face, and empty when no face is cut (every element is a face).
    child_start, child_count : (N,) int64
        Children of node ``k`` are ``child_start[k] ...`` (``child_count`` 0 for
        bottom nodes).
    tri_start, tri_count : (N,) int64
        Elements of bottom nodes (``tri_count`` 0 for inner nodes).
    level : (N,) int64
        0 for bottom nodes, one above the highest child for the others.
    decimation_level : (N,) int64
        The decimation level a node came from (0 for bottom clusters), -1 for
        nodes of a median split; within each decimated part, the bottom
        clusters partition the part's elements, and the nodes of each
        decimation level above partition those outside its flat convex
        regions (polygon nodes' subtrees).
    tri_closed : (E,) float64
        1 for elements of closed parts, 0 otherwise, in tree order; the inside
        test counts closed parts only, since an open surface has no inside.
    faces : (F, 3) int64
        The mesh's faces in the caller's order.
    part_root : (P,) int64
        The node at the root of each part's subtree (see
        :func:`objao.geometry.mesh_parts`).
    part_closed : (P,) bool
    part_decimated_levels : (P,) int64
        Decimation levels of each part (0: median split).
    node_part : (N,) int64
        The part a node's subtree lies in, -1 for the nodes above the parts.
    closed_part_root : (N,) int8
        1 at the root of a closed part: its winding number is 0 at any point
        outside the node's bounding sphere.
    polygon_node : (P,) int64
        The root of each flat convex region's subtree (:mod:`.planar`).
    polygon_corners : (P, K) int64
        Its polygon's corners, vertex indices counter-clockwise about the
        region's normal, padded with -1.
    fan_vertices, fan_polygon : (T, 3), (T,) int64
        The polygons' fan triangles (vertex indices) and the polygon of each.
    fan_start, fan_count : (N,) int64
        Each node's first fan triangle and their count (0: no polygon).
    """

    def __init__(self, faces, vertex_count, tri_order, child_start, child_count,
                 tri_start, tri_count, level, decimated_levels, decimation_level, tri_closed,
                 tri_bary=None, part_root=None, part_closed=None, part_decimated_levels=None,
                 node_part=None, polygon_node=None, polygon_corners=None):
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
        if tri_bary is None:  # every element is its whole face
            tri_bary = np.zeros((0, 3, 3))
        self.tri_bary = tri_bary
        n = len(child_start)
        if part_root is None:  # one part: the whole tree
            part_root = np.zeros(1, dtype=np.int64)
            part_closed = np.array([bool(len(tri_closed)) and bool(np.all(tri_closed == 1))])
            part_decimated_levels = np.array([decimated_levels], dtype=np.int64)
            node_part = np.zeros(n, dtype=np.int64)
        self.part_root = part_root
        self.part_closed = part_closed
        self.part_decimated_levels = part_decimated_levels
        self.node_part = node_part
        self.closed_part_root = np.zeros(n, dtype=np.int8)
        self.closed_part_root[part_root[part_closed]] = 1
        if polygon_node is None:
            polygon_node = np.zeros(0, dtype=np.int64)
            polygon_corners = np.zeros((0, MAX_CORNERS), dtype=np.int64)
        self.polygon_node = np.asarray(polygon_node, dtype=np.int64)
        self.polygon_corners = np.asarray(polygon_corners, dtype=np.int64)
        (self.fan_vertices, self.fan_polygon, self.fan_start,
         self.fan_count) = polygon_fans(self.polygon_node, self.polygon_corners, n)

    @property
    def node_count(self):
        return len(self.child_start)

    @property
    def element_count(self):
        return len(self.tri_order)

    @property
    def part_count(self):
        return len(self.part_root)

    def __repr__(self):
        return (f"Hierarchy({len(self.faces)} triangles, {self.element_count} elements, "
                f"{self.part_count} parts, {self.node_count} nodes, "
                f"{self.decimated_levels} decimated levels, depth {int(self.level.max()) + 1})")


@jit_serial
def _face_geometry(vertices, faces, vector_area, area, centre, longest):
    """Per face, in one pass: vector area, area, centroid, longest edge squared."""
    for i in range(faces.shape[0]):
        a, b, c = faces[i, 0], faces[i, 1], faces[i, 2]
        ex = vertices[b, 0] - vertices[a, 0]
        ey = vertices[b, 1] - vertices[a, 1]
        ez = vertices[b, 2] - vertices[a, 2]
        fx = vertices[c, 0] - vertices[a, 0]
        fy = vertices[c, 1] - vertices[a, 1]
        fz = vertices[c, 2] - vertices[a, 2]
        vx = 0.5 * (ey * fz - ez * fy)
        vy = 0.5 * (ez * fx - ex * fz)
        vz = 0.5 * (ex * fy - ey * fx)
        vector_area[i, 0] = vx
        vector_area[i, 1] = vy
        vector_area[i, 2] = vz
        area[i] = np.sqrt(vx * vx + vy * vy + vz * vz)
        for k in range(3):
            centre[i, k] = (vertices[a, k] + vertices[b, k] + vertices[c, k]) / 3.0
        gx = vertices[c, 0] - vertices[b, 0]
        gy = vertices[c, 1] - vertices[b, 1]
        gz = vertices[c, 2] - vertices[b, 2]
        longest[i] = max(ex * ex + ey * ey + ez * ez, fx * fx + fy * fy + fz * fz,
                         gx * gx + gy * gy + gz * gz)


def _split_key(centre):
    """Centres in the unit frame rounded to 1e-6, the median split's keys: ties
    (a regular grid's rows) stay ties after the mesh is moved or scaled, where
    the unit frame's rounding (1e-10 at an offset of 1e6) would break them at
    random and give another tree."""
    return np.round(centre, 6)


def _elements(unit, faces, face_area, aspect, min_piece, split_edge, max_per_face):
    """Occluder elements (None: the faces themselves); where they would be too
    many, the shortest piece and the longest edge grow until they are not
    (both by 1.5x a round: the unit frame's edges are at most 1, so it ends)."""
    if not (np.isfinite(aspect) or np.isfinite(split_edge)):
        return None
    spacing = vertex_spacing(unit, faces, face_area)
    if not spacing > 0:
        return None
    limit = int(max_per_face * len(faces)) + 1
    shortest = min_piece * spacing
    longest = split_edge * spacing
    while True:
        found = occluder_elements(unit, faces, aspect, shortest, longest, limit)
        if found is not None:
            return found
        shortest = max(1.5 * shortest, 0.05 * spacing)
        longest *= 1.5


def _breadth_first(parent, root):
    """New ids of a tree given by parent links: breadth-first from the root,
    the children of each node contiguous and in the order of their old ids."""
    n = len(parent)
    depth = np.full(n, -1, dtype=np.int64)
    depth[root] = 0
    # depths by pointer chasing, one tree level per pass
    pending = np.flatnonzero(depth < 0)
    d = 0
    while len(pending):
        d += 1
        hit = depth[parent[pending]] == d - 1
        depth[pending[hit]] = d
        pending = pending[~hit]
    new_id = np.empty(n, dtype=np.int64)
    new_id[root] = 0
    by_depth = np.argsort(depth, kind="stable")
    bounds = np.searchsorted(depth[by_depth], np.arange(depth.max() + 2))
    for k in range(1, len(bounds) - 1):
        nodes = by_depth[bounds[k]:bounds[k + 1]]
        nodes = nodes[np.lexsort((nodes, new_id[parent[nodes]]))]
        new_id[nodes] = bounds[k] + np.arange(len(nodes))
    return new_id


def build_hierarchy(vertices, faces, *, reduction=0.75, top_nodes=16, leaf_size=LEAF_SIZE,
                    aspect=ASPECT, min_piece=MIN_PIECE, split_edge=SPLIT_EDGE,
                    max_per_face=MAX_ELEMENTS_PER_FACE, decimate="auto", together=True,
                    cluster_size=CLUSTER_SIZE, polygons=True, closing_faces=None,
                    decimator="matching"):
    """Build the occluder tree of a mesh (once per topology).

    Parameters
    ----------
    vertices : (V, 3) float
        Rest positions (used for decimation, splits and parts only; the tree
        stays valid for any later positions of the same topology).
    faces : (F, 3) int
    reduction : float
        Fraction of triangles each decimation level removes (0.75: a quarter
        of the triangles remain, so a node has about four children).
    top_nodes : int
        Decimation stops at this many clusters; a median split joins each
        part's remaining clusters.
    leaf_size, cluster_size : int
        Most elements per bottom cluster of a median split, of decimation.
    aspect, min_piece : float
        Thin faces are cut into pieces of at most this aspect, none shorter than
        ``min_piece`` vertex spacings (``sqrt(area / V)``); inf: no cut.
    split_edge : float
        Faces with an edge longer than this many vertex spacings are halved
        first (inf: never).
    max_per_face : float
        The cut makes at most this many elements per face on average.
    decimate : {"auto", True, False}
        Which parts are clustered by decimation: "auto" those with at least
        ``DECIMATE_MIN_FACES`` faces and at most ``DECIMATE_MAX_THIN_AREA`` of
        their area in thin faces; True every part with more than
        ``leaf_size`` faces; False none (median splits only).
    together : bool
        Decimate those parts in one call (True) or one by one.
    polygons : bool
        Give each flat convex region of many faces a subtree whose root is a
        polygon node (:mod:`objao.hierarchy.planar`).
    decimator : {"matching", "fast-simplification"}
        How the decimated parts are clustered level by level
        (:mod:`objao.hierarchy.decimation`).
    closing_faces : int, optional
        Only the first ``closing_faces`` faces decide which parts are closed
        (default: all). The caps over a mesh's holes (:mod:`objao.hole_caps`)
        come after them: they close no part, so the inside test sees the
        mesh as it is.

    Returns
    -------
    Hierarchy
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    leaf_size = max(int(leaf_size), 1)
    # work in a frame centred on the mesh and of unit size, so that the tree
    # does not depend on where the mesh is or how large (quadric errors lose
    # their precision at large offsets)
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    size = float(np.linalg.norm(hi - lo)) or 1.0
    unit = (vertices - 0.5 * (lo + hi)) / size
    n_faces = len(faces)
    vector_area = np.empty((n_faces, 3))
    face_area = np.empty(n_faces)
    face_centre = np.empty((n_faces, 3))
    longest_edge = np.empty(n_faces)
    _face_geometry(unit, faces, vector_area, face_area, face_centre, longest_edge)
    face_part, part_closed = mesh_parts(vertices, faces, face_vector_area=vector_area)
    n_parts = len(part_closed)
    if closing_faces is not None and closing_faces < n_faces:
        part_closed = parts_closed(face_part[:closing_faces], vector_area[:closing_faces],
                                   n_parts)
    if polygons:
        face_region, polygon_corners = planar_regions(unit, faces, face_part)
    else:
        face_region = np.full(n_faces, -1, dtype=np.int64)
        polygon_corners = np.zeros((0, MAX_CORNERS), dtype=np.int64)
    in_region = face_region >= 0
    n_regions = len(polygon_corners)

    found = _elements(unit, faces, face_area, aspect, min_piece, split_edge, max_per_face)
    if found is None or len(found[0]) == n_faces:
        element_face, bary = np.arange(n_faces, dtype=np.int64), None
        el_centre = face_centre
    else:
        element_face, bary = found
        el_centre = element_centres(unit, faces, element_face, bary)
    el_part = face_part[element_face]

    # which parts decimate: the big ones, unless cut into pieces (a decimated
    # cluster holds whole faces; the pieces of a long face want a spatial split)
    # (a region's faces are split in a subtree of their own, not decimated)
    part_faces = np.bincount(face_part[~in_region], minlength=n_parts)
    if decimate == "auto":
        decimated = part_faces >= max(DECIMATE_MIN_FACES, leaf_size + 1)
        part_area = np.bincount(face_part, weights=face_area, minlength=n_parts)
        if bary is not None:
            cut = np.bincount(element_face, minlength=n_faces) > 1
            cut_area = np.bincount(face_part, weights=face_area * cut, minlength=n_parts)
            decimated &= cut_area <= DECIMATE_MAX_CUT_AREA * part_area
        decimated &= (_thin_area(longest_edge, face_area, face_part, n_parts)
                      <= DECIMATE_MAX_THIN_AREA * part_area)
    elif decimate is True:
        decimated = part_faces > leaf_size
    elif decimate is False:
        decimated = np.zeros(n_parts, dtype=bool)
    else:
        raise ValueError(f"decimate must be 'auto', True or False, got {decimate!r}")

    # bottom groups: the level-1 clusters of decimated parts, or a whole part.
    # Parts decimate together (one call for all: edge collapses never join
    # two parts, and the quadric order is global) or one by one.
    face_group = np.full(n_faces, -1, dtype=np.int64)
    units = []                       # (faces, decimation labels)
    sel = decimated[face_part] & ~in_region
    if together:
        members = [np.flatnonzero(sel)] if sel.any() else []
    else:
        outside = np.flatnonzero(~in_region)
        by_part = outside[np.argsort(face_part[outside], kind="stable")]
        bounds = np.concatenate([[0], np.cumsum(part_faces)])
        members = [by_part[bounds[p]:bounds[p + 1]] for p in np.flatnonzero(decimated)]
    n_groups = 0
    for fu in members:
        used, local = dense_labels(faces[fu].ravel(), len(unit))
        labels = decimation_levels(unit[used], local.reshape(-1, 3), reduction, top_nodes,
                                   decimator)
        if not labels:
            decimated[face_part[fu]] = False
            continue
        units.append((fu, labels, n_groups))
        face_group[fu] = n_groups + labels[0]
        n_groups += int(labels[0].max()) + 1
    group_part = np.zeros(n_groups, dtype=np.int64)
    for fu, labels, base in units:
        group_part[base + labels[0]] = face_part[fu]
    spatial = np.flatnonzero(~decimated)
    spatial_group = np.full(n_parts, -1, dtype=np.int64)
    spatial_group[spatial] = n_groups + np.arange(len(spatial))
    plain = ~decimated[face_part] & ~in_region
    face_group[plain] = spatial_group[face_part[plain]]
    region_group = n_groups + len(spatial) + np.arange(n_regions)
    face_group[in_region] = region_group[face_region[in_region]]
    region_part = np.zeros(n_regions, dtype=np.int64)
    region_part[face_region[in_region]] = face_part[in_region]
    group_part = np.concatenate([group_part, spatial, region_part]).astype(np.int64)
    group_limit = np.where(np.arange(len(group_part)) < n_groups, cluster_size, leaf_size)
    el_group = face_group[element_face]

    # 1. bottom clusters of at most leaf_size (cluster_size) elements
    leaf_parent, leaf_group, el_leaf, group_root = split_groups(_split_key(el_centre), el_group,
                                                                group_limit)
    m1 = len(leaf_parent)
    holds = np.bincount(el_leaf, minlength=m1) > 0
    parent = [leaf_parent.copy()]
    dlevel = [np.where(holds, 0, -1).astype(np.int64)]
    npart = [group_part[leaf_group]]
    # 2. the decimation levels above the level-1 clusters
    next_id = m1
    links = []                                # (child ids, parent ids)
    part_levels = np.zeros(n_parts, dtype=np.int64)
    for fu, labels, base in units:
        k1 = int(labels[0].max()) + 1
        prev = group_root[base:base + k1]     # the level-1 clusters' nodes
        prev_part = group_part[base:base + k1]
        np.maximum.at(part_levels, prev_part, 1)
        for k, lab in enumerate(labels[1:], start=1):
            n_here = int(lab.max()) + 1
            ids = next_id + np.arange(n_here)
            links.append((prev, ids[lab]))
            here_part = np.empty(n_here, dtype=np.int64)
            here_part[lab] = prev_part        # clusters never span two parts
            parent.append(np.full(n_here, -1, dtype=np.int64))
            dlevel.append(np.full(n_here, k, dtype=np.int64))
            npart.append(here_part)
            np.maximum.at(part_levels, here_part, k + 1)
            next_id += n_here
            prev, prev_part = ids, here_part
    m2 = next_id
    parent = np.concatenate(parent)
    dlevel = np.concatenate(dlevel)
    npart = np.concatenate(npart)
    for child, par in links:
        parent[child] = par

    # 3. each part's top nodes joined into its root
    el_top = group_root[el_group]
    while True:  # follow the decimation links up, one level per pass
        up = parent[el_top]
        if (up < 0).all():
            break
        el_top = np.where(up >= 0, up, el_top)
    tops, top_index = dense_labels(el_top, m2)
    count = np.bincount(top_index, minlength=len(tops))
    top_centre = np.column_stack([np.bincount(top_index, weights=el_centre[:, k],
                                              minlength=len(tops)) for k in range(3)])
    top_centre /= np.maximum(count, 1)[:, None]
    top_part = npart[tops]
    join_parent, join_group, top_parent, part_join_root = split_groups(_split_key(top_centre),
                                                                       top_part, 2,
                                                                       join=True)
    m3 = len(join_parent)
    parent = np.concatenate([parent, np.where(join_parent >= 0, join_parent + m2, -1)])
    dlevel = np.concatenate([dlevel, np.full(m3, -1, dtype=np.int64)])
    npart = np.concatenate([npart, join_group])
    parent[tops] = np.where(top_parent >= 0, top_parent + m2, -1)
    part_root = np.where(part_join_root >= 0, part_join_root + m2, -1)
    # a part with one top node: that node is its root
    single = np.flatnonzero(part_join_root[top_part] < 0)
    part_root[top_part[single]] = tops[single]

    # 4. the tree over the parts
    part_count = np.bincount(el_part, minlength=n_parts)
    part_centre = np.column_stack([np.bincount(el_part, weights=el_centre[:, k],
                                               minlength=n_parts) for k in range(3)])
    part_centre /= np.maximum(part_count, 1)[:, None]
    top_parent2, _, root_parent, root_of_all = split_groups(
        _split_key(part_centre), np.zeros(n_parts, dtype=np.int64), 2, join=True)
    m4 = len(top_parent2)
    base = m2 + m3
    parent = np.concatenate([parent, np.where(top_parent2 >= 0, top_parent2 + base, -1)])
    dlevel = np.concatenate([dlevel, np.full(m4, -1, dtype=np.int64)])
    npart = np.concatenate([npart, np.full(m4, -1, dtype=np.int64)])
    parent[part_root] = np.where(root_parent >= 0, root_parent + base, -1)
    root = int(root_of_all[0] + base) if root_of_all[0] >= 0 else int(part_root[0])

    # breadth-first layout from the root, children contiguous
    n = len(parent)
    new_id = _breadth_first(parent, root)
    new_parent = np.full(n, -1, dtype=np.int64)
    has = parent >= 0
    new_parent[new_id[has]] = new_id[parent[has]]
    child_count = np.bincount(new_parent[new_parent >= 0], minlength=n).astype(np.int64)
    child_start = np.zeros(n, dtype=np.int64)
    kids = np.flatnonzero(new_parent >= 0)
    # children are contiguous and ascending: the first is the smallest id
    first = np.full(n, n, dtype=np.int64)
    np.minimum.at(first, new_parent[kids], kids)
    child_start[child_count > 0] = first[child_count > 0]
    level = np.zeros(n, dtype=np.int64)
    _heights(new_parent, level)

    # bottom nodes own contiguous runs of elements
    leaf_new = new_id[el_leaf]
    perm = np.argsort(leaf_new, kind="stable")
    counts = np.bincount(leaf_new, minlength=n)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    tri_start = np.where(child_count == 0, starts, 0).astype(np.int64)
    tri_count = np.where(child_count == 0, counts, 0).astype(np.int64)
    polygon_node = new_id[group_root[region_group]]
    dl = np.empty(n, dtype=np.int64)
    dl[new_id] = dlevel
    node_part = np.empty(n, dtype=np.int64)
    node_part[new_id] = npart
    return Hierarchy(faces, len(vertices), element_face[perm].astype(np.int64), child_start,
                     child_count, tri_start, tri_count, level,
                     int(part_levels.max()) if n_parts else 0, dl,
                     part_closed[el_part[perm]].astype(np.float64),
                     tri_bary=None if bary is None else np.ascontiguousarray(bary[perm]),
                     part_root=new_id[part_root], part_closed=part_closed,
                     part_decimated_levels=part_levels, node_part=node_part,
                     polygon_node=polygon_node, polygon_corners=polygon_corners)


def _heights(parent, level):
    """Height of every node (0 at the bottom) from parent links in
    breadth-first order (children after parents)."""
    order = np.arange(len(parent) - 1, 0, -1)
    # one pass per tree level: raise each parent to one above its children
    while True:
        kids = order[parent[order] >= 0]
        proposed = np.zeros_like(level)
        np.maximum.at(proposed, parent[kids], level[kids] + 1)
        merged = np.maximum(level, proposed)
        if np.array_equal(merged, level):
            return
        level[:] = merged
