"""A scene's frame: the pair terms it changed, made, and the sums they go into.

:class:`PairTerms` keeps a :class:`~.receiving.ReceivingObject` per object
(its terms and their sums) from the last cached frame. A frame visits only
the pairs that can have changed: every pair of an object that moved (or is
new, or whose receiver offsets changed), and for every other object the pairs
with an occluder that moved. The others keep their terms without a look,
and an object none of whose terms changed keeps its AO. Their new terms of
static and rigid occluders, of every receiving object, are walked in one
call of the forest of those objects' trees.
"""

import numpy as np

from ..api import RECEIVER_OFFSET
from ..geometry import clamp_offsets
from ..kernels import cell_capacity
from ..solver import VIS_CELLS, hierarchy_occlusion
from ..solver.forest import Forest, forest_pair_cells, placed_receivers
from ..solver.packets import morton_order
from .pairs import PairKeys, culled, gaps
from .placement import (far_from_boxes, fixed, in_pair_frame, pair_receivers, pair_winding,
                        surface_distances, world_point)
from .receiving import ReceivingObject, Term

__all__ = ["PairTerms", "FOREST_RECEIVERS"]

#: The most receivers one forest walk of a frame takes (summed over its pairs).
FOREST_RECEIVERS = 1 << 20


def _limit(settings):
    return settings.max_distance if settings.max_distance is not None else 0.0


class PairTerms:
    """The kept terms of a scene's objects, and the frames that update them.

    ``solve`` gives every object's AO (and bent normals) for the current
    frame; with ``cache`` it starts from, and updates, the terms of the last
    cached frame, else it makes every term afresh and keeps nothing. Both give
    the same numbers, bit for bit.
    """

    def __init__(self):
        self.receiving = {}          # object index -> ReceivingObject (last cached frame)
        self.keys = PairKeys()
        self._forest_of = None       # (members, Forest, object index -> tree)
        self._rest_of = None         # (members, the members' rest receivers joined, first rows)

    def forget(self):
        """Drop the kept terms (the cells or the splat rule changed)."""
        self.receiving = {}

    def kept_bytes(self):
        """Bytes held by the kept terms and sums."""
        seen = set()
        return sum(rec.kept_bytes(seen) for rec in self.receiving.values())

    def solve(self, objects, settings, cache, stats, bent_normals):
        """Each object's (AO, bent normals or None) for the frame, in order."""
        state = self.receiving if cache else {}
        try:
            return _Frame(self, objects, settings, state, stats).solve(bent_normals)
        except BaseException:
            # a frame cut short leaves sums half updated: start afresh next time
            if cache:
                self.receiving = {}
            raise

    # -- fixed geometry, shared by every frame -------------------------------------

    def forest(self, objects):
        """The static and rigid objects' fixed trees as one forest, and each
        one's tree in it; made again when objects are added."""
        members = tuple(o.index for o in objects if fixed(o))
        if self._forest_of is None or self._forest_of[0] != members:
            forest = Forest([(objects[i].hierarchy, objects[i].rest_data) for i in members])
            self._forest_of = (members, forest, {i: k for k, i in enumerate(members)})
        return self._forest_of[1], self._forest_of[2]

    def rest_receivers(self, objects):
        """The static and rigid objects' rest vertices, normals and tangents
        joined, and where each one's rows start."""
        members = tuple(o.index for o in objects if fixed(o))
        if self._rest_of is None or self._rest_of[0] != members:
            parts = [objects[i] for i in members]
            first = np.cumsum([0] + [len(o.rest) for o in parts])
            joined = tuple(np.ascontiguousarray(np.concatenate([getattr(o, name) for o in parts]),
                                                dtype=np.float64)
                           for name in ("rest", "rest_normals", "rest_tangents"))
            self._rest_of = (members, joined, dict(zip(members, first[:-1].tolist())))
        return self._rest_of[1], self._rest_of[2]


