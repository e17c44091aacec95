"""Accuracy-vs-time benchmark: every speed or accuracy claim, reproducible in one command.

``python -m objao.bench --mesh fandisk rocker-arm --method raytrace:16 exact``
prints a table and writes CSV (and JSON) with, per method and mesh: vertices,
the first call's seconds (numba compile included), the median of repeated
calls, the compile time (first minus median), and MAE, 95th percentile and
bias of the error against a reference AO array.

Methods are written ``NAME[:RAYS]``: ``raytrace:64`` and ``exact`` are objao's;
``embree-plain:16`` is the baseline that objao's ray mode is compared with, a
plain embreex call with numpy-made random cosine-weighted rays, one thread.
"""
import argparse
import csv
import json
import os
import statistics
import sys
import time

import numpy as np

from .api import RECEIVER_OFFSET, ambient_occlusion
from .geometry import as_vertices_faces, bounding_diagonal, vertex_normals
from .io import load_mesh

__all__ = ["shared_meshes_dir", "resolve_mesh", "plain_embree_ao", "run_benchmark", "main"]

DEFAULT_MESHES = ("fandisk", "rocker-arm", "stanford-bunny")
DEFAULT_METHODS = ("raytrace:16", "raytrace:64", "raytrace:256", "embree-plain:16", "exact")


def shared_meshes_dir():
    """The folder of shared test meshes: ``$OBJAO_SHARED/meshes`` or ``../shared/meshes``.

    Returns None when neither exists (as on a user's machine).
    """
    candidates = []
    if os.environ.get("OBJAO_SHARED"):
        candidates.append(os.path.join(os.environ["OBJAO_SHARED"], "meshes"))
    here = os.path.dirname(os.path.abspath(__file__))
    candidates += [os.path.join(os.getcwd(), "..", "shared", "meshes"),
                   os.path.join(here, "..", "..", "shared", "meshes")]
    for c in candidates:
        if os.path.isdir(c):
            return os.path.normpath(c)
    return None


def resolve_mesh(name):
    """Mesh path and reference-AO path (or None) for a shared-mesh name or a file."""
    if os.path.exists(name):
        return name, None
    folder = shared_meshes_dir()
    if folder is None:
        raise FileNotFoundError(
            f"{name!r} is neither a file nor a shared mesh (no ../shared/meshes here)")
    for fname in sorted(os.listdir(folder)):
        stem = fname.rsplit(".", 1)[0]
        if fname == name or stem == name:
            ref = os.path.join(folder, "gt", fname + ".cos.npy")
            return os.path.join(folder, fname), (ref if os.path.exists(ref) else None)
    raise FileNotFoundError(f"no shared mesh called {name!r} in {folder}")


def plain_embree_ao(vertices, faces, normals, rays, seed=0):
    """The plain embreex loop: numpy random cosine rays for all vertices, one call.

    This is what a user would write in a few lines without objao; it is the
    baseline for the ray mode's speed.
    """
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    scene = rtcore_scene.EmbreeScene()
    TriangleMesh(scene, vertices[faces].astype(np.float32))
    rng = np.random.default_rng(seed)
    n = len(vertices)
    u = rng.random((n * rays, 2))
    r, phi = np.sqrt(u[:, 0]), 2 * np.pi * u[:, 1]
    local = np.column_stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(1 - u[:, 0])])
    nrm = np.repeat(normals, rays, axis=0)
    helper = np.where(np.abs(nrm[:, :1]) > 0.9, [[0.0, 1.0, 0.0]], [[1.0, 0.0, 0.0]])
    t = np.cross(nrm, helper)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    b = np.cross(nrm, t)
    dirs = local[:, :1] * t + local[:, 1:2] * b + local[:, 2:] * nrm
    org = np.repeat(vertices + RECEIVER_OFFSET * bounding_diagonal(vertices) * normals, rays, axis=0)
    hit = scene.run(org.astype(np.float32), dirs.astype(np.float32), query="OCCLUDED")
    return 1.0 - (hit >= 0).reshape(n, rays).mean(axis=1)


def _parse_method(spec):
    name, _, rays = spec.partition(":")
    return name, (int(rays) if rays else 64)


