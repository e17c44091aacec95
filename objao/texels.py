"""Texels of a UV layout as receivers, and what maps need around them.

A texel ``(row, col)`` of an ``(H, W)`` map has its centre at pixel
coordinates ``(col + 0.5, row + 0.5)``, x to the right and y down, row 0 at
the top of the image as PNG writes it. UVs come in trimesh's convention
(``v = 1`` is the top row, :func:`uv_to_pixels`), or glTF's (``v = 0`` is
the top row, ``flip_v=False``).

:func:`texel_receivers` rasterizes the UV triangles: every texel whose centre
lies in a triangle is a receiver at that barycentric position, and so,
conservatively, is every texel whose square a triangle touches without
covering its centre (at the triangle's point nearest the centre, so that the
texels along a chart's border, which bilinear filtering reads, hold the AO of
the border itself). Where two triangles claim a texel, a centre inside wins
over a touch, the nearer touch over a farther one, and otherwise the first
triangle; texels whose centre lies inside two triangles (overlapping UVs, or
one mesh drawn twice) are counted.

:func:`pad_map` dilates a map into the empty texels around its charts (edge
padding, so that mipmaps and bilinear filtering do not blend the background
into a chart), and :func:`sample_bilinear` reads a map as a renderer does.
This stage knows nothing of AO.
"""
import math
from collections import namedtuple

import numpy as np

from ._numba import jit_serial
from .errors import InvalidMeshError, InvalidOptionError

__all__ = ["TexelReceivers", "texel_receivers", "uv_to_pixels", "pad_map", "sample_bilinear",
           "map_shape", "spatial_order", "corner_normals", "coarse_texels", "texel_stencils",
           "interpolate_texels"]

# a centre this far inside two triangles (in barycentric weight) is an overlap,
# not a shared edge
_OVERLAP_WEIGHT = 1e-6

TexelReceivers = namedtuple("TexelReceivers",
                            "shape rows cols faces weights inside points normals overlaps")
TexelReceivers.__doc__ = """Texels of a map that receive AO.

Attributes
----------
shape : (int, int)
    The map's ``(height, width)``.
rows, cols : (T,) int64
    Each receiving texel, row 0 at the top.
faces : (T,) int64
    The triangle each texel lies in (or, for a border texel, touches).
weights : (T, 3) float64
    Barycentric weights of the receiver in that triangle's corners.
inside : (T,) bool
    The texel's centre lies in the triangle (False: a conservative border texel
    at the triangle's point nearest its centre).
points, normals : (T, 3) float64
    Receiver positions and unit normals (interpolated vertex normals).
overlaps : int
    Texels whose centre lies inside more than one triangle.
"""


def map_shape(size):
    """``(height, width)`` of a map from an int (square) or a pair."""
    if isinstance(size, (int, np.integer)) and not isinstance(size, bool):
        shape = (int(size), int(size))
    else:
        try:
            shape = tuple(int(s) for s in size)
        except (TypeError, ValueError):
            raise InvalidOptionError(f"size must be an int or (height, width), got {size!r}") \
                from None
        if len(shape) != 2 or any(isinstance(s, bool) for s in size):
            raise InvalidOptionError(f"size must be an int or (height, width), got {size!r}")
    if min(shape) < 1 or max(shape) > 32768:
        raise InvalidOptionError(f"a map's sides must be 1 to 32768 texels, got {shape}")
    return shape


def uv_to_pixels(uv, shape, flip_v=True):
    """Pixel coordinates ``(x, y)`` of UVs in a map of ``shape`` (height, width).

    ``flip_v=True``: trimesh's (and OBJ's) convention, ``v = 1`` at the top
    row; False: glTF's, ``v = 0`` at the top.
    """
    uv = np.asarray(uv, dtype=np.float64)
    height, width = shape
    y = (1.0 - uv[:, 1]) if flip_v else uv[:, 1]
    return np.column_stack([uv[:, 0] * width, y * height])


