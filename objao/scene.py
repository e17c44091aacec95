"""Scenes of objects that are static, move rigidly or deform, solved frame after frame.

Each object keeps its hierarchy (built once, when it is added) and its rest
geometry. AO at an object's vertices combines what every object does to
them as independent blockers (DESIGN.md section 2),

    AO_i = prod_j A_ij,

where ``A_ij`` is the accessibility of object i's vertices with object j as
the only occluder (``A_ii``: self-occlusion, with the hemisphere cells and
the inside test within the object). The product makes every pair's term
separable, so a frame recomputes only the terms whose inputs changed:

* ``A_ii`` of a static or rigid object never changes (a rigid motion moves
  the surface, its normals and the hemisphere cells' tangents together):
  computed once.
* ``A_ij`` depends only on the pose of j relative to i and on their shapes:
  reused while both are static or rigid and their relative transform is the
  same (two objects moving together, or not at all).
* Pairs whose bounding spheres are so far apart that j's form factor at any
  of i's vertices is below ``cull_factor`` are skipped whole (``A_ij = 1``),
  and so is everything beyond ``max_distance``.

:attr:`Scene.stats` counts what the last :meth:`Scene.solve` computed, reused
and culled. A cached frame equals a full recompute (``solve(cache=False)``)
to float rounding.

Bent normals are opt-in (``solve(bent_normals=True)``). Each pair term then
also keeps the open moment of the receiver's hemisphere cells, in the cells'
own frame (which moves with the surface, so a cached term stays valid under
the same rigid motions as its AO); the occluded moments of the pairs add up,
as independent blockers' covers do for small occluders, and the sum turned
into world space and normalised is the bent normal. Without the option no
moment is computed or kept.
"""

import numpy as np

from .api import (DEFAULT_OPENING_EPS, RECEIVER_OFFSET, WINDING_EPS, _check_distance,
                  _falloff_mode)
from .errors import InvalidMeshError, InvalidOptionError
from .geometry import (as_vertices_faces, bounding_diagonal, clamp_offsets, offset_floor,
                       validate_vertices, vertex_normals, vertex_tangents)
from .hierarchy import build_hierarchy, refit
from .kernels import cell_directions
from .solver import VIS_CELLS, hierarchy_occlusion, inside_factor, surface_above, winding_numbers
from .solver import bent_normals as bent_normals_from_moments  # the option's name is taken

__all__ = ["Scene", "SceneObject", "MOTIONS"]

MOTIONS = ("static", "rigid", "deforming")