def _run_method(spec, mesh, vertices, faces, normals):
    name, rays = _parse_method(spec)
    if name == "embree-plain":
        return plain_embree_ao(vertices, faces, normals, rays)
    if name == "raytrace":
        return ambient_occlusion(mesh, method="raytrace", rays=rays, normals=normals)
    return ambient_occlusion(mesh, method=name, normals=normals)


def error_stats(ao, reference):
    """MAE, 95th percentile of |error| and mean error (bias) against a reference."""
    err = np.asarray(ao, np.float64) - np.asarray(reference, np.float64)
    return float(np.abs(err).mean()), float(np.percentile(np.abs(err), 95)), float(err.mean())


def run_benchmark(meshes=DEFAULT_MESHES, methods=DEFAULT_METHODS, repeats=3, reference=None,
                  out=sys.stdout):
    """Time and score each method on each mesh; returns a list of row dicts."""
    rows = []
    for mesh_name in meshes:
        path, ref_path = resolve_mesh(mesh_name)
        if reference is not None:
            ref_path = reference
        mesh = load_mesh(path)
        vertices, faces = as_vertices_faces(mesh)
        normals = vertex_normals(vertices, faces)
        ref = np.load(ref_path) if ref_path else None
        for spec in methods:
            t0 = time.perf_counter()
            ao = _run_method(spec, mesh, vertices, faces, normals)
            first = time.perf_counter() - t0
            times = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                ao = _run_method(spec, mesh, vertices, faces, normals)
                times.append(time.perf_counter() - t0)
            median = statistics.median(times) if times else first
            row = {"method": spec, "mesh": os.path.basename(path), "vertices": len(vertices),
                   "faces": len(faces), "seconds": median, "first_call_s": first,
                   "compile_s": max(0.0, first - median), "repeats": repeats,
                   "us_per_vertex": 1e6 * median / len(vertices)}
            if ref is not None:
                row["mae"], row["p95"], row["bias"] = error_stats(ao, ref)
            rows.append(row)
            if out is not None:
                print(_format_row(row), file=out, flush=True)
    return rows


_COLUMNS = ("method", "mesh", "vertices", "seconds", "compile_s", "us_per_vertex",
            "mae", "p95", "bias")


def _format_row(row):
    def cell(k):
        v = row.get(k, "")
        if isinstance(v, float):
            return f"{v:.4f}" if k in ("mae", "p95", "bias", "seconds", "compile_s") else f"{v:.2f}"
        return str(v)
    return "  ".join(cell(k).rjust(w) for k, w in zip(_COLUMNS, (16, 20, 8, 8, 9, 13, 7, 7, 8)))


def header():
    return "  ".join(k.rjust(w) for k, w in zip(_COLUMNS, (16, 20, 8, 8, 9, 13, 7, 7, 8)))


def write_rows(rows, csv_path=None, json_path=None):
    keys = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    if csv_path:
        with open(csv_path, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=keys)
            w.writeheader()
            w.writerows(rows)
    if json_path:
        with open(json_path, "w") as fh:
            json.dump(rows, fh, indent=1)


def add_arguments(parser):
    parser.add_argument("--mesh", nargs="+", default=list(DEFAULT_MESHES),
                        help="shared mesh names (e.g. fandisk) or mesh files")
    parser.add_argument("--method", nargs="+", default=list(DEFAULT_METHODS),
                        help="methods as NAME[:RAYS]: raytrace:64, exact, embree-plain:16")
    parser.add_argument("--repeats", type=int, default=3, help="timed repeats after the first call")
    parser.add_argument("--reference", help="reference AO .npy (default: the shared gt array)")
    parser.add_argument("--csv", default="bench.csv", help="CSV output (default bench.csv)")
    parser.add_argument("--json", help="JSON output, optional")


def run_from_args(args):
    print(header())
    rows = run_benchmark(args.mesh, args.method, args.repeats, args.reference)
    write_rows(rows, args.csv, args.json)
    print(f"wrote {args.csv}" + (f" and {args.json}" if args.json else ""))
    return 0


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m objao.bench", description=__doc__.split("\n")[0])
    add_arguments(parser)
    return run_from_args(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
