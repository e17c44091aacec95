"""What one object of a scene receives: its kept pair terms and their sums.

A :class:`ReceivingObject` holds, for one object, the term of every occluder
that matters to it, and the sums of their covers and winding numbers, kept in
fixed point (:mod:`objao.solver.sums`) so that a frame that changes a few terms
takes the old ones out and puts the new ones in, and still holds exactly what
adding every term afresh gives. Its AO is made from the sums only when they
changed.
"""

import numpy as np

from ..kernels import cell_directions
from ..solver import bent_normals as bent_normals_from_moments  # the option's name is taken
from ..solver import buried
from ..solver.receivers import combine_cells
from ..solver.sums import (add_quantized, add_quantized_at, dequantized, nonzero_cells,
                           saturated_occlusion)

__all__ = ["Term", "ReceivingObject"]


class Term:
    """One pair's term at the receiving object's receivers, held as its
    nonzero covers.

    ``key``: what it depends on; ``rows``: the receivers walked for it (None:
    all of them, most terms, whose rows would cost more than their covers);
    ``index``, ``values``: the flat indices (receiver * cells + cell) and the
    float32 values of its nonzero unsaturated covers, every other entry 0;
    ``winding``: ``(rows, values)`` of the receivers in the occluder's box,
    or None where the winding number is 0 at all of them.
    """

    __slots__ = ("key", "rows", "index", "values", "winding", "replaced")

    def __init__(self, key, winding):
        self.key, self.winding = key, winding
        self.rows = self.index = self.values = None
        self.replaced = None   # the term this one replaces, until its cells come

    def walked(self, count):
        """(count,) bool: the receivers walked for it."""
        if self.rows is None:
            return np.ones(count, dtype=bool)
        out = np.zeros(count, dtype=bool)
        out[self.rows] = True
        return out


class ReceivingObject:
    """One object's kept terms, their sums and what was made from them.

    After every frame each term has been walked at least at the receivers
    open then (not inside another object's closed part), and ``cover`` and
    ``winding`` hold the sums of the terms' cells and windings.
    """

    def __init__(self, obj, ncells):
        n = len(obj.rest)
        self.terms = {}                 # occluder index -> Term
        self.cover = np.zeros((n, ncells), dtype=np.int64)
        self.winding = np.zeros(n, dtype=np.int64)
        self.open = None                # (V,) bool: receivers not buried, last frame
        self.offset = None              # (V,) receiver offsets
        self.offset_version = 0         # bumped when they change: part of every key
        self.order = None               # the receivers' packet order
        self.hits = {}                  # occluder index -> (key, distances above a's vertices)
        self.moves = None               # the object's placements when last solved
        self.ao = self.bent = None
        self.changed = True             # the sums changed since ao was made

    # -- the sums ----------------------------------------------------------------

    def _add(self, term, sign, cells=True, winding=True):
        if cells and term.values is not None:
            add_quantized_at(self.cover, term.values, term.index, sign)
        if winding and term.winding is not None:
            add_quantized(self.winding, term.winding[1], term.winding[0], sign)

    def set_winding(self, b, term):
        """Term ``term`` of occluder b replaces b's kept one: its winding now,
        its cells when :meth:`set_cells` gives them (the old cells stay in the
        sum until then)."""
        old = self.terms.get(b)
        if old is not None:
            self._add(old, -1, cells=False)
            term.replaced = old
        self._add(term, 1, cells=False)
        self.terms[b] = term
        self.changed = True

    def set_cells(self, term, rows, cells):
        """A walk's cells for ``term`` at receivers ``rows``: the whole term if
        it is new this frame, else the rows its earlier walks left out."""
        rows = np.asarray(rows, dtype=np.int64)
        index, values = nonzero_cells(np.asarray(cells, dtype=np.float32), rows)
        add_quantized_at(self.cover, values, index)
        if term.values is None:
            if term.replaced is not None:
                self._add(term.replaced, -1, winding=False)
                term.replaced = None
            term.rows = None if len(rows) == len(self.cover) else rows
            term.index, term.values = index, values
        else:
            term.rows = np.concatenate([term.rows, rows])
            term.index = np.concatenate([term.index, index])
            term.values = np.concatenate([term.values, values])
        self.changed = True

    def drop(self, b):
        """Occluder b no longer matters (culled): its term leaves the sums.
        Returns whether it had one."""
        old = self.terms.pop(b, None)
        if old is None:
            return False
        self._add(old, -1)
        self.changed = True
        return True

    def kept_bytes(self, seen):
        """Bytes this object keeps: its sums and its terms' arrays (those in
        ``seen``, ids of arrays already counted, once: terms made in one frame
        share their walked rows)."""
        total = self.cover.nbytes + self.winding.nbytes
        for term in self.terms.values():
            arrays = (term.index, term.values, term.rows) + (term.winding or ())
            for arr in arrays:
                if arr is not None:
                    owner = arr if arr.base is None else arr.base
                    if id(owner) not in seen:
                        seen.add(id(owner))
                        total += owner.nbytes
        return total

    def open_receivers(self):
        """The receivers not inside another object's closed part, from the sums."""
        return ~buried(dequantized(self.winding))

    # -- what is made from the sums ------------------------------------------------

    def results(self, obj, capacity, layout, bent_normals, moved):
        """The object's AO and, if asked for, bent normals: made again only
        where the sums changed (bent normals also where the object moved, as
        they turn with it)."""
        remake_bent = bent_normals and (self.changed or moved or self.bent is None)
        if self.changed or self.ao is None:
            # every object's cover in a cell counts once, up to the cell's share
            self.ao = combine_cells(saturated_occlusion(self.cover, capacity),
                                    dequantized(self.winding))
            self.bent = None
            self.changed = False
        if remake_bent:
            saturated = np.minimum(dequantized(self.cover), capacity)
            moment = (1.0 - saturated / capacity) @ cell_directions(*layout)
            moment[~self.open] = 0.0  # buried: nothing open, its normal
            self.bent = bent_normals_from_moments(moment, obj.normals,
                                                  obj.tangents).astype(np.float32)
        # copies: the kept ones serve the next frame
        return self.ao.copy(), (self.bent.copy() if bent_normals else None)
