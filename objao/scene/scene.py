"""A scene's objects and their frames: AO that computes only what changed.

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

A frame looks only at the pairs that can have changed: every pair of an
object placed since the last frame, and every other object's pairs with those
(``objao.scene.terms``). Each object keeps the sums of its terms' covers and
winding numbers in fixed point (``objao.solver.sums``: multiples of 2^-32 in
int64), so that a frame takes a changed term out of the sums and puts the new
one in exactly, in any order; an object none of whose terms changed keeps its
AO. The new terms of static and rigid pairs, of every receiving object, are
walked in one call (``objao.solver.forest``).

The cost of keeping covers is memory: a kept pair term holds its nonzero
covers (a float32 and an int64 index each: a far object fills a few of a
receiver's cells; 1.8-4.2 % of the entries on the benches), and each object
an int64 sum per cell and vertex.

:attr:`Scene.stats` counts what the last :meth:`Scene.solve` did: pair terms
computed, reused and culled (``pairs``, ``computed``, ``reused``, ``culled``,
and of them the self terms, ``self_computed``, ``self_reused``), receiver
offsets searched per pair (``hits_computed``), and receivers inside another
object's closed part, which no pair walks (``buried``). A cached frame equals
a full recompute (``solve(cache=False)``) bit for bit: terms of static and
rigid pairs are computed in the occluding object's own frame (its geometry
fixed once, the receivers moved there by the rounded relative pose that is
also their key), so a reused term is made from the same numbers as a
recomputed one.

Bent normals are opt-in (``solve(bent_normals=True)``): the open moment of
the summed, saturated cells, turned into world space. The pair terms are the
same with or without them.
"""

import numpy as np

from ..api import DEFAULT_OPENING_EPS
from ..errors import InvalidMeshError, InvalidOptionError
from ..geometry import as_vertices_faces, validate_vertices
from ..hole_caps import solver_caps
from ..kernels import auto_cell_layout, auto_splat
from ..validation import (DEFAULT_CELL_LAYOUT, check_cell_layout, check_cull, check_distance,
                          check_falloff, check_flag, check_transform)
from .objects import MOTIONS, SceneObject
from .pairs import PairSettings
from .terms import PairTerms

__all__ = ["Scene", "SceneResult"]


class SceneResult(dict):
    """What :meth:`Scene.solve` returns: ``result[obj]`` -> AO, and, when asked
    for, ``result.bent_normals[obj]`` -> (V, 3) float32 unit bent normals."""

    def __init__(self):
        super().__init__()
        self.bent_normals = {}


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

    Notes
    -----
    Every pair of objects near enough to matter is a term of its own, walked
    and kept apart. Parts that move together belong in one object: a scene of
    many touching parts, one object each, costs 2.1-2.5x one walk of the same
    parts joined into one mesh on a full recompute (assembly-60, the box of
    balls, the gearbox; ``objao bench scene --assembly``), where the joined
    mesh's tree takes a group of far parts as one node. A frame in which 3 of
    those parts moved costs 0.34-0.87x that walk.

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
        self._pairs = PairTerms()
        self.stats = {}

    @property
    def cell_layout(self):
        """The cells of this scene's receivers: as given, or by its objects'
        parts (:func:`objao.kernels.auto_cell_layout`; several objects are
        several parts)."""
        return auto_cell_layout(self._cell_layout, self._parts())

    @property
    def kept_bytes(self):
        """Memory the kept pair terms and their sums hold, in bytes (0 before a
        cached :meth:`solve`; a ``solve(cache=False)`` keeps nothing)."""
        return self._pairs.kept_bytes()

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
                 "self_reused": 0, "hits_computed": 0, "buried": 0}
        layout = self.cell_layout
        # splats as one mesh joining the objects would (kernels.cells.SPLAT_FROM)
        splat = auto_splat(self._parts())
        rule = (layout, splat)
        if rule != self._solved_rule:
            # an object added to a scene of one can change the cells and the
            # splats: terms kept with the old ones no longer add up
            self._pairs.forget()
            self._solved_rule = rule
        settings = PairSettings(self.opening_eps, self.max_distance, self.falloff_mode,
                                self.cull_factor, self.offset, self.cull_hidden, layout, splat)
        result = SceneResult()
        solved = self._pairs.solve(self.objects, settings, cache, stats, bent_normals)
        for a, (ao, bent) in zip(self.objects, solved):
            result[a] = result[a.name] = ao
            if bent_normals:
                result.bent_normals[a] = result.bent_normals[a.name] = bent
        self.stats = stats
        return result