def _check_transform(transform):
    try:
        t = np.asarray(transform, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidOptionError("transform must be a numeric 4 x 4 matrix") from None
    if t.shape != (4, 4):
        raise InvalidOptionError(f"transform must be a 4 x 4 matrix, got shape {t.shape}")
    if not np.isfinite(t).all():
        raise InvalidOptionError("transform holds NaN or inf")
    if not np.allclose(t[3], [0, 0, 0, 1]):
        raise InvalidOptionError("transform's last row must be (0, 0, 0, 1): no projections")
    rot = t[:3, :3]
    if not np.allclose(rot.T @ rot, np.eye(3), atol=1e-6) or np.linalg.det(rot) < 0:
        raise InvalidOptionError(
            "a rigid transform must be a rotation and a translation (orthonormal, det +1); "
            "for scaled or deformed shapes give vertices to a 'deforming' object")
    return t


def _pose_bytes(t):
    # rounded so that poses equal up to float noise compare equal; + 0.0
    # turns -0.0 into 0.0, whose bytes differ
    return (np.round(t, 10) + 0.0).tobytes()


class SceneResult(dict):
    """What :meth:`Scene.solve` returns: ``result[obj]`` -> AO, and, when asked
    for, ``result.bent_normals[obj]`` -> (V, 3) float32 unit bent normals."""

    def __init__(self):
        super().__init__()
        self.bent_normals = {}


class SceneObject:
    """One object of a :class:`Scene` (returned by :meth:`Scene.add`)."""

    def __init__(self, index, vertices, faces, motion, transform, name):
        self.index = index
        self.name = name or f"object{index}"
        self.motion = motion
        self.rest = vertices
        self.faces = faces
        self.transform = transform
        self.vertices = None          # current world positions
        self.hierarchy = build_hierarchy(vertices, faces)
        self.data = None              # refit node data, world space
        self.version = 0              # bumped when the shape changes (deforming)
        self.normals = None
        self.tangents = None
        self.points = None
        self.centre = None
        self.radius = None
        self._place()

    def _place(self, vertices=None):
        if vertices is not None:
            self.vertices = vertices
        elif self.transform is None:
            self.vertices = self.rest
        else:
            t = self.transform
            self.vertices = self.rest @ t[:3, :3].T + t[:3, 3]
        v = self.vertices
        self.data = refit(self.hierarchy, v, self.data)
        self.normals = vertex_normals(v, self.faces)
        self.tangents = vertex_tangents(v, self.faces, self.normals)
        lo, hi = v.min(axis=0), v.max(axis=0)
        self.centre = 0.5 * (lo + hi)
        self.radius = float(np.linalg.norm(v - self.centre, axis=1).max())

    def __repr__(self):
        return f"SceneObject({self.name!r}, {self.motion}, {len(self.rest)} vertices)"


class Scene:
    """Objects with motion, and per-frame AO that computes only what changed.

    Parameters
    ----------
    opening_eps : float
        The hierarchy's accuracy knob, as for :func:`objao.ambient_occlusion`.
    max_distance : float, optional
        Occluders farther than this are ignored (also culls pairs).
    falloff : {"step", "quadratic"}
        Weighting within ``max_distance``.
    cull_factor : float
        A pair is skipped when the largest form factor that the occluder's
        bounding sphere can have at any receiver is below this (an upper
        bound: 1e-3 is a quarter of one grey level of an 8-bit picture).
    offset : float, optional
        Receiver offset along the normals (default: 1e-4 of the diagonal of
        the whole scene's bounding box at the first solve).

    Examples
    --------
    >>> scene = Scene()                                    # doctest: +SKIP
    >>> floor = scene.add(floor_mesh)                      # static
    >>> arm = scene.add(arm_mesh, motion="rigid")          # doctest: +SKIP
    >>> for t in transforms:                               # doctest: +SKIP
    ...     scene.update(arm, transform=t)
    ...     result = scene.solve()
    ...     ao = result[arm]
    """

    def __init__(self, *, opening_eps=DEFAULT_OPENING_EPS, max_distance=None, falloff="step",
                 cull_factor=1e-3, offset=None):
        self.opening_eps = _check_distance("opening_eps", opening_eps, allow_none=False)
        self.max_distance = _check_distance("max_distance", max_distance)
        self.falloff_mode = _falloff_mode(falloff, self.max_distance)
        self.cull_factor = float(cull_factor)
        if not (self.cull_factor >= 0):
            raise InvalidOptionError(f"cull_factor must be >= 0, got {cull_factor!r}")
        self.offset = None if offset is None else _check_distance("offset", offset)
        self.objects = []
        self._cache = {}
        self._hit_cache = {}
        self.stats = {}

    def add(self, mesh, faces=None, *, motion="static", transform=None, name=None):
        """Add an object; its hierarchy is built now, once.

        Parameters
        ----------
        mesh : trimesh.Trimesh or (V, 3) array_like
            Rest geometry (object space for rigid objects).
        faces : (F, 3) array_like, optional
        motion : {"static", "rigid", "deforming"}
        transform : (4, 4) array_like, optional
            Initial pose (static and rigid objects).
        name : str, optional
        """
        if motion not in MOTIONS:
            raise InvalidOptionError(f"unknown motion {motion!r}: use one of {', '.join(MOTIONS)}")
        v, f = as_vertices_faces(mesh, faces)
        t = None if transform is None else _check_transform(transform)
        if t is not None and motion == "deforming":
            raise InvalidOptionError("a deforming object takes vertices, not a transform")
        obj = SceneObject(len(self.objects), v, f, motion, t, name)
        self.objects.append(obj)
        return obj

    def _object(self, obj):
        if not isinstance(obj, SceneObject) or obj.index >= len(self.objects) or \
                self.objects[obj.index] is not obj:
            raise InvalidOptionError(f"{obj!r} is not an object of this scene")
        return obj

    def update(self, obj, *, transform=None, vertices=None):
        """Move a rigid object (``transform``) or reshape a deforming one (``vertices``)."""
        obj = self._object(obj)
        if (transform is None) == (vertices is None):
            raise InvalidOptionError("update takes exactly one of transform= or vertices=")
        if transform is not None:
            if obj.motion != "rigid":
                raise InvalidOptionError(
                    f"{obj.name} is {obj.motion}: only rigid objects take a transform")
            obj.transform = _check_transform(transform)
            obj._place()
        else:
            if obj.motion != "deforming":
                raise InvalidOptionError(
                    f"{obj.name} is {obj.motion}: only deforming objects take vertices")
            v = validate_vertices(vertices)
            if len(v) != len(obj.rest):
                raise InvalidMeshError(
                    f"frame has {len(v)} vertices but {obj.name} has {len(obj.rest)}: a frame "
                    "must keep the topology")
            obj.version += 1
            obj._place(v)

    # -- the pair terms -------------------------------------------------------

    def _key(self, i, j):
        """What A_ij depends on: it is reused while this stays the same."""
        a, b = self.objects[i], self.objects[j]
        if a is b:
            # self-occlusion: invariant under the object's own rigid motion
            return ("self", a.version)
        if a.motion != "deforming" and b.motion != "deforming":
            ta = np.eye(4) if a.transform is None else a.transform
            tb = np.eye(4) if b.transform is None else b.transform
            return ("pose", _pose_bytes(np.linalg.solve(ta, tb)))
        # a deforming object lives in world space: its shape version and the
        # other's world pose (or version) matter
        def state(o):
            if o.motion == "deforming":
                return ("v", o.version)
            t = np.eye(4) if o.transform is None else o.transform
            return ("t", _pose_bytes(t))
        return ("world", state(a), state(b))

    def _culled(self, a, b):
        if a is b:
            return False
        gap = float(np.linalg.norm(a.centre - b.centre)) - a.radius - b.radius
        if self.max_distance is not None and gap >= self.max_distance:
            return True
        if gap <= 0:
            return False
        # the largest form factor a sphere of radius R can have at distance d
        return (b.radius / (gap + b.radius)) ** 2 < self.cull_factor

    def _offsets(self, cache, stats):
        """Each object's receiver offsets, clamped to half the distance to any
        surface just above a vertex (its own or another object's), as
        :func:`objao.ambient_occlusion` does within one mesh. The distances per
        pair of objects are cached under the same keys as the pair terms."""
        objs = self.objects
        corners = np.vstack([o.vertices[o.faces].reshape(-1, 3) for o in objs])
        floor = offset_floor(np.vstack([o.vertices for o in objs]), corners)
        reach = 2.0 * self.offset
        start = max(self.offset * 1e-3, floor)
        fresh = {}
        out = {}
        for a in objs:
            hit = np.full(len(a.vertices), np.inf)
            for b in objs:
                gap = float(np.linalg.norm(a.centre - b.centre)) - a.radius - b.radius
                if a is not b and gap > reach:
                    continue
                key = self._key(a.index, b.index)
                cached = self._hit_cache.get((a.index, b.index)) if cache else None
                if cached is not None and cached[0] == key:
                    h = cached[1]
                else:
                    # only receivers within reach of b's bounding sphere can meet it
                    h = np.full(len(a.vertices), np.inf)
                    near = np.flatnonzero(((a.vertices - b.centre) ** 2).sum(axis=1)
                                          <= (b.radius + reach) ** 2)
                    if len(near):
                        h[near] = surface_above(b.hierarchy, b.data, a.vertices[near],
                                                a.normals[near], start, reach)
                    stats["hits_computed"] += 1
                fresh[(a.index, b.index)] = (key, h)
                np.minimum(hit, h, out=hit)
            out[a.index] = clamp_offsets(np.full(len(a.vertices), self.offset), hit, floor)
        if cache:
            self._hit_cache = fresh
        return out

    def _pair(self, a, b, offset, with_moment=False):
        points = a.vertices + offset[:, None] * a.normals
        limit = self.max_distance if self.max_distance is not None else 0.0
        moment = np.empty((len(points), 3)) if with_moment else None
        occ, _ = hierarchy_occlusion(b.hierarchy, b.data, points, a.normals,
                                     opening_eps=self.opening_eps, max_distance=limit,
                                     falloff_mode=self.falloff_mode, visibility=VIS_CELLS,
                                     tangents=a.tangents, bent=moment)
        acc = np.clip(1.0 - occ, 0.0, 1.0)
        acc *= inside_factor(winding_numbers(b.hierarchy, b.data, points, opening_eps=WINDING_EPS))
        return acc, moment

    def solve(self, cache=True, bent_normals=False):
        """AO of every object for the current frame.

        Parameters
        ----------
        cache : bool
            Reuse the pair terms whose inputs did not change (False: recompute all).
        bent_normals : bool
            Also give each object's unit bent normals, ``result.bent_normals[obj]``
            -> (V, 3) float32 (see the module's notes); off: nothing is spent on them.

        Returns
        -------
        SceneResult (a dict)
            ``result[obj]`` -> (V,) float32 for each object (also by name).
        """
        if not isinstance(bent_normals, (bool, np.bool_)):
            raise InvalidOptionError(f"bent_normals must be True or False, got {bent_normals!r}")
        if not self.objects:
            return {}
        if self.offset is None:
            allv = np.vstack([o.vertices for o in self.objects])
            self.offset = RECEIVER_OFFSET * bounding_diagonal(allv)
        stats = {"pairs": 0, "computed": 0, "reused": 0, "culled": 0, "self_computed": 0,
                 "self_reused": 0, "hits_computed": 0}
        offsets = self._offsets(cache, stats)
        fresh = {}
        result = SceneResult()
        # the open hemisphere's moment (only when bent normals are asked)
        full = cell_directions(4, 12).sum(axis=0) if bent_normals else None
        for a in self.objects:
            ao = np.ones(len(a.vertices))
            moment = np.tile(full, (len(a.vertices), 1)) if bent_normals else None
            for b in self.objects:
                stats["pairs"] += 1
                if self._culled(a, b):
                    stats["culled"] += 1
                    continue
                # a term also depends on the receivers' offsets, which another
                # object coming close enough to touch can clamp
                key = (self._key(a.index, b.index), offsets[a.index].tobytes())
                cached = self._cache.get((a.index, b.index)) if cache else None
                # a term kept without its moment is computed again when one is asked
                if key is not None and cached is not None and cached[0] == key and \
                        (cached[2] is not None or not bent_normals):
                    term, term_moment = cached[1], cached[2]
                    stats["reused"] += 1
                    if a is b:
                        stats["self_reused"] += 1
                else:
                    term, term_moment = self._pair(a, b, offsets[a.index], bent_normals)
                    stats["computed"] += 1
                    if a is b:
                        stats["self_computed"] += 1
                fresh[(a.index, b.index)] = (key, term, term_moment)
                ao *= term
                if bent_normals:
                    moment -= full - term_moment
            out = np.clip(ao, 0.0, 1.0).astype(np.float32)
            result[a] = out
            result[a.name] = out
            if bent_normals:
                # covers that add up to more than the hemisphere leave nothing open
                moment[moment[:, 2] <= 0.0] = 0.0
                bent = bent_normals_from_moments(moment, a.normals, a.tangents)
                result.bent_normals[a] = result.bent_normals[a.name] = bent.astype(np.float32)
        if cache:
            self._cache = fresh
        self.stats = stats
        return result
