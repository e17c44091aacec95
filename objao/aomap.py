"""AO maps: static AO baked into a texture, as light maps are baked.

:func:`bake_ao_map` rasterizes a mesh's UV triangles into texel receivers
(:func:`objao.texels.texel_receivers`: texels whose centre lies in a
triangle, and conservatively those a triangle only touches, so that chart
borders are covered), computes AO at them with the solvers that compute it
at vertices (:func:`objao.ambient_occlusion_at`: the hierarchy, rays or the
exact sum, with the receiver offset and its clamp below nearby surfaces),
and pads the charts by dilation (:func:`objao.texels.pad_map`).

With ``adaptive=True`` it solves a quarter of the texels first (even rows and
columns, and every chart border texel), then takes each other texel as the
mean of its solved neighbours where they agree within ``adaptive_tolerance``
and lie in its chart, and solves the rest: AO from the hierarchy is smooth
from texel to texel, so most texels are interpolated and only the edges of
contact shadows are solved again. Rays are noisy from texel to texel, so
fewer of their neighbours agree (the bunny's 1024 map: 45 % of the texels
solved for the hierarchy, 58 % for 64 rays; the MAE unchanged for both).

The image is laid out as written to PNG: row 0 is the top, ``v = 1`` in
trimesh's UV convention, so ``trimesh.visual.TextureVisuals(uv, image=...)``
shows it as baked. Texels no chart covers (beyond the padding) are NaN.

Receiver normals are interpolated from normals per triangle corner
(:func:`objao.texels.corner_normals`): angle-weighted over the faces around
the corner's point, the mesh welded by position, and only over faces within
``crease_angle`` of the corner's own. Welded, because a UV seam splits a
surface's vertices, and the normals of the split halves, and so the AO of the
two texels of one point, would differ across it; creased, because a box's
corners shared by three faces would otherwise tilt the texels of a whole face
towards its neighbours (a texel of a flat face then sees the face's own slab
and comes out darker towards its edges). Each texel's hemisphere cells are
oriented by its normal alone, for the seams' sake too.
"""
import numpy as np

from .api import DEFAULT_METHOD, DEFAULT_OPENING_EPS, RECEIVER_OFFSET, ambient_occlusion_at
from .errors import InvalidMeshError, InvalidOptionError
from .geometry import as_vertices_faces, bounding_diagonal, validate_normals
from .texels import (TexelReceivers, coarse_texels, corner_normals, interpolate_texels, map_shape,
                     pad_map, spatial_order, texel_receivers, texel_stencils, uv_to_pixels)
from .uv_layout import unwrap_mesh
from .validation import DEFAULT_CELL_LAYOUT

__all__ = ["bake_ao_map", "corner_normals", "mesh_uv", "solve_texels", "solve_texels_adaptive",
           "assemble_map", "TexelReceivers", "DEFAULT_PADDING", "ADAPTIVE_TOLERANCE"]

DEFAULT_PADDING = 4
# normals are shared across edges whose faces turn by less than this (degrees);
# a box's faces stay flat, a low-poly cylinder of 8 or more sides is smooth
DEFAULT_CREASE_ANGLE = 60.0
# an adaptive bake interpolates a texel whose solved neighbours' AO spans at
# most this (README, "AO maps": on the bunny's map the MAE at random points
# stays as it was, 0.0075 at eps 2, with 45 % of the texels solved)
ADAPTIVE_TOLERANCE = 0.02


def mesh_uv(mesh):
    """The (V, 2) UVs of a trimesh-like mesh, or None."""
    uv = getattr(getattr(mesh, "visual", None), "uv", None)
    if uv is None:
        return None
    uv = np.asarray(uv, dtype=np.float64)
    return uv if uv.ndim == 2 and uv.shape == (len(mesh.vertices), 2) else None


def _no_uv_error():
    return InvalidMeshError(
        "the mesh has no UVs (texture coordinates), so an AO map has nowhere to go: pass "
        "uv=(V, 2) coordinates, unwrap it first (objao.unwrap_mesh(mesh), which needs xatlas: "
        "pip install 'objao[unwrap]'; objao.planar_unwrap(mesh) for faceted low-poly meshes), "
        "or ask bake_ao_map(..., unwrap=True)")


def _check_padding(padding):
    if isinstance(padding, bool) or not isinstance(padding, (int, np.integer)) or padding < 0:
        raise InvalidOptionError(f"padding must be a whole number of texels >= 0, got "
                                 f"{padding!r}")
    return int(padding)


