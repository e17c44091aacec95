"""What the hierarchy walk does per receiver, counted in numpy (no objao kernels).

:func:`walk_counts` replays ``objao.solver.hierarchy_occlusion``'s opening
rule (horizon cull, blend zone, bottom clusters opened into their elements)
breadth-first for all receivers at once, and counts per receiver: nodes
visited, elements visited (the two add up to the kernel's ``visits``), far
nodes evaluated, elements seen from behind (``behind``: left out, both
kernels give them 0; ``fans_behind`` the same of polygon nodes' fan
triangles, visited all the same), elements taken by the point kernel,
elements handed to the exact kernel (``exact_calls``: inside the opening
distance) and those of them evaluated exactly (``exact_elements``: a corner
above the receiver's tangent plane, where the clipped form factor is
computed; the others are rejected at once), and polygon nodes' fan triangles
(``polygon_triangles``: exact, where the walk takes a polygon node instead of
opening it). A test checks the visits and exact triangles against the kernel.
"""
import numpy as np

from objao.kernels import auto_element_eps


def _blend(d2, threshold, zone):
    lo = (1.0 - zone) * threshold
    if zone <= 0.0:
        return np.where(d2 <= lo, 0.0, 1.0)
    w = (d2 - lo) / (2.0 * zone * threshold)
    return np.where(d2 <= lo, 0.0, np.minimum(w, 1.0))


def _behind(v, unit_normal):
    """Whether a receiver at ``-v`` from a triangle's centre sees it from
    behind (its normal and ``v`` agree beyond a cosine of 1e-6)."""
    facing = (v * unit_normal).sum(axis=1)
    return facing > 1e-6 * np.linalg.norm(v, axis=1)


def walk_counts(h, d, points, normals, opening_eps=8.0, zone=0.1, chunk=256,
                element_eps=None):
    """Per-receiver counts of the walk (dict of (R,) int64 arrays); the
    elements' threshold ``element_eps`` by default as the walk's."""
    if element_eps is None:
        element_eps = auto_element_eps(opening_eps)
    points = np.asarray(points, dtype=np.float64)
    normals = np.asarray(normals, dtype=np.float64)
    n = len(points)
    keys = ("nodes", "elements", "zero_area", "behind", "far_nodes", "point_elements",
            "exact_calls", "exact_elements", "polygon_triangles", "fans_behind")
    out = {k: np.zeros(n, dtype=np.int64) for k in keys}
    box = d.box
    for s in range(0, n, chunk):
        e = min(n, s + chunk)
        _walk_chunk(h, d, points[s:e], normals[s:e], opening_eps, element_eps, zone,
                    {k: v[s:e] for k, v in out.items()}, box)
    out["visits"] = (out["nodes"] + out["elements"] + out["polygon_triangles"]
                     + out["fans_behind"])
    return out


def _walk_chunk(h, d, p, nrm, eps, element_eps, zone, out, box):
    m = len(p)
    r = np.arange(m)
    node = np.zeros(m, dtype=np.int64)
    w = np.ones(m)
    while len(r):
        out["nodes"] += np.bincount(r, minlength=m)
        v = d.centre[node] - p[r]
        d2 = (v * v).sum(axis=1)
        rad = d.radius[node]
        # wholly below the tangent plane by the node's sphere or its box
        b = box[node]
        keep = ((v * nrm[r]).sum(axis=1) >= -rad) & (
            ((b[:, :3] - p[r]) * nrm[r]).sum(axis=1) + (b[:, 3:] * np.abs(nrm[r])).sum(axis=1)
            >= 0.0)
        r, node, w, v, d2, rad = r[keep], node[keep], w[keep], v[keep], d2[keep], rad[keep]
        threshold = eps * np.maximum(d.area[node], rad * rad)
        far = np.where(d2 > rad * rad, _blend(d2, threshold, zone), 0.0)
        cos_r = (v * nrm[r]).sum(axis=1)
        out["far_nodes"] += np.bincount(r[(far > 0) & (cos_r > 0)], minlength=m)
        near = w * (1.0 - far)
        keep = near > 0
        r, node, near = r[keep], node[keep], near[keep]
        # polygon nodes: their fan triangles, exact, instead of their children
        fans = d.fan_count[node]
        polygon = fans > 0
        if polygon.any():
            pr = np.repeat(r[polygon], fans[polygon])
            first = np.repeat(d.fan_start[node[polygon]]
                              - np.concatenate([[0], np.cumsum(fans[polygon])[:-1]]),
                              fans[polygon])
            fan = d.fan_corners[first + np.arange(fans[polygon].sum())]
            g = np.cross(fan[:, 1] - fan[:, 0], fan[:, 2] - fan[:, 0])
            g /= np.linalg.norm(g, axis=1, keepdims=True)
            front = ~_behind(fan.mean(axis=1) - p[pr], g)
            out["fans_behind"] += np.bincount(pr[~front], minlength=m)
            out["polygon_triangles"] += np.bincount(pr[front], minlength=m)
        r, node, near = r[~polygon], node[~polygon], near[~polygon]
        inner = h.child_count[node] > 0
        # bottom clusters: their elements
        lr, ln, lw = r[~inner], node[~inner], near[~inner]
        cnt = h.tri_count[ln]
        er = np.repeat(lr, cnt)
        first = np.repeat(h.tri_start[ln] - np.concatenate([[0], np.cumsum(cnt)[:-1]]), cnt)
        ei = first + np.arange(cnt.sum())
        out["elements"] += np.bincount(er, minlength=m)
        a = d.tri_area[ei]
        ok = a > 0
        out["zero_area"] += np.bincount(er[~ok], minlength=m)
        er, ei, a = er[ok], ei[ok], a[ok]
        wv = d.tri_centre[ei] - p[er]
        # a triangle seen from behind: neither kernel takes it
        front = ~_behind(wv, d.tri_normal[ei])
        out["behind"] += np.bincount(er[~front], minlength=m)
        er, ei, a, wv = er[front], ei[front], a[front], wv[front]
        e2 = (wv * wv).sum(axis=1)
        t2 = d.tri_radius2[ei]
        tfar = np.where(e2 > t2, _blend(e2, element_eps * np.maximum(a, t2), zone), 0.0)
        out["point_elements"] += np.bincount(er[tfar > 0], minlength=m)
        exact = tfar < 1
        er, ei = er[exact], ei[exact]
        out["exact_calls"] += np.bincount(er, minlength=m)
        above = (((d.tri[ei] - p[er][:, None, :]) * nrm[er][:, None, :]).sum(axis=2) > 0).any(1)
        out["exact_elements"] += np.bincount(er[above], minlength=m)
        # inner nodes: their children
        ir, inode, iw = r[inner], node[inner], near[inner]
        cnt = h.child_count[inode]
        r = np.repeat(ir, cnt)
        w = np.repeat(iw, cnt)
        first = np.repeat(h.child_start[inode] - np.concatenate([[0], np.cumsum(cnt)[:-1]]), cnt)
        node = first + np.arange(cnt.sum())
