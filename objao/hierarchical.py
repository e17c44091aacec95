"""The hierarchy's solver for one mesh topology, solved again for each frame.

:class:`HierarchicalAO` builds the occluder tree once and, per frame, refits
it (O(N)) and walks it. Given skinning weights or rigid pieces found in the
frames, it keeps what each rigid piece does to its own receivers and walks
only the rest per frame (:mod:`objao.piece_frames`).
"""
import numpy as np

from .errors import InvalidMeshError, InvalidOptionError
from .geometry import (as_vertices_faces, used_vertices, validate_normals, validate_vertices,
                       vertex_normals)
from .hierarchy import build_hierarchy, refit
from .hole_caps import occluder_faces, occluder_vertices, solver_caps
from .kernels import auto_cell_layout
from .piece_frames import PieceFrames, checked_pieces
from .rigid_motion import RIGID_TOLERANCE
from .skinning import validate_bone_matrices, validate_skin_weights
from .solver import VIS_CELLS, VIS_SUM, buried, hierarchy_occlusion, winding_numbers
from .solver import bent_normals as solver_bent_normals  # the argument's name is taken
from .solver.packets import morton_order, order_of_subset
from .solver.pieces import rigid_pieces
from .solver.receivers import (WINDING_EPS, combine_cells, default_offset, prepare_receivers,
                               tree_hits)
from .solver.winding import escape_reach
from .validation import (DEFAULT_CELL_LAYOUT, DEFAULT_OPENING_EPS, check_bent, check_fraction,
                         check_nonnegative, checked_solver_settings)

__all__ = ["HierarchicalAO", "node_average"]


