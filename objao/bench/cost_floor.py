"""``objao bench cost-floor``: what the parts of the packet walk cost, and so the
least a walk can cost.

For each mesh and ``opening_eps`` the walk (visibility ``"cells"``) is timed
whole and with parts left out (the ``SKIP_*`` masks of :mod:`objao.solver`,
each compiled into a measurement kernel of its own): far-field node
evaluations, exact triangles, point-kernel triangles, cell deposits.
"Traversal only" keeps the opening decisions and nothing else: no walk that
makes those decisions per receiver can be cheaper. Beside the times, from the
walk's :class:`objao.solver.WalkStats`: lane visits (nodes and triangles a
receiver's lane was active at) and packet steps per receiver, lane visits per
second, and the lanes' occupancy. A whole solve (refit, normals, offsets,
inside test and walk) is timed beside it, built here from the solver's
public parts. Medians of ``repeats`` after a first call.
"""
import os
import statistics
import sys

import numpy as np

from ..api import RECEIVER_OFFSET, WINDING_EPS
from ..geometry import (as_vertices_faces, bounding_diagonal, clamp_offsets, offset_floor,
                        offset_search_start, vertex_normals, vertex_tangents)
from ..hierarchy import build_hierarchy, refit
from ..kernels import auto_cell_layout
from ..raytrace import clamped_offsets
from ..solver import (SKIP_DEPOSITS, SKIP_EXACT_DEPOSITS, SKIP_EXACT_TRIANGLES, SKIP_NODES,
                      SKIP_POINT_TRIANGLES, VIS_CELLS, hierarchy_occlusion, inside_factor,
                      surface_above, winding_numbers)
from .common import (Column, Table, add_output_arguments, load_case_mesh, positive_int, timed,
                     write_outputs, write_rows)

__all__ = ["COST_PARTS", "DEFAULT_MESHES", "DEFAULT_EPS", "solve_cells", "time_walk_parts",
           "cost_floor_study", "floor_summary", "add_arguments", "run"]

COMMAND = "cost-floor"
HELP = ("what each part of the packet walk costs: the walk timed with parts left out, lane "
        "visits, packet steps, occupancy")

DEFAULT_MESHES = ("elephant", "stanford-bunny")
DEFAULT_EPS = (1.0, 2.0, 4.0, 8.0)

# what cost_floor_study times: the walk with these parts of it switched off
COST_PARTS = (("whole walk", 0),
              ("without far-field deposits", SKIP_DEPOSITS),
              ("without far-field node evaluations", SKIP_NODES),
              ("without exact triangles", SKIP_EXACT_TRIANGLES),
              ("without exact polygons' deposits", SKIP_EXACT_DEPOSITS),
              ("exact triangles and traversal only", SKIP_NODES | SKIP_POINT_TRIANGLES),
              ("traversal only", SKIP_NODES | SKIP_POINT_TRIANGLES | SKIP_EXACT_TRIANGLES))
WHOLE_SOLVE = "whole solve (refit, offsets, inside)"

COLUMNS = (Column("mesh", width=20), Column("opening_eps", "eps", fmt="g"),
           Column("part", width=36, align="<"), Column("ms", fmt=".1f"),
           Column("us_per_vertex", "us/vertex", fmt=".2f"),
           Column("visits_per_receiver", "lane visits/rcv", fmt=".1f"),
           Column("exact_per_receiver", "exact/rcv", fmt=".1f"),
           Column("packet_steps_per_receiver", "packet steps/rcv", fmt=".1f"),
           Column("visits_per_s", "lane visits/s", fmt=".3g"),
           Column("lane_occupancy", "occupancy", fmt=".3f"))
SUMMARY_COLUMNS = (Column("mesh", width=20), Column("opening_eps", "eps", fmt="g"),
                   Column("solve_us_per_vertex", "solve us/vtx", fmt=".2f"),
                   Column("walk_us_per_vertex", "walk us/vtx", fmt=".2f"),
                   Column("traversal_us_per_vertex", "traversal us/vtx", fmt=".2f"),
                   Column("traversal_share", "traversal/walk", fmt=".2f"),
                   Column("threads"))


def solve_cells(hierarchy, data, vertices, faces, normals, opening_eps):
    """AO by the default hierarchy solve (visibility ``"cells"``, default offset,
    no distance limit) from its public parts: refit, the clamped offsets, the
    walk, the inside test. Equals ``HierarchicalAO(vertices, faces,
    opening_eps=opening_eps).solve(normals=normals)`` bit for bit (tested), but
    walks every time: the solver's held-pose shortcut would time a comparison.

    Returns AO and the refitted node data (reused by the next call, as the
    solver reuses its own).
    """
    # TODO(issue 18): prepare_receivers / combine_cells, once they exist
    h, v, f, n = hierarchy, vertices, faces, normals
    data = refit(h, v, data)
    offset = np.broadcast_to(np.asarray(RECEIVER_OFFSET * bounding_diagonal(v)), (len(v),))
    if offset.max() > 0:
        floor = offset_floor(v, v[np.unique(f)])
        start = offset_search_start(offset.max(), floor)
        hit = surface_above(h, data, v, n, start, 2.0 * offset)
        offset = clamp_offsets(offset, hit, floor)
    points = v + offset[:, None] * n
    tangents = vertex_tangents(v, f, n)
    rings, sectors = auto_cell_layout(None, h.part_count)  # the solver's cells
    occ, _ = hierarchy_occlusion(h, data, points, n, opening_eps=opening_eps, zone=0.1,
                                 max_distance=0.0, falloff_mode=0, visibility=VIS_CELLS,
                                 tangents=tangents, rings=rings, sectors=sectors)
    ao = np.clip(1.0 - occ, 0.0, 1.0)
    ao *= inside_factor(winding_numbers(h, data, points, opening_eps=WINDING_EPS))
    return np.clip(ao, 0.0, 1.0).astype(np.float32), data


