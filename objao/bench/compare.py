"""``objao bench compare``: methods against each other on meshes, timed and scored.

Per method and mesh: vertices, the first call's seconds (numba compile
included), the median of repeated calls, the compile time (first minus
median), and MAE, 95th percentile and bias of the error against a reference
AO array (the shared one, or ``--reference``). Methods are written
``NAME[:N]`` (:mod:`objao.bench.methods`); meshes are shared mesh names,
files, or the procedural hard scenes of :mod:`objao.procedural`.
"""
import statistics
import sys

from ..geometry import as_vertices_faces, vertex_normals
from .common import (Column, Table, add_output_arguments, count, error_stats, load_case, timed,
                     write_outputs)
from .methods import run_method

__all__ = ["DEFAULT_MESHES", "DEFAULT_METHODS", "COLUMNS", "time_method", "round_order",
           "time_interleaved", "run_benchmark", "add_arguments", "run"]

COMMAND = "compare"
HELP = "methods against each other on meshes: seconds, compile time, MAE, p95, bias"

DEFAULT_MESHES = ("fandisk", "rocker-arm", "stanford-bunny")
DEFAULT_METHODS = ("raytrace:16", "raytrace:64", "raytrace:256", "embree-plain:16", "exact")

COLUMNS = (Column("method", width=16), Column("mesh", width=20), Column("vertices", width=8),
           Column("seconds", width=8), Column("compile_s", width=9),
           Column("us_per_vertex", width=13, fmt=".2f"), Column("mae", width=7),
           Column("p95", width=7), Column("bias", width=8))


def time_method(spec, mesh, vertices, faces, normals, repeats):
    """AO of the last call, the first call's seconds, the repeats' seconds, and
    the extra columns of each repeat (those of the first call when none)."""
    return time_interleaved([spec], mesh, vertices, faces, normals, repeats)[spec]


def round_order(methods, round_index):
    """The methods' order in an interleaved round: as given in even rounds,
    reversed in odd ones, so that no method always runs first or last."""
    methods = list(methods)
    return methods if round_index % 2 == 0 else methods[::-1]


def time_interleaved(methods, mesh, vertices, faces, normals, repeats):
    """:func:`time_method` for several methods at once: every method's first
    call, then ``repeats`` rounds in which each method runs once
    (:func:`round_order`). On a machine whose speed drifts (a shared VM) the
    methods then share its slow and fast spells, and their ratios hold where
    back-to-back medians do not. Returns ``{spec: (ao, first, times, extras)}``."""
    ao, first, times, extras = {}, {}, {}, {}
    for spec in methods:
        (ao[spec], extra), first[spec] = timed(run_method, spec, mesh, vertices, faces, normals)
        times[spec], extras[spec] = [], [extra]
    for r in range(repeats):
        for spec in round_order(methods, r):
            (ao[spec], extra), seconds = timed(run_method, spec, mesh, vertices, faces, normals)
            if not times[spec]:
                extras[spec] = []  # the repeats' columns, once there are any
            times[spec].append(seconds)
            extras[spec].append(extra)
    return {spec: (ao[spec], first[spec], times[spec], extras[spec]) for spec in methods}


def _timed_methods(methods, interleave, mesh, vertices, faces, normals, repeats):
    """``(spec, timing)`` of each method in turn: all timed in one interleaved
    group, or each on its own (its repeats right after its first call, its row
    ready before the next method runs)."""
    for group in ([list(methods)] if interleave else [[spec] for spec in methods]):
        yield from time_interleaved(group, mesh, vertices, faces, normals, repeats).items()


def run_benchmark(meshes=DEFAULT_MESHES, methods=DEFAULT_METHODS, repeats=3, reference=None,
                  out=sys.stdout, cache="bench-cache", interleave=False):
    """Time and score each method on each mesh; returns a list of row dicts
    (printed as a table to ``out`` as they come, unless it is None).
    ``interleave``: each mesh's methods timed in interleaved rounds
    (:func:`time_interleaved`) instead of one method's repeats after another's."""
    table = Table(COLUMNS, out)
    rows = []
    for mesh_name in meshes:
        label, mesh, ref = load_case(mesh_name, reference, cache)
        vertices, faces = as_vertices_faces(mesh)
        normals = vertex_normals(vertices, faces)
        for spec, (ao, first, times, extras) in _timed_methods(methods, interleave, mesh,
                                                               vertices, faces, normals,
                                                               repeats):
            median = statistics.median(times) if times else first
            row = {"method": spec, "mesh": label, "vertices": len(vertices),
                   "faces": len(faces), "seconds": median, "first_call_s": first,
                   "compile_s": max(0.0, first - median), "repeats": repeats,
                   "us_per_vertex": 1e6 * median / len(vertices)}
            for key in extras[0]:
                row[key] = statistics.median(e[key] for e in extras)
            if ref is not None:
                row["mae"], row["p95"], row["bias"] = error_stats(ao, ref)
            rows.append(row)
            table.add(row)
    return rows


def add_arguments(parser, meshes=DEFAULT_MESHES, methods=DEFAULT_METHODS, csv="bench.csv"):
    parser.add_argument("--mesh", nargs="+", default=list(meshes),
                        help="shared mesh names (e.g. fandisk), mesh files or hard scenes "
                             f"(default: {' '.join(meshes)})")
    parser.add_argument("--method", nargs="+", default=list(methods),
                        help="methods as NAME[:N]: raytrace:64, hierarchy:8, hierarchy-cull:8, "
                             "hierarchy-sum:8, hierarchy-bunnell:8, exact, exact-cells, "
                             f"embree-plain:16 (default: {' '.join(methods)})")
    parser.add_argument("--repeats", type=count, default=3,
                        help="timed repeats after the first call (default 3)")
    parser.add_argument("--interleave", action="store_true",
                        help="time each mesh's methods in interleaved rounds (each method once "
                             "a round, the order reversed every other round), so that a "
                             "machine's slow spells fall on all of them alike")
    parser.add_argument("--reference", help="reference AO .npy (default: the shared gt array)")
    parser.add_argument("--cache", default="bench-cache",
                        help="folder for the hard scenes' reference arrays (default bench-cache)")
    add_output_arguments(parser, csv)


def run(args):
    rows = run_benchmark(args.mesh, args.method, args.repeats, args.reference, out=sys.stdout,
                         cache=args.cache, interleave=args.interleave)
    write_outputs(rows, args)
    return rows