class HierarchicalAO(PieceFrames):
    """AO of one mesh topology, solved again for each new set of positions.

    The occluder hierarchy is built once in the constructor; each call of
    :meth:`solve` refits it to the given positions (O(N)) and walks it.

    Parameters
    ----------
    vertices : (V, 3) array_like
        Rest positions (they also serve as the first frame).
    faces : (F, 3) array_like of int
    opening_eps, visibility, max_distance, falloff, offset, cull_hidden, cell_layout
        As for :func:`ambient_occlusion`.
    weights : (V, B) array_like, optional
        Skinning weights (``vertices`` the rest pose). Then ``solve(bone_matrices=B)``
        poses the mesh by linear blend skinning, and what each rigid piece (the
        vertices whose dominant weight reaches ``rigid_weight``, and the
        triangles on them) does to its own receivers is computed once and kept:
        each frame walks only the other occluders (visibility ``"cells"``).
    rigid_weight : float
        The dominant weight at which a vertex rides its bone rigidly. Below 1
        a kept term is the rest pose's while the vertex moves a little apart
        from its bone (README: the error it costs on the elephant clip).
    pieces : (V,) array_like of int, optional
        Rigid pieces for frames given as positions (a point cache): each
        vertex's piece, -1 for none, as :func:`objao.find_rigid_pieces` finds
        them from the frames. Then each ``solve(vertices)`` fits every
        piece's rigid motion from the rest pose (least squares); a piece whose
        vertices all lie within ``rigid_tolerance`` of that motion keeps what
        it does to its own receivers, as with ``weights``, and the other
        pieces' receivers walk everything that frame. Frames solved with
        ``normals`` given walk everything.
    rigid_tolerance : float
        How far a piece's vertices may stray from its fitted motion, over the
        rest pose's bounding diagonal, for its kept terms to be used.
    hole_caps : bool
        Cap the mesh's holes with occluders (:mod:`objao.hole_caps`), as
        :func:`ambient_occlusion` does. Found once, on the rest positions;
        the caps follow the rims in every frame. Off with ``max_distance``
        and with ``visibility="bunnell"``.

    Examples
    --------
    >>> solver = HierarchicalAO(rest_vertices, faces)      # doctest: +SKIP
    >>> for frame in frames:                               # doctest: +SKIP
    ...     ao = solver.solve(frame)
    >>> skinned = HierarchicalAO(rest_vertices, faces, weights=w)      # doctest: +SKIP
    >>> for bones in bone_matrices:                                    # doctest: +SKIP
    ...     ao = skinned.solve(bone_matrices=bones)
    >>> pieces = objao.find_rigid_pieces(rest_vertices, frames)        # doctest: +SKIP
    >>> cached = HierarchicalAO(rest_vertices, faces, pieces=pieces)   # doctest: +SKIP
    >>> for frame in frames:                                           # doctest: +SKIP
    ...     ao = cached.solve(frame)
    """

    def __init__(self, vertices, faces, *, opening_eps=DEFAULT_OPENING_EPS, visibility="cells",
                 max_distance=None, falloff="step", offset=None, zone=0.1, cull_hidden=False,
                 cell_layout=DEFAULT_CELL_LAYOUT, weights=None, rigid_weight=0.99,
                 pieces=None, rigid_tolerance=RIGID_TOLERANCE, hole_caps=True):
        self.vertices, self.faces = as_vertices_faces(vertices, faces)
        settings = checked_solver_settings(opening_eps=opening_eps, visibility=visibility,
                                            max_distance=max_distance, falloff=falloff,
                                            offset=offset, cull_hidden=cull_hidden,
                                            cell_layout=cell_layout)
        self.opening_eps = settings["opening_eps"]
        self.visibility = settings["visibility"]
        self.cull_hidden = settings["cull_hidden"]
        self.cell_layout = settings["cell_layout"]
        self.max_distance = settings["max_distance"]
        self.falloff_mode = settings["falloff_mode"]
        self.offset = settings["offset"]
        self.zone = float(zone)
        self.caps = solver_caps(self.vertices, self.faces, hole_caps, self.max_distance,
                                self.visibility)
        self._occluder_faces = occluder_faces(self.caps, self.faces)
        self.hierarchy = build_hierarchy(occluder_vertices(self.caps, self.vertices),
                                         self._occluder_faces, closing_faces=len(self.faces))
        self.cell_layout = auto_cell_layout(self.cell_layout, self.hierarchy.part_count)
        self._corner_vertices = used_vertices(self.faces, len(self.vertices))
        self._data = None
        self.last_visits = None
        self.last_exact = None
        self._last = None   # (vertices, normals given, settings, result) of the last solve
        self.weights = None
        self.rigid_weight = None
        self.rigid_tolerance = None
        self._pieces = None
        self.last_reuse = None         # share of receivers that used kept terms last frame
        self.last_rigid_pieces = None  # pieces that stayed rigid in the last fitted frame
        if weights is not None and pieces is not None:
            raise InvalidOptionError("give weights= (skinned frames) or pieces= (frames as "
                                     "positions), not both")
        if weights is not None:
            w = validate_skin_weights(weights, len(self.vertices))
            self.rigid_weight = check_fraction("rigid_weight", rigid_weight)
            vertex_piece, bones = rigid_pieces(w, self.rigid_weight)
            self.weights = w
            self._set_pieces(vertex_piece, "weights", bones=bones)
        elif pieces is not None:
            self.rigid_tolerance = check_nonnegative("rigid_tolerance", rigid_tolerance)
            self._set_pieces(checked_pieces(pieces, len(self.vertices)), "pieces",
                             tolerance=self.rigid_tolerance)

    def _walk(self, points, normals, tangents, vis, data, bent=None, cells_out=None,
              node_weight=None, tri_weight=None, pieces=None, order=None):
        stats = {}
        occ, visits = hierarchy_occlusion(
            self.hierarchy, data, points, normals, opening_eps=self.opening_eps, zone=self.zone,
            max_distance=self.max_distance if self.max_distance is not None else 0.0,
            falloff_mode=self.falloff_mode, visibility=vis, node_weight=node_weight,
            tri_weight=tri_weight, tangents=tangents, rings=self.cell_layout[0],
            sectors=self.cell_layout[1], bent=bent, cells_out=cells_out,
            cull_hidden=self.cull_hidden and vis == VIS_CELLS, pieces=pieces, order=order,
            stats=stats)
        self.last_visits = visits
        self.last_exact = stats["walk"].exact
        return occ

    def _open_walk(self, points, normals, tangents, data, order, winding, bent):
        """The cells' walk of the receivers that the inside test leaves open.

        A receiver inside another closed part (its inside factor 0) gets AO 0
        whatever its cells hold, and nothing open: its walk is left out, its
        occlusion read as 0 and its open moment (``bent``) as 0, so that its
        bent normal is its normal. The other receivers' AO and bent normals are
        the same to the last bit (the walk of a receiver does not depend on the
        others in its packet). Left out: assembly-60 40 % of the receivers,
        the gearbox 17 %, the box of balls 14 %.
        """
        walked = np.flatnonzero(~buried(winding))
        if len(walked) == len(points):
            return self._walk(points, normals, tangents, VIS_CELLS, data, bent=bent,
                              order=order)
        occlusion = np.zeros(len(points))
        visits = np.zeros(len(points), dtype=np.int64)
        exact = np.zeros(len(points), dtype=np.int64)
        if bent is not None:
            bent[:] = 0.0
        if len(walked):
            open_bent = None if bent is None else np.empty((len(walked), 3))
            occlusion[walked] = self._walk(points[walked], normals[walked], tangents[walked],
                                           VIS_CELLS, data, bent=open_bent,
                                           order=order_of_subset(order, walked, len(points)))
            visits[walked] = self.last_visits
            exact[walked] = self.last_exact
            if bent is not None:
                bent[walked] = open_bent
        self.last_visits, self.last_exact = visits, exact
        return occlusion

    def solve(self, vertices=None, normals=None, bent_normals=False, bone_matrices=None):
        """AO for positions ``vertices`` (default: the rest positions), or for
        the pose of ``bone_matrices`` ((B, 3, 4) or (B, 4, 4); needs ``weights``).

        With ``bent_normals=True`` (visibility ``"cells"`` only) the unit bent
        normals come too, as for :func:`ambient_occlusion`.

        The same positions (and normals) as the last call give its result again
        without a walk: a held pose in an animation costs an O(V) comparison.

        Returns
        -------
        (V,) float32, or a tuple with the (V, 3) float32 bent normals
        """
        bent_normals = check_bent(bent_normals, "hierarchy", self.visibility)
        if bone_matrices is not None:
            if self._pieces is None:
                raise InvalidOptionError("bone_matrices pose a skinned mesh: give the solver "
                                         "weights= first")
            if vertices is not None or normals is not None:
                raise InvalidOptionError("give either bone_matrices or vertices (and normals), "
                                         "not both")
            return self._skinned_solve(validate_bone_matrices(bone_matrices,
                                                              self.weights.shape[1]),
                                       bent_normals)
        if vertices is None:
            vertices = self.vertices
        else:
            vertices = validate_vertices(vertices)
            if len(vertices) != len(self.vertices):
                raise _frame_size_error(len(vertices), len(self.vertices))
        if normals is not None:
            normals = validate_normals(normals, len(vertices))
        last = self._last
        settings = (self.opening_eps, self.visibility, self.max_distance, self.falloff_mode,
                    self.offset, self.zone, self.cull_hidden, self.cell_layout, bent_normals)
        if (last is not None and last[2] == settings and np.array_equal(last[0], vertices)
                and _same_or_both_none(last[1], normals)):
            # the frame of the last call again (a held pose): its result, not a walk
            return _copied(last[3])
        given_normals = None if normals is None else normals.copy()
        if self._pieces is not None and self.weights is None and normals is None:
            result = self._fitted_solve(vertices, bent_normals)
            self._last = (np.array(vertices, copy=True), None, settings, _copied(result))
            return result
        if normals is None:
            normals = vertex_normals(vertices, self.faces)
        self._data = refit(self.hierarchy, occluder_vertices(self.caps, vertices), self._data)
        h, d = self.hierarchy, self._data
        # the offset clamped as the ray methods clamp it, found on the refitted
        # tree: a short segment per vertex, no BVH built per frame; the floor from
        # the triangles' corners, without gathering all 3F of them each frame
        # one packet order for the offset search and every walk of these points
        # (the receivers lie an offset above the vertices; a packet's lanes come
        # out the same in any packing)
        order = morton_order(vertices)
        # the inside test's escape rays (cells only) cast by the offset search's walk
        hits = tree_hits(h, d, order,
                         escape_reach(h, d) if self.visibility == "cells" else None)
        receivers = prepare_receivers(vertices, self.faces, normals,
                                      default_offset(vertices, self.offset), hits,
                                      corners=vertices[self._corner_vertices])
        points, tangents = receivers.points, receivers.tangents
        bent = np.empty((len(vertices), 3)) if bent_normals else None

        def walk(vis, node_weight=None, tri_weight=None):
            return self._walk(points, normals, tangents, vis, d, order=order,
                              bent=bent if vis == VIS_CELLS else None, node_weight=node_weight,
                              tri_weight=tri_weight)

        if self.visibility == "bunnell":
            first = np.clip(1.0 - walk(VIS_SUM), 0.0, 1.0)  # each triangle's own accessibility
            tri_w = first[self.faces[h.tri_order]].mean(axis=1)
            node_w = node_average(h, d.tri_area, tri_w)
            ao = combine_cells(walk(VIS_SUM, node_w, tri_w))
        elif self.visibility == "cells":
            winding = winding_numbers(h, d, points, opening_eps=WINDING_EPS, order=order,
                                      directions=normals, escaped=hits.escaped)
            ao = combine_cells(self._open_walk(points, normals, tangents, d, order, winding, bent),
                               winding)
        else:
            ao = combine_cells(walk(VIS_SUM))
        result = ao if not bent_normals else (
            ao, solver_bent_normals(bent, normals, tangents).astype(np.float32))
        # copies both ways: neither the caller nor the next call may change the other's
        self._last = (np.array(vertices, copy=True), given_normals, settings, _copied(result))
        return result


