"""Rigid pieces inside a deforming mesh, and the terms they keep.

In a skinned mesh most vertices follow one bone: those whose dominant weight
reaches a threshold form that bone's rigid piece, and so do the triangles whose
three corners ride it. What a piece's own occluders do to a receiver on the
same piece does not change while the piece moves rigidly (the receiver, its
normal, its tangent and the occluders move together), so that term, the cover
of the receiver's hemisphere cells, is computed once (:data:`OWN_PIECE` walk,
rest pose) and each frame walks only the other occluders (:data:`OTHER_PIECES`):
the covers are added before the cells saturate, as a :class:`objao.Scene` adds
the terms of its objects. Receivers on no piece (blended regions) walk
everything.

The tree is the mesh's; a node knows which pieces' occluders it holds (a bit
each, :func:`node_piece_masks`), so a walk leaves out a node that holds only
what it leaves out, and opens one that holds both kinds.
"""
import numpy as np

from .._numba import jit_parallel, jit_serial, prange
from .lanes import ALL_PIECES, OTHER_PIECES, OWN_PIECE

__all__ = ["MAX_PIECES", "ALL_PIECES", "OTHER_PIECES", "OWN_PIECE", "rigid_pieces",
           "triangle_pieces", "node_piece_masks", "occlusion_with_kept"]

# a bit per piece in an int64 node mask, bit 63 for occluders riding none
MAX_PIECES = 63
_NO_PIECE_BIT = np.int64(-(2 ** 63))  # bit 63


def rigid_pieces(weights, threshold):
    """Each vertex's rigid piece: its dominant bone where that bone's weight is
    at least ``threshold``, else -1. Bones are renumbered by how many vertices
    ride them, and only the ``MAX_PIECES`` largest form pieces."""
    weights = np.asarray(weights, dtype=np.float64)
    bone = np.argmax(weights, axis=1)
    dominant = weights[np.arange(len(weights)), bone]
    rigid = dominant >= threshold
    counts = np.bincount(bone[rigid], minlength=weights.shape[1])
    rank = np.argsort(-counts, kind="stable")
    piece_of_bone = np.full(weights.shape[1], -1, dtype=np.int64)
    kept = rank[:MAX_PIECES][counts[rank[:MAX_PIECES]] > 0]
    piece_of_bone[kept] = np.arange(len(kept))
    out = np.where(rigid, piece_of_bone[bone], -1)
    bone_of_piece = kept.astype(np.int64)
    return out.astype(np.int64), bone_of_piece


def triangle_pieces(faces, vertex_piece):
    """A triangle's piece: its corners' when all three ride the same one, else -1."""
    p = vertex_piece[np.asarray(faces)]
    same = (p[:, 0] == p[:, 1]) & (p[:, 1] == p[:, 2])
    return np.where(same, p[:, 0], -1).astype(np.int64)


def node_piece_masks(hierarchy, tri_piece):
    """Per node, a bit for each piece whose triangles it holds (bit 63: a
    triangle on no piece); ``tri_piece`` in the tree's triangle order."""
    h = hierarchy
    tri_piece = np.ascontiguousarray(tri_piece, dtype=np.int64)
    mask = np.zeros(h.node_count, dtype=np.int64)
    _fold_masks(h.child_start, h.child_count, h.tri_start, h.tri_count, tri_piece, mask)
    return mask


@jit_serial
def _fold_masks(child_start, child_count, tri_start, tri_count, tri_piece, mask):
    # children follow parents in breadth-first order: fold them in from the end
    for node in range(child_start.shape[0] - 1, -1, -1):
        m = np.int64(0)
        if child_count[node] == 0:
            for i in range(tri_start[node], tri_start[node] + tri_count[node]):
                p = tri_piece[i]
                m |= (np.int64(1) << np.int64(p)) if p >= 0 else _NO_PIECE_BIT
        else:
            for c in range(child_start[node], child_start[node] + child_count[node]):
                m |= mask[c]
        mask[node] = m


@jit_parallel
def _occlusion_with_kept(cover, kept, reused, capacity, out):
    for r in prange(cover.shape[0]):
        total = 0.0
        for c in range(cover.shape[1]):
            # float32 + float32, as the covers are kept
            x = cover[r, c] + kept[r, c] if reused[r] else cover[r, c]
            total += min(np.float64(x), capacity[c])
        out[r] = total


def occlusion_with_kept(cover, kept, reused, capacity):
    """Each receiver's occlusion from a frame's walk of the other pieces
    (``cover``, float32 ``(V, C)``) and, where it ``reused`` them, its kept
    own-piece covers (``kept``): ``sum_c min(cover_c + kept_c, capacity_c)``
    in one pass. The same as adding the kept rows into ``cover`` and
    saturating it in numpy, to the rounding of the sum's order, without the
    gathered rows and the two ``(V, C)`` float64 temporaries (about 2 ms of
    an elephant frame)."""
    out = np.empty(len(cover))
    if len(cover):
        _occlusion_with_kept(cover, kept, np.ascontiguousarray(reused, dtype=np.bool_),
                             np.ascontiguousarray(capacity, dtype=np.float64), out)
    return out
