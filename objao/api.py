"""The public entry point: ``ambient_occlusion(mesh, ...)``."""
import numpy as np

from .errors import InvalidOptionError
from .geometry import (as_vertices_faces, closed_triangle_mask, mesh_parts, used_vertices,
                       validate_normals, validate_vertices, vertex_normals)
from .hierarchical import HierarchicalAO
from .hole_caps import solver_caps
from .hierarchy import build_hierarchy, refit
from .kernels import auto_cell_layout
from .raytrace import EmbreeOccluder, raytraced_accessibility, require_embree
from .solver import (VIS_CELLS, VIS_SUM, exact_occlusion_sum, exact_winding_numbers,
                     buried, hierarchy_occlusion, winding_numbers)
from .solver.packets import morton_order
from .solver.receivers import (RECEIVER_OFFSET, WINDING_EPS, combine_cells, default_offset,
                               point_receivers, prepare_receivers, tree_hits)
from .solver import bent_normals as solver_bent_normals  # the argument's name is taken
from .validation import (DEFAULT_CELL_LAYOUT, DEFAULT_OPENING_EPS, VISIBILITY, check_bent,
                         check_cell_layout, check_cull, check_distance, check_falloff,
                         check_offset, check_positive_int, check_seed, check_visibility)

__all__ = ["ambient_occlusion", "ambient_occlusion_at", "HierarchicalAO", "warm_up", "METHODS", "DEFAULT_METHOD",
           "DEFAULT_OPENING_EPS", "VISIBILITY", "RECEIVER_OFFSET"]

METHODS = ("hierarchy", "raytrace", "exact")
DEFAULT_METHOD = "hierarchy"
# receivers per chunk when a progress callback wants updates from the exact sum
_EXACT_CHUNK = 2048
# receivers per chunk of ambient_occlusion_at when a progress callback wants
# updates: about a second of the hierarchy's walk on two cores
_POINT_CHUNK = 32768