def _same_or_both_none(a, b):
    if a is None or b is None:
        return a is None and b is None
    return np.array_equal(a, b)


def _copied(result):
    """A copy of a solve's result: an array, or a tuple of arrays."""
    return tuple(a.copy() for a in result) if isinstance(result, tuple) else result.copy()


def _frame_size_error(got, expected):
    return InvalidMeshError(
        f"frame has {got} vertices but the mesh has {expected}: a frame must keep the topology")


def node_average(hierarchy, tri_area, tri_value):
    """Area-weighted mean of a per-triangle value (in ``tri_order``) for every node."""
    h = hierarchy
    n = h.node_count
    total = np.zeros(n)
    weight = np.zeros(n)
    bottom = np.flatnonzero(h.child_count == 0)
    cum_v = np.concatenate([[0.0], np.cumsum(tri_area * tri_value)])
    cum_a = np.concatenate([[0.0], np.cumsum(tri_area)])
    s, e = h.tri_start[bottom], h.tri_start[bottom] + h.tri_count[bottom]
    total[bottom] = cum_v[e] - cum_v[s]
    weight[bottom] = cum_a[e] - cum_a[s]
    for k in range(n - 1, -1, -1):
        c = h.child_count[k]
        if c:
            sl = slice(h.child_start[k], h.child_start[k] + c)
            total[k] = total[sl].sum()
            weight[k] = weight[sl].sum()
    return np.where(weight > 0, total / np.where(weight > 0, weight, 1), 1.0)
