"""Validation of user input and the per-element data that every method needs.

Nothing here imports the rest of objao: these are numpy functions that take
``(V, 3)`` vertices and ``(F, 3)`` faces and return arrays, plus one compiled
loop (the angle-weighted normal sum, which every animation frame needs).
Vertex order is never changed.
"""
import math

import numpy as np

from ._numba import jit_parallel, jit_serial, prange
from .errors import InvalidMeshError

__all__ = [
    "as_vertices_faces",
    "validate_vertices",
    "validate_faces",
    "validate_normals",
    "face_normals_areas",
    "used_vertices",
    "vertex_normals",
    "bounding_diagonal",
    "vertex_tangents",
    "mesh_parts",
]


def _describe(x):
    return f"array of shape {np.shape(x)} and dtype {getattr(x, 'dtype', type(x).__name__)}"


def validate_vertices(vertices, name="vertices"):
    """Return ``vertices`` as a C-contiguous float64 ``(V, 3)`` array.

    Raises
    ------
    InvalidMeshError
        If the array is not ``(V, 3)`` numeric, is empty, or holds NaN or inf.
    """
    try:
        arr = np.asarray(vertices)
    except Exception as exc:  # ragged lists and the like
        raise InvalidMeshError(f"{name} could not be read as an array: {exc}") from None
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.floating)
                                   or np.issubdtype(arr.dtype, np.integer)):
        raise InvalidMeshError(f"{name} must be a numeric (V, 3) array, got {_describe(arr)}")
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InvalidMeshError(f"{name} must have shape (V, 3), got shape {arr.shape}")
    if arr.shape[0] == 0:
        raise InvalidMeshError(f"{name} is empty: the mesh has no vertices")
    arr = np.ascontiguousarray(arr, dtype=np.float64)
    bad = ~np.isfinite(arr).all(axis=1)
    if bad.any():
        idx = np.flatnonzero(bad)
        raise InvalidMeshError(
            f"{name} contain NaN or inf coordinates at {idx.size} vertices "
            f"(first at index {idx[0]}: {arr[idx[0]].tolist()})")
    return arr


def validate_faces(faces, vertex_count, name="faces"):
    """Return ``faces`` as a C-contiguous int64 ``(F, 3)`` array of valid indices.

    Raises
    ------
    InvalidMeshError
        If the array is not ``(F, 3)`` of integers, is empty, or refers to a
        vertex that does not exist.
    """
    if faces is None:
        raise InvalidMeshError(f"{name} are missing: pass faces with a (V, 3) vertex array")
    try:
        arr = np.asarray(faces)
    except Exception as exc:
        raise InvalidMeshError(f"{name} could not be read as an array: {exc}") from None
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InvalidMeshError(
            f"{name} must have shape (F, 3) (triangles only), got shape {arr.shape}")
    if arr.shape[0] == 0:
        raise InvalidMeshError(f"{name} is empty: the mesh has no triangles")
    if np.issubdtype(arr.dtype, np.floating):
        if not np.isfinite(arr).all() or (arr != np.round(arr)).any():
            raise InvalidMeshError(f"{name} must hold integer vertex indices, got non-integer values")
    elif not np.issubdtype(arr.dtype, np.integer):
        raise InvalidMeshError(f"{name} must hold integer vertex indices, got {_describe(arr)}")
    arr = np.ascontiguousarray(arr, dtype=np.int64)
    lo, hi = int(arr.min()), int(arr.max())
    if lo < 0:
        raise InvalidMeshError(f"{name} hold a negative vertex index ({lo})")
    if hi >= vertex_count:
        raise InvalidMeshError(
            f"{name} refer to vertex {hi}, out of range for {vertex_count} vertices")
    return arr


def as_vertices_faces(mesh, faces=None):
    """Split a trimesh-like object or a vertex array into checked arrays.

    Parameters
    ----------
    mesh : trimesh.Trimesh or (V, 3) array_like
        Anything with ``.vertices`` and ``.faces`` attributes, or vertex
        positions (then ``faces`` is required).
    faces : (F, 3) array_like of int, optional
        Triangles, when ``mesh`` is a vertex array.

    Returns
    -------
    vertices : (V, 3) float64
    faces : (F, 3) int64
    """
    if hasattr(mesh, "vertices") and hasattr(mesh, "faces"):
        if faces is not None:
            raise InvalidMeshError("faces given twice: pass either a mesh object or (vertices, faces)")
        vertices, faces = mesh.vertices, mesh.faces
    else:
        vertices = mesh
    v = validate_vertices(vertices)
    f = validate_faces(faces, len(v))
    return v, f


