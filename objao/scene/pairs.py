"""A scene's pair terms: what one object does to another's receivers, kept between frames.

A pair term of receiving object a and occluding object b holds b's
unsaturated cover of a's hemisphere cells and b's winding number at a's
receivers. It is kept under the key of what it depends on (:meth:`PairTerms.key`)
and reused while the key stays. :class:`PairTerms` also keeps, under the same
keys, the distances to the surfaces just above a's vertices that clamp its
receiver offsets, and the rounded relative poses of rigid pairs.
"""

import math
from collections import namedtuple

import numpy as np

from ..api import RECEIVER_OFFSET, WINDING_EPS
from ..geometry import clamp_offsets, offset_search_start
from ..solver import VIS_CELLS, buried, hierarchy_occlusion, surface_above, winding_numbers
from ..solver.forest import Forest, forest_cells
from ..solver.packets import morton_order
from .objects import pose_bytes, rounded_pose

__all__ = ["PairTerms", "PairSettings", "ObjectCover", "outside_box", "gap", "culled"]

#: What every pair term of a frame is computed with (from the scene's options).
PairSettings = namedtuple("PairSettings", "opening_eps max_distance falloff_mode cull_factor "
                                          "offset cull_hidden layout splat")

#: One receiving object in a frame: the summed unsaturated covers of all its pairs,
#: the summed winding numbers, and which receivers are open (not buried).
ObjectCover = namedtuple("ObjectCover", "cover winding open")


def outside_box(points, data):
    """Whether every point lies outside the occluder's box (its root's, ``data.box[0]``).

    There every closed part of the occluder has winding number exactly 0: the
    winding walk adds nothing at points outside the box of a part, or of a
    node above parts, and the root's box holds them all.
    """
    centre, half = data.box[0, :3], data.box[0, 3:]
    return not (np.abs(points - centre) <= half).all(axis=1).any()


def gap(a, b):
    """Distance between the objects' bounding spheres (negative: they overlap)."""
    (ax, ay, az), (bx, by, bz) = a._centre, b._centre
    return math.sqrt((ax - bx) ** 2 + (ay - by) ** 2 + (az - bz) ** 2) - a.radius - b.radius


def culled(a, b, settings):
    """Whether b is too far from a to matter: beyond ``max_distance``, or
    its bounding sphere's largest form factor below ``cull_factor``."""
    if a is b:
        return False
    distance = gap(a, b)
    if settings.max_distance is not None and distance >= settings.max_distance:
        return True
    if distance <= 0:
        return False
    # the largest form factor a sphere of radius R can have at distance d
    return (b.radius / (distance + b.radius)) ** 2 < settings.cull_factor


#: The most receivers (summed over its trees) one forest walk of a scene takes.
FOREST_RECEIVERS = 1 << 20


def _limit(settings):
    return settings.max_distance if settings.max_distance is not None else 0.0


