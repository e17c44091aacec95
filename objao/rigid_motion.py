"""Rigid pieces of a deforming mesh found from its positions alone.

A point cache (PC2, MDD, a sequence of meshes) holds positions, not bones.
Where parts of the mesh still move rigidly (a character's torso, the links of
a machine, the wheels of a vehicle), their vertices keep their distances to
one another in every frame: one rotation and translation takes the rest pose
of all of them to each frame. :func:`find_rigid_pieces` finds such groups of
vertices; :func:`fit_pieces` fits each group's motion in one frame (least
squares, Kabsch) and says how far its vertices stray from it. A solver keeps
what a piece does to its own receivers while the piece stays rigid, as it does
for the rigid pieces of a skinned mesh (:mod:`objao.solver.pieces`).

Takes the solver's packet order (for its seeds) and its limit on pieces.
"""
import collections

import numpy as np

from ._numba import jit_serial
from .errors import InvalidMeshError
from .solver.packets import morton_order
from .solver.pieces import MAX_PIECES

__all__ = ["find_rigid_pieces", "fit_pieces", "RIGID_TOLERANCE", "MAX_RIGID_PIECES"]

# how far (over the rest pose's bounding diagonal) a piece's vertices may lie
# from its rigid fit and still count as riding it. On the elephant clip's
# frames given as positions 1e-5 / 1e-4 / 1e-3 found 43 / 46 / 50 % of the
# vertices on pieces (session 14); at 1e-4 the AO is 0.0004 from a full walk
# on average (README "Rigid pieces found in the positions")
RIGID_TOLERANCE = 1e-4
# a piece is a bit in the solver's int64 node masks (bit 63: no piece)
MAX_RIGID_PIECES = MAX_PIECES
_SEED_SIZE = 32           # vertices of a seed group, neighbours along a Morton curve
_SMALLEST_SEED = 4        # a seed halved no further (three points fix a motion)
_SAMPLE_FRAMES = 32       # frames a search looks at, evenly spread over the clip
# a search admits vertices within this share of the tolerance, so that the
# frames it did not look at stay within the whole (the solver checks each)
_SEARCH_SHARE = 0.5


def _fit(rest, frames):
    """The least-squares rigid motion of ``rest`` (n, 3) onto each of
    ``frames`` (F, n, 3): rotations (F, 3, 3) and translations (F, 3)."""
    cp = rest.mean(axis=0)
    cq = frames.mean(axis=1)
    h = np.einsum("ni,fnj->fij", rest - cp, frames - cq[:, None, :])
    return _rotations_of(h, cp, cq)


def _rotations_of(h, cp, cq):
    """Kabsch's rotation from cross-covariances ``h`` (K, 3, 3) and the
    translation that takes centroids ``cp`` (K, 3) or (3,) to ``cq`` (K, 3)."""
    u, _, vt = np.linalg.svd(h)
    # a reflection is no motion: flip the axis of the smallest singular value
    d = np.sign(np.linalg.det(np.einsum("kji,klj->kil", vt, u)))
    d = np.where(d == 0.0, 1.0, d)
    vt = vt.copy()
    vt[:, 2, :] *= d[:, None]
    rot = np.einsum("kji,klj->kil", vt, u)
    t = cq - np.einsum("kij,kj->ki", rot, np.broadcast_to(cp, cq.shape))
    return rot, t


def _strays(rot, t, rest, frames):
    """Each vertex's largest distance over the frames from the motion (rot, t)."""
    out = np.empty(len(rest))
    _strays_kernel(np.ascontiguousarray(rot), np.ascontiguousarray(t),
                   np.ascontiguousarray(rest), np.ascontiguousarray(frames), out)
    return out


@jit_serial(inline=True)
def _stray2(rot, t, k, rest, i, x, y, z):
    """Squared distance from (x, y, z) to where motion ``k`` (rot, t) takes
    rest vertex ``i``."""
    d2 = 0.0
    for a, target in enumerate((x, y, z)):
        moved = (rot[k, a, 0] * rest[i, 0] + rot[k, a, 1] * rest[i, 1]
                 + rot[k, a, 2] * rest[i, 2] + t[k, a])
        d2 += (moved - target) ** 2
    return d2


