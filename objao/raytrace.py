"""Monte Carlo ambient occlusion with Embree: a user-facing method and the reference.

Directions are a stratified cosine-weighted set per receiver: the ``k``-point
Hammersley set shifted by a per-receiver Cranley-Patterson rotation (seeded,
independent of chunking and thread count), mapped to the hemisphere around the
receiver's normal. Rays are generated in compiled code in chunks and traced by
Embree (through embreex) on several threads: embreex releases the GIL while it
traces, and the ray generation runs without the GIL too.

embreex is imported softly, as trimesh does: objao imports without it, and the
ray mode raises :class:`~objao.errors.BackendUnavailableError` saying what to
install.
"""
import math
import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ._numba import jit_serial
from .errors import BackendUnavailableError
from .geometry import clamp_offsets, offset_floor, offset_search_start
from .kernels import FALLOFF_NONE, FALLOFF_QUADRATIC, FALLOFF_STEP, orthonormal_basis

try:  # soft import: the ray mode needs Embree, nothing else does
    from embreex import rtcore_scene as _rtcs
    from embreex.mesh_construction import TriangleMesh as _EmbreeTriangleMesh
    HAS_EMBREE = True
except Exception as _exc:  # pragma: no cover - depends on the install
    _rtcs = None
    _EmbreeTriangleMesh = None
    HAS_EMBREE = False
    _EMBREE_ERROR = str(_exc)

__all__ = ["HAS_EMBREE", "EmbreeOccluder", "raytraced_accessibility",
           "hemisphere_directions", "require_embree", "clamped_offsets"]

# rays per batch handed to one Embree call (bounded memory, good throughput)
_RAYS_PER_BATCH = 1 << 17


def require_embree():
    """Raise a clear error when Embree (embreex) is not importable."""
    if not HAS_EMBREE:
        raise BackendUnavailableError(
            "the 'raytrace' method needs Embree through the 'embreex' package, which could "
            f"not be imported ({_EMBREE_ERROR}); install it with: pip install embreex")


