"""UV layouts for meshes that have none: what an AO map needs to exist.

* :func:`unwrap_mesh`: xatlas (the library behind trimesh's
  ``mesh.unwrap()``, an optional extra: ``pip install "objao[unwrap]"``),
  its charts packed for the map's size with a gutter of ``padding`` texels,
  so that edge padding has room between the charts.
* :func:`planar_unwrap`: one chart per flat, connected set of faces
  (a low-polygon, faceted asset: boxes, panels, a floor), each projected on
  its plane and shelf-packed at one texel density; numpy alone.

Both return a new ``trimesh.Trimesh`` whose vertices are split where the
charts part (the seams), with the UVs in trimesh's convention (``v = 1`` at
the top row of the image); the original vertices are untouched.
"""
import numpy as np

from .errors import BackendUnavailableError, InvalidOptionError
from .geometry import as_vertices_faces, face_normals_areas
from .texels import map_shape

__all__ = ["unwrap_mesh", "planar_unwrap", "has_xatlas"]


def has_xatlas():
    """True when xatlas (``objao[unwrap]``) can be imported."""
    import importlib.util

    return importlib.util.find_spec("xatlas") is not None


# the share of a map's texels the charts are aimed to cover, and how often a
# smaller density is tried when they do not fit
_FILL = 0.5
_TRIES = 4


def _textured(vertices, faces, uv):
    import trimesh

    return trimesh.Trimesh(vertices, faces, visual=trimesh.visual.TextureVisuals(uv=uv),
                           process=False)


def unwrap_mesh(mesh, size=1024, padding=4, faces=None):
    """The mesh with a UV atlas made by xatlas, packed for a ``size`` map.

    Parameters
    ----------
    mesh : trimesh.Trimesh or (V, 3) array_like
    size : int or (int, int)
        The map the atlas is packed for (its larger side sets the resolution).
    padding : int
        Texels kept free around each chart (xatlas's ``padding``), at least 1.

    Returns
    -------
    trimesh.Trimesh
        Vertices split at the seams (``vertices[k]`` is an input vertex), the
        atlas as ``visual.uv``; its ``metadata["vertex_map"]`` gives, for each
        new vertex, the input vertex it copies.

    Raises
    ------
    objao.errors.BackendUnavailableError
        Without xatlas.
    """
    vertices, faces = as_vertices_faces(mesh, faces)
    try:
        import xatlas
    except ImportError:
        raise BackendUnavailableError(
            "unwrapping needs xatlas: pip install 'objao[unwrap]' (or pip install xatlas)") \
            from None
    height, width = map_shape(size)
    side = int(max(height, width))
    # texels per unit of surface for charts that fill about half the map (the
    # rest is gutter): xatlas's own estimate for a resolution leaves a mesh of
    # many charts (the bunny: 1053) with a fifth of the map covered
    tri = vertices[faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]),
                                axis=1).sum()
    density = np.sqrt(_FILL * side * side / area) if area > 0 else 0.0
    for attempt in range(_TRIES + 1):
        if attempt == _TRIES:
            # the charts and their gutters never fitted (a small map, many charts):
            # xatlas's own density, one atlas scaled into the map, the gutters
            # narrower than asked
            density = 0.0
        atlas = xatlas.Atlas()
        atlas.add_mesh(vertices.astype(np.float32), faces.astype(np.uint32))
        pack = xatlas.PackOptions()
        pack.resolution = side
        pack.texels_per_unit = float(density)
        pack.padding = max(int(padding), 1)
        pack.bilinear = True
        atlas.generate(pack_options=pack)
        if atlas.atlas_count == 1 or density == 0.0:
            break
        density *= 0.8  # the charts did not fit one map: smaller
    if atlas.atlas_count != 1:
        raise InvalidOptionError(f"xatlas could not pack the charts into one {side} x {side} "
                                 "map: a larger map or less padding")
    vmap, new_faces, uv = atlas[0]
    out = _textured(vertices[vmap], np.asarray(new_faces, dtype=np.int64),
                    np.asarray(uv, dtype=np.float64))
    out.metadata["vertex_map"] = np.asarray(vmap, dtype=np.int64)
    return out