@jit_serial
def _cover(px, faces, height, width, edges, face_of, weights, score, strict):
    """Claim texels for triangles (see the module's notes); returns the
    number of texels whose centre two triangles both hold inside."""
    overlaps = 0
    for f in range(faces.shape[0]):
        i0, i1, i2 = faces[f, 0], faces[f, 1], faces[f, 2]
        x0, y0, x1, y1, x2, y2 = px[i0, 0], px[i0, 1], px[i1, 0], px[i1, 1], px[i2, 0], px[i2, 1]
        area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        if not abs(area) > 1e-12:  # no texel can show a triangle without UV area (or NaN)
            continue
        inv = 1.0 / area
        absarea = abs(area)
        # half the L1 length of each edge (opposite corner k): the reach of a
        # texel square across that edge's line
        h0 = 0.5 * (abs(x2 - x1) + abs(y2 - y1))
        h1 = 0.5 * (abs(x0 - x2) + abs(y0 - y2))
        h2 = 0.5 * (abs(x1 - x0) + abs(y1 - y0))
        lo_x, hi_x = min(x0, x1, x2), max(x0, x1, x2)
        lo_y, hi_y = min(y0, y1, y2), max(y0, y1, y2)
        # texels whose square [j, j + 1] meets [lo, hi]
        j_lo = max(int(math.ceil(lo_x - 1.0)), 0)
        j_hi = min(int(math.floor(hi_x)), width - 1)
        i_lo = max(int(math.ceil(lo_y - 1.0)), 0)
        i_hi = min(int(math.floor(hi_y)), height - 1)
        for i in range(i_lo, i_hi + 1):
            cy = i + 0.5
            for j in range(j_lo, j_hi + 1):
                cx = j + 0.5
                w0 = ((x1 - cx) * (y2 - cy) - (x2 - cx) * (y1 - cy)) * inv
                w1 = ((x2 - cx) * (y0 - cy) - (x0 - cx) * (y2 - cy)) * inv
                w2 = 1.0 - w0 - w1
                t = i * width + j
                if w0 >= 0.0 and w1 >= 0.0 and w2 >= 0.0:
                    deep = min(w0, w1, w2) > _OVERLAP_WEIGHT
                    if score[t] > 0.0:
                        score[t] = 0.0
                        face_of[t] = f
                        weights[t, 0], weights[t, 1], weights[t, 2] = w0, w1, w2
                        strict[t] = deep
                    elif deep and strict[t]:
                        overlaps += 1
                    continue
                if not edges:
                    continue
                # the square and the triangle are apart when the square lies
                # wholly outside one edge's line (the separating axes beside the
                # bounding box's, which the loop bounds settle)
                if (w0 * absarea + h0 < 0.0 or w1 * absarea + h1 < 0.0
                        or w2 * absarea + h2 < 0.0):
                    continue
                # the triangle's point nearest the centre lies on an edge
                best, bk, bt = np.inf, 0, 0.0
                for k in range(3):
                    ax, ay = px[faces[f, k], 0], px[faces[f, k], 1]
                    bx, by = px[faces[f, (k + 1) % 3], 0], px[faces[f, (k + 1) % 3], 1]
                    ex, ey = bx - ax, by - ay
                    length2 = ex * ex + ey * ey
                    s = ((cx - ax) * ex + (cy - ay) * ey) / length2 if length2 > 0.0 else 0.0
                    s = min(max(s, 0.0), 1.0)
                    dx, dy = cx - (ax + s * ex), cy - (ay + s * ey)
                    d2 = dx * dx + dy * dy
                    if d2 < best:
                        best, bk, bt = d2, k, s
                distance = math.sqrt(best)
                if distance < score[t]:
                    score[t] = distance
                    face_of[t] = f
                    weights[t, 0], weights[t, 1], weights[t, 2] = 0.0, 0.0, 0.0
                    weights[t, bk] = 1.0 - bt
                    weights[t, (bk + 1) % 3] = bt
                    strict[t] = False
    return overlaps


