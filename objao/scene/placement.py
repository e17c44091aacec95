"""A receiving object's receivers in a pair's frame, and which of them can meet the occluder.

A static or rigid pair is computed in the occluder's own frame, the
receivers placed there by the rounded relative pose; a pair with a deforming
object in the world. The inside test and the offset search need only the
receivers that can meet the occluder (within the sphere round its box, or
within reach of its bounding sphere): tests in the world find them first,
with a margin for the rounding between the world and the pair's frame, and
only those are placed. A receiver's winding number and surface distance do
not depend on the other points walked with it, so this changes nothing.
"""

import numpy as np

from ..api import WINDING_EPS
from ..geometry import offset_search_start
from ..solver import surface_above, winding_numbers
from ..solver.forest import placed_receivers
from .pairs import outside_box

__all__ = ["fixed", "in_pair_frame", "near_sphere", "far_from_boxes", "pair_receivers",
           "surface_distances", "pair_winding"]


def fixed(o):
    """Whether the object's terms are computed in its own frame (static, rigid)."""
    return o.motion != "deforming"


def in_pair_frame(a, b):
    """Whether the pair is computed in the occluder's own frame."""
    return fixed(a) and fixed(b)


def world_point(b, local, pair_frame):
    """A point of b's frame in the world (``local`` is already there unless
    the pair is computed in b's frame)."""
    if pair_frame and b.transform is not None:
        return b.transform[:3, :3] @ local + b.transform[:3, 3]
    return np.asarray(local, dtype=np.float64)


def near_sphere(points, centre, radius):
    """Which world points may lie within ``radius`` of ``centre`` once placed
    in the pair's frame: a test in the world, with a margin for the rounding
    between the world and the pair's frame (the pose is rounded to 1e-10)."""
    margin = 1e-6 * (radius + float(np.abs(centre).max()) + float(np.abs(points).max(initial=0.0)))
    d = points - centre
    return (d[:, 0] ** 2 + d[:, 1] ** 2 + d[:, 2] ** 2) <= (radius + margin + 1e-12) ** 2


def far_from_boxes(a, offset, centres, radii):
    """Which boxes (the world centres and radii of their spheres) a's receivers
    (its vertices pushed off by at most ``offset``) all lie beyond, so outside
    them: a test in the world, before a's receivers are placed in a pair's
    frame, with a margin for the rounding between the two."""
    (x, y, z), c = a._centre, centres
    distance = np.sqrt((c[:, 0] - x) ** 2 + (c[:, 1] - y) ** 2 + (c[:, 2] - z) ** 2)
    reach = a.radius + offset + radii
    # the rounding of a pose grows with the coordinates, not with the objects
    scale = np.abs(c).max(axis=1, initial=0.0) + max(abs(x), abs(y), abs(z))
    return distance > reach + 1e-6 * (reach + scale) + 1e-12


def pair_receivers(keys, a, b, offset, rows):
    """a's receivers ``rows``, pushed off along their normals by ``offset``
    (one per vertex of a), as the pair is computed: points, normals, tangents
    in b's frame for a static or rigid pair, else in the world."""
    if in_pair_frame(a, b):
        return placed_receivers(a.rest, a.rest_normals, a.rest_tangents, offset, rows,
                                np.zeros(len(rows), dtype=np.int64),
                                keys.receiver_pose(a, b)[None])
    return (a.vertices[rows] + offset[rows, None] * a.normals[rows], a.normals[rows],
            a.tangents[rows])


def surface_distances(keys, a, b, offset, reach):
    """Distances from a's vertices to b's surface just above them (inf where none)."""
    start = offset_search_start(offset, a.floor)
    pair_frame = in_pair_frame(a, b)
    data, centre, radius = ((b.rest_data, b.rest_centre, b.rest_radius) if pair_frame
                            else (b.data, b.centre, b.radius))
    h = np.full(len(a.vertices), np.inf)
    # only receivers within reach of b's bounding sphere can meet it: found
    # in the world first, so that only those are placed in b's frame
    rows = np.flatnonzero(near_sphere(a.vertices, world_point(b, centre, pair_frame),
                                      radius + reach))
    if len(rows) == 0:
        return h
    va, na, _ = pair_receivers(keys, a, b, np.zeros(len(a.vertices)), rows)
    near = ((va - centre) ** 2).sum(axis=1) <= (radius + reach) ** 2
    if near.any():
        h[rows[near]] = surface_above(b.hierarchy, data, va[near], na[near], start, reach)
    return h


def pair_winding(keys, a, rec, b):
    """The winding number of b's closed parts at a's receivers in b's box
    ``(rows, values)``, or None where there are none: elsewhere it is 0
    (the walk adds nothing outside a part's box, or a node's above parts,
    and the root's box holds them all). The caller has already left out the
    occluders whose box a's bounding sphere does not reach (:func:`far_from_boxes`)."""
    offset = float(rec.offset.max(initial=0.0))
    pair_frame = in_pair_frame(a, b)
    data = b.rest_data if pair_frame else b.data
    box = data.box[0]
    # the receivers that can lie in b's box, found in the world and then
    # placed in b's frame; a receiver's winding number does not depend on
    # the others walked with it
    near = near_sphere(a.vertices, world_point(b, box[:3], pair_frame),
                       float(np.linalg.norm(box[3:])) + offset)
    if not near.any():
        return None
    rows = rec.order[near[rec.order]]
    points, normals, _ = pair_receivers(keys, a, b, rec.offset, rows)
    # a pair with none of a's receivers in b's box needs no walk (the box
    # of balls as 35 objects: 1033 of its 1225 pairs, each a call of
    # 0.07-0.5 ms)
    if outside_box(points, data):
        return None
    # an object's own closed part: a receiver whose ray along its normal
    # escapes lies outside it, unwalked, as objao.ambient_occlusion does
    return rows, winding_numbers(b.hierarchy, data, points, opening_eps=WINDING_EPS,
                                 order=np.arange(len(rows)),
                                 directions=normals if a is b else None)
