"""Scenes of objects that are static, move rigidly or deform, solved frame after frame.

Each object keeps its hierarchy (built once, when it is added) and its rest
geometry. A pair term ``T_ij`` holds what object j does to object i's
vertices: the unsaturated coverage of each vertex's hemisphere cells (48 at
4 x 12, the default for several parts; the walk of j's hierarchy from i's vertices) and j's
winding number there. AO at
i's vertices adds the covers of every object, saturates each cell once and
applies the inside test to the summed winding numbers, exactly as one walk
over all the objects joined into one mesh would. (DESIGN.md section 2 proposes
the product of per-pair accessibilities; that counts stacked objects once per
object: on the 60-part assembly as 60 objects, MAE 0.051 against 0.011 for
the joined mesh. Adding covers before saturating gives the joined mesh's
0.011.) The terms are separable, so a frame recomputes only those whose
inputs changed:

* ``T_ii`` of a static or rigid object never changes (a rigid motion moves
  the surface, its normals and the hemisphere cells' tangents together):
  computed once.
* ``T_ij`` depends only on the pose of j relative to i, on their shapes and
  on i's receiver offsets: reused while both are static or rigid and their
  relative transform is the same (two objects moving together, or not at all).
* Pairs whose bounding spheres are so far apart that j's form factor at any
  of i's vertices is below ``cull_factor`` are skipped whole, and so is
  everything beyond ``max_distance``.

The cost of keeping covers is memory: a float32 per cell, vertex and kept pair
term (a 1000-vertex object near 30 others, 4 x 12 cells: 5.8 MB).

:attr:`Scene.stats` counts what the last :meth:`Scene.solve` computed, reused
and culled. A cached frame equals a full recompute (``solve(cache=False)``)
bit for bit: terms of static and rigid pairs are computed in the receiving
object's own frame, from the rounded relative pose that is also their key, so
a reused term is made from the same numbers as a recomputed one.

Bent normals are opt-in (``solve(bent_normals=True)``): the open moment of
the summed, saturated cells, turned into world space. The pair terms are the
same with or without them.
"""

import math

import numpy as np

from .api import DEFAULT_OPENING_EPS, RECEIVER_OFFSET, WINDING_EPS
from .errors import InvalidMeshError, InvalidOptionError
from .geometry import (as_vertices_faces, bounding_diagonal, clamp_offsets, offset_floor,
                       offset_search_start, validate_vertices, vertex_normals, vertex_tangents)
from .hierarchy import build_hierarchy, refit
from .hole_caps import occluder_faces, occluder_vertices, solver_caps
from .kernels import auto_cell_layout, auto_splat, cell_capacity, cell_directions
from .solver import VIS_CELLS, buried, hierarchy_occlusion, surface_above, winding_numbers
from .solver.packets import morton_order
from .solver.receivers import combine_cells
from .solver import bent_normals as bent_normals_from_moments  # the option's name is taken
from .validation import (DEFAULT_CELL_LAYOUT, check_cell_layout, check_cull, check_distance,
                         check_falloff, check_flag, check_transform)

__all__ = ["Scene", "SceneObject", "MOTIONS"]

MOTIONS = ("static", "rigid", "deforming")


def _rounded_pose(t):
    # rounded so that poses equal up to float noise compare equal; + 0.0
    # turns -0.0 into 0.0, whose bytes differ
    return np.round(t, 10) + 0.0


def _pose_bytes(t):
    return _rounded_pose(t).tobytes()




class SceneResult(dict):
    """What :meth:`Scene.solve` returns: ``result[obj]`` -> AO, and, when asked
    for, ``result.bent_normals[obj]`` -> (V, 3) float32 unit bent normals."""

    def __init__(self):
        super().__init__()
        self.bent_normals = {}


