"""Slow, obvious reference implementations that the fast kernels are checked against."""
import numpy as np


def triangle_form_factor_quadrature(p, n, tri, m=300):
    """Form factor of a triangle at point ``p`` with normal ``n`` by direct quadrature.

    The integrand ``max(cos_r, 0) max(cos_e, 0) / (pi r^2)`` over the triangle's
    area, evaluated at the centroids of an ``m x m`` split into congruent
    sub-triangles. The ``max`` clips to the receiver's hemisphere and to the
    triangle's front side by itself, so nothing here shares code or ideas with
    the edge formula.
    """
    a, b, c = (np.asarray(x, float) for x in tri)
    normal = np.cross(b - a, c - a)
    area = 0.5 * np.linalg.norm(normal)
    normal = normal / (2 * area)
    i, j = np.meshgrid(np.arange(m), np.arange(m), indexing="ij")
    keep = i + j <= m - 1
    up = np.column_stack([(i[keep] + 1 / 3), (j[keep] + 1 / 3)]) / m
    keep2 = i + j <= m - 2
    down = np.column_stack([(i[keep2] + 2 / 3), (j[keep2] + 2 / 3)]) / m
    uv = np.vstack([up, down])
    pts = a + uv[:, :1] * (b - a) + uv[:, 1:] * (c - a)
    d = pts - p
    r2 = np.einsum("ij,ij->i", d, d)
    r = np.sqrt(r2)
    cos_r = np.maximum(d @ n / r, 0)
    cos_e = np.maximum(-(d @ normal) / r, 0)
    return float(np.sum(cos_r * cos_e / (np.pi * r2)) * area / m**2)


def exact_sum_loop(triangles, points, normals, kernel):
    """Per-receiver sum over triangles with a plain double loop over a serial kernel."""
    out = np.zeros(len(points))
    poly = np.empty((4, 3))
    for r in range(len(points)):
        for t in range(len(triangles)):
            f, _ = kernel(triangles[t] - points[r], *normals[r], poly)
            out[r] += f
    return out


def cosine_monte_carlo(p, n, hit, rays=200000, seed=1):
    """Plain random cosine-weighted estimate of occlusion with a caller's hit test."""
    rng = np.random.default_rng(seed)
    u = rng.random((rays, 2))
    r, phi = np.sqrt(u[:, 0]), 2 * np.pi * u[:, 1]
    local = np.column_stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(1 - u[:, 0])])
    helper = np.array([1.0, 0, 0]) if abs(n[0]) < 0.9 else np.array([0, 1.0, 0])
    t = np.cross(n, helper)
    t /= np.linalg.norm(t)
    b = np.cross(n, t)
    w = local[:, :1] * t + local[:, 1:2] * b + local[:, 2:] * n
    return float(np.mean(hit(p, w)))


def angle_weighted_normal_sum(vertices, faces):
    """Plain loops: each face's unit normal times its corner angle (from the
    law of cosines), added to its corners. The reference for the compiled sum."""
    import math
    out = np.zeros((len(vertices), 3))
    for face in faces:
        a, b, c = (np.asarray(vertices[i], dtype=float) for i in face)
        cross = np.cross(b - a, c - a)
        length = math.sqrt(float(cross @ cross))
        if length == 0.0:
            continue
        for k in range(3):
            p = np.asarray(vertices[face[k]], dtype=float)
            u = np.asarray(vertices[face[(k + 1) % 3]], dtype=float) - p
            w = np.asarray(vertices[face[(k + 2) % 3]], dtype=float) - p
            cos = float(u @ w) / math.sqrt(float(u @ u) * float(w @ w))
            out[face[k]] += cross / length * math.acos(max(-1.0, min(1.0, cos)))
    return out