@jit_serial
def _splitmix64(x):
    x = (x + np.uint64(0x9E3779B97F4A7C15))
    z = x
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@jit_serial
def _unit_from_bits(z):
    # top 53 bits to a float in [0, 1)
    return float(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@jit_serial
def _radical_inverse_base2(i):
    result = 0.0
    f = 0.5
    while i > 0:
        if i & 1:
            result += f
        i >>= 1
        f *= 0.5
    return result


@jit_serial(nogil=True)
def _fill_rays(points, normals, first, count, rays, seed, offsets, org, dirs):
    """Write ``count * rays`` rays for receivers ``first .. first+count-1``."""
    seed64 = np.uint64(seed)
    for r in range(count):
        v = first + r
        nx, ny, nz = normals[v, 0], normals[v, 1], normals[v, 2]
        tx, ty, tz, bx, by, bz = orthonormal_basis(nx, ny, nz)
        h = _splitmix64(seed64 * np.uint64(0x100000001B3) ^ np.uint64(v))
        shift_u = _unit_from_bits(h)
        shift_v = _unit_from_bits(_splitmix64(h))
        offset = offsets[v]
        ox = points[v, 0] + offset * nx
        oy = points[v, 1] + offset * ny
        oz = points[v, 2] + offset * nz
        for k in range(rays):
            u = (k + 0.5) / rays + shift_u
            w = _radical_inverse_base2(k) + shift_v
            u -= math.floor(u)
            w -= math.floor(w)
            # Malley's method: uniform on the disc, lifted to the hemisphere
            rad = math.sqrt(u)
            phi = 2.0 * math.pi * w
            lx = rad * math.cos(phi)
            ly = rad * math.sin(phi)
            lz = math.sqrt(max(0.0, 1.0 - u))
            i = r * rays + k
            org[i, 0] = ox
            org[i, 1] = oy
            org[i, 2] = oz
            dirs[i, 0] = lx * tx + ly * bx + lz * nx
            dirs[i, 1] = lx * ty + ly * by + lz * ny
            dirs[i, 2] = lx * tz + ly * bz + lz * nz


@jit_serial(nogil=True)
def _accumulate_hits(hit_value, dirs, count, rays, max_distance, falloff_mode, by_distance,
                     normals, out, bent, first):
    """Accessibility per receiver from its rays' hits; with a non-empty ``bent``
    also the bent normal, the mean direction of what each ray leaves open."""
    want_bent = bent.shape[0] > 0
    for r in range(count):
        occluded = 0.0
        sx = 0.0
        sy = 0.0
        sz = 0.0
        for k in range(rays):
            x = hit_value[r * rays + k]
            share = 0.0  # of this ray that is blocked (falloff: partly)
            if by_distance:
                if x < max_distance:
                    q = x / max_distance
                    share = 1.0 - q * q if falloff_mode == 2 else 1.0
            elif x >= 0:
                # embreex's occlusion query: 0 for a hit, -1 for a miss
                share = 1.0
            occluded += share
            if want_bent:
                sx += (1.0 - share) * dirs[r * rays + k, 0]
                sy += (1.0 - share) * dirs[r * rays + k, 1]
                sz += (1.0 - share) * dirs[r * rays + k, 2]
        i = first + r
        out[i] = 1.0 - occluded / rays
        if want_bent:
            length = math.sqrt(sx * sx + sy * sy + sz * sz)
            if length > 1e-9:
                bent[i, 0], bent[i, 1], bent[i, 2] = sx / length, sy / length, sz / length
            else:  # nothing open: the normal itself
                bent[i, 0], bent[i, 1], bent[i, 2] = normals[i, 0], normals[i, 1], normals[i, 2]


def hemisphere_directions(normals, rays, seed=0):
    """The ray directions the ray mode uses, as a ``(V, rays, 3)`` array.

    Meant for tests and inspection; the tracer itself generates them in
    chunks without this temporary.
    """
    normals = np.ascontiguousarray(normals, dtype=np.float64)
    n = len(normals)
    org = np.empty((n * rays, 3), np.float32)
    dirs = np.empty((n * rays, 3), np.float32)
    _fill_rays(np.zeros_like(normals), normals, 0, n, rays, seed, np.zeros(n), org, dirs)
    return dirs.reshape(n, rays, 3)


class EmbreeOccluder:
    """An Embree scene of triangles that answers occlusion rays.

    Parameters
    ----------
    triangles : (F, 3, 3) float
        Occluder triangles (both sides block rays).
    """

    def __init__(self, triangles):
        require_embree()
        triangles = np.asarray(triangles, dtype=np.float64)
        # Embree works in float32: relative to the centre of the occluders' box,
        # a scene translated by 1e6 keeps its precision
        flat = triangles.reshape(-1, 3)
        self.centre = 0.5 * (flat.min(axis=0) + flat.max(axis=0))
        self._triangles = np.ascontiguousarray(triangles - self.centre, dtype=np.float32)
        self._scene = _rtcs.EmbreeScene()
        self._mesh = _EmbreeTriangleMesh(self._scene, self._triangles)

    def local(self, points):
        """Points as float32 relative to the occluders' centre, as the rays need them."""
        return np.ascontiguousarray(np.asarray(points, dtype=np.float64) - self.centre,
                                    dtype=np.float32)

    def occluded(self, origins, directions, max_distance=None):
        """0 where a ray hits something (within ``max_distance``), -1 where it escapes.

        ``origins`` are relative to :attr:`centre` (see :meth:`local`).
        """
        if max_distance is None:
            return self._scene.run(origins, directions, query="OCCLUDED")
        dists = np.full(len(origins), max_distance, dtype=np.float32)
        return self._scene.run(origins, directions, dists=dists, query="OCCLUDED")

    def surface_hits(self, points, normals, start, reach):
        """Distance from each point to the nearest surface along its normal,
        looked for from ``start`` on (``reach`` is not needed: rays are cheap
        to the end); ``inf`` where none. The search that
        :func:`objao.solver.receivers.prepare_receivers` asks for."""
        org = self.local(points + start * normals)
        return self.hit_distance(org, normals.astype(np.float32)).astype(np.float64) + start

    def hit_distance(self, origins, directions):
        """Distance to the first hit along each ray (about 1e37 when it escapes);
        ``origins`` relative to :attr:`centre`."""
        return self._scene.run(origins, directions, query="DISTANCE")


def raytraced_accessibility(triangles, points, normals, *, rays=64, seed=0, offset=0.0,
                            max_distance=None, falloff_mode=FALLOFF_NONE, workers=None,
                            progress=None, occluder=None, bent=None):
    """Cosine-weighted Monte Carlo accessibility per receiver.

    Parameters
    ----------
    triangles : (F, 3, 3) float
        Occluders.
    points, normals : (V, 3) float
        Receivers and their unit normals.
    rays : int
        Rays per receiver.
    seed : int
        Seed of the per-receiver rotations; the result is a pure function of it.
    offset : float or (V,) array
        Receivers are pushed out by this distance along their normal.
    max_distance : float or None
        Hits beyond it do not count.
    falloff_mode : int
        ``FALLOFF_STEP`` or ``FALLOFF_QUADRATIC`` with ``max_distance``.
    workers : int, optional
        Threads tracing at once (default: the number of CPUs).
    progress : callable, optional
        Called with the number of receivers finished after each batch.
    occluder : EmbreeOccluder, optional
        An Embree scene of ``triangles`` already built (saves building it again).
    bent : (V, 3) float64 array, optional
        Filled with unit bent normals: the mean direction of the rays that
        escape (each weighted by its open share under a falloff); the normal
        where none escapes.

    Returns
    -------
    (V,) float64
        Fraction of the cosine-weighted rays that escape (1 = open).
    """
    occ = occluder if occluder is not None else EmbreeOccluder(triangles)
    points = np.ascontiguousarray(np.asarray(points, dtype=np.float64) - occ.centre)
    normals = np.ascontiguousarray(normals, dtype=np.float64)
    n = len(points)
    out = np.empty(n, dtype=np.float64)
    if n == 0:
        return out
    offsets = np.broadcast_to(np.asarray(offset, dtype=np.float64), (n,)).copy()
    if max_distance is None:
        falloff_mode = FALLOFF_NONE
    by_distance = falloff_mode == FALLOFF_QUADRATIC
    limit = float(max_distance) if max_distance is not None else math.inf
    per_batch = max(1, _RAYS_PER_BATCH // rays)
    no_bent = np.zeros((0, 3))
    starts = list(range(0, n, per_batch))
    workers = workers or os.cpu_count() or 1

    def trace(first):
        count = min(per_batch, n - first)
        org = np.empty((count * rays, 3), np.float32)
        dirs = np.empty((count * rays, 3), np.float32)
        _fill_rays(points, normals, first, count, rays, seed, offsets, org, dirs)
        if by_distance:
            hits = occ.hit_distance(org, dirs).astype(np.float64)
        elif falloff_mode == FALLOFF_STEP:
            hits = occ.occluded(org, dirs, max_distance=limit)
        else:
            hits = occ.occluded(org, dirs)
        _accumulate_hits(hits, dirs, count, rays, limit, falloff_mode, by_distance, normals,
                         out, no_bent if bent is None else bent, first)
        return count

    if workers == 1 or len(starts) == 1:
        for s in starts:
            done = trace(s)
            if progress is not None:
                progress(done)
    else:
        with ThreadPoolExecutor(max_workers=workers) as pool:
            for done in pool.map(trace, starts):
                if progress is not None:
                    progress(done)
    return out


def clamped_offsets(triangles, points, normals, offset, start=None, occluder=None):
    """Receiver offsets that never cross the nearest surface above a receiver.

    One ray per receiver along its normal (from ``start``, a hair above the
    surface, so that its own faces are not hit) finds the nearest surface above
    it; the offset is at most half that distance. Two plates closer than the
    default offset then still see each other. ``occluder``: an Embree scene of
    ``triangles`` already built.

    Returns
    -------
    (V,) float64
    """
    points = np.asarray(points, dtype=np.float64)
    normals = np.asarray(normals, dtype=np.float64)
    n = len(points)
    offsets = np.broadcast_to(np.asarray(offset, dtype=np.float64), (n,)).copy()
    if n == 0 or offsets.max() <= 0:
        return offsets
    occ = occluder if occluder is not None else EmbreeOccluder(triangles)
    # closer than the floor, Embree cannot tell a surface from the receiver's own
    floor = offset_floor(points, triangles)
    if start is None:
        start = offset_search_start(offsets.max(), floor)
    offsets = clamp_offsets(offsets, occ.surface_hits(points, normals, start, None), floor)
    return offsets