def solve_texels(vertices, faces, points, normals, *, progress=None, **options):
    """AO at texel receivers, the mesh ``(vertices, faces)`` occluding:
    :func:`objao.ambient_occlusion_at` with the receivers taken in a spatial
    order (so that each chunk it solves, and each packet of the walk, is a
    compact set of neighbours) and the result put back in the given order."""
    order = spatial_order(points)
    out = np.empty(len(points), dtype=np.float32)
    if len(points):
        out[order] = ambient_occlusion_at(vertices, points[order], normals[order], faces,
                                          progress=progress, **options)
    return out


def solve_texels_adaptive(vertices, faces, receivers, stencils, *, tolerance=ADAPTIVE_TOLERANCE,
                          progress=None, **options):
    """AO at a map's texel receivers, the coarse grid solved and the rest
    interpolated where their neighbours agree (see the module's notes).

    Parameters
    ----------
    vertices, faces : the occluders
    receivers : TexelReceivers
    stencils : (T, 4) int64
        :func:`objao.texels.texel_stencils` of the receivers.
    tolerance : float
        Largest spread of the neighbours' AO that is interpolated.
    progress : callable, optional
        Called with texels finished (solved or interpolated).
    options
        As for :func:`solve_texels`.

    Returns
    -------
    values : (T,) float32
    solved : (T,) bool
        The texels solved (the others interpolated).

    Each of the two solves builds the occluders' tree anew (0.17 s on the
    bunny, against the 8-14 s of its 1024 map).
    """
    tolerance_given = tolerance
    tolerance = float(tolerance)
    if not np.isfinite(tolerance) or tolerance < 0:
        raise InvalidOptionError(f"adaptive_tolerance must be finite and >= 0, got "
                                 f"{tolerance_given!r}")
    count = len(receivers.rows)
    values = np.zeros(count, dtype=np.float32)
    first = coarse_texels(receivers) | ~(stencils >= 0).all(axis=1)
    idx = np.flatnonzero(first)
    values[idx] = solve_texels(vertices, faces, receivers.points[idx], receivers.normals[idx],
                               progress=progress, **options)
    filled, done = interpolate_texels(values, stencils, tolerance)
    done &= ~first
    values[done] = filled[done]
    if progress is not None and done.any():
        progress(int(done.sum()))
    again = np.flatnonzero(~first & ~done)
    values[again] = solve_texels(vertices, faces, receivers.points[again],
                                 receivers.normals[again], progress=progress, **options)
    return values, ~done


def assemble_map(receivers, values, padding=DEFAULT_PADDING):
    """The ``(H, W)`` float32 map of texel values, padded; NaN elsewhere."""
    image = np.full(receivers.shape, np.nan, dtype=np.float64)
    image[receivers.rows, receivers.cols] = values
    return pad_map(image, _check_padding(padding))


