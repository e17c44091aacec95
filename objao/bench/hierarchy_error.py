"""``objao bench hierarchy-error``: the hierarchy's own error, against ``"exact"``.

The default walk against ``method="exact"`` with the same visibility
treatment: hemisphere cells, the inside test over closed parts and the same
clamped receiver offsets, at every vertex, or at ``receivers`` random ones on
larger meshes (exact is O(V F)). What is left is the far field's error and
the blend across the opening threshold.
"""
import sys

import numpy as np

from ..api import RECEIVER_OFFSET, HierarchicalAO
from ..geometry import (as_vertices_faces, bounding_diagonal, closed_triangle_mask,
                        vertex_normals, vertex_tangents)
from ..raytrace import clamped_offsets
from ..solver import VIS_CELLS, exact_occlusion_sum, exact_winding_numbers, inside_factor
from .common import Column, Table, add_output_arguments, load_case_mesh, timed, write_outputs

__all__ = ["DEFAULT_MESHES", "exact_receivers", "exact_cells_ao", "score", "hierarchy_error_study", "add_arguments", "run"]

COMMAND = "hierarchy-error"
HELP = ("the hierarchy's own error: the default walk against 'exact' with the same "
        "visibility (cells, inside test, offsets)")

DEFAULT_MESHES = ("fandisk", "rocker-arm", "stanford-bunny", "igea")

COLUMNS = (Column("mesh", width=22), Column("vertices"), Column("receivers"), Column("mae"),
           Column("p95"), Column("max"), Column("bias", fmt="+.4f"),
           Column("hierarchy_s", fmt=".3f"), Column("exact_s", fmt=".3f"))


def exact_receivers(vertices, faces, normals, pick):
    """Points and tangents of the vertices ``pick``, pushed out by the default
    offset, clamped as the ray methods clamp it."""
    v, f, n = vertices, faces, normals
    offset = clamped_offsets(v[f], v, n, RECEIVER_OFFSET * bounding_diagonal(v))
    return v[pick] + offset[pick, None] * n[pick], vertex_tangents(v, f, n)[pick]


def exact_cells_ao(vertices, faces, normals, points, tangents):
    """``"exact"`` with cells and the inside test at the given receivers."""
    tri = vertices[faces]
    occ = exact_occlusion_sum(tri, points, normals, visibility=VIS_CELLS, tangents=tangents)
    closed = closed_triangle_mask(vertices, faces)
    return np.clip((1.0 - occ) * inside_factor(exact_winding_numbers(tri[closed], points)),
                   0.0, 1.0)


def score(hier, exact, pick):
    """The error of the hierarchy's AO at ``pick`` against exact AO there."""
    err = np.abs(hier[pick].astype(np.float64) - exact)
    return {"mae": float(err.mean()), "p95": float(np.percentile(err, 95)),
            "max": float(err.max()), "bias": float((hier[pick] - exact).mean())}


def hierarchy_error_study(meshes=DEFAULT_MESHES, receivers=12000, seed=0, out=sys.stdout):
    """Per mesh: the default walk against ``"exact"`` with the same visibility
    at ``receivers`` random vertices (every vertex of a smaller mesh)."""
    table = Table(COLUMNS, out)
    rows = []
    for name in meshes:
        label, mesh, _ = load_case_mesh(name)
        v, f = as_vertices_faces(mesh)
        n = vertex_normals(v, f)
        hier, hier_s = timed(lambda: HierarchicalAO(v, f).solve(normals=n))
        pick = np.sort(np.random.default_rng(seed).choice(len(v), min(receivers, len(v)),
                                                          replace=False))
        points, tangents = exact_receivers(v, f, n, pick)
        exact, exact_s = timed(exact_cells_ao, v, f, n[pick], points, tangents)
        row = {"mesh": label, "vertices": len(v), "receivers": len(pick),
               **score(hier, exact, pick), "hierarchy_s": hier_s, "exact_s": exact_s}
        rows.append(row)
        table.add(row)
    return rows


def add_arguments(parser):
    parser.add_argument("--mesh", nargs="+", default=list(DEFAULT_MESHES),
                        help=f"shared mesh names or files (default: {' '.join(DEFAULT_MESHES)})")
    parser.add_argument("--receivers", type=int, default=12000,
                        help="random vertices per mesh where it has more (default 12000)")
    parser.add_argument("--seed", type=int, default=0, help="seed of that choice (default 0)")
    add_output_arguments(parser, "hierarchy_error.csv")


def run(args):
    rows = hierarchy_error_study(args.mesh, receivers=args.receivers, seed=args.seed,
                                 out=sys.stdout)
    write_outputs(rows, args)
    return rows