def time_walk_parts(hierarchy, data, points, normals, tangents, opening_eps, repeats,
                    parts=COST_PARTS):
    """Per part: the median seconds of ``repeats`` walks after a first one, and
    that first walk's :class:`objao.solver.WalkStats`."""
    out = []
    rings, sectors = auto_cell_layout(None, hierarchy.part_count)  # the solver's cells
    for part, mask in parts:
        def walk(mask=mask, stats=None):
            return hierarchy_occlusion(hierarchy, data, points, normals, opening_eps=opening_eps,
                                       tangents=tangents, stats=stats, _skip=mask,
                                       rings=rings, sectors=sectors)

        stats = {}
        walk(stats=stats)
        seconds = statistics.median(timed(walk)[1] for _ in range(repeats))
        out.append((part, mask, seconds, stats["walk"]))
    return out


def _threads():
    import numba

    return int(numba.get_num_threads())


def cost_floor_study(meshes=DEFAULT_MESHES, eps_values=DEFAULT_EPS, repeats=3, out=sys.stdout):
    """What the parts of the walk cost, per mesh and ``opening_eps``: a row per
    part (``COST_PARTS``) with its median seconds, microseconds per vertex,
    lane visits and packet steps per receiver, lane visits per second, lane
    occupancy, and the whole solve's median seconds (``solve_s``)."""
    table = Table(COLUMNS, out)
    rows = []
    threads = _threads()
    for name in meshes:
        label, mesh, _ = load_case_mesh(name)
        v, f = as_vertices_faces(mesh)
        n = vertex_normals(v, f)
        offset = clamped_offsets(v[f], v, n, RECEIVER_OFFSET * bounding_diagonal(v))
        points = v + offset[:, None] * n
        tangents = vertex_tangents(v, f, n)
        nv = len(v)
        for eps in eps_values:
            h = build_hierarchy(v, f)
            held = [None]

            def solve():
                held[0] = solve_cells(h, held[0], v, f, n, eps)[1]

            solve()
            solve_s = statistics.median(timed(solve)[1] for _ in range(repeats))
            d = held[0]
            for part, mask, seconds, stats in time_walk_parts(h, d, points, n, tangents, eps,
                                                              repeats):
                visits = stats.visits
                row = {"mesh": label, "vertices": nv, "opening_eps": eps, "part": part,
                       "skip_mask": mask, "seconds": seconds,
                       "us_per_vertex": seconds / nv * 1e6,
                       "visits_per_receiver": float(visits.mean()), "solve_s": solve_s,
                       "exact_per_receiver": float(stats.exact.mean()),
                       "packet_steps_per_receiver": float(stats.packet_visits.sum()) / nv,
                       "packets": int(len(stats.packet_visits)),
                       "visits_per_s": float(visits.sum()) / seconds,
                       "lane_occupancy": stats.lane_occupancy,
                       "threads": threads, "repeats": repeats}
                rows.append(row)
                table.add({**row, "ms": seconds * 1e3})
            table.add({"mesh": label, "opening_eps": eps, "part": WHOLE_SOLVE,
                       "ms": solve_s * 1e3, "us_per_vertex": solve_s / nv * 1e6})
    return rows


def floor_summary(rows):
    """Per mesh and ``opening_eps``: the whole solve, the whole walk and the bare
    traversal in microseconds per vertex, and the traversal's share of the walk."""
    out = []
    for key in dict.fromkeys((r["mesh"], r["opening_eps"]) for r in rows):
        parts = {r["part"]: r for r in rows if (r["mesh"], r["opening_eps"]) == key}
        whole, bare = parts.get("whole walk"), parts.get("traversal only")
        if whole is None or bare is None:
            continue
        out.append({"mesh": key[0], "opening_eps": key[1],
                    "solve_us_per_vertex": whole["solve_s"] / whole["vertices"] * 1e6,
                    "walk_us_per_vertex": whole["us_per_vertex"],
                    "traversal_us_per_vertex": bare["us_per_vertex"],
                    "traversal_share": bare["seconds"] / whole["seconds"],
                    "threads": whole["threads"]})
    return out


def add_arguments(parser):
    parser.add_argument("--mesh", nargs="+", default=list(DEFAULT_MESHES),
                        help=f"shared mesh names or files (default: {' '.join(DEFAULT_MESHES)})")
    parser.add_argument("--eps", nargs="+", type=float, default=list(DEFAULT_EPS),
                        help="opening_eps values (default: 1 2 4 8)")
    parser.add_argument("--repeats", type=positive_int, default=3,
                        help="timed repeats after the first call, median (default 3)")
    add_output_arguments(parser, "cost_floor.csv")


def run(args):
    rows = cost_floor_study(args.mesh, eps_values=tuple(args.eps), repeats=args.repeats,
                            out=sys.stdout)
    summary = floor_summary(rows)
    print(f"\nthe floor: a bare traversal against the whole walk, per vertex "
          f"({summary[0]['threads'] if summary else _threads()} numba threads)")
    Table(SUMMARY_COLUMNS, sys.stdout).print(summary)
    summary_csv = os.path.splitext(args.csv)[0] + "_summary.csv"
    write_rows(summary, summary_csv)
    write_outputs(rows, args, also=[summary_csv])
    return rows