@jit_serial
def _strays_kernel(rot, t, rest, frames, out):
    # a loop, not numpy: the (F, V, 3) temporaries of the expression made a
    # search on igea's 134k vertices take minutes
    for i in range(rest.shape[0]):
        worst = 0.0
        for f in range(frames.shape[0]):
            worst = max(worst, _stray2(rot, t, f, rest, i, frames[f, i, 0], frames[f, i, 1],
                                       frames[f, i, 2]))
        out[i] = np.sqrt(worst)


def _checked_frames(rest, frames):
    rest = np.asarray(rest, dtype=np.float64)
    frames = np.asarray(frames, dtype=np.float64)
    if rest.ndim != 2 or rest.shape[1] != 3:
        raise InvalidMeshError(f"rest vertices must have shape (V, 3), got {rest.shape}")
    if frames.ndim == 2:
        frames = frames[None]
    if frames.ndim != 3 or frames.shape[1:] != rest.shape:
        raise InvalidMeshError(f"frames must have shape (F, {len(rest)}, 3) like the rest pose, "
                               f"got {frames.shape}")
    if not (np.isfinite(rest).all() and np.isfinite(frames).all()):
        raise InvalidMeshError("rest vertices and frames must be finite (found NaN or inf)")
    return rest, frames


def find_rigid_pieces(rest_vertices, frames, *, tolerance=RIGID_TOLERANCE, min_vertices=16,
                      max_frames=_SAMPLE_FRAMES):
    """Groups of vertices that move rigidly together from the rest pose to
    every frame.

    Seeds are runs of neighbouring vertices (along a Morton curve over the
    rest pose; one that does not move rigidly is halved, down to 4); a seed
    whose vertices one rigid motion per frame takes to the frames (none
    strays further than ``tolerance`` times the rest pose's
    bounding diagonal; half of that here, so that frames not looked at stay
    within it) gathers every vertex not yet in a piece that rides the same
    motions, is fitted again on all of them, and becomes a piece if it
    holds ``min_vertices``. A piece need not be connected: whatever moves as
    one is one. At most :data:`MAX_RIGID_PIECES`, the largest.

    Parameters
    ----------
    rest_vertices : (V, 3) array_like
    frames : (F, V, 3) array_like
        Positions of the same vertices; ``max_frames`` of them, evenly spread,
        are looked at. A solver checks every frame it solves again
        (:func:`fit_pieces`), so a piece that bends in a frame not looked at
        here costs that frame its reuse, never its accuracy.
    tolerance : float
        Over the rest pose's bounding diagonal.

    Returns
    -------
    (V,) int64
        Each vertex's piece, 0 the largest, or -1 for a vertex on none.
    """
    rest, frames = _checked_frames(rest_vertices, frames)
    if not np.isfinite(tolerance) or tolerance < 0.0:
        raise InvalidMeshError(f"tolerance must be a finite number >= 0, got {tolerance}")
    if len(frames) > max_frames:
        frames = frames[np.linspace(0, len(frames) - 1, max_frames).round().astype(np.int64)]
    n = len(rest)
    label = np.full(n, -1, dtype=np.int64)
    if n == 0:
        return label
    reach = _SEARCH_SHARE * tolerance * float(np.linalg.norm(rest.max(axis=0) - rest.min(axis=0)))
    order = morton_order(rest)
    free = np.ones(n, dtype=bool)
    # vertices whose group was too small for a piece seed nothing again (they
    # may still join a piece that another seed grows)
    tried = np.zeros(n, dtype=bool)
    sizes = []
    # seeds in Morton order; one that does not move rigidly (it straddles two
    # pieces, or a blended region) is tried again as its two halves
    seeds = collections.deque((s, min(_SEED_SIZE, n - s)) for s in range(0, n, _SEED_SIZE))
    while seeds:
        start, length = seeds.popleft()
        seed = order[start:start + length]
        seed = seed[free[seed] & ~tried[seed]]
        if len(seed) < _SMALLEST_SEED:
            continue
        rot, t = _fit(rest[seed], frames[:, seed])
        if _strays(rot, t, rest[seed], frames[:, seed]).max() > reach:
            if length >= 2 * _SMALLEST_SEED:
                half = length // 2
                seeds.extendleft(((start + half, length - half), (start, half)))
            continue
        members = free & (_strays(rot, t, rest, frames) <= reach)
        if members.sum() > len(seed):
            # fitted again on all of them: the seed's few vertices fix the
            # motion less well than the whole piece does
            rot, t = _fit(rest[members], frames[:, members])
            members = free & (_strays(rot, t, rest, frames) <= reach)
        if members.sum() >= max(min_vertices, _SMALLEST_SEED):
            label[members] = len(sizes)
            sizes.append(int(members.sum()))
            free &= ~members
        else:
            tried |= members
    # the largest first, and no more than the node masks hold
    rank = np.argsort(-np.asarray(sizes, dtype=np.int64), kind="stable")
    new = np.full(len(sizes) + 1, -1, dtype=np.int64)
    kept = rank[:MAX_RIGID_PIECES]
    new[kept] = np.arange(len(kept))
    return new[label]  # label -1 reads new[-1], which is -1