def texel_receivers(vertices, faces, uv, normals, shape, *, flip_v=True, edges=True,
                    face_mask=None):
    """The texels of a map that receive AO, with their points and normals.

    Parameters
    ----------
    vertices : (V, 3) float
    faces : (F, 3) int
    uv : (V, 2) float
        Texture coordinates per vertex.
    normals : (V, 3) or (F, 3, 3) float
        Unit normals per vertex, or per triangle corner
        (:func:`corner_normals`), interpolated to the texels.
    shape : (int, int)
        The map's (height, width).
    flip_v : bool
        True: ``v = 1`` at the top row (trimesh, OBJ); False: glTF's ``v = 0``.
    edges : bool
        Also the texels a triangle touches without covering their centre.
    face_mask : (F,) bool, optional
        Only these triangles have texels (the others may still occlude).

    Returns
    -------
    TexelReceivers
        In row-major texel order.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    normals = np.asarray(normals, dtype=np.float64)
    uv = np.asarray(uv, dtype=np.float64)
    if normals.shape not in ((len(vertices), 3), (len(faces), 3, 3)):
        raise InvalidMeshError(f"normals must be (V, 3) per vertex or (F, 3, 3) per corner, got "
                               f"{normals.shape}")
    if uv.ndim != 2 or uv.shape != (len(vertices), 2):
        raise InvalidMeshError(f"uv must be (V, 2) with V = {len(vertices)} vertices, "
                               f"got {uv.shape}")
    if not np.isfinite(uv).all():
        raise InvalidMeshError("uv holds NaN or inf values")
    height, width = shape
    px = np.ascontiguousarray(uv_to_pixels(uv, shape, flip_v))
    drawn = faces if face_mask is None else faces[np.asarray(face_mask, dtype=bool)]
    index = np.arange(len(faces)) if face_mask is None else \
        np.flatnonzero(np.asarray(face_mask, dtype=bool))
    n = height * width
    face_of = np.full(n, -1, dtype=np.int64)
    weights = np.zeros((n, 3))
    score = np.full(n, np.inf)
    strict = np.zeros(n, dtype=np.bool_)
    overlaps = _cover(px, np.ascontiguousarray(drawn), int(height), int(width), bool(edges),
                      face_of, weights, score, strict)
    texels = np.flatnonzero(face_of >= 0)
    local = face_of[texels]
    face = index[local]
    w = weights[texels]
    corners = faces[face]
    points = np.einsum("tk,tkd->td", w, vertices[corners])
    at_corners = normals[face] if normals.ndim == 3 else normals[corners]
    normal = _unit_normals(np.einsum("tk,tkd->td", w, at_corners), vertices, corners,
                           at_corners)
    rows, cols = np.divmod(texels, width)
    return TexelReceivers((height, width), rows, cols, face, w, score[texels] == 0.0, points,
                          normal, int(overlaps))


def _unit_normals(normal, vertices, corners, at_corners):
    """Interpolated normals made unit; where they cancel (a fold), the
    triangle's own normal, then a corner's, so that every texel has a
    hemisphere."""
    length = np.linalg.norm(normal, axis=1)
    weak = ~(length > 1e-9)
    if weak.any():
        tri = vertices[corners[weak]]
        cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        c_len = np.linalg.norm(cross, axis=1)
        fallback = np.where(c_len[:, None] > 0, cross / np.where(c_len > 0, c_len, 1)[:, None],
                            at_corners[weak, 0])
        normal[weak] = fallback
        length[weak] = np.linalg.norm(fallback, axis=1)
    bad = ~(length > 1e-12)
    normal[bad] = (0.0, 0.0, 1.0)
    length[bad] = 1.0
    return normal / length[:, None]


def coarse_texels(receivers):
    """The texels an adaptive bake solves first: those in even rows and even
    columns, and every border texel (a centre outside its triangle: the
    chart's edge, where a neighbour may lie in another chart)."""
    return ((receivers.rows % 2 == 0) & (receivers.cols % 2 == 0)) | ~receivers.inside


# a stencil texel this many texel footprints (3D length per pixel of the
# texel's triangle) from where it should be lies across a seam, in another chart
_STENCIL_REACH = 2.5
# and one whose normal turns from the texel's by more than this (cosine) lies
# across a crease
_STENCIL_COS = 0.9


def texel_stencils(receivers, vertices, faces, uv_pixels):
    """For each texel, the solved texels that bilinear interpolation on the
    coarse grid (:func:`coarse_texels`) reads: the two in its column or row
    beside it, or the four diagonal ones.

    Returns
    -------
    (T, 4) int64
        Indices into the receivers; ``-1`` where the texel has no stencil
        (it is coarse itself, a neighbour is not a coarse texel, lies across a
        seam or a crease): such a texel must be solved.
    """
    rows, cols = receivers.rows, receivers.cols
    height, width = receivers.shape
    index = np.full((height, width), -1, dtype=np.int64)
    coarse = coarse_texels(receivers)
    index[rows[coarse], cols[coarse]] = np.flatnonzero(coarse)
    # the texel's footprint: 3D length per pixel of its triangle
    tri = vertices[faces]
    area3 = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    puv = uv_pixels[faces]
    area2 = 0.5 * np.abs((puv[:, 1, 0] - puv[:, 0, 0]) * (puv[:, 2, 1] - puv[:, 0, 1])
                         - (puv[:, 2, 0] - puv[:, 0, 0]) * (puv[:, 1, 1] - puv[:, 0, 1]))
    footprint = np.sqrt(area3 / np.maximum(area2, 1e-300))[receivers.faces]
    odd_r, odd_c = rows % 2 == 1, cols % 2 == 1
    offsets = np.zeros((len(rows), 4, 2), dtype=np.int64)
    offsets[odd_r & ~odd_c] = [(-1, 0), (1, 0), (-1, 0), (1, 0)]
    offsets[~odd_r & odd_c] = [(0, -1), (0, 1), (0, -1), (0, 1)]
    offsets[odd_r & odd_c] = [(-1, -1), (-1, 1), (1, -1), (1, 1)]
    r = rows[:, None] + offsets[:, :, 0]
    c = cols[:, None] + offsets[:, :, 1]
    inside = (r >= 0) & (r < height) & (c >= 0) & (c < width)
    out = np.where(inside, index[np.clip(r, 0, height - 1), np.clip(c, 0, width - 1)], -1)
    ok = (out >= 0).all(axis=1) & ~coarse
    # within reach in 3D and facing the same way, so that the stencil lies in
    # the texel's own chart and on its side of any crease
    near = out.clip(0)
    dist = np.linalg.norm(receivers.points[near] - receivers.points[:, None], axis=2)
    pixels = np.sqrt((offsets ** 2).sum(axis=2))
    ok &= (dist <= _STENCIL_REACH * footprint[:, None] * pixels).all(axis=1)
    ok &= (np.einsum("tkd,td->tk", receivers.normals[near], receivers.normals)
           >= _STENCIL_COS).all(axis=1)
    out[~ok] = -1
    return out


def interpolate_texels(values, stencils, tolerance):
    """Texel values from their stencils where the stencil's values agree.

    Parameters
    ----------
    values : (T,) float
        Solved values (read at the stencils only).
    stencils : (T, 4) int64
        From :func:`texel_stencils`.
    tolerance : float
        Largest spread (max - min) of a stencil's values that is interpolated.

    Returns
    -------
    filled : (T,) float64
        The stencil means (NaN where not interpolated).
    done : (T,) bool
        Texels interpolated.
    """
    has = (stencils >= 0).all(axis=1)
    got = values[stencils.clip(0)]
    spread = got.max(axis=1) - got.min(axis=1)
    done = has & (spread <= tolerance)
    filled = np.where(done, got.mean(axis=1), np.nan)
    return filled, done


def pad_map(image, padding, covered=None):
    """Dilate a map into the empty texels around its charts.

    Each of ``padding`` passes gives every empty texel beside a filled one
    (its 8 neighbours) the mean of those filled neighbours, so texels up to
    ``padding`` texels (in the max norm) from a chart are filled and no
    farther.

    Parameters
    ----------
    image : (H, W) float
        NaN where empty (unless ``covered`` says).
    padding : int
        Passes; 0 returns a copy.
    covered : (H, W) bool, optional
        The filled texels (default: the finite ones).

    Returns
    -------
    (H, W) float32
        NaN where still empty.
    """
    if isinstance(padding, bool) or not isinstance(padding, (int, np.integer)) or padding < 0:
        raise InvalidOptionError(f"padding must be a whole number of texels >= 0, got "
                                 f"{padding!r}")
    out = np.array(image, dtype=np.float64)
    filled = np.isfinite(out) if covered is None else np.asarray(covered, dtype=bool).copy()
    out[~filled] = np.nan
    height, width = out.shape
    for _ in range(int(padding)):
        if filled.all():
            break
        total = np.zeros((height + 2, width + 2))
        count = np.zeros((height + 2, width + 2))
        value = np.where(filled, out, 0.0)
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                if dx == 0 and dy == 0:
                    continue
                total[1 + dy:height + 1 + dy, 1 + dx:width + 1 + dx] += value
                count[1 + dy:height + 1 + dy, 1 + dx:width + 1 + dx] += filled
        total, count = total[1:-1, 1:-1], count[1:-1, 1:-1]
        grow = ~filled & (count > 0)
        if not grow.any():
            break
        out[grow] = total[grow] / count[grow]
        filled |= grow
    return out.astype(np.float32)


def sample_bilinear(image, uv, flip_v=True):
    """A map read at UVs as a renderer's bilinear filter reads it (texel
    centres at half-integer pixel coordinates, edges clamped).

    Returns
    -------
    (N,) float64
        NaN where a texel it blends is NaN.
    """
    image = np.asarray(image, dtype=np.float64)
    px = uv_to_pixels(uv, image.shape, flip_v)
    height, width = image.shape
    x = np.clip(px[:, 0] - 0.5, 0.0, width - 1.0)
    y = np.clip(px[:, 1] - 0.5, 0.0, height - 1.0)
    j0 = np.minimum(np.floor(x).astype(np.int64), width - 1)
    i0 = np.minimum(np.floor(y).astype(np.int64), height - 1)
    j1, i1 = np.minimum(j0 + 1, width - 1), np.minimum(i0 + 1, height - 1)
    fx, fy = x - j0, y - i0
    top = image[i0, j0] * (1 - fx) + image[i0, j1] * fx
    bottom = image[i1, j0] * (1 - fx) + image[i1, j1] * fx
    return top * (1 - fy) + bottom * fy


def spatial_order(points, bits=10):
    """An order of points along a Morton (Z) curve of their bounding box, so
    that consecutive receivers are neighbours in space: a map's texels leave
    the rasterizer in rows that jump from chart to chart, and a solver taking
    them in chunks walks and traces coherent sets instead."""
    points = np.asarray(points, dtype=np.float64)
    if len(points) == 0:
        return np.zeros(0, dtype=np.int64)
    lo, hi = points.min(axis=0), points.max(axis=0)
    span = np.where(hi > lo, hi - lo, 1.0)
    q = np.minimum(((points - lo) / span * (1 << bits)).astype(np.uint64), (1 << bits) - 1)
    code = np.zeros(len(points), dtype=np.uint64)
    for b in range(bits):
        for axis in range(3):
            code |= ((q[:, axis] >> np.uint64(b)) & np.uint64(1)) << np.uint64(3 * b + axis)
    return np.argsort(code, kind="stable")


@jit_serial
def _crease_sums(face_normal, corner_angle, group_start, group_corner, cos_crease, out):
    """For each corner, the angle-weighted sum of the normals of the faces
    around its point (one group of corners) that turn from its own face by
    less than the crease angle."""
    for g in range(group_start.shape[0] - 1):
        s, e = group_start[g], group_start[g + 1]
        for a in range(s, e):
            ca = group_corner[a]
            fa = ca // 3
            for b in range(s, e):
                cb = group_corner[b]
                fb = cb // 3
                dot = (face_normal[fa, 0] * face_normal[fb, 0]
                       + face_normal[fa, 1] * face_normal[fb, 1]
                       + face_normal[fa, 2] * face_normal[fb, 2])
                if fa == fb or dot >= cos_crease:
                    w = corner_angle[cb]
                    out[ca, 0] += w * face_normal[fb, 0]
                    out[ca, 1] += w * face_normal[fb, 1]
                    out[ca, 2] += w * face_normal[fb, 2]


def corner_normals(vertices, faces, crease_angle=60.0):
    """Unit normals per triangle corner, ``(F, 3, 3)``: angle-weighted over the
    faces around the corner's point (vertices welded by position, so that the
    two sides of a UV seam get one normal) whose normals turn from the
    corner's own face by less than ``crease_angle`` degrees (so that the
    faces of a box stay flat, where normals shared across its edges would tilt
    a whole face's texels towards its neighbours). ``crease_angle=180``:
    smooth everywhere, the angle-weighted vertex normals of the welded mesh."""
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    angle = float(crease_angle)
    if not 0.0 <= angle <= 180.0:
        raise InvalidOptionError(f"crease_angle must be 0 to 180 degrees, got {crease_angle!r}")
    _, welded = np.unique(vertices, axis=0, return_inverse=True)
    point = welded.reshape(-1)[faces].reshape(-1)
    tri = vertices[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(cross, axis=1)
    face_normal = np.where(length[:, None] > 0, cross / np.where(length > 0, length, 1)[:, None],
                           0.0)
    corner_angle = np.empty((len(faces), 3))
    for k in range(3):
        u = tri[:, (k + 1) % 3] - tri[:, k]
        w = tri[:, (k + 2) % 3] - tri[:, k]
        corner_angle[:, k] = np.arctan2(np.linalg.norm(np.cross(u, w), axis=1),
                                        (u * w).sum(axis=1))
    order = np.argsort(point, kind="stable")
    starts = np.flatnonzero(np.r_[True, point[order][1:] != point[order][:-1], True])
    out = np.zeros((3 * len(faces), 3))
    cos_crease = -2.0 if angle >= 180.0 else float(np.cos(np.radians(angle)))
    _crease_sums(face_normal, corner_angle.reshape(-1), starts.astype(np.int64),
                 order.astype(np.int64), cos_crease, out)
    out = out.reshape(-1, 3, 3)
    size = np.linalg.norm(out, axis=2)
    weak = ~(size > 1e-12)
    out[weak] = np.broadcast_to(face_normal[:, None, :], out.shape)[weak]
    size[weak] = np.linalg.norm(out[weak], axis=1)
    bad = ~(size > 1e-12)
    out[bad] = (0.0, 0.0, 1.0)
    size[bad] = 1.0
    return out / size[..., None]
