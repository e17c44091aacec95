"""A slow, plain reference for objao.hierarchy.decimation's matching: Python
sets, dicts and lists, each round and pass spelt out, checked against the numba
kernel in tests/test_decimation.py."""
import numpy as np

from objao.hierarchy.decimation import MAX_PASSES, MAX_ROUNDS, SLOW_PASS


def vertex_quadrics(points, tris):
    """Per vertex: the sum over its triangles of area * (plane quadric), and a
    third of their area, as a dict of 11 numbers."""
    q = [[0.0] * 11 for _ in points]
    for a, b, c in tris:
        n = np.cross(points[b] - points[a], points[c] - points[a])
        length = float(np.linalg.norm(n))
        if length == 0.0:
            continue
        n = n / length
        d = -float(n @ points[a])
        terms = [n[0] * n[0], n[0] * n[1], n[0] * n[2], n[0] * d, n[1] * n[1], n[1] * n[2],
                 n[1] * d, n[2] * n[2], n[2] * d, d * d]
        for v in (a, b, c):
            for k in range(10):
                q[v][k] += 0.5 * length * terms[k]
            q[v][10] += 0.5 * length / 3.0
    return np.array(q)


def merge_cost(q, pos, u, w, weight):
    """The summed quadric's error at the midpoint, plus the length term,
    rounded to float32 (written in the kernel's order of operations, so that
    the two agree to the last bit and decide ties alike)."""
    x, y, z = (0.5 * (pos[u][k] + pos[w][k]) for k in range(3))
    s = [q[u][k] + q[w][k] for k in range(11)]
    error = (s[0] * x * x + 2.0 * s[1] * x * y + 2.0 * s[2] * x * z + 2.0 * s[3] * x
             + s[4] * y * y + 2.0 * s[5] * y * z + 2.0 * s[6] * y + s[7] * z * z
             + 2.0 * s[8] * z + s[9])
    dx, dy, dz = (pos[u][k] - pos[w][k] for k in range(3))
    d2 = dx * dx + dy * dy + dz * dz
    return float(np.float32(max(error, 0.0) + weight * d2 * s[10]))


def matching_clusters(points, tris, quadrics, target, weight):
    """Each vertex's cluster (its lowest vertex) after rounds of matching."""
    n = len(points)
    rep = list(range(n))
    pos = [list(map(float, p)) for p in points]
    q = [list(map(float, row)) for row in quadrics]
    edges = sorted({(min(a, b), max(a, b)) for t in tris
                    for a, b in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0]))})
    count, rounds = n, 0
    while rounds < MAX_ROUNDS and count > target and edges:
        rounds += 1
        cost = [merge_cost(q, pos, u, w, weight) for u, w in edges]
        mate = {}
        at_start = count
        for _ in range(MAX_PASSES):
            best = {}   # each free cluster's cheapest edge to a free one, the first of ties
            for i, (u, w) in enumerate(edges):
                if u in mate or w in mate:
                    continue
                for a, b in ((u, w), (w, u)):
                    if a not in best or cost[i] < best[a][0]:
                        best[a] = (cost[i], b)
            before = count
            for u in sorted(best):
                w = best[u][1]
                if w > u and best[w][1] == u and count > target:
                    mate[u], mate[w] = w, u
                    count -= 1
            if count <= target or (before - count) * SLOW_PASS < before - target:
                break
        if count > target:
            # the sweep: each free cluster in order takes its cheapest free neighbour
            for u in range(n):
                if u in mate or count <= target:
                    continue
                options = [(cost[i], i, b if a == u else a) for i, (a, b) in enumerate(edges)
                           if u in (a, b) and (b if a == u else a) not in mate]
                if options:
                    w = min(options)[2]
                    mate[u], mate[w] = w, u
                    count -= 1
        if count == at_start:
            break
        for r, m in mate.items():
            if m > r:
                total = q[r][10] + q[m][10]
                for k in range(3):
                    pos[r][k] = ((q[r][10] * pos[r][k] + q[m][10] * pos[m][k]) / total
                                 if total > 0.0 else 0.5 * (pos[r][k] + pos[m][k]))
                q[r] = [q[r][k] + q[m][k] for k in range(11)]
        rep = [min(r, mate.get(r, r)) for r in rep]
        merged = {v: min(v, mate.get(v, v)) for v in range(n)}
        edges = sorted({(min(merged[u], merged[w]), max(merged[u], merged[w]))
                        for u, w in edges if merged[u] != merged[w]})
    return np.array(rep), np.array(pos)