def _flat_charts(vertices, faces, normals, tolerance):
    """A chart label per face: faces joined across shared edges (by position)
    when their normals agree within ``tolerance`` (1 - cos)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    _, welded = np.unique(np.round(vertices, 12), axis=0, return_inverse=True)
    welded = welded.reshape(-1)[faces]
    edges = np.sort(np.stack([welded[:, [0, 1]], welded[:, [1, 2]], welded[:, [2, 0]]], 1),
                    axis=2).reshape(-1, 2)
    owner = np.repeat(np.arange(len(faces)), 3)
    order = np.lexsort((edges[:, 1], edges[:, 0]))
    e, o = edges[order], owner[order]
    same = (e[1:] == e[:-1]).all(axis=1)
    a, b = o[:-1][same], o[1:][same]
    flat = (normals[a] * normals[b]).sum(axis=1) >= 1.0 - tolerance
    a, b = a[flat], b[flat]
    graph = coo_matrix((np.ones(len(a)), (a, b)), shape=(len(faces), len(faces)))
    return connected_components(graph, directed=False)[1]


def planar_unwrap(mesh, size=1024, padding=4, faces=None, tolerance=1e-6):
    """The mesh with one UV chart per flat, connected set of faces.

    For faceted, low-polygon assets (the case where an AO map is worth most:
    a few large triangles, contact shadows inside them): each chart is
    projected on its plane, and the charts are packed in shelves at one texel
    density, as large as the map allows, with ``2 * padding + 2`` texels
    between them.

    Parameters
    ----------
    mesh : trimesh.Trimesh or (V, 3) array_like
    size : int or (int, int)
        The map the layout is made for.
    padding : int
        Edge padding the map will get (the gutter is twice that, and 2 more).
    tolerance : float
        Faces belong to one chart when ``1 - cos`` of their normals' angle is
        at most this.

    Returns
    -------
    trimesh.Trimesh
        As :func:`unwrap_mesh`.
    """
    vertices, faces = as_vertices_faces(mesh, faces)
    height, width = map_shape(size)
    if isinstance(padding, bool) or int(padding) != padding or padding < 0:
        raise InvalidOptionError(f"padding must be a whole number of texels >= 0, got "
                                 f"{padding!r}")
    normals, area = face_normals_areas(vertices, faces)
    labels = _flat_charts(vertices, faces, normals, tolerance)
    charts = []
    for c in range(labels.max() + 1):
        member = np.flatnonzero(labels == c)
        n = (normals[member] * area[member, None]).sum(axis=0)
        n = n / max(np.linalg.norm(n), 1e-300)
        # u along a horizontal direction of the face where there is one, v up
        ref = np.array([0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
        t = np.cross(ref, n)
        t /= max(np.linalg.norm(t), 1e-300)
        b = np.cross(n, t)
        used, local = np.unique(faces[member], return_inverse=True)
        # image rows run down, so the chart's up (b) is minus y: not mirrored
        flat = np.column_stack([vertices[used] @ t, -(vertices[used] @ b)])
        flat -= flat.min(axis=0)
        charts.append((member, used, local.reshape(-1, 3), flat))
    gap = 2 * int(padding) + 2
    extents = np.array([c[3].max(axis=0) for c in charts])
    scale = _fitting_scale(extents, width, height, gap)
    placed = _shelves(extents * scale, width, gap)
    new_vertices, new_faces, uv, vmap = [], np.empty((len(faces), 3), dtype=np.int64), [], []
    base = 0
    for (member, used, local, flat), (x, y) in zip(charts, placed):
        px = flat * scale + (x, y)
        # pixel y grows downwards, trimesh's v upwards
        uv.append(np.column_stack([px[:, 0] / width, 1.0 - px[:, 1] / height]))
        new_vertices.append(vertices[used])
        vmap.append(used)
        new_faces[member] = local + base
        base += len(used)
    out = _textured(np.vstack(new_vertices), new_faces, np.vstack(uv))
    out.metadata["vertex_map"] = np.concatenate(vmap)
    return out


def _shelves(extents, width, gap):
    """Top-left corners (pixels, y down from ``gap``) of boxes packed in
    shelves, tallest first, ``gap`` apart and from the borders."""
    order = np.argsort(-extents[:, 1], kind="stable")
    out = np.zeros((len(extents), 2))
    x = y = float(gap)
    shelf = 0.0
    for k in order:
        w, h = extents[k]
        if x + w + gap > width and x > gap:
            x, y = float(gap), y + shelf + gap
            shelf = 0.0
        out[k] = (x, y)
        x += w + gap
        shelf = max(shelf, h)
    return out


def _fitting_scale(extents, width, height, gap):
    """The largest texels-per-unit for which the shelves fit the map."""
    def fits(scale):
        placed = _shelves(extents * scale, width, gap)
        ends = placed + extents * scale
        return (ends[:, 0] <= width - gap).all() and (ends[:, 1] <= height - gap).all()

    span = max(float(extents.max()), 1e-300)
    lo, hi = 0.0, max(width, height) / span
    if not fits(1e-9 * hi):
        raise InvalidOptionError(f"{len(extents)} charts with a {gap}-texel gap do not fit a "
                                 f"{height} x {width} map: a larger map or less padding")
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if fits(mid) else (lo, mid)
    return lo