class SceneObject:
    """One object of a :class:`Scene` (returned by :meth:`Scene.add`)."""

    def __init__(self, index, vertices, faces, motion, transform, name, caps=None):
        self.index = index
        self.name = name or f"object{index}"
        self.motion = motion
        self.rest = vertices
        self.faces = faces
        self.transform = transform
        self.vertices = None          # current world positions
        # caps over its holes, as occluders (objao.hole_caps), found on the rest shape
        self.caps = caps
        self.hierarchy = build_hierarchy(occluder_vertices(caps, vertices),
                                         occluder_faces(caps, faces), closing_faces=len(faces))
        self.data = None              # refit node data, world space
        # static and rigid objects' terms are computed in their own frame, from
        # geometry fixed once, so that a term reused after a rigid motion is
        # bit for bit the term computed again
        self.rest_data = self.rest_normals = self.rest_tangents = None
        if motion != "deforming":
            self.rest_data = refit(self.hierarchy, occluder_vertices(self.caps, vertices))
            self.rest_normals = vertex_normals(vertices, faces)
            self.rest_tangents = vertex_tangents(vertices, faces, self.rest_normals)
        self.version = 0              # bumped when the shape changes (deforming)
        # the default receiver offset's scale and its float32 floor, from the
        # object's own shape: the rest shape of a static or rigid object (its
        # terms are computed in its own frame), the current one of a deforming
        # object; never from where the objects are, nor from an earlier frame
        self._corner_vertices = np.unique(faces)
        self.diagonal = self.floor = None
        if motion != "deforming":
            self._measure(vertices)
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
        if self.motion == "deforming":
            self._measure(v)
        self.data = refit(self.hierarchy, occluder_vertices(self.caps, v), self.data)
        self.normals = vertex_normals(v, self.faces)
        self.tangents = vertex_tangents(v, self.faces, self.normals)
        lo, hi = v.min(axis=0), v.max(axis=0)
        self.centre = 0.5 * (lo + hi)
        self.radius = float(np.linalg.norm(v - self.centre, axis=1).max())
        self._centre = tuple(float(c) for c in self.centre)
        self.moves = getattr(self, "moves", -1) + 1  # bumped by every placement

    def _measure(self, v):
        self.diagonal = bounding_diagonal(v)
        self.floor = offset_floor(v, v[self._corner_vertices])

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
        Receiver offset along the normals. Default: 1e-4 of each object's own
        bounding-box diagonal, as :func:`objao.ambient_occlusion` does for one
        mesh (a static or rigid object's rest shape, a deforming object's
        current one). It depends on no object's position, so a scene's AO
        depends only on its current state: solved at one pose and moved to
        another, it equals a scene built at the second pose, bit for bit.
    cull_hidden : bool
        As for :func:`objao.ambient_occlusion`, within each pair term: a far
        node of one object behind a cell that the same object already filled
        adds no cover (covers of different objects are added afterwards).
    cell_layout : (int, int), optional
        ``(rings, sectors)`` of every receiver's hemisphere cells, as for
        :func:`objao.ambient_occlusion`; each kept pair term holds that many
        float32 covers per vertex. Default: 6 x 12 for a scene of one object of
        one part (what :func:`objao.ambient_occlusion` gives it), else 4 x 12.
    hole_caps : bool
        Cap each object's holes with occluders, as :func:`objao.ambient_occlusion`
        does (off with ``max_distance``).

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
                 cull_factor=1e-3, offset=None, cull_hidden=False,
                 cell_layout=DEFAULT_CELL_LAYOUT, hole_caps=True):
        self.opening_eps = check_distance("opening_eps", opening_eps, allow_none=False)
        self._cell_layout = check_cell_layout(cell_layout)
        self._solved_rule = None
        self.cull_hidden = check_cull(cull_hidden, "hierarchy", "cells")
        self.max_distance = check_distance("max_distance", max_distance)
        self.falloff_mode = check_falloff(falloff, self.max_distance)
        self.cull_factor = float(cull_factor)
        if not (self.cull_factor >= 0):
            raise InvalidOptionError(f"cull_factor must be >= 0, got {cull_factor!r}")
        self.offset = None if offset is None else check_distance("offset", offset)
        self.hole_caps = bool(hole_caps)
        self.objects = []
        self._cache = {}
        self._hit_cache = {}
        self._rel_cache = {}
        self.stats = {}

    @property
    def cell_layout(self):
        """The cells of this scene's receivers: as given, or by its objects'
        parts (:func:`objao.kernels.auto_cell_layout`; several objects are
        several parts)."""
        return auto_cell_layout(self._cell_layout, self._parts())

    def _parts(self):
        # the scene's parts, as one mesh joining its objects would have them
        return sum(o.hierarchy.part_count for o in self.objects)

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
        t = None if transform is None else check_transform(transform)
        if t is not None and motion == "deforming":
            raise InvalidOptionError("a deforming object takes vertices, not a transform")
        obj = SceneObject(len(self.objects), v, f, motion, t, name,
                          solver_caps(v, f, self.hole_caps, self.max_distance))
        self.objects.append(obj)
        return obj

    def _object(self, obj):
        if not isinstance(obj, SceneObject) or obj.index >= len(self.objects) or \
                self.objects[obj.index] is not obj:
            raise InvalidOptionError(f"{obj!r} is not an object of this scene")
        return obj

    def update(self, obj, *, transform=None, vertices=None):
        """Move a rigid object (``transform``) or reshape a deforming one (``vertices``).

        Giving an object the pose or positions it already has changes nothing,
        so a deforming object that holds still for some frames reuses its terms.
        """
        obj = self._object(obj)
        if (transform is None) == (vertices is None):
            raise InvalidOptionError("update takes exactly one of transform= or vertices=")
        if transform is not None:
            if obj.motion != "rigid":
                raise InvalidOptionError(
                    f"{obj.name} is {obj.motion}: only rigid objects take a transform")
            transform = check_transform(transform)
            if obj.transform is not None and np.array_equal(transform, obj.transform):
                return  # the same pose again: nothing to refit, every term stays valid
            obj.transform = transform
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
            if np.array_equal(v, obj.vertices):
                # a frame where the object holds still costs nothing: its terms
                # stay valid (O(V) to check, against a refit and walks)
                return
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
            return ("pose", self._relative(a, b).tobytes())
        # a deforming object lives in world space: its shape version and the
        # other's world pose (or version) matter
        def state(o):
            if o.motion == "deforming":
                return ("v", o.version)
            t = np.eye(4) if o.transform is None else o.transform
            return ("t", _pose_bytes(t))
        return ("world", state(a), state(b))

    def _pair_key(self, a, b, memo):
        """:meth:`_key`, made once per pair and frame (offsets and terms both ask)."""
        k = ("key", a.index, b.index)
        if k not in memo:
            memo[k] = self._key(a.index, b.index)
        return memo[k]

    def _relative(self, a, b):
        """b's pose in a's frame, rounded so that poses equal up to float noise
        are equal (the key), and the geometry is made from the rounded pose.
        Kept until either object is placed again."""
        kept = self._rel_cache.get((a.index, b.index))
        if kept is not None and kept[0] == a.moves and kept[1] == b.moves:
            return kept[2]
        if a.transform is None:
            rel = np.eye(4) if b.transform is None else b.transform
        else:
            # a rigid transform's inverse is its transpose and a turned shift
            r, t = a.transform[:3, :3], a.transform[:3, 3]
            inv = np.eye(4)
            inv[:3, :3] = r.T
            inv[:3, 3] = -(r.T @ t)
            rel = inv if b.transform is None else inv @ b.transform
        rel = _rounded_pose(rel)
        self._rel_cache[a.index, b.index] = (a.moves, b.moves, rel)
        return rel

    def _geometry(self, a, b, memo):
        """Receivers (vertices, normals, tangents), occluder data and the
        occluder's bounding sphere, in the frame where the pair is computed:
        a's own for two static or rigid objects, else the world."""
        if (a.index, b.index) in memo:
            return memo[a.index, b.index]
        if a.motion != "deforming" and b.motion != "deforming":
            receivers = (a.rest, a.rest_normals, a.rest_tangents)
            if a is b or (a.transform is None and b.transform is None):
                # the same frame already: b's own fixed geometry serves
                vb, data = b.rest, b.rest_data
            else:
                rel = self._relative(a, b)
                vb = b.rest @ rel[:3, :3].T + rel[:3, 3]
                data = refit(b.hierarchy, occluder_vertices(b.caps, vb))
        else:
            receivers = (a.vertices, a.normals, a.tangents)
            vb, data = b.vertices, b.data
        lo, hi = vb.min(axis=0), vb.max(axis=0)
        centre = 0.5 * (lo + hi)
        radius = float(np.linalg.norm(vb - centre, axis=1).max())
        memo[a.index, b.index] = out = (receivers, data, centre, radius)
        return out

    @staticmethod
    def _gap(a, b):
        """Distance between the objects' bounding spheres (negative: they overlap)."""
        (ax, ay, az), (bx, by, bz) = a._centre, b._centre
        return math.sqrt((ax - bx) ** 2 + (ay - by) ** 2 + (az - bz) ** 2) - a.radius - b.radius

    def _culled(self, a, b):
        if a is b:
            return False
        gap = self._gap(a, b)
        if self.max_distance is not None and gap >= self.max_distance:
            return True
        if gap <= 0:
            return False
        # the largest form factor a sphere of radius R can have at distance d
        return (b.radius / (gap + b.radius)) ** 2 < self.cull_factor

    def _receiver_offset(self, a):
        return self.offset if self.offset is not None else RECEIVER_OFFSET * a.diagonal

    def _offsets(self, cache, stats, memo):
        """Each object's receiver offsets, clamped to half the distance to any
        surface just above a vertex (its own or another object's), as
        :func:`objao.ambient_occlusion` does within one mesh. The distances per
        pair of objects are cached under the same keys as the pair terms."""
        objs = self.objects
        fresh = {}
        out = {}
        for a in objs:
            offset = self._receiver_offset(a)
            reach = 2.0 * offset
            start = offset_search_start(offset, a.floor)
            hit = np.full(len(a.vertices), np.inf)
            for b in objs:
                if a is not b and self._gap(a, b) > reach:
                    continue
                key = self._pair_key(a, b, memo)
                cached = self._hit_cache.get((a.index, b.index)) if cache else None
                if cached is not None and cached[0] == key:
                    h = cached[1]
                else:
                    (va, na, _), data, centre, radius = self._geometry(a, b, memo)
                    # only receivers within reach of b's bounding sphere can meet it
                    h = np.full(len(va), np.inf)
                    near = np.flatnonzero(((va - centre) ** 2).sum(axis=1)
                                          <= (radius + reach) ** 2)
                    if len(near):
                        h[near] = surface_above(b.hierarchy, data, va[near], na[near], start,
                                                reach)
                    stats["hits_computed"] += 1
                fresh[(a.index, b.index)] = (key, h)
                np.minimum(hit, h, out=hit)
            out[a.index] = clamp_offsets(np.full(len(a.vertices), offset), hit, a.floor)
        if cache:
            self._hit_cache = fresh
        return out

    def _pair_points(self, a, b, offset, memo):
        """a's receivers (points, normals, tangents) and their packet order, in
        the pair's frame, with b's occluder data and the memo's key of those
        receivers."""
        (va, na, ta), data, _, _ = self._geometry(a, b, memo)
        # a's receivers are the same points for every occluder in the same
        # frame: made and ordered once a frame (the Morton order took a third
        # of a cached frame when it was made per pair)
        at = ("receivers", a.index, va is a.rest)
        if at not in memo:
            points = va + offset[:, None] * na
            memo[at] = (points, morton_order(points))
        points, order = memo[at]
        return points, na, ta, order, data, at

    def _pair_winding(self, a, b, offset, memo):
        """The winding number of b's closed parts at a's receivers."""
        points, _, _, order, data, _ = self._pair_points(a, b, offset, memo)
        return winding_numbers(b.hierarchy, data, points, opening_eps=WINDING_EPS, order=order)

    def _pair_cells(self, a, b, offset, memo, layout, splat, walked=None):
        """b's unsaturated cover of a's receivers' cells; only the receivers
        ``walked`` (indices; all if None) are walked, the others' rows are 0.
        A receiver's walk does not depend on the others walked with it."""
        points, na, ta, order, data, receivers_key = self._pair_points(a, b, offset, memo)
        limit = self.max_distance if self.max_distance is not None else 0.0
        rings, sectors = layout
        cells = np.zeros((len(points), rings * sectors), dtype=np.float32)
        if walked is not None:
            if len(walked) == 0:
                return cells
            # the same open receivers for every occluder of a in a frame:
            # gathered and ordered once
            at = ("open", receivers_key, walked.tobytes())
            if at not in memo:
                picked = points[walked]
                memo[at] = (picked, na[walked], ta[walked], morton_order(picked))
            points, na, ta, order = memo[at]
        out = np.empty((len(points), rings * sectors), dtype=np.float32)
        hierarchy_occlusion(b.hierarchy, data, points, na, opening_eps=self.opening_eps,
                            max_distance=limit, falloff_mode=self.falloff_mode,
                            visibility=VIS_CELLS, tangents=ta, cells_out=out,
                            rings=rings, sectors=sectors, cull_hidden=self.cull_hidden,
                            order=order, splat=splat)
        if walked is None:
            return out
        cells[walked] = out
        return cells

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
        bent_normals = check_flag("bent_normals", bent_normals)
        if not self.objects:
            return {}
        stats = {"pairs": 0, "computed": 0, "reused": 0, "culled": 0, "self_computed": 0,
                 "self_reused": 0, "hits_computed": 0}
        layout = self.cell_layout
        # splats as one mesh joining the objects would (kernels.cells.SPLAT_FROM)
        splat = auto_splat(self._parts())
        rule = (layout, splat)
        if rule != self._solved_rule:
            # an object added to a scene of one can change the cells and the
            # splats: terms kept with the old ones no longer add up
            self._cache = {}
            self._solved_rule = rule
        memo = {}  # pair geometry made this frame, shared by offsets and terms
        offsets = self._offsets(cache, stats, memo)
        fresh = {}
        result = SceneResult()
        capacity = cell_capacity(*layout)
        for a in self.objects:
            offset_key = offsets[a.index].tobytes()
            # the pairs' winding numbers first: a receiver inside another
            # object's closed part gets AO 0 whatever its cells hold, and
            # nothing open (its bent normal is its normal), so no pair walks it
            terms = []
            winding = np.zeros(len(a.vertices))
            for b in self.objects:
                stats["pairs"] += 1
                if self._culled(a, b):
                    stats["culled"] += 1
                    continue
                # a term also depends on the receivers' offsets, which another
                # object coming close enough to touch can clamp
                key = (self._pair_key(a, b, memo), offset_key)
                cached = self._cache.get((a.index, b.index)) if cache else None
                if cached is None or cached[0] != key:
                    cached = (key, None, self._pair_winding(a, b, offsets[a.index], memo), None)
                terms.append((b, cached))
                winding += cached[2]
            open_ = ~buried(winding)
            cover = np.zeros((len(a.vertices), len(capacity)))
            for b, (key, cells, term_winding, walked) in terms:
                # a pair's kept cells serve the receivers walked for it; those
                # left out then and open now are walked and added
                missing = open_ if walked is None else open_ & ~walked
                if cells is not None and not missing.any():
                    stats["reused"] += 1
                    if a is b:
                        stats["self_reused"] += 1
                else:
                    part = self._pair_cells(a, b, offsets[a.index], memo, layout, splat,
                                            None if missing.all() else np.flatnonzero(missing))
                    if cells is None:
                        cells, walked = part, missing
                    else:
                        cells = np.where(missing[:, None], part, cells)
                        walked = walked | missing
                    stats["computed"] += 1
                    if a is b:
                        stats["self_computed"] += 1
                fresh[(a.index, b.index)] = (key, cells, term_winding, walked)
                cover += cells
            # every object's cover in a cell counts once, up to the cell's share
            saturated = np.minimum(cover, capacity)
            out = combine_cells(saturated.sum(axis=1), winding)
            result[a] = out
            result[a.name] = out
            if bent_normals:
                open_fraction = 1.0 - saturated / capacity
                moment = open_fraction @ cell_directions(*layout)
                moment[~open_] = 0.0  # buried: nothing open, its normal
                bent = bent_normals_from_moments(moment, a.normals, a.tangents)
                result.bent_normals[a] = result.bent_normals[a.name] = bent.astype(np.float32)
        if cache:
            self._cache = fresh
        self.stats = stats
        return result