class _Frame:
    """One frame of :meth:`PairTerms.solve`."""

    def __init__(self, terms, objects, settings, state, stats):
        self.terms, self.keys, self.objects = terms, terms.keys, objects
        self.settings, self.stats = settings, stats
        self.centres = np.array([o._centre for o in objects], dtype=np.float64)
        self.radii = np.array([o.radius for o in objects], dtype=np.float64)
        # each occluder's root box, as the spheres round it in the world: as
        # a static or rigid receiver's pairs see it (its own frame's box,
        # placed), and as a deforming one's do (the world box)
        self._box_world = None
        own = np.array([world_point(o, o.rest_data.box[0, :3], True) if fixed(o) else
                        o.data.box[0, :3] for o in objects]).reshape(-1, 3)
        half = np.array([(o.rest_data if fixed(o) else o.data).box[0, 3:]
                         for o in objects]).reshape(-1, 3)
        self.box_fixed = (own, np.linalg.norm(half, axis=1))
        ncells = settings.layout[0] * settings.layout[1]
        self.recs = [state.get(o.index) or state.setdefault(o.index, ReceivingObject(o, ncells))
                     for o in objects]
        # an object placed since the last frame (or new to it): every pair
        # with it may have changed; no other pair can have
        self.moved_index = np.array([o.index for o, r in zip(objects, self.recs)
                                     if r.moves != o.moves], dtype=np.int64)
        self._gaps = {}

    @property
    def box_world(self):
        """The world boxes, for a deforming receiver's pairs (made when one asks)."""
        if self._box_world is None:
            world = np.array([o.data.box[0] for o in self.objects],
                             dtype=np.float64).reshape(-1, 6)
            self._box_world = (world[:, :3], np.linalg.norm(world[:, 3:], axis=1))
        return self._box_world

    def touched(self, whole):
        """Which objects a frame must visit: those it looks at whole, and those
        with a moved occluder that matters to them now (not culled, or within
        reach of their offset search) or did last frame (a kept term or
        distance to take out). Each test is the one :meth:`pairs` and
        :meth:`offsets` make, for all objects at once: an object left out would
        have had nothing to do (300 rigid objects, 3 moving: most of them)."""
        visit = np.array(whole, dtype=bool)
        moved = self.moved_index
        rest = np.flatnonzero(~visit)
        if len(moved) == 0 or len(rest) == 0:
            return visit
        s = self.settings
        r = self.radii[moved]
        distance = gaps(self.centres[rest], self.radii[rest], self.centres[moved], r)
        matters = ~culled(distance.ravel(), np.tile(r, len(rest)), s).reshape(distance.shape)
        offset = np.array([self.offset(self.objects[i]) for i in rest.tolist()])
        matters |= distance <= 2.0 * offset[:, None]
        visit[rest] = matters.any(axis=1)
        for k in np.flatnonzero(~visit[rest]).tolist():
            rec = self.recs[rest[k]]
            visit[rest[k]] = any(b in rec.terms or b in rec.hits for b in moved.tolist())
        return visit

    def offset(self, a):
        """a's receiver offset before any clamp: the scene's, else 1e-4 of a's diagonal."""
        s = self.settings
        return s.offset if s.offset is not None else RECEIVER_OFFSET * a.diagonal

    def gaps(self, a, cand, whole):
        """:func:`gaps` of a and the occluders ``cand`` (``candidates(whole)``),
        made once a frame for the offsets and the pairs both."""
        key = (a.index, whole)
        if key not in self._gaps:
            k = [a.index]
            self._gaps[key] = gaps(self.centres[k], self.radii[k], self.centres[cand],
                                   self.radii[cand])[0]
        return self._gaps[key]

    def candidates(self, whole):
        """The occluders whose pair with an object may have changed: all of
        them (``whole``: it moved, or its offsets changed), else those moved."""
        return np.arange(len(self.objects)) if whole else self.moved_index

    def solve(self, bent_normals):
        objects, recs, stats = self.objects, self.recs, self.stats
        whole = [r.moves != a.moves for a, r in zip(objects, recs)]
        visit = self.touched(whole)
        for a, rec, w in zip(objects, recs, whole):
            if visit[a.index] and self.offsets(a, rec, w):
                whole[a.index] = True
        walks = []
        for a, rec, w in zip(objects, recs, whole):
            if visit[a.index] or w:
                walks += self.pairs(a, rec, w)
        self.walk(walks)
        capacity = cell_capacity(*self.settings.layout)
        out = []
        n = len(objects)
        for a, rec in zip(objects, recs):
            stats["pairs"] += n
            stats["culled"] += n - len(rec.terms)
            stats["reused"] += len(rec.terms)
            stats["self_reused"] += a.index in rec.terms
            stats["buried"] += len(rec.open) - int(rec.open.sum())
            out.append(rec.results(a, capacity, self.settings.layout, bent_normals,
                                   rec.moves != a.moves))
            rec.moves = a.moves
        stats["computed"] = len(walks)
        stats["reused"] -= len(walks)
        stats["self_computed"] = sum(a is b for a, _, b, _, _ in walks)
        stats["self_reused"] -= stats["self_computed"]
        return out

    # -- receiver offsets ------------------------------------------------------------

    def offsets(self, a, rec, whole):
        """a's receiver offsets, clamped to half the distance to any surface
        just above a vertex (its own or another object's), as
        :func:`objao.ambient_occlusion` does within one mesh; the distances per
        pair are kept under the pair's key. Returns whether they changed (every
        term of a depends on them)."""
        offset = self.offset(a)
        reach = 2.0 * offset
        cand = self.candidates(whole)
        hits = {} if whole else dict(rec.hits)
        changed = whole or rec.offset is None
        near = self.gaps(a, cand, whole) <= reach
        self.keys.prepare(a, [self.objects[i] for i in cand[near].tolist()])
        for b_index, is_near in zip(cand.tolist(), near.tolist()):
            b = self.objects[b_index]
            if not (is_near or a is b):
                changed |= hits.pop(b_index, None) is not None
                continue
            key = self.keys.key(a, b)
            kept = rec.hits.get(b_index)
            if kept is not None and kept[0] == key:
                hits[b_index] = kept
                continue
            hits[b_index] = (key, surface_distances(self.keys, a, b, offset, reach))
            changed = True
            self.stats["hits_computed"] += 1
        rec.hits = hits
        if not changed:
            return False
        hit = np.full(len(a.vertices), np.inf)
        for _, h in hits.values():
            np.minimum(hit, h, out=hit)
        new = clamp_offsets(np.full(len(a.vertices), offset), hit, a.floor)
        moved_shape = not fixed(a) and rec.moves != a.moves
        if rec.offset is not None and np.array_equal(new, rec.offset) and not moved_shape:
            return False
        rec.offset = new
        rec.offset_version += 1
        # one packet order for a's receivers in every pair, made in a's own
        # frame (a rigid motion keeps the packets close)
        own = (a.rest, a.rest_normals) if fixed(a) else (a.vertices, a.normals)
        rec.order = morton_order(own[0] + new[:, None] * own[1])
        return True

    # -- which terms change --------------------------------------------------------------

    def pairs(self, a, rec, whole):
        """Visit a's pairs with the occluders ``candidates(whole)``: a culled pair's term
        leaves the sums, a pair whose key changed gets a new term (its winding
        now), and the walks that a's new terms and open receivers call for
        (``(a, rec, b, term, rows)``, rows in packet order)."""
        new, dropped = [], False
        cand = self.candidates(whole)
        if len(cand):
            cull = culled(self.gaps(a, cand, whole), self.radii[cand], self.settings)
            cull[cand == a.index] = False
            centres, radii = self.box_fixed if fixed(a) else self.box_world
            outside = far_from_boxes(a, float(rec.offset.max(initial=0.0)), centres[cand],
                                     radii[cand])
            self.keys.prepare(a, [self.objects[i] for i in cand[~cull].tolist()])
            for b_index, c, out in zip(cand.tolist(), cull.tolist(), outside.tolist()):
                if c:
                    dropped |= rec.drop(b_index)
                    continue
                b = self.objects[b_index]
                key = (self.keys.key(a, b), rec.offset_version)
                kept = rec.terms.get(b_index)
                if kept is not None and kept.key == key:
                    continue
                term = Term(key, None if out else pair_winding(self.keys, a, rec, b))
                rec.set_winding(b_index, term)
                new.append((b, term))
        open_ = rec.open_receivers() if (new or dropped or rec.open is None) else rec.open
        walks = []
        if rec.open is not None and (open_ & ~rec.open).any():
            # receivers left out before (inside another object) and open now:
            # each kept term is walked there and added
            fresh = {id(t) for _, t in new}
            for b_index, term in rec.terms.items():
                missing = (open_ & ~term.walked(len(open_))) if id(term) not in fresh else None
                if missing is not None and missing.any():
                    walks.append((a, rec, self.objects[b_index], term,
                                  rec.order[missing[rec.order]]))
        rec.open = open_
        rows = rec.order if open_.all() else rec.order[open_[rec.order]]
        walks += [(a, rec, b, term, rows) for b, term in new]
        return walks

    # -- the walks ------------------------------------------------------------------------

    def walk(self, walks):
        """Walk every pair's receivers and put the cells into the sums."""
        together = [w for w in walks if in_pair_frame(w[0], w[2]) and len(w[4])]
        picked = {id(w) for w in together}
        for w, cells in zip(together, self.terms_walked_together(together)):
            w[1].set_cells(w[3], w[4], cells)
        for w in walks:
            if id(w) not in picked:
                a, rec, b, term, rows = w
                w[1].set_cells(term, rows, self.cells_alone(a, rec, b, rows))

    def cells_alone(self, a, rec, b, rows):
        """b's unsaturated cover of a's receivers ``rows``, a walk of b's tree alone."""
        s = self.settings
        rings, sectors = s.layout
        out = np.zeros((len(rows), rings * sectors), dtype=np.float32)
        if len(rows) == 0:
            return out
        points, normals, tangents = pair_receivers(self.keys, a, b, rec.offset, rows)
        data = b.rest_data if in_pair_frame(a, b) else b.data
        hierarchy_occlusion(b.hierarchy, data, points, normals, opening_eps=s.opening_eps,
                            max_distance=_limit(s), falloff_mode=s.falloff_mode,
                            visibility=VIS_CELLS, tangents=tangents, cells_out=out,
                            rings=rings, sectors=sectors, cull_hidden=s.cull_hidden,
                            order=np.arange(len(rows)), splat=s.splat)
        return out

    def terms_walked_together(self, walks):
        """:meth:`cells_alone` of every static or rigid pair in ``walks``, in as
        few walks of their forest as :data:`FOREST_RECEIVERS` allows: the same,
        bit for bit, without a call per pair (about 40 us each)."""
        if not walks:
            return []
        s = self.settings
        forest, tree_of = self.terms.forest(self.objects)
        (rest, normals, tangents), first = self.terms.rest_receivers(self.objects)
        offsets = np.concatenate([self.recs[i].offset for i in first])
        rows = [first[a.index] + r for a, _, _, _, r in walks]
        poses = np.stack([self.keys.receiver_pose(a, b) for a, _, b, _, _ in walks])
        counts = np.array([len(r) for r in rows], dtype=np.int64)
        ends = np.cumsum(counts)
        out = []
        begin = 0
        while begin < len(walks):
            # at least one pair a call, then as many as fit
            taken = ends[begin] - counts[begin]
            end = max(begin + 1, int(np.searchsorted(ends, taken + FOREST_RECEIVERS, "right")))
            points = placed_receivers(rest, normals, tangents, offsets,
                                      np.concatenate(rows[begin:end]),
                                      np.repeat(np.arange(end - begin), counts[begin:end]),
                                      poses[begin:end])
            cells = forest_pair_cells(forest, [tree_of[w[2].index] for w in walks[begin:end]],
                                      *points, counts[begin:end],
                                      opening_eps=s.opening_eps, rings=s.layout[0],
                                      sectors=s.layout[1], splat=s.splat,
                                      max_distance=_limit(s), falloff_mode=s.falloff_mode,
                                      cull_hidden=s.cull_hidden)
            # views: a term keeps copies of its nonzero entries only
            out += np.split(cells, np.cumsum(counts[begin:end])[:-1])
            begin = end
        return out

