"""The rigid pieces of a solver's mesh and the terms they keep (split from
:mod:`objao.hierarchical`): what each piece does to its own receivers is
computed once in the rest pose, and a frame walks only the other occluders.
The pieces come from skinning weights (a bone each, posed by the frame's bone
matrices) or from positions (:mod:`objao.rigid_motion`, each piece's motion
fitted to the frame); :mod:`objao.solver.pieces` has the walk's side.
"""
import numpy as np

from .errors import InvalidMeshError, InvalidOptionError
from .geometry import bounding_diagonal, vertex_normals, vertex_tangents
from .hierarchy import refit
from .hole_caps import occluder_vertices
from .kernels import cell_capacity, cell_directions
from .rigid_motion import fit_pieces
from .skinning import skin
from .solver import VIS_CELLS, buried, winding_numbers
from .solver import bent_normals as solver_bent_normals
from .solver.packets import morton_order
from .solver.pieces import (MAX_PIECES, OTHER_PIECES, OWN_PIECE, node_piece_masks,
                            occlusion_with_kept, triangle_pieces)
from .solver.receivers import (WINDING_EPS, combine_cells, default_offset, point_receivers,
                               prepare_receivers, tree_hits)
from .solver.winding import escape_reach

__all__ = ["PieceFrames", "checked_pieces"]


