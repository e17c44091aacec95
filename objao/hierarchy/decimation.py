"""The decimation levels of the occluder tree: which fine vertices (and so
triangles) form each cluster, level after level.

Two decimators, both quadric edge collapses along the surface:

* ``"matching"`` (the default): each level is made in rounds of greedy
  matching. A round gives every edge between two clusters the quadric error
  of merging them (the sum of their area-weighted plane quadrics at the
  merged cluster's centre) plus a small length term, and merges pairs of
  clusters whose edge is the cheapest for both (a locally dominant matching:
  the pairs that a greedy pass over the sorted edges takes), pass after pass,
  until the level holds ``1 - reduction`` of the vertices; where the passes
  stall, each free cluster in turn takes its cheapest free neighbour. A
  merged cluster carries its quadric and area-weighted centre to the next
  round and level, as an edge collapse carries its quadric. Every cluster of
  a level is then at most ``2**rounds`` vertices (4 to 8 in practice),
  compact, and does not cross a crease that a merge elsewhere could avoid.
  Measured against fast-simplification's collapse history (2026-12-24,
  eps 8, paired in one process; README "The tree's levels by quadric
  matching"): the build 0.46-0.69x of the time (its serial collapse queue
  was 45-65 % of the build: fandisk 6 of 12-17 ms, the bunny 81 of 127-157
  ms), lane visits per receiver 0.75-0.90x (igea 1046 -> 781, the bunny 800
  -> 688, fandisk 402 -> 338), the whole call 0.77-0.90x; MAE fandisk
  0.00227 -> 0.00198, rocker-arm 0.00246 -> 0.00236, the bunny 0.00317 ->
  0.00320, the elephant 0.00341 -> 0.00346, the nested shells 0.0103 ->
  0.0106.
* ``"fast-simplification"``: fast-simplification's decimation to ``1 -
  reduction`` of the triangles, its collapse history (``return_collapses``)
  mapping every vertex to the one it was collapsed into
  (:func:`collapse_map`). Its C++ core keeps global state (call it from one
  thread) and holds the GIL.

Either way a triangle joins the cluster of its first corner, and a level's
clusters are the next level's vertices (:func:`decimation_levels`).
"""
import numpy as np

from .._numba import jit_serial

__all__ = ["DECIMATORS", "decimation_levels", "collapse_map", "vertex_quadrics",
           "matching_clusters", "cluster_quadrics", "dense_labels"]

DECIMATORS = ("matching", "fast-simplification")
# the length term's weight against the quadric error: a merge's cost is its
# error plus LENGTH_WEIGHT * |e|^2 * (the two clusters' area). On a flat patch
# the error is 0 and the term keeps clusters round; across a crease of angle
# theta the error is about sin^2(theta) |e|^2 A, so the crease dominates past
# about 6 degrees. Measured 0.001 / 0.01 / 0.03 / 0.1, MAE at eps 8: fandisk
# 0.00203 / 0.00198 / 0.00207 / 0.00214, the bunny 0.00324 / 0.00317 /
# 0.00320 / 0.00316, nested shells 0.0106 / 0.0107 / 0.0106 / 0.0107 (visits
# fall 5 % from 0.001 to 0.1)
LENGTH_WEIGHT = 0.01
QUADRIC_TERMS = 11       # the plane quadric's 10 coefficients, then the area
MAX_ROUNDS = 8           # rounds of matching per level (2-3 reach the target)
MAX_PASSES = 32          # passes of mutual choices per round (real meshes 4-8)
SLOW_PASS = 20           # a pass that closes less than 1/20 of the gap to the
                         # target ends the passes; a greedy sweep ends the round
# fast-simplification's aggressiveness (its default 7; lower follows the
# quadrics more closely). Measured, MAE at eps 8 with 7 / 5 / 3: fandisk
# 0.00228 / 0.00214 / 0.00216, rocker-arm 0.00353 / 0.00328 / 0.00328, the
# elephant 0.00386 / 0.00370 / 0.00381, the bunny 0.00384 / 0.00378 /
# 0.00377, nested shells 0.0105 / 0.0103 / 0.0104, igea 0.0020 all
DECIMATE_AGGRESSIVENESS = 5.0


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