def bake_ao_map(mesh, size=1024, *, faces=None, uv=None, normals=None,
                crease_angle=DEFAULT_CREASE_ANGLE, occluders=None,
                unwrap=False, method=DEFAULT_METHOD, opening_eps=DEFAULT_OPENING_EPS, rays=64,
                seed=0, max_distance=None, falloff="step", offset=None, visibility="cells",
                cell_layout=DEFAULT_CELL_LAYOUT, padding=DEFAULT_PADDING, edges=True,
                flip_v=True, workers=None, progress=None, return_receivers=False,
                adaptive=False, adaptive_tolerance=ADAPTIVE_TOLERANCE, hole_caps=True):
    """Bake AO into a texture of the mesh's UV layout.

    Parameters
    ----------
    mesh : trimesh.Trimesh or (V, 3) array_like
        The mesh (with ``faces`` when an array): receiver, through its UVs,
        and occluder.
    size : int or (int, int)
        The map's side, or its ``(height, width)``.
    uv : (V, 2) array_like, optional
        Texture coordinates per vertex (default: ``mesh.visual.uv``).
    normals : (V, 3) or (F, 3, 3) array_like, optional
        Normals per vertex (a file's own, say) or per triangle corner,
        interpolated to the texels. Default: :func:`corner_normals` with
        ``crease_angle``.
    crease_angle : float
        Degrees: faces around a point share their normals when they turn by
        less than this (default 60); 180 smooths everywhere.
    occluders : trimesh.Trimesh or (vertices, faces), optional
        More geometry that shadows the map but has no texels in it (props on a
        floor whose map is baked).
    unwrap : bool
        Without UVs, make them with xatlas (:func:`objao.unwrap_mesh`, packed
        for this map with ``padding`` texels around each chart); the unwrapped
        mesh is returned too, since the map belongs to its UVs.
    method, opening_eps, rays, seed, max_distance, falloff, offset, visibility, cell_layout, workers
        As for :func:`objao.ambient_occlusion_at` (``rays``: per texel).
    padding : int
        Texels of edge padding: each empty texel within ``padding`` texels (max
        norm) of a chart gets the mean of its filled neighbours, pass by pass,
        so that mipmaps and bilinear filtering do not blend the background in.
    edges : bool
        Also bake the texels a triangle touches without covering their centre
        (conservative rasterization), at the triangle's nearest point.
    flip_v : bool
        True (trimesh, OBJ): ``v = 1`` is the image's top row; False (glTF's
        raw ``TEXCOORD``): ``v = 0`` is.
    progress : callable, optional
        Called with the number of texels finished, as work proceeds.
    return_receivers : bool
        Also return the :class:`objao.texels.TexelReceivers` (where each texel's
        receiver is) and their unpadded AO.
    adaptive : bool
        Solve the even rows and columns and the chart borders first, then
        interpolate each other texel from its solved neighbours where their
        AO spans at most ``adaptive_tolerance`` (and they lie in its chart,
        on its side of any crease), and solve the rest (see the module's
        notes). Off: every texel is solved.
    adaptive_tolerance : float
        See ``adaptive``.
    hole_caps : bool
        Cap the occluders' holes, as :func:`objao.ambient_occlusion` does.

    Returns
    -------
    image : (H, W) float32
        AO in [0, 1], 1 = open; NaN where no chart covers (beyond the padding).
        Row 0 is the top of the image, as PNG writes it.
    mesh : trimesh.Trimesh
        Only with ``unwrap=True`` where the mesh had no UVs: the unwrapped mesh.
    receivers, values : TexelReceivers, (T,) float32
        Only with ``return_receivers=True``.

    Raises
    ------
    objao.errors.InvalidMeshError
        Without UVs (and ``unwrap=False``), or on bad UVs or normals.
    objao.errors.BackendUnavailableError
        ``unwrap=True`` without xatlas.
    """
    vertices, faces = as_vertices_faces(mesh, faces)
    shape = map_shape(size)
    padding = _check_padding(padding)
    unwrapped = None
    if uv is None:
        uv = mesh_uv(mesh) if hasattr(mesh, "visual") else None
    if uv is None:
        if not unwrap:
            raise _no_uv_error()
        if normals is not None:
            raise InvalidOptionError("normals= belong to the input's vertices, which unwrapping "
                                     "splits: leave them out with unwrap=True")
        unwrapped = unwrap_mesh(vertices, size=shape, padding=max(padding, 1), faces=faces)
        vertices, faces = as_vertices_faces(unwrapped)
        uv = mesh_uv(unwrapped)
        flip_v = True
    uv = np.asarray(uv, dtype=np.float64)
    if normals is None:
        normals = corner_normals(vertices, faces, crease_angle)
    else:
        normals = _checked_normals(normals, len(vertices), len(faces))
    receivers = texel_receivers(vertices, faces, uv, normals, shape, flip_v=flip_v,
                                edges=bool(edges))
    occ_v, occ_f = vertices, faces
    if occluders is not None:
        extra_v, extra_f = as_vertices_faces(*occluders) if isinstance(occluders, tuple) \
            else as_vertices_faces(occluders)
        occ_v = np.vstack([vertices, extra_v])
        occ_f = np.vstack([faces, extra_f + len(vertices)])
    options = dict(method=method, opening_eps=opening_eps, rays=rays, seed=seed,
                   max_distance=max_distance, falloff=falloff,
                   offset=_default_offset(vertices, offset), visibility=visibility,
                   cell_layout=cell_layout, workers=workers, hole_caps=hole_caps)
    if adaptive:
        stencils = texel_stencils(receivers, vertices, faces, uv_to_pixels(uv, shape, flip_v))
        values, _ = solve_texels_adaptive(occ_v, occ_f, receivers, stencils,
                                          tolerance=adaptive_tolerance, progress=progress,
                                          **options)
    else:
        values = solve_texels(occ_v, occ_f, receivers.points, receivers.normals,
                              progress=progress, **options)
    image = assemble_map(receivers, values, padding)
    out = (image,)
    if unwrapped is not None:
        out += (unwrapped,)
    if return_receivers:
        out += (receivers, values)
    return out[0] if len(out) == 1 else out


def _checked_normals(normals, vertex_count, face_count):
    """(V, 3) normals per vertex or (F, 3, 3) per corner, unit."""
    arr = np.asarray(normals, dtype=np.float64)
    if arr.ndim == 3 and arr.shape == (face_count, 3, 3):
        return validate_normals(arr.reshape(-1, 3), 3 * face_count).reshape(-1, 3, 3)
    if arr.ndim == 3:
        raise InvalidMeshError(f"per-corner normals must be (F, 3, 3) with F = {face_count}, "
                               f"got {arr.shape}")
    return validate_normals(arr, vertex_count)


def _default_offset(vertices, offset):
    """The receiver offset from the receiving mesh's own size (as for its
    vertices), not from the occluders joined with it."""
    return RECEIVER_OFFSET * bounding_diagonal(vertices) if offset is None else offset