class PieceFrames:
    """The rigid-piece frames of :class:`objao.HierarchicalAO` (a base class of
    it): the pieces' tree masks, their kept rest-pose terms, and a frame that
    adds those to a walk of the other occluders."""

    def _set_pieces(self, vertex_piece, given, bones=None, tolerance=None):
        if self.visibility != "cells":
            raise InvalidOptionError("kept rigid-piece terms are hemisphere cells: use "
                                     f"visibility='cells' with {given}")
        h = self.hierarchy
        # the caps' apexes ride no piece, so neither do the caps
        apex_piece = np.full(0 if self.caps is None else self.caps.count, -1,
                             dtype=vertex_piece.dtype)
        tri_piece = triangle_pieces(self._occluder_faces,
                                    np.concatenate([vertex_piece, apex_piece]))[h.tri_order]
        self._pieces = {"vertex": vertex_piece, "bone": bones, "tri": tri_piece,
                        "masks": node_piece_masks(h, tri_piece), "kept": None,
                        "count": int(vertex_piece.max()) + 1 if len(vertex_piece) else 0,
                        # how far a fitted piece's vertices may stray (pieces= only)
                        "reach": (None if tolerance is None
                                  else tolerance * bounding_diagonal(self.vertices))}

    def _kept_terms(self):
        """The rest pose's receivers and each one's cover by its own piece."""
        pieces = self._pieces
        if pieces["kept"] is None:
            v = self.vertices
            data = refit(self.hierarchy, occluder_vertices(self.caps, v))
            normals = vertex_normals(v, self.faces)
            receivers = prepare_receivers(v, self.faces, normals,
                                          default_offset(v, self.offset),
                                          tree_hits(self.hierarchy, data),
                                          corners=v[self._corner_vertices])
            cover = np.zeros((len(v), self.cell_layout[0] * self.cell_layout[1]),
                             dtype=np.float32)
            self._walk(receivers.points, normals, receivers.tangents, VIS_CELLS, data,
                       cells_out=cover, pieces=(OWN_PIECE, pieces["masks"], pieces["tri"],
                                                pieces["vertex"]))
            pieces["kept"] = (normals, receivers.tangents, receivers.offsets, cover)
        return pieces["kept"]

    def _skinned_solve(self, bone_matrices, bent_normals):
        """A posed frame: the kept own-piece covers plus a walk of the rest."""
        pieces = self._pieces
        bones = np.asarray(bone_matrices, dtype=np.float64)
        vertices = skin(self.vertices, self.weights, bones)
        return self._piece_frame(vertices, bones[pieces["bone"], :3, :3], pieces["vertex"],
                                 bent_normals)

    def _fitted_solve(self, vertices, bent_normals):
        """A frame given as positions: each piece's rigid motion fitted, its
        kept covers used where its vertices stay within the tolerance."""
        pieces = self._pieces
        rot, _, stray = fit_pieces(self.vertices, vertices, pieces["vertex"], pieces["count"])
        rigid_now = np.append(stray <= pieces["reach"], False)  # index -1: on no piece
        self.last_rigid_pieces = int(rigid_now.sum())
        frame_piece = np.where(rigid_now[pieces["vertex"]], pieces["vertex"], -1)
        return self._piece_frame(vertices, rot, frame_piece, bent_normals)

    def _piece_frame(self, vertices, piece_rotations, vertex_piece, bent_normals):
        """The frame at ``vertices``: the rest pose's kept own-piece covers of
        the receivers on a piece (``vertex_piece``, -1: none this frame), whose
        normals and tangents turn with the piece (``piece_rotations``), plus a
        walk of every other occluder."""
        pieces = self._pieces
        rest_normals, rest_tangents, rest_offsets, kept = self._kept_terms()
        self._data = refit(self.hierarchy, occluder_vertices(self.caps, vertices), self._data)
        h, d = self.hierarchy, self._data
        normals = vertex_normals(vertices, self.faces)
        rigid = vertex_piece >= 0
        # a rigid receiver's normal and tangent turn with its piece, as its
        # kept term's cells do
        rot = piece_rotations[vertex_piece[rigid]]
        turned_n = np.einsum("vij,vj->vi", rot, rest_normals[rigid])
        turned_n /= np.linalg.norm(turned_n, axis=1, keepdims=True)
        normals[rigid] = turned_n
        tangents = vertex_tangents(vertices, self.faces, normals)
        turned_t = np.einsum("vij,vj->vi", rot, rest_tangents[rigid])
        turned_t -= np.einsum("vi,vi->v", turned_t, turned_n)[:, None] * turned_n
        tangents[rigid] = turned_t / np.linalg.norm(turned_t, axis=1, keepdims=True)
        # one packet order for the offset search, the walk and the inside test:
        # the receivers lie an offset above the vertices, and a packet's lanes
        # come out the same in any packing
        order = morton_order(vertices)
        # the rest pose's offset (the kept terms were made with it), clamped
        # anew; the inside test's escape rays cast by the same walk
        hits = tree_hits(h, d, order, escape_reach(h, d))
        receivers = point_receivers(vertices, normals, default_offset(self.vertices, self.offset),
                                    hits, vertices[self._corner_vertices], tangents)
        # a receiver whose offset the frame clamped otherwise than the rest pose
        # did has no valid kept term: it walks everything
        frame_piece = np.where(receivers.offsets == rest_offsets, vertex_piece, -1)
        cover = np.zeros((len(vertices), kept.shape[1]), dtype=np.float32)
        self._walk(receivers.points, normals, tangents, VIS_CELLS, d, cells_out=cover,
                   pieces=(OTHER_PIECES, pieces["masks"], pieces["tri"], frame_piece),
                   order=order)
        reused = frame_piece >= 0
        self.last_reuse = float(reused.mean())
        capacity = cell_capacity(*self.cell_layout)
        winding = winding_numbers(h, d, receivers.points, opening_eps=WINDING_EPS, order=order,
                                  directions=normals, escaped=hits.escaped)
        ao = combine_cells(occlusion_with_kept(cover, kept, reused, capacity), winding)
        if not bent_normals:
            return ao
        cover[reused] += kept[reused]
        saturated = np.minimum(cover, capacity)
        moments = (1.0 - saturated / capacity) @ cell_directions(*self.cell_layout)
        moments[buried(winding)] = 0.0  # nothing open: its normal
        return ao, solver_bent_normals(moments, normals, tangents).astype(np.float32)


def checked_pieces(pieces, vertex_count):
    """A rigid piece per vertex as int64 ``(V,)``, -1 for none."""
    arr = np.asarray(pieces)
    if arr.shape != (vertex_count,):
        raise InvalidMeshError(f"pieces must hold one piece per vertex, shape ({vertex_count},), "
                               f"got {arr.shape}")
    if arr.dtype.kind not in "iu":
        raise InvalidMeshError(f"pieces must be integers (-1 for a vertex on none), got "
                               f"{arr.dtype}")
    arr = arr.astype(np.int64)
    if len(arr) and (arr.min() < -1 or arr.max() >= MAX_PIECES):
        raise InvalidMeshError(f"pieces must lie in -1 .. {MAX_PIECES - 1}, got "
                               f"{arr.min()} .. {arr.max()}")
    return arr