def dense_labels(values, bound):
    """``np.unique(values, return_inverse=True)`` for integers in [0, bound)."""
    mark = np.zeros(bound, dtype=bool)
    mark[values] = True
    rank = np.cumsum(mark) - 1
    return np.flatnonzero(mark), rank[values]


@jit_serial
def vertex_quadrics(points, tris):
    """Each vertex's plane quadric ``(V, 11)``: the sum over its triangles of
    area times (n n^T, n d, d^2) of the triangle's plane (``n.x + d = 0``),
    upper triangle row by row (xx, xy, xz, xd, yy, yz, yd, zz, zd, dd), and a
    third of their area."""
    q = np.zeros((points.shape[0], QUADRIC_TERMS))
    for i in range(tris.shape[0]):
        a, b, c = tris[i, 0], tris[i, 1], tris[i, 2]
        ex = points[b, 0] - points[a, 0]
        ey = points[b, 1] - points[a, 1]
        ez = points[b, 2] - points[a, 2]
        fx = points[c, 0] - points[a, 0]
        fy = points[c, 1] - points[a, 1]
        fz = points[c, 2] - points[a, 2]
        nx = ey * fz - ez * fy
        ny = ez * fx - ex * fz
        nz = ex * fy - ey * fx
        length = np.sqrt(nx * nx + ny * ny + nz * nz)
        if length == 0.0:
            continue
        area = 0.5 * length
        nx, ny, nz = nx / length, ny / length, nz / length
        d = -(nx * points[a, 0] + ny * points[a, 1] + nz * points[a, 2])
        terms = (nx * nx, nx * ny, nx * nz, nx * d, ny * ny, ny * nz, ny * d, nz * nz, nz * d,
                 d * d)
        for v in (a, b, c):
            for k in range(10):
                q[v, k] += area * terms[k]
            q[v, 10] += area / 3.0
    return q


@jit_serial
def _merge_cost(q, pos, u, w, length_weight):
    """The cost of merging clusters u and w: their summed quadric's error at
    the midpoint of their centres plus the length term, rounded to float32
    so that ties of a regular grid stay ties wherever the mesh lies (the
    scan order then decides them, as it does for any tie)."""
    x = 0.5 * (pos[u, 0] + pos[w, 0])
    y = 0.5 * (pos[u, 1] + pos[w, 1])
    z = 0.5 * (pos[u, 2] + pos[w, 2])
    error = ((q[u, 0] + q[w, 0]) * x * x + 2.0 * (q[u, 1] + q[w, 1]) * x * y
             + 2.0 * (q[u, 2] + q[w, 2]) * x * z + 2.0 * (q[u, 3] + q[w, 3]) * x
             + (q[u, 4] + q[w, 4]) * y * y + 2.0 * (q[u, 5] + q[w, 5]) * y * z
             + 2.0 * (q[u, 6] + q[w, 6]) * y + (q[u, 7] + q[w, 7]) * z * z
             + 2.0 * (q[u, 8] + q[w, 8]) * z + (q[u, 9] + q[w, 9]))
    dx = pos[u, 0] - pos[w, 0]
    dy = pos[u, 1] - pos[w, 1]
    dz = pos[u, 2] - pos[w, 2]
    length = length_weight * (dx * dx + dy * dy + dz * dz) * (q[u, 10] + q[w, 10])
    return np.float64(np.float32(max(error, 0.0) + length))


@jit_serial
def _counting_order(key, count, n, order):
    """``order[:count]`` stably sorted by ``key[order]`` (keys in [0, n))."""
    start = np.zeros(n + 1, dtype=np.int64)
    for j in range(count):
        start[key[order[j]] + 1] += 1
    for v in range(n):
        start[v + 1] += start[v]
    out = np.empty(count, dtype=np.int64)
    for j in range(count):
        k = key[order[j]]
        out[start[k]] = order[j]
        start[k] += 1
    return out


