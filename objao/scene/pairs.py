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


def gaps(a, centres, radii):
    """Distances between a's bounding sphere and those given (negative: they overlap)."""
    (x, y, z), d = a._centre, centres
    return (np.sqrt((d[:, 0] - x) ** 2 + (d[:, 1] - y) ** 2 + (d[:, 2] - z) ** 2)
            - radii - a.radius)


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


def _relative(ta, tb):
    """b's pose in a's frame from their world poses (None: the identity)."""
    if ta is None:
        return np.eye(4) if tb is None else tb
    # a rigid transform's inverse is its transpose and a turned shift
    rt = ta[:3, :3].T
    rel = np.zeros((4, 4))
    rel[3, 3] = 1.0
    if tb is None:
        rel[:3, :3] = rt
        rel[:3, 3] = -(rt @ ta[:3, 3])
    else:
        rel[:3, :3] = rt @ tb[:3, :3]
        rel[:3, 3] = rt @ (tb[:3, 3] - ta[:3, 3])
    return rel


class PairKeys:
    """What the term of (a, b) depends on, and b's rounded pose in a's frame."""

    def __init__(self):
        self._relative = {}   # (a, b) -> (a.moves, b.moves, b's rounded pose in a's frame)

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

    def relative_pose(self, a, b):
        """b's pose in a's frame, rounded so that poses equal up to float noise
        are equal (the key), and the geometry is made from the rounded pose.
        Kept until either object is placed again."""
        kept = self._relative.get((a.index, b.index))
        if kept is not None and kept[0] == a.moves and kept[1] == b.moves:
            return kept[2]
        rel = rounded_pose(_relative(a.transform, b.transform))
        self._relative[a.index, b.index] = (a.moves, b.moves, rel)
        return rel

    def receiver_pose(self, a, b):
        """a's pose in b's frame (3 x 4), where a static or rigid pair is
        computed: made from the rounded relative pose (the key), so that a term
        computed again is made from the same numbers."""
        if a is b or (a.transform is None and b.transform is None):
            return IDENTITY_POSE
        rel = self.relative_pose(a, b)
        r = rel[:3, :3].T
        return np.concatenate([r, -(r @ rel[:3, 3])[:, None]], axis=1)