def fit_pieces(rest_vertices, vertices, vertex_piece, count):
    """Each piece's least-squares rigid motion from the rest pose to one frame.

    Returns rotations ``(count, 3, 3)``, translations ``(count, 3)`` and each
    piece's largest stray: how far its farthest vertex lies from where the
    motion takes it (0 for a piece with no vertices, whose motion is the
    identity). The sums and the strays are compiled loops over the vertices
    (a frame's fit, in numpy, was 1.5 ms of an elephant frame).
    """
    rest = np.ascontiguousarray(rest_vertices, dtype=np.float64)
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    piece = np.ascontiguousarray(vertex_piece, dtype=np.int64)
    size = np.zeros(count)
    cp = np.zeros((count, 3))
    cq = np.zeros((count, 3))
    h = np.zeros((count, 3, 3))
    _piece_moments(rest, v, piece, size, cp, cq, h)
    rot, t = _rotations_of(h, cp, cq)
    empty = size == 0
    rot[empty] = np.eye(3)
    t[empty] = 0.0
    stray = np.zeros(count)
    _piece_strays(rest, v, piece, rot, t, stray)
    return rot, t, stray


@jit_serial
def _piece_moments(rest, v, piece, size, cp, cq, h):
    """Each piece's vertex count, centroids at rest and in the frame, and
    cross-covariance about them (two passes: about the centroids, not the
    origin, so that a small piece far from it keeps its digits)."""
    for i in range(piece.shape[0]):
        p = piece[i]
        if p < 0:
            continue
        size[p] += 1.0
        for k in range(3):
            cp[p, k] += rest[i, k]
            cq[p, k] += v[i, k]
    for p in range(size.shape[0]):
        if size[p] > 0.0:
            for k in range(3):
                cp[p, k] /= size[p]
                cq[p, k] /= size[p]
    for i in range(piece.shape[0]):
        p = piece[i]
        if p < 0:
            continue
        for a in range(3):
            for b in range(3):
                h[p, a, b] += (rest[i, a] - cp[p, a]) * (v[i, b] - cq[p, b])


@jit_serial
def _piece_strays(rest, v, piece, rot, t, stray):
    """Each piece's largest distance from a vertex to where (rot, t) takes its rest position."""
    for i in range(piece.shape[0]):
        p = piece[i]
        if p < 0:
            continue
        stray[p] = max(stray[p], np.sqrt(_stray2(rot, t, p, rest, i, v[i, 0], v[i, 1],
                                                 v[i, 2])))