class PairTerms:
    """The kept pair terms, hit distances and relative poses of a scene's objects.

    A frame goes :meth:`offsets` first (every object's clamped receiver
    offsets), then :meth:`cover` for each receiving object, then
    :meth:`finish` (the terms made or used this frame replace the kept ones,
    or are dropped).
    ``memo`` is a dict made per frame: geometry shared within it.
    """

    def __init__(self):
        self.terms = {}       # (a, b) -> (key, cells, winding, walked receivers)
        self._fresh = {}
        self._hits = {}       # (a, b) -> (key, distances to the surface above a's vertices)
        self._relative = {}   # (a, b) -> (a.moves, b.moves, b's rounded pose in a's frame)
        self._forest_of = None  # (members, Forest, object index -> tree)

    def forget(self):
        """Drop the kept terms (the cells or the splat rule changed)."""
        self.terms = {}

    def finish(self, keep):
        """The terms of the frame just solved become the kept ones (``keep``),
        or are dropped."""
        if keep:
            self.terms = self._fresh
        self._fresh = {}

    # -- what a term depends on ------------------------------------------------

    def key(self, a, b, memo):
        """What the term of (a, b) depends on, made once per pair and frame: it
        is reused while this stays the same."""
        k = ("key", a.index, b.index)
        if k not in memo:
            memo[k] = self._key(a, b)
        return memo[k]

    def _key(self, a, b):
        if a is b:
            # self-occlusion: invariant under the object's own rigid motion
            return ("self", a.version)
        if a.motion != "deforming" and b.motion != "deforming":
            return ("pose", self.relative_pose(a, b).tobytes())
        # a deforming object lives in world space: its shape version and the
        # other's world pose (or version) matter
        def state(o):
            if o.motion == "deforming":
                return ("v", o.version)
            t = np.eye(4) if o.transform is None else o.transform
            return ("t", pose_bytes(t))
        return ("world", state(a), state(b))

    def relative_pose(self, a, b):
        """b's pose in a's frame, rounded so that poses equal up to float noise
        are equal (the key), and the geometry is made from the rounded pose.
        Kept until either object is placed again."""
        kept = self._relative.get((a.index, b.index))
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
        rel = rounded_pose(rel)
        self._relative[a.index, b.index] = (a.moves, b.moves, rel)
        return rel

    # -- the geometry a term is made from ----------------------------------------

    def geometry(self, a, b, memo):
        """Receivers (vertices, normals, tangents), occluder data and the
        occluder's bounding sphere, in the frame where the pair is computed:
        b's own for two static or rigid objects (a's receivers are moved
        there, b's fixed geometry serves: no refit per pair), else the world."""
        if (a.index, b.index) in memo:
            return memo[a.index, b.index]
        if a.motion != "deforming" and b.motion != "deforming":
            receivers = (a.rest, a.rest_normals, a.rest_tangents)
            if not (a is b or (a.transform is None and b.transform is None)):
                # a's pose in b's frame, made from the rounded relative pose (the
                # key), so that a term computed again is made from the same numbers
                rel = self.relative_pose(a, b)
                r = rel[:3, :3].T
                shift = -(r @ rel[:3, 3])
                receivers = (a.rest @ r.T + shift, a.rest_normals @ r.T, a.rest_tangents @ r.T)
            out = (receivers, b.rest_data, b.rest_centre, b.rest_radius)
        else:
            out = ((a.vertices, a.normals, a.tangents), b.data, b.centre, b.radius)
        memo[a.index, b.index] = out
        return out

    @staticmethod
    def receiver_offset(a, settings):
        return settings.offset if settings.offset is not None else RECEIVER_OFFSET * a.diagonal

    def offsets(self, objects, settings, cache, stats, memo):
        """Each object's receiver offsets, clamped to half the distance to any
        surface just above a vertex (its own or another object's), as
        :func:`objao.ambient_occlusion` does within one mesh. The distances per
        pair of objects are kept under the same keys as the pair terms."""
        fresh = {}
        out = {}
        for a in objects:
            offset = self.receiver_offset(a, settings)
            reach = 2.0 * offset
            start = offset_search_start(offset, a.floor)
            hit = np.full(len(a.vertices), np.inf)
            for b in objects:
                if a is not b and gap(a, b) > reach:
                    continue
                key = self.key(a, b, memo)
                kept = self._hits.get((a.index, b.index)) if cache else None
                if kept is not None and kept[0] == key:
                    h = kept[1]
                else:
                    (va, na, _), data, centre, radius = self.geometry(a, b, memo)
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
            self._hits = fresh
        return out

    def _points(self, a, b, offset, memo):
        """a's receivers (points, normals, tangents) in the pair's frame, their
        packet order, b's occluder data and the memo's key of a's receivers."""
        (va, na, ta), data, _, _ = self.geometry(a, b, memo)
        at = ("receivers", a.index, a.motion != "deforming" and b.motion != "deforming")
        if at not in memo:
            # one packet order for a's receivers in every pair of a frame, made
            # in a's own frame (the Morton order took a third of a cached frame
            # when it was made per pair); a rigid motion keeps the packets close
            own = (a.rest, a.rest_normals) if at[2] else (a.vertices, a.normals)
            memo[at] = morton_order(own[0] + offset[:, None] * own[1])
        if (at, b.index) not in memo:
            memo[at, b.index] = va + offset[:, None] * na
        return memo[at, b.index], na, ta, memo[at], data, at

    def _winding(self, a, b, offset, memo):
        """The winding number of b's closed parts at a's receivers."""
        points, _, _, order, data, _ = self._points(a, b, offset, memo)
        # a pair with none of a's receivers in b's box needs no walk (the box
        # of balls as 35 objects: 1033 of its 1225 pairs, each a call of
        # 0.07-0.5 ms)
        if outside_box(points, data):
            return np.zeros(len(points))
        return winding_numbers(b.hierarchy, data, points, opening_eps=WINDING_EPS, order=order)

    def _walked(self, a, b, offset, memo, walked):
        """a's receivers ``walked`` (indices; all if None) in the pair's frame:
        points, normals, tangents, their packet order, and b's occluder data."""
        points, na, ta, order, data, receivers_key = self._points(a, b, offset, memo)
        if walked is None:
            return points, na, ta, order, data
        # the same open receivers for every occluder of a in a frame: ordered once
        at = ("open", receivers_key, walked.tobytes())
        if at not in memo:
            memo[at] = np.argsort(np.argsort(order)[walked], kind="stable")
        return points[walked], na[walked], ta[walked], memo[at], data

    def _cells(self, a, b, offset, memo, settings, walked=None):
        """b's unsaturated cover of a's receivers' cells; only the receivers
        ``walked`` (indices; all if None) are walked, the others' rows are 0.
        A receiver's walk does not depend on the others walked with it."""
        rings, sectors = settings.layout
        cells = np.zeros((len(a.vertices), rings * sectors), dtype=np.float32)
        if walked is not None and len(walked) == 0:
            return cells
        points, na, ta, order, data = self._walked(a, b, offset, memo, walked)
        out = cells if walked is None else np.empty((len(points), rings * sectors),
                                                     dtype=np.float32)
        hierarchy_occlusion(b.hierarchy, data, points, na, opening_eps=settings.opening_eps,
                            max_distance=_limit(settings), falloff_mode=settings.falloff_mode,
                            visibility=VIS_CELLS, tangents=ta, cells_out=out,
                            rings=rings, sectors=sectors, cull_hidden=settings.cull_hidden,
                            order=order, splat=settings.splat)
        if walked is not None:
            cells[walked] = out
        return cells

    def _forest(self, objects):
        """The static and rigid objects' fixed trees as one forest, and each
        one's tree in it; made again when objects are added."""
        members = tuple(o.index for o in objects if o.motion != "deforming")
        if self._forest_of is None or self._forest_of[0] != members:
            forest = Forest([(objects[i].hierarchy, objects[i].rest_data) for i in members])
            self._forest_of = (members, forest, {i: k for k, i in enumerate(members)})
        return self._forest_of[1], self._forest_of[2]

    def _cells_together(self, a, occluders, objects, offset, memo, settings, walked=None):
        """:meth:`_cells` of several static or rigid occluders of a (a static or
        rigid object too) in one walk of their forest: the same, bit for bit,
        without a call per pair (about 40 us each)."""
        rings, sectors = settings.layout
        out = {b.index: np.zeros((len(a.vertices), rings * sectors), dtype=np.float32)
               for b in occluders}
        if walked is not None and len(walked) == 0:
            return out
        forest, tree_of = self._forest(objects)
        receivers = len(a.vertices) if walked is None else len(walked)
        # at most FOREST_RECEIVERS receivers a call, all trees together: the
        # receivers are copied once per tree into the call
        step = max(1, FOREST_RECEIVERS // receivers)
        for first in range(0, len(occluders), step):
            chunk = occluders[first:first + step]
            seen = [self._walked(a, b, offset, memo, walked) for b in chunk]
            covers = forest_cells(forest, [tree_of[b.index] for b in chunk],
                                  np.stack([v[0] for v in seen]), np.stack([v[1] for v in seen]),
                                  np.stack([v[2] for v in seen]), seen[0][3],
                                  opening_eps=settings.opening_eps, rings=rings,
                                  sectors=sectors, splat=settings.splat,
                                  max_distance=_limit(settings),
                                  falloff_mode=settings.falloff_mode,
                                  cull_hidden=settings.cull_hidden)
            for b, cover in zip(chunk, covers):
                if walked is None:
                    out[b.index] = cover
                else:
                    out[b.index][walked] = cover
        return out

    # -- a receiving object's frame ------------------------------------------------

    def cover(self, a, objects, offset, settings, cache, stats, memo):
        """The pairs' summed covers and winding numbers at a's receivers
        (offsets ``offset``), each pair's term kept or made anew.

        The windings come first: a receiver inside another object's closed part
        gets AO 0 whatever its cells hold, and nothing open (its bent normal is
        its normal), so no pair walks it.
        """
        offset_key = offset.tobytes()
        terms = []
        winding = np.zeros(len(a.vertices))
        for b in objects:
            stats["pairs"] += 1
            if culled(a, b, settings):
                stats["culled"] += 1
                continue
            # a term also depends on the receivers' offsets, which another
            # object coming close enough to touch can clamp
            key = (self.key(a, b, memo), offset_key)
            kept = self.terms.get((a.index, b.index)) if cache else None
            if kept is None or kept[0] != key:
                kept = (key, None, self._winding(a, b, offset, memo), None)
            terms.append((b, kept))
            winding += kept[2]
        open_ = ~buried(winding)
        stats["buried"] += len(open_) - int(open_.sum())
        # summed in float32, as the terms are kept: a float32 term added to a
        # float64 sum costs 5x as much (27 against 6 us for 600 x 48 cells),
        # and was a quarter of a cached frame of the 31-object bench
        cover = np.zeros((len(a.vertices), settings.layout[0] * settings.layout[1]),
                         dtype=np.float32)
        walked_open = None if open_.all() else np.flatnonzero(open_)
        # the new terms of static and rigid occluders (the pair computed in the
        # occluder's fixed frame), all of a's open receivers each: one walk
        together = {}
        if a.motion != "deforming":
            fresh = [b for b, kept in terms if kept[1] is None and b.motion != "deforming"]
            if len(fresh) > 1:
                together = self._cells_together(a, fresh, objects, offset, memo, settings,
                                                walked_open)
        for b, (key, cells, term_winding, walked) in terms:
            # a pair's kept cells serve the receivers walked for it; those
            # left out then and open now are walked and added
            missing = open_ if walked is None else open_ & ~walked
            if cells is not None and not missing.any():
                stats["reused"] += 1
                if a is b:
                    stats["self_reused"] += 1
            else:
                part = together.get(b.index) if cells is None else None
                if part is None:
                    part = self._cells(a, b, offset, memo, settings,
                                       None if missing.all() else np.flatnonzero(missing))
                if cells is None:
                    cells, walked = part, missing
                else:
                    cells = np.where(missing[:, None], part, cells)
                    walked = walked | missing
                stats["computed"] += 1
                if a is b:
                    stats["self_computed"] += 1
            self._fresh[(a.index, b.index)] = (key, cells, term_winding, walked)
            cover += cells
        return ObjectCover(cover, winding, open_)