@jit_serial
def _unique_edges(eu, ew, count, n):
    """The first ``count`` edges ``(eu[e] < ew[e])`` in lexicographic order,
    each once, in place; returns how many. Two counting sorts (linear in the
    edges)."""
    order = np.arange(count)
    order = _counting_order(ew, count, n, order)
    order = _counting_order(eu, count, n, order)
    u_sorted = eu[order]
    w_sorted = ew[order]
    kept = 0
    for j in range(count):
        if kept > 0 and u_sorted[j] == eu[kept - 1] and w_sorted[j] == ew[kept - 1]:
            continue
        eu[kept] = u_sorted[j]
        ew[kept] = w_sorted[j]
        kept += 1
    return kept


@jit_serial
def _greedy_sweep(eu, ew, cost, ne, n, mate, count, target):
    """Match each unmatched cluster, in order, with its cheapest unmatched
    neighbour (heavy-edge matching), until ``count`` reaches ``target``;
    returns the count. Where the passes of mutual choices stall (a chain of
    tied costs, each cluster choosing the neighbour that chose another:
    one pair a pass), this ends the round in one sweep."""
    start = np.zeros(n + 1, dtype=np.int64)
    for e in range(ne):
        start[eu[e] + 1] += 1
        start[ew[e] + 1] += 1
    for v in range(n):
        start[v + 1] += start[v]
    slot = start[:n].copy()
    edge = np.empty(2 * ne, dtype=np.int64)
    for e in range(ne):
        edge[slot[eu[e]]] = e
        slot[eu[e]] += 1
        edge[slot[ew[e]]] = e
        slot[ew[e]] += 1
    for u in range(n):
        if mate[u] >= 0:
            continue
        choice = -1
        lowest = np.inf
        for j in range(start[u], start[u + 1]):
            e = edge[j]
            w = ew[e] if eu[e] == u else eu[e]
            if mate[w] < 0 and cost[e] < lowest:
                lowest = cost[e]
                choice = w
        if choice >= 0:
            mate[u] = choice
            mate[choice] = u
            count -= 1
            if count <= target:
                break
    return count


@jit_serial
def matching_clusters(points, tris, quadrics, target, length_weight):
    """Clusters of the vertices by rounds of greedy matching (see the module's
    notes), until at most ``target`` remain or no edge joins two clusters.

    Returns
    -------
    representative : (V,) int64
        Each vertex's cluster, named by its lowest vertex.
    centres : (V, 3) float64
        At a cluster's representative, its area-weighted centre (a vertex
        merged into another keeps its centre at that time).
    rounds, passes : int
        Rounds and matching passes made.
    """
    n = points.shape[0]
    rep = np.arange(n)
    pos = points.copy()
    q = quadrics.copy()
    count = n
    eu = np.empty(3 * tris.shape[0], dtype=np.int64)
    ew = np.empty(3 * tris.shape[0], dtype=np.int64)
    for i in range(tris.shape[0]):
        for k in range(3):
            a, b = tris[i, k], tris[i, (k + 1) % 3]
            eu[3 * i + k] = min(a, b)
            ew[3 * i + k] = max(a, b)
    ne = _unique_edges(eu, ew, 3 * tris.shape[0], n)
    cost = np.empty(ne)
    best = np.empty(n, dtype=np.int64)
    best_cost = np.empty(n)
    mate = np.empty(n, dtype=np.int64)
    rounds = 0
    passes = 0
    while rounds < MAX_ROUNDS and count > target and ne > 0:
        rounds += 1
        for e in range(ne):
            cost[e] = _merge_cost(q, pos, eu[e], ew[e], length_weight)
        mate[:] = -1
        at_start = count
        for _ in range(MAX_PASSES):
            passes += 1
            best[:] = -1
            best_cost[:] = np.inf
            for e in range(ne):
                u, w = eu[e], ew[e]
                if mate[u] >= 0 or mate[w] >= 0:
                    continue
                if cost[e] < best_cost[u]:
                    best_cost[u] = cost[e]
                    best[u] = w
                if cost[e] < best_cost[w]:
                    best_cost[w] = cost[e]
                    best[w] = u
            before = count
            for u in range(n):
                w = best[u]
                if w > u and best[w] == u:
                    mate[u] = w
                    mate[w] = u
                    count -= 1
                    if count <= target:
                        break
            if count <= target or (before - count) * SLOW_PASS < before - target:
                break
        if count > target:
            count = _greedy_sweep(eu, ew, cost, ne, n, mate, count, target)
        merged = at_start - count
        if merged == 0:
            break
        for r in range(n):
            m = mate[r]
            if m > r:
                a_r, a_m = q[r, 10], q[m, 10]
                total = a_r + a_m
                for k in range(3):
                    pos[r, k] = ((a_r * pos[r, k] + a_m * pos[m, k]) / total if total > 0.0
                                 else 0.5 * (pos[r, k] + pos[m, k]))
                for k in range(QUADRIC_TERMS):
                    q[r, k] += q[m, k]
        for v in range(n):
            m = mate[rep[v]]
            if m >= 0 and m < rep[v]:
                rep[v] = m
        # the edges between clusters of the merged level (those inside one go)
        # an int64, not the constant 0: numba compiles a callee given a
        # counter that starts at a literal once for that literal too
        kept = np.int64(0)
        for e in range(ne):
            u, w = eu[e], ew[e]
            if mate[u] >= 0 and mate[u] < u:
                u = mate[u]
            if mate[w] >= 0 and mate[w] < w:
                w = mate[w]
            if u != w:
                eu[kept] = min(u, w)
                ew[kept] = max(u, w)
                kept += 1
        ne = _unique_edges(eu, ew, kept, n)
    return rep, pos, rounds, passes


