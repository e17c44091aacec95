"""The public entry point: ``ambient_occlusion(mesh, ...)``."""
import math
import numbers

import numpy as np

from .errors import InvalidOptionError
from .geometry import as_vertices_faces, bounding_diagonal, validate_normals, vertex_normals
from .kernels import FALLOFF_NONE, FALLOFF_QUADRATIC, FALLOFF_STEP
from .raytrace import raytraced_accessibility, require_embree
from .solver import exact_occlusion_sum

__all__ = ["ambient_occlusion", "METHODS", "DEFAULT_METHOD", "RECEIVER_OFFSET"]

METHODS = ("raytrace", "exact")
DEFAULT_METHOD = "raytrace"
# receivers are pushed out by this fraction of the bounding-box diagonal along
# their normal, as the shared references were made; it keeps a receiver at a
# concave crease from seeing its own neighbouring faces edge-on
RECEIVER_OFFSET = 1e-4
_FALLOFFS = {"step": FALLOFF_STEP, "quadratic": FALLOFF_QUADRATIC}
# receivers per chunk when a progress callback wants updates from the exact sum
_EXACT_CHUNK = 2048


def _check_positive_int(name, value):
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
        raise InvalidOptionError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def _check_distance(name, value, allow_none=True):
    if value is None and allow_none:
        return None
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InvalidOptionError(f"{name} must be a positive number, got {value!r}") from None
    if not math.isfinite(x) or x <= 0:
        raise InvalidOptionError(f"{name} must be a positive finite number, got {value!r}")
    return x


def ambient_occlusion(mesh, faces=None, *, method=DEFAULT_METHOD, normals=None, rays=64,
                      seed=0, max_distance=None, falloff="step", offset=None,
                      workers=None, progress=None):
    """Per-vertex ambient occlusion (accessibility) of a triangle mesh.

    Parameters
    ----------
    mesh : trimesh.Trimesh or (V, 3) array_like
        The mesh, or its vertex positions (then ``faces`` is required). The mesh
        is both receiver (its vertices) and occluder (its triangles).
    faces : (F, 3) array_like of int, optional
        Triangles, when ``mesh`` is a vertex array.
    method : {"raytrace", "exact"}
        ``"raytrace"``: Monte Carlo with Embree, ``rays`` stratified
        cosine-weighted rays per vertex. ``"exact"``: the sum over all
        triangles of the exact form factor, clipped to each receiver's tangent
        plane, front-facing triangles only, single pass, clamped to [0, 1];
        it costs O(V F) and counts every layer that a ray would cross.
    normals : (V, 3) array_like, optional
        Receiver normals. Default: angle-weighted vertex normals, as trimesh
        computes them.
    rays : int
        Rays per vertex for ``"raytrace"``.
    seed : int
        Seed of the ray directions; a fixed seed gives the same result.
    max_distance : float, optional
        Occluders farther than this from a receiver are ignored.
    falloff : {"step", "quadratic"}
        With ``max_distance``: ``"step"`` counts occluders fully inside it;
        ``"quadratic"`` weights them by ``1 - (d / max_distance)^2``. The exact
        method evaluates the distance at each clipped triangle's centre, which
        is accurate when triangles are small against ``max_distance``.
    offset : float, optional
        Receivers are pushed out by this distance along their normals. Default:
        ``1e-4`` times the bounding-box diagonal.
    workers : int, optional
        Threads for the ray tracer (default: all CPUs).
    progress : callable, optional
        Called with a count of vertices finished, as work proceeds.

    Returns
    -------
    (V,) float32
        AO in [0, 1], 1 = fully open, in the caller's vertex order.

    Raises
    ------
    ValueError
        On invalid meshes, normals or options (:class:`objao.errors.InvalidMeshError`,
        :class:`objao.errors.InvalidOptionError`).
    ImportError
        When ``"raytrace"`` is asked for and embreex is missing
        (:class:`objao.errors.BackendUnavailableError`).
    """
    vertices, faces = as_vertices_faces(mesh, faces)
    if method not in METHODS:
        raise InvalidOptionError(f"unknown method {method!r}: choose one of {', '.join(METHODS)}")
    if normals is None:
        normals = vertex_normals(vertices, faces)
    else:
        normals = validate_normals(normals, len(vertices))
    max_distance = _check_distance("max_distance", max_distance)
    if falloff not in _FALLOFFS:
        raise InvalidOptionError(f"unknown falloff {falloff!r}: use 'step' or 'quadratic'")
    falloff_mode = _FALLOFFS[falloff] if max_distance is not None else FALLOFF_NONE
    if offset is None:
        offset = RECEIVER_OFFSET * bounding_diagonal(vertices)
    else:
        try:
            offset = float(offset)
        except (TypeError, ValueError):
            raise InvalidOptionError(f"offset must be a number >= 0, got {offset!r}") from None
        if not math.isfinite(offset) or offset < 0:
            raise InvalidOptionError(f"offset must be a finite number >= 0, got {offset!r}")
    if workers is not None:
        workers = _check_positive_int("workers", workers)
    triangles = vertices[faces]

    if method == "raytrace":
        rays = _check_positive_int("rays", rays)
        if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
            raise InvalidOptionError(f"seed must be an integer >= 0, got {seed!r}")
        require_embree()
        ao = raytraced_accessibility(triangles, vertices, normals, rays=rays, seed=int(seed),
                                     offset=offset, max_distance=max_distance,
                                     falloff_mode=falloff_mode, workers=workers,
                                     progress=progress)
    else:
        points = vertices + offset * normals
        limit = max_distance if max_distance is not None else 0.0
        if progress is None:
            occlusion = exact_occlusion_sum(triangles, points, normals, limit, falloff_mode)
        else:
            occlusion = np.empty(len(points))
            for s in range(0, len(points), _EXACT_CHUNK):
                e = min(s + _EXACT_CHUNK, len(points))
                occlusion[s:e] = exact_occlusion_sum(triangles, points[s:e], normals[s:e],
                                                     limit, falloff_mode)
                progress(e - s)
        ao = 1.0 - occlusion
    return np.clip(ao, 0.0, 1.0).astype(np.float32)
