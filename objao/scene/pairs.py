"""A scene's pairs of objects: which matter, and what a pair's term depends on.

A pair term of receiving object a and occluding object b holds b's
unsaturated cover of a's hemisphere cells and b's winding number at a's
receivers (:mod:`.receiving` keeps them, :mod:`.terms` makes them). This
module decides which pairs are too far apart to matter, and the key of what a
term depends on (:class:`PairKeys`): it is reused while its key stays.
"""

from collections import namedtuple

import numpy as np

from .objects import pose_bytes, rounded_pose

__all__ = ["PairSettings", "PairKeys", "outside_box", "gaps", "culled", "IDENTITY_POSE"]

#: What every pair term of a frame is computed with (from the scene's options).
PairSettings = namedtuple("PairSettings", "opening_eps max_distance falloff_mode cull_factor "
                                          "offset cull_hidden layout splat")

#: A receiver's pose in its own frame (3 x 4: rotation, shift).
IDENTITY_POSE = np.eye(4)[:3]


def outside_box(points, data):
    """Whether every point lies outside the occluder's box (its root's, ``data.box[0]``).

    There every closed part of the occluder has winding number exactly 0: the
    winding walk adds nothing at points outside the box of a part, or of a
    node above parts, and the root's box holds them all.
    """
    centre, half = data.box[0, :3], data.box[0, 3:]
    return not (np.abs(points - centre) <= half).all(axis=1).any()


def gaps(centres, radii, others, other_radii):
    """Distances between bounding spheres (``centres`` (K, 3), ``radii`` (K,))
    and others ((M, 3), (M,)), (K, M), negative where they overlap. One
    expression for one pair or many, element by element, so that a frame's
    test of all objects at once decides as each object's own test does."""
    x, y, z = (centres[:, k, None] for k in range(3))
    return (np.sqrt((others[None, :, 0] - x) ** 2 + (others[None, :, 1] - y) ** 2
                    + (others[None, :, 2] - z) ** 2)
            - other_radii[None, :] - radii[:, None])


def culled(distance, radii, settings):
    """Which occluders (bounding spheres ``radii`` at ``distance`` from the
    receiving object's) are too far to matter: beyond ``max_distance``, or their
    sphere's largest form factor below ``cull_factor``. An overlapping pair
    (distance <= 0) always matters."""
    out = np.zeros(len(distance), dtype=bool)
    if settings.max_distance is not None:
        out |= distance >= settings.max_distance
    apart = distance > 0
    # the largest form factor a sphere of radius R can have at distance d
    out[apart] |= (radii[apart] / (distance[apart] + radii[apart])) ** 2 < settings.cull_factor
    return out


def _relative(ta, tbs):
    """Each b's pose in a's frame from their world poses ``tbs`` (K, 4, 4)
    (``ta`` None: the identity)."""
    if ta is None:
        return tbs.copy()
    # a rigid transform's inverse is its transpose and a turned shift; the
    # sums written out, so that a pose's numbers do not depend on the others
    # made with it (as a matrix product's blocking might)
    rt = ta[:3, :3].T
    rel = np.zeros(tbs.shape)
    rel[:, 3, 3] = 1.0
    rel[:, :3, :3] = _turned(rt, tbs[:, :3, :3])
    rel[:, :3, 3] = _turned(rt, (tbs[:, :3, 3] - ta[:3, 3])[:, :, None])[:, :, 0]
    return rel


def _turned(r, m):
    """``r @ m[k]`` for each k: r (3, 3), m (K, 3, J)."""
    return (r[None, :, 0, None] * m[:, None, 0, :] + r[None, :, 1, None] * m[:, None, 1, :]
            + r[None, :, 2, None] * m[:, None, 2, :])


class PairKeys:
    """What the term of (a, b) depends on, and b's rounded pose in a's frame."""

    def __init__(self):
        # (a, b) -> (a.moves, b.moves, b's rounded pose in a's frame, a's in b's)
        self._relative = {}

    def key(self, a, b):
        """The term of (a, b) is reused while this stays the same."""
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
            return ("t", pose_bytes(np.eye(4) if o.transform is None else o.transform))
        return ("world", state(a), state(b))

    def prepare(self, a, occluders):
        """Make b's rounded pose in a's frame, and a's in b's, for every static
        or rigid b of ``occluders`` whose kept one is out of date, together.
        Kept until either object is placed again."""
        if a.motion == "deforming":
            return
        todo = [b for b in occluders
                if b is not a and b.motion != "deforming" and self._current(a, b) is None]
        if not todo:
            return
        world = np.stack([np.eye(4) if b.transform is None else b.transform for b in todo])
        # rounded so that poses equal up to float noise are equal (the key),
        # and the geometry is made from the rounded pose
        rel = rounded_pose(_relative(a.transform, world))
        # a's pose in b's frame (3 x 4), where the pair is computed
        r = np.transpose(rel[:, :3, :3], (0, 2, 1))
        shift = -(r[:, :, 0] * rel[:, None, 0, 3] + r[:, :, 1] * rel[:, None, 1, 3]
                  + r[:, :, 2] * rel[:, None, 2, 3])
        placed = np.concatenate([r, shift[:, :, None]], axis=2)
        identity = a.transform is None
        for b, m, p in zip(todo, rel, placed):
            pose = IDENTITY_POSE if identity and b.transform is None else p
            self._relative[a.index, b.index] = (a.moves, b.moves, m, pose)

    def _current(self, a, b):
        """The kept poses of (a, b) while neither has moved since, else None."""
        kept = self._relative.get((a.index, b.index))
        return kept if kept is not None and kept[0] == a.moves and kept[1] == b.moves else None

    def _kept(self, a, b):
        kept = self._current(a, b)
        if kept is None:
            self.prepare(a, (b,))
            kept = self._relative[a.index, b.index]
        return kept

    def relative_pose(self, a, b):
        """b's pose in a's frame, rounded (see :meth:`prepare`)."""
        return np.eye(4) if a is b else self._kept(a, b)[2]

    def receiver_pose(self, a, b):
        """a's pose in b's frame (3 x 4), where a static or rigid pair is
        computed: made from the rounded relative pose (the key), so that a term
        computed again is made from the same numbers."""
        return IDENTITY_POSE if a is b else self._kept(a, b)[3]