@jit_serial
def cluster_quadrics(quadrics, label, count):
    """The quadrics of ``count`` clusters: the sum of their vertices' (``label``
    each vertex's cluster)."""
    out = np.zeros((count, quadrics.shape[1]))
    for v in range(quadrics.shape[0]):
        for k in range(quadrics.shape[1]):
            out[label[v], k] += quadrics[v, k]
    return out


def decimation_levels(vertices, faces, reduction, top_nodes, decimator="matching"):
    """Cluster labels per level from repeated decimation.

    ``labels[0][t]`` is triangle t's level-1 cluster and ``labels[k][j]`` the
    level-(k+1) cluster of level-k cluster j. Each node has a head vertex in
    the current coarse mesh; a node's parent is the cluster its head vertex
    joins at the next level. Decimation stops at ``top_nodes`` clusters or at
    a level that reduces them by less than 1.5x.
    """
    if decimator not in DECIMATORS:
        raise ValueError(f"decimator must be one of {DECIMATORS}, got {decimator!r}")
    points = np.array(vertices, dtype=np.float64)
    tris = np.ascontiguousarray(faces, dtype=np.int64)
    head = tris[:, 0].copy()  # triangles join the cluster of their first corner
    node_count = len(faces)
    quadrics = vertex_quadrics(points, tris) if decimator == "matching" else None
    labels = []
    while node_count > top_nodes and len(tris) >= 8:
        if decimator == "matching":
            target = max(int(round((1.0 - reduction) * len(points))), 1)
            survivor, centres, _, _ = matching_clusters(points, tris, quadrics, target,
                                                        LENGTH_WEIGHT)
        else:
            import fast_simplification
            _, _, collapses = fast_simplification.simplify(
                points, tris, target_reduction=reduction, agg=DECIMATE_AGGRESSIVENESS,
                return_collapses=True)
            survivor, centres = collapse_map(len(points), collapses), points
        # np.unique by marks: the values are indices, so no sort is needed
        keep, dense = dense_labels(survivor, len(points))
        used, compact = dense_labels(dense[head], len(keep))
        if len(used) * 1.5 > node_count:
            break  # decimation stalled (many small parts): the spatial split takes over
        labels.append(compact.astype(np.int64))
        coarse = dense[tris]
        ok = ((coarse[:, 0] != coarse[:, 1]) & (coarse[:, 1] != coarse[:, 2])
              & (coarse[:, 0] != coarse[:, 2]))
        if quadrics is not None:
            quadrics = cluster_quadrics(quadrics, dense, len(keep))
        points = np.ascontiguousarray(centres[keep])
        tris = np.ascontiguousarray(coarse[ok])
        head = used  # node j of the new level is headed by coarse vertex used[j]
        node_count = len(used)
    return labels