def ambient_occlusion(mesh, faces=None, *, method=DEFAULT_METHOD, normals=None, rays=64,
                      seed=0, max_distance=None, falloff="step", offset=None,
                      opening_eps=DEFAULT_OPENING_EPS, visibility=None,
                      workers=None, progress=None, bent_normals=False, cull_hidden=False,
                      cell_layout=DEFAULT_CELL_LAYOUT, hole_caps=True):
    """Per-vertex ambient occlusion (accessibility) of a triangle mesh.

    Parameters
    ----------
    mesh : trimesh.Trimesh or (V, 3) array_like
        The mesh, or its vertex positions (then ``faces`` is required). The mesh
        is both receiver (its vertices) and occluder (its triangles).
    faces : (F, 3) array_like of int, optional
        Triangles, when ``mesh`` is a vertex array.
    method : {"hierarchy", "raytrace", "exact"}
        ``"hierarchy"`` (default): a walk of the level-of-detail occluder tree,
        exact clipped triangles near the receiver and coarse nodes far away,
        about O(log F) per vertex. ``"raytrace"``: Monte Carlo with Embree,
        ``rays`` stratified cosine-weighted rays per vertex. ``"exact"``: every
        triangle's exact form factor, clipped to each receiver's tangent plane,
        front-facing triangles only; O(V F), the reference for the hierarchy.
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
    opening_eps : float
        The hierarchy's accuracy knob: a node of area ``A`` and bounding radius
        ``R`` at distance ``d`` is used whole when ``d^2 >= opening_eps * max(A, R^2)``.
        Larger is more accurate and slower.
    visibility : {"cells", "sum", "bunnell"}, optional
        How occluders combine (``"hierarchy"`` and ``"exact"``). ``"cells"``
        accumulates them per cell of each receiver's hemisphere, saturating,
        so that occluders behind occluders are not counted twice, and darkens
        receivers buried inside another closed part (by their generalised
        winding number), which front-facing occluders alone cannot see
        (default for ``"hierarchy"``). ``"sum"`` is the single-pass sum of form factors,
        clamped (default for ``"exact"``, which then counts every layer).
        ``"bunnell"`` is Bunnell's two-pass correction, for comparison.
    workers : int, optional
        Threads for the ray tracer (default: all CPUs).
    progress : callable, optional
        Called with a count of vertices finished, as work proceeds.
    bent_normals : bool
        Also return each vertex's bent normal: the unit cosine-weighted mean
        of the open directions (the normal itself where nothing is open, as
        at a vertex inside another closed part, whose AO is 0). From the
        hemisphere cells (``visibility="cells"``) or from the rays that escape
        (``"raytrace"``); off by default, and then it costs nothing.
    cull_hidden : bool
        ``"hierarchy"`` with ``"cells"`` only: far-field nodes that lie behind
        an already full cell add no cover, so that their spread does not leak
        into the cells beside it. Opt-in: on stacked occluders more accurate
        and about 8 % faster (README), while the default matches ``"exact"``
        more closely on single meshes.

    cell_layout : (int, int), optional
        ``(rings, sectors)`` of every receiver's hemisphere cells (``"cells"``
        visibility): finer cells count stacked occluders more exactly and cost
        more. Default: 6 x 12 for a mesh of one connected part, 4 x 12 for
        several (:func:`objao.kernels.auto_cell_layout`; README "The cells'
        resolution against the deposits' aliasing").
    hole_caps : bool
        ``"hierarchy"`` and ``"exact"``: cap the mesh's holes with occluders
        (:mod:`objao.hole_caps`), so that what looks into a hole of a closed
        surface meets its inside, as a ray does (those methods count only
        front-facing occluders, and the inside faces away). Only holes that
        open onto the back of a surface are capped; a mesh without holes is
        unchanged. Off with ``max_distance`` (a cap is nearer than the inside
        it stands for) and with ``visibility="bunnell"``; ``"raytrace"`` sees
        the inside itself.

    Returns
    -------
    (V,) float32
        AO in [0, 1], 1 = fully open, in the caller's vertex order.
    (V, 3) float32
        Unit bent normals, only with ``bent_normals=True`` (then a tuple).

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
    max_distance = check_distance("max_distance", max_distance)
    falloff_mode = check_falloff(falloff, max_distance)
    offset = default_offset(vertices, check_offset(offset))
    if workers is not None:
        workers = check_positive_int("workers", workers)
    if visibility is None:
        visibility = "sum" if method == "exact" and not bent_normals else "cells"
    check_visibility(visibility)
    bent_normals = check_bent(bent_normals, method, visibility)
    cull_hidden = check_cull(cull_hidden, method, visibility)
    cell_layout = check_cell_layout(cell_layout)
    bent = np.empty((len(vertices), 3)) if bent_normals else None
    opening_eps = check_distance("opening_eps", opening_eps, allow_none=False)
    # checked for every method: a bad value is a mistake whichever method runs
    rays = check_positive_int("rays", rays)
    check_seed(seed)

    require_embree()
    if method != "hierarchy":
        # never push a receiver through a surface just above it (plates closer than the
        # offset); the hierarchy's solver does the same for each frame on its tree
        triangles = vertices[faces]
        occluder = EmbreeOccluder(triangles)
        receivers = prepare_receivers(vertices, faces, normals, offset, occluder.surface_hits,
                                      corners=triangles.reshape(-1, 3))
    if method == "raytrace":
        ao = raytraced_accessibility(triangles, vertices, normals, rays=rays, seed=int(seed),
                                     offset=receivers.offsets, max_distance=max_distance,
                                     falloff_mode=falloff_mode, workers=workers,
                                     progress=progress, occluder=occluder, bent=bent)
    elif method == "exact":
        points, tangents = receivers.points, receivers.tangents
        limit = max_distance if max_distance is not None else 0.0
        occ_vertices, occ_faces, closed_mask = _occluder_mesh(vertices, faces, hole_caps,
                                                              max_distance, visibility)
        triangles = occ_vertices[occ_faces]
        rings, sectors = _cells_for(cell_layout, occ_vertices, occ_faces)

        def solve(vis, tri_weight=None):
            if progress is None:
                return exact_occlusion_sum(triangles, points, normals, limit, falloff_mode,
                                           vis, rings, sectors, tri_weight=tri_weight,
                                           tangents=tangents, bent=bent)
            occlusion = np.empty(len(points))
            for s in range(0, len(points), _EXACT_CHUNK):
                e = min(s + _EXACT_CHUNK, len(points))
                occlusion[s:e] = exact_occlusion_sum(triangles, points[s:e], normals[s:e],
                                                     limit, falloff_mode, vis, rings, sectors,
                                                     tri_weight=tri_weight,
                                                     tangents=tangents[s:e],
                                                     bent=None if bent is None else bent[s:e])
                progress(e - s)
            return occlusion

        if visibility == "bunnell":
            first = np.clip(1.0 - solve(VIS_SUM), 0.0, 1.0)  # each triangle's own accessibility
            ao = combine_cells(solve(VIS_SUM, first[faces].mean(axis=1)))
        elif visibility == "cells":
            closed = closed_mask()
            winding = exact_winding_numbers(triangles[closed], points)
            ao = combine_cells(solve(VIS_CELLS), winding)
            if bent is not None:
                # a receiver inside a closed part has nothing open: its normal
                bent[buried(winding)] = 0.0
        else:
            ao = combine_cells(solve(VIS_SUM))
    else:
        solver = HierarchicalAO(vertices, faces, opening_eps=opening_eps,
                                visibility=visibility, max_distance=max_distance,
                                falloff=falloff, offset=offset, cull_hidden=cull_hidden,
                                cell_layout=cell_layout, hole_caps=hole_caps)
        result = solver.solve(normals=normals, bent_normals=bent_normals)
        if progress is not None:
            progress(len(vertices))
        return result
    ao = np.clip(ao, 0.0, 1.0).astype(np.float32)  # the rays' accessibility, as the others'
    if not bent_normals:
        return ao
    if method == "exact":  # open moments in the cell frames, not yet directions
        bent = solver_bent_normals(bent, normals, tangents)
    return ao, bent.astype(np.float32)


def ambient_occlusion_at(mesh, points, normals, faces=None, *, method=DEFAULT_METHOD,
                         tangents=None, rays=64, seed=0, max_distance=None, falloff="step",
                         offset=None, opening_eps=DEFAULT_OPENING_EPS, visibility="cells",
                         cell_layout=DEFAULT_CELL_LAYOUT, workers=None, progress=None,
                         hole_caps=True):
    """AO at given points on (or near) a mesh's surface, with given normals:
    the texels of an AO map, say. The mesh is the occluder; every method and
    option works as in :func:`ambient_occlusion`, whose receivers are the
    vertices.

    Parameters
    ----------
    mesh : trimesh.Trimesh or (V, 3) array_like
        The occluders (with ``faces`` when an array).
    points : (P, 3) array_like
        Receivers, pushed out along their normals by ``offset`` (default 1e-4
        of the mesh's bounding-box diagonal) and clamped below any surface just
        above them, as vertices are.
    normals : (P, 3) array_like
        Their normals (normalised here).
    tangents : (P, 3) array_like, optional
        Unit tangents orienting the hemisphere cells; default: a frame from
        each normal alone (equal normals give equal frames, so that a point
        seen twice, as two texels across a UV seam, gets one AO).
    hole_caps : bool
        Cap the mesh's holes with occluders, as for :func:`ambient_occlusion`.

    Returns
    -------
    (P,) float32
        AO in [0, 1], 1 = open, in the order of ``points``.
    """
    vertices, faces = as_vertices_faces(mesh, faces)
    if method not in METHODS:
        raise InvalidOptionError(f"unknown method {method!r}: choose one of {', '.join(METHODS)}")
    points = validate_vertices(points, name="points")
    normals = validate_normals(normals, len(points))
    if tangents is not None:
        tangents = validate_normals(tangents, len(points))
    max_distance = check_distance("max_distance", max_distance)
    falloff_mode = check_falloff(falloff, max_distance)
    offset = default_offset(vertices, check_offset(offset))
    visibility = check_visibility(visibility)
    if visibility == "bunnell":
        raise InvalidOptionError("visibility='bunnell' needs AO at the mesh's own vertices: "
                                 "use 'cells' or 'sum' at other points")
    opening_eps = check_distance("opening_eps", opening_eps, allow_none=False)
    cell_layout = check_cell_layout(cell_layout)
    rays = check_positive_int("rays", rays)
    check_seed(seed)
    if workers is not None:
        workers = check_positive_int("workers", workers)
    limit = max_distance if max_distance is not None else 0.0
    corners = vertices[used_vertices(faces, len(vertices))]
    occ_vertices, occ_faces, closed_mask = _occluder_mesh(
        vertices, faces, hole_caps and method != "raytrace", max_distance, visibility)
    if method == "hierarchy":
        h = build_hierarchy(occ_vertices, occ_faces, closing_faces=len(faces))
        d = refit(h, occ_vertices)
        rings, sectors = auto_cell_layout(cell_layout, h.part_count)
        receivers = point_receivers(points, normals, offset, tree_hits(h, d), corners, tangents)
        vis = VIS_CELLS if visibility == "cells" else VIS_SUM

        def walk(s, e):
            at = receivers.points[s:e]
            order = morton_order(at)  # one packet order for the walk and the inside test
            occ, _ = hierarchy_occlusion(h, d, at, normals[s:e], opening_eps=opening_eps,
                                         max_distance=limit, falloff_mode=falloff_mode,
                                         visibility=vis, rings=rings, sectors=sectors,
                                         tangents=receivers.tangents[s:e], order=order)
            winding = (winding_numbers(h, d, at, opening_eps=WINDING_EPS, order=order,
                                       directions=normals[s:e])
                       if vis == VIS_CELLS else None)
            return combine_cells(occ, winding)
        return _in_chunks(walk, len(points), progress)
    require_embree()
    triangles = vertices[faces]
    occluder = EmbreeOccluder(triangles)
    receivers = point_receivers(points, normals, offset, occluder.surface_hits, corners, tangents)
    if method == "raytrace":
        ao = raytraced_accessibility(triangles, points, normals, rays=rays, seed=int(seed),
                                     offset=receivers.offsets, max_distance=max_distance,
                                     falloff_mode=falloff_mode, workers=workers,
                                     progress=progress, occluder=occluder)
        return np.clip(ao, 0.0, 1.0).astype(np.float32)
    vis = VIS_CELLS if visibility == "cells" else VIS_SUM
    closed = closed_mask() if vis == VIS_CELLS else None
    triangles = occ_vertices[occ_faces]
    rings, sectors = _cells_for(cell_layout, occ_vertices, occ_faces)

    def exact(s, e):
        at = receivers.points[s:e]
        occ = exact_occlusion_sum(triangles, at, normals[s:e], limit, falloff_mode, vis,
                                  rings, sectors, tangents=receivers.tangents[s:e])
        winding = None if closed is None else exact_winding_numbers(triangles[closed], at)
        return combine_cells(occ, winding)
    return _in_chunks(exact, len(points), progress, _EXACT_CHUNK)


def _cells_for(cell_layout, vertices, faces):
    """The exact method's cells: as given, or by the occluders' parts (as the
    hierarchy's, :func:`objao.kernels.auto_cell_layout`)."""
    if cell_layout is not None:
        return cell_layout
    return auto_cell_layout(None, len(mesh_parts(vertices, faces)[1]))


def _occluder_mesh(vertices, faces, hole_caps, max_distance, visibility):
    """The occluders of the hierarchy and the exact method: the mesh, and
    caps over its holes where the settings use them (:func:`objao.hole_caps.solver_caps`).
    Returns the occluders' vertices and faces and a function giving their
    closed-part mask (caps close no part: the inside test sees the mesh)."""
    caps = solver_caps(vertices, faces, hole_caps, max_distance, visibility)
    if caps is None:
        return vertices, faces, lambda: closed_triangle_mask(vertices, faces)
    return (caps.occluder_vertices(vertices), caps.occluder_faces(faces),
            lambda: caps.closed_mask(closed_triangle_mask(vertices, faces)))


def _in_chunks(solve, count, progress, chunk=None):
    """``solve(start, end)`` over all receivers at once, or, for a progress
    callback (an AO map's millions of texels), in chunks with a report after
    each; each receiver's AO is its own, so the chunks change nothing."""
    if progress is None:
        return solve(0, count)
    out = np.empty(count, dtype=np.float32)
    chunk = chunk or _POINT_CHUNK
    for s in range(0, count, chunk):
        e = min(s + chunk, count)
        out[s:e] = solve(s, e)
        progress(e - s)
    return out


def warm_up(method=DEFAULT_METHOD, **options):
    """Compile (or load from numba's disk cache) the kernels that ``method``
    runs, on a tiny mesh, and say how long that took, so that it stays out of
    the timing of real work.

    The first call in a new installation compiles (tens of seconds); later
    processes load the compiled kernels from the cache (about a second).

    Parameters
    ----------
    method : str
        As for :func:`ambient_occlusion`; ``options`` too (``visibility``,
        ``bent_normals``, ...).

    Returns
    -------
    seconds : float
    compiled : bool
        True when something was compiled, False when all came from the cache.
    """
    import sys
    import time

    import trimesh
    from numba.core.registry import CPUDispatcher

    from .solver.walk import _walk_kernel

    def misses():
        kernels = list(_walk_kernel.values())
        for name, module in list(sys.modules.items()):
            if name.startswith("objao"):
                kernels += [k for k in vars(module).values() if isinstance(k, CPUDispatcher)]
        return sum(sum(k.stats.cache_misses.values()) for k in kernels)

    before = misses()
    # two closed parts, one inside the other, so that the inside test runs too
    outer = trimesh.creation.icosphere(subdivisions=1)
    inner = trimesh.creation.box(extents=(0.5, 0.5, 0.5))
    mesh = trimesh.util.concatenate([outer, inner])
    t0 = time.perf_counter()
    ambient_occlusion(mesh, method=method, **options)
    seconds = time.perf_counter() - t0
    compiled = misses() > before
    return seconds, compiled