def parallel_rectangle_form_factor(x, y, height, x0, x1, y0, y1):
    """Form factor of the rectangle [x0, x1] x [y0, y1] in the plane z = height
    at receivers (x, y, 0) with normal +z, facing it: the closed form for a
    corner-located parallel rectangle (Howell's catalogue, C-11), combined by
    inclusion-exclusion over the four corners. A different formula from the
    edge sum that the kernels use."""
    def corner(a, b):
        # receiver under one corner of an a x b rectangle (signed: a, b may be negative)
        p, q = np.abs(a) / height, np.abs(b) / height
        sp, sq = np.sqrt(1 + p * p), np.sqrt(1 + q * q)
        value = p / sp * np.arctan(q / sp) + q / sq * np.arctan(p / sq)
        return np.sign(a) * np.sign(b) * value / (2 * np.pi)
    x, y = np.asarray(x, float), np.asarray(y, float)
    return (corner(x1 - x, y1 - y) - corner(x0 - x, y1 - y) - corner(x1 - x, y0 - y)
            + corner(x0 - x, y0 - y))


def distance_to_triangles(points, triangles):
    """Unsigned distance from each point to the nearest of the triangles, by
    brute force in plain numpy: the foot of the perpendicular when it falls
    inside a triangle, else the nearest point of its three edges."""
    p = np.asarray(points, float)[:, None, :]                      # (P, 1, 3)
    t = np.asarray(triangles, float)[None]                         # (1, T, 3, 3)
    a, b, c = t[..., 0, :], t[..., 1, :], t[..., 2, :]
    n = np.cross(b - a, c - a)
    area2 = np.linalg.norm(n, axis=-1)
    unit = n / np.where(area2 > 0, area2, 1.0)[..., None]
    h = ((p - a) * unit).sum(-1)
    foot = p - h[..., None] * unit
    inside = np.broadcast_to(area2 > 0, h.shape).copy()
    for u, w in ((a, b), (b, c), (c, a)):
        # the foot lies on the inner side of every edge (same side as the normal)
        inside &= (np.cross(w - u, foot - u) * unit).sum(-1) >= 0
    best = np.where(inside, np.abs(h), np.inf)
    for u, w in ((a, b), (b, c), (c, a)):
        e = w - u
        s = np.clip(((p - u) * e).sum(-1) / np.maximum((e * e).sum(-1), 1e-300), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(p - (u + s[..., None] * e), axis=-1))
    return best.min(axis=1)


def first_edge_tangents(vertices, faces, normals):
    """Plain loops: each vertex's first edge (the first face that uses it, face
    by face, then its next corner) projected onto its tangent plane; where
    that is shorter than 1e-9 of the longest such edge, or there is no edge,
    ``n x (1, 0, 0)`` (``n x (0, 1, 0)`` where ``|n_x| >= 0.9``). Unit length.
    The reference for the compiled tangents."""
    vertices = np.asarray(vertices, dtype=float)
    following = {}
    for face in np.asarray(faces):
        for k in range(3):
            following.setdefault(int(face[k]), int(face[(k + 1) % 3]))
    edges = {i: vertices[j] - vertices[i] for i, j in following.items()}
    longest = max([float(np.linalg.norm(e)) for e in edges.values()], default=0.0)
    out = np.zeros_like(vertices)
    for i in range(len(vertices)):
        n = np.asarray(normals[i], dtype=float)
        t = edges.get(i, np.zeros(3))
        t = t - float(t @ n) * n
        if np.linalg.norm(t) <= 1e-9 * max(longest, 1e-300):
            t = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
        out[i] = t / np.linalg.norm(t)
    return out


def ray_hits_brute_force(tri, points, directions, reach, margin):
    """Whether each ray meets any triangle, Moller-Trumbore over all of them
    (numpy), the barycentric test widened by ``margin``."""
    hit = np.zeros(len(points), dtype=bool)
    a = tri[:, 0]
    e1, e2 = tri[:, 1] - a, tri[:, 2] - a
    for r, (o, dvec) in enumerate(zip(points, directions)):
        h = np.cross(dvec, e2)
        det = np.einsum("ij,ij->i", e1, h)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / det
            s = o - a
            u = np.einsum("ij,ij->i", s, h) * inv
            q = np.cross(s, e1)
            v = (q @ dvec) * inv
            t = np.einsum("ij,ij->i", e2, q) * inv
            ok = ((u >= -margin) & (v >= -margin) & (u + v <= 1 + margin)
                  & (t >= -margin * reach) & (t <= reach))
        hit[r] = bool((ok | (det == 0.0)).any())
    return hit