def validate_normals(normals, vertex_count):
    """Return caller-given normals as unit float64 ``(V, 3)``.

    Raises
    ------
    InvalidMeshError
        On a wrong shape, NaN or inf, or a zero-length normal.
    """
    n = validate_vertices(normals, name="normals")
    if len(n) != vertex_count:
        raise InvalidMeshError(
            f"normals must have one row per vertex: got {len(n)} rows for {vertex_count} vertices")
    length = np.linalg.norm(n, axis=1)
    if (length <= 1e-30).any():
        raise InvalidMeshError(
            f"normals has zero-length vectors (first at vertex {int(np.argmax(length <= 1e-30))})")
    return n / length[:, None]


def used_vertices(faces, vertex_count):
    """The vertices that the faces use, sorted (``np.unique(faces)`` by a mark
    per vertex: the values are indices below ``vertex_count``, so no sort is
    needed)."""
    used = np.zeros(vertex_count, dtype=bool)
    used[np.asarray(faces).ravel()] = True
    return np.flatnonzero(used)


def face_normals_areas(vertices, faces):
    """Unit face normals (zero for degenerate faces) and face areas.

    Returns
    -------
    normals : (F, 3) float64
    areas : (F,) float64
    """
    tri = vertices[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    double_area = np.linalg.norm(cross, axis=1)
    normals = np.zeros_like(cross)
    ok = double_area > 0
    normals[ok] = cross[ok] / double_area[ok, None]
    return normals, 0.5 * double_area


def _angle_weighted_sum(vertices, faces, out):
    """Add each face's unit normal times its corner angle to its three vertices
    (faces in order, corners in order); degenerate faces add nothing. The
    corners' terms are made in parallel (three arctangents a face: most of
    the time), then added in that order on one thread, so that the sums do
    not depend on the threads."""
    terms = np.empty((len(faces), 3, 3))
    _corner_terms(vertices, faces, terms)
    _add_corner_terms(faces, terms, out)


@jit_parallel
def _corner_terms(vertices, faces, terms):
    for f in prange(faces.shape[0]):
        i0, i1, i2 = faces[f, 0], faces[f, 1], faces[f, 2]
        ax, ay, az = vertices[i0, 0], vertices[i0, 1], vertices[i0, 2]
        ux, uy, uz = vertices[i1, 0] - ax, vertices[i1, 1] - ay, vertices[i1, 2] - az
        wx, wy, wz = vertices[i2, 0] - ax, vertices[i2, 1] - ay, vertices[i2, 2] - az
        cx, cy, cz = uy * wz - uz * wy, uz * wx - ux * wz, ux * wy - uy * wx
        double_area = math.sqrt(cx * cx + cy * cy + cz * cz)
        if double_area <= 0.0:
            for k in range(3):
                terms[f, k, 0] = terms[f, k, 1] = terms[f, k, 2] = math.nan
            continue
        nx, ny, nz = cx / double_area, cy / double_area, cz / double_area
        for k in range(3):
            p = faces[f, k]
            q = faces[f, (k + 1) % 3]
            r = faces[f, (k + 2) % 3]
            px, py, pz = vertices[q, 0] - vertices[p, 0], vertices[q, 1] - vertices[p, 1], \
                vertices[q, 2] - vertices[p, 2]
            qx, qy, qz = vertices[r, 0] - vertices[p, 0], vertices[r, 1] - vertices[p, 1], \
                vertices[r, 2] - vertices[p, 2]
            sx, sy, sz = py * qz - pz * qy, pz * qx - px * qz, px * qy - py * qx
            # atan2 of |u x w| and u.w is accurate for needle triangles, unlike arccos
            angle = math.atan2(math.sqrt(sx * sx + sy * sy + sz * sz),
                               px * qx + py * qy + pz * qz)
            terms[f, k, 0] = nx * angle
            terms[f, k, 1] = ny * angle
            terms[f, k, 2] = nz * angle


@jit_serial
def _add_corner_terms(faces, terms, out):
    for f in range(faces.shape[0]):
        if math.isnan(terms[f, 0, 0]):
            continue  # degenerate: adds nothing
        for k in range(3):
            p = faces[f, k]
            out[p, 0] += terms[f, k, 0]
            out[p, 1] += terms[f, k, 1]
            out[p, 2] += terms[f, k, 2]


def vertex_normals(vertices, faces, weighting="angle"):
    """Unit vertex normals, in vertex order.

    Parameters
    ----------
    vertices : (V, 3) float
    faces : (F, 3) int
    weighting : {"angle", "area"}
        ``"angle"`` weights each face normal by its corner angle at the vertex
        (Thuermer and Wuethrich), as trimesh's ``vertex_normals`` does and as the
        shared reference AO was made; ``"area"`` weights by face area.

    Returns
    -------
    (V, 3) float64
        Unit normals. A vertex that no face uses, or whose face normals cancel,
        gets the area-weighted normal if that exists and +z otherwise, so that
        every receiver has a defined hemisphere.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    summed = np.zeros_like(vertices)
    if weighting == "angle":
        # compiled: this runs for every frame of an animation (numpy: 7 ms on 12k faces)
        _angle_weighted_sum(vertices, faces, summed)
    elif weighting == "area":
        fn, area = face_normals_areas(vertices, faces)
        idx = faces.ravel()
        contrib = np.repeat(fn * area[:, None], 3, axis=0)  # one row per corner
        for axis in range(3):
            # bincount sums repeated indices, many times faster than np.add.at
            summed[:, axis] = np.bincount(idx, weights=contrib[:, axis], minlength=len(vertices))
    else:
        raise InvalidMeshError(f"unknown normal weighting {weighting!r}: use 'angle' or 'area'")
    length = _row_lengths(summed)
    weak = length <= 1e-12 * max(1.0, float(length.max(initial=0.0)))
    if weak.any() and weighting == "angle":
        fallback = vertex_normals(vertices, faces, weighting="area")
        summed[weak] = fallback[weak]
        length[weak] = 1.0
    out = np.empty_like(summed)
    _unit_rows(summed, length, out)
    return out


@jit_serial
def _row_lengths(rows):
    """``np.linalg.norm(rows, axis=1)`` of (N, 3) rows, in its order of additions."""
    out = np.empty(rows.shape[0])
    for i in range(rows.shape[0]):
        out[i] = math.sqrt((rows[i, 0] * rows[i, 0] + rows[i, 1] * rows[i, 1])
                           + rows[i, 2] * rows[i, 2])
    return out


@jit_serial
def _unit_rows(summed, length, out):
    """Each row over its length; +z where the length is 0 or the quotient is
    not a finite unit vector (to 1e-6)."""
    for i in range(summed.shape[0]):
        if length[i] <= 0.0:
            out[i, 0], out[i, 1], out[i, 2] = 0.0, 0.0, 1.0
            continue
        x = summed[i, 0] / length[i]
        y = summed[i, 1] / length[i]
        z = summed[i, 2] / length[i]
        unit = math.sqrt((x * x + y * y) + z * z)
        bad = not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)) or not (
            abs(unit - 1.0) <= 1e-6)
        if bad:
            x, y, z = 0.0, 0.0, 1.0
        out[i, 0], out[i, 1], out[i, 2] = x, y, z


def bounding_diagonal(vertices):
    """Length of the axis-aligned bounding box diagonal (1.0 for a single point)."""
    lo, hi = box_corners(vertices)
    extent = hi - lo
    diag = float(np.linalg.norm(extent))
    return diag if diag > 0 else 1.0


def box_corners(points):
    """The lowest and highest coordinates of ``(N, 3)`` points (N > 0), as
    ``points.min(axis=0)`` and ``points.max(axis=0)`` give them, in one
    compiled pass (numpy's two reductions along the short axis: 0.5 ms of an
    elephant frame). Finite points only (a NaN is not carried through)."""
    points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    if len(points) == 0:
        raise ValueError("box_corners needs at least one point")
    lo = np.empty(3)
    hi = np.empty(3)
    _box_kernel(points, lo, hi)
    return lo, hi


@jit_serial
def _box_kernel(points, lo, hi):
    for k in range(3):
        lo[k] = points[0, k]
        hi[k] = points[0, k]
    for i in range(1, points.shape[0]):
        for k in range(3):
            lo[k] = min(lo[k], points[i, k])
            hi[k] = max(hi[k], points[i, k])


@jit_serial
def _farthest_coordinate(points, centre):
    """``np.abs(points - centre).max()``."""
    far = 0.0
    for i in range(points.shape[0]):
        for k in range(3):
            far = max(far, abs(points[i, k] - centre[k]))
    return far


def vertex_tangents(vertices, faces, normals):
    """A unit tangent per vertex that moves with the surface.

    The first edge leaving the vertex in the first face that uses it,
    projected onto the vertex's tangent plane. A rigid motion of the mesh
    moves these tangents with it, so anything laid out in the tangent frame
    (objao's hemisphere cells) is invariant under rigid motion. Vertices with
    no usable edge get an arbitrary tangent.

    Returns
    -------
    (V, 3) float64, orthogonal to ``normals``.
    """
    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    normals = np.ascontiguousarray(normals, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    out = np.empty_like(vertices)
    # compiled: every frame of an animation makes them (numpy: 1.3 ms of an
    # elephant frame)
    _tangent_kernel(vertices, faces, normals, out)
    return out


@jit_serial
def _tangent_kernel(vertices, faces, normals, out):
    n_v = vertices.shape[0]
    following = np.full(n_v, -1, dtype=np.int64)
    # the first corner (face-major order) where each vertex appears
    for f in range(faces.shape[0]):
        for k in range(3):
            v = faces[f, k]
            if following[v] < 0:
                following[v] = faces[f, (k + 1) % 3]
    length = np.zeros(n_v)
    scale = 0.0
    for i in range(n_v):
        j = following[i]
        if j < 0:
            out[i, 0] = out[i, 1] = out[i, 2] = 0.0
            continue
        tx = vertices[j, 0] - vertices[i, 0]
        ty = vertices[j, 1] - vertices[i, 1]
        tz = vertices[j, 2] - vertices[i, 2]
        scale = max(scale, math.sqrt(tx * tx + ty * ty + tz * tz))
        # the order numpy's einsum added them in before, so that the tangents stayed the same
        dot = (tx * normals[i, 0] + tz * normals[i, 2]) + ty * normals[i, 1]
        tx -= dot * normals[i, 0]
        ty -= dot * normals[i, 1]
        tz -= dot * normals[i, 2]
        out[i, 0], out[i, 1], out[i, 2] = tx, ty, tz
        length[i] = math.sqrt(tx * tx + ty * ty + tz * tz)
    weak = 1e-9 * max(scale, 1e-300)
    for i in range(n_v):
        if length[i] <= weak:
            # any vector not parallel to the normal, made orthogonal
            nx, ny, nz = normals[i, 0], normals[i, 1], normals[i, 2]
            if abs(nx) < 0.9:   # n x (1, 0, 0)
                tx, ty, tz = 0.0, nz, -ny
            else:               # n x (0, 1, 0)
                tx, ty, tz = -nz, 0.0, nx
            out[i, 0], out[i, 1], out[i, 2] = tx, ty, tz
            length[i] = math.sqrt(tx * tx + ty * ty + tz * tz)
        out[i, 0] /= length[i]
        out[i, 1] /= length[i]
        out[i, 2] /= length[i]


def _weld_labels(vertices):
    """One label per distinct position (lexicographic order; 2.5x faster than
    ``np.unique(axis=0)``, and -0.0 equals 0.0)."""
    order = np.lexsort((vertices[:, 2], vertices[:, 1], vertices[:, 0]))
    ranked = vertices[order]
    new = np.ones(len(vertices), dtype=bool)
    new[1:] = (ranked[1:] != ranked[:-1]).any(axis=1)
    label = np.empty(len(vertices), dtype=np.int64)
    label[order] = np.cumsum(new) - 1
    return label


@jit_serial
def _vertex_components(faces, n):
    """Each vertex's component of the graph of the faces' edges, named by one
    of its vertices (union-find with path halving; scipy's connected
    components of the 3F edges, through a sparse matrix, took 26-41 ms on
    igea's 268k faces)."""
    parent = np.arange(n)
    for f in range(len(faces)):
        for c in range(2):
            a, b = faces[f, c], faces[f, c + 1]
            while parent[a] != a:
                parent[a] = parent[parent[a]]
                a = parent[a]
            while parent[b] != b:
                parent[b] = parent[parent[b]]
                b = parent[b]
            if a != b:
                if a < b:
                    parent[b] = a
                else:
                    parent[a] = b
    for v in range(n):
        r = v
        while parent[r] != r:
            r = parent[r]
        parent[v] = r
    return parent


def mesh_parts(vertices, faces, tolerance=0.01, face_vector_area=None):
    """The mesh's parts and which of them are closed.

    Parts are the connected components after welding coincident vertices
    (for this analysis only; the caller's vertices are untouched). A part is
    closed when its surface closes up, ``|sum A_i n_i| <= tolerance * sum A_i``:
    exactly 0 for any closed surface, T-junctions and seams included, and
    large for open ones (1 for a plane, 0.5 for a hemisphere). A nearly closed
    part (a small hole) counts as closed, and its winding number inside is
    then nearly 1.

    ``face_vector_area`` may give the faces' vector areas ``A_i n_i`` (in any
    frame that differs from the vertices' by a rotation, translation and
    uniform scale), when the caller has them.

    Returns
    -------
    face_part : (F,) int64
        Each face's part, numbered in the order of their first faces.
    part_closed : (P,) bool
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    if len(faces) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=bool)
    f = faces
    label = _vertex_components(f, len(vertices))
    if (label[faces[:, 0]] != label[faces[0, 0]]).any():
        # welding can only join components: needed only where there are several
        weld = _weld_labels(vertices)
        f = weld[faces]
        label = _vertex_components(f, int(weld.max()) + 1)
    # renumber the parts in the order of their first faces (independent of how
    # scipy names components)
    component = label[f[:, 0]]
    # components without faces (unreferenced vertices) are no parts
    used = np.zeros(int(label.max()) + 1, dtype=bool)
    used[component] = True
    component = (np.cumsum(used) - 1)[component]
    count = int(used.sum())
    first = np.full(count, len(faces), dtype=np.int64)
    np.minimum.at(first, component, np.arange(len(faces)))
    rank = np.empty(count, dtype=np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(count)
    face_part = rank[component]
    if face_vector_area is None:
        tri = vertices[faces]
        cross = 0.5 * np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    else:
        cross = np.asarray(face_vector_area, dtype=np.float64)
    return face_part.astype(np.int64), parts_closed(face_part, cross, count, tolerance)


def parts_closed(face_part, face_vector_area, count, tolerance=0.01):
    """Which of ``count`` parts close up (see :func:`mesh_parts`), from their
    faces' parts and vector areas."""
    cross = np.asarray(face_vector_area, dtype=np.float64)
    area = np.linalg.norm(cross, axis=1)
    total = np.bincount(face_part, weights=area, minlength=count)
    vec = np.column_stack([np.bincount(face_part, weights=cross[:, k], minlength=count)
                           for k in range(3)])
    closed = np.linalg.norm(vec, axis=1) <= tolerance * np.maximum(total, 1e-300)
    closed &= total > 0
    return closed


def closed_triangle_mask(vertices, faces, tolerance=0.01):
    """Which triangles belong to a closed part (see :func:`mesh_parts`).

    Returns
    -------
    (F,) bool
    """
    face_part, closed = mesh_parts(vertices, faces, tolerance)
    return closed[face_part]


def offset_floor(points, corners):
    """The smallest receiver offset that ray tracing in float32 can honour:
    a few float32 steps at the scene's extent, measured from the centre of the
    occluders' box (``corners``: their vertices), as the tracer works."""
    corners = np.asarray(corners, dtype=np.float64).reshape(-1, 3)
    points = np.asarray(points, dtype=np.float64)
    if len(corners) == 0 or len(points) == 0:
        return 0.0
    lo, hi = box_corners(corners)
    centre = 0.5 * (lo + hi)
    extent = (_farthest_coordinate(np.ascontiguousarray(points).reshape(-1, 3), centre)
              + _farthest_coordinate(np.ascontiguousarray(corners), centre))
    return 8 * float(np.finfo(np.float32).eps) * extent


def offset_search_start(largest_offset, floor):
    """Where the search for a surface above a receiver starts: a thousandth of
    the largest offset above it, so that its own faces are not found, and never
    closer than ``floor``."""
    return max(float(largest_offset) * 1e-3, floor)


def clamp_offsets(offsets, hit, floor):
    """Offsets no larger than half the distance ``hit`` to the surface above
    (and, there, not below ``floor`` unless asked smaller): a receiver is
    never pushed through a plate lying closer than twice its offset."""
    offsets = np.array(offsets, dtype=np.float64)
    near = hit < 2.0 * offsets
    offsets[near] = np.maximum(0.5 * hit[near], np.minimum(floor, offsets[near]))
    return offsets
