"""``objao bench aomap``: AO maps, the hierarchy against Embree per texel.

Each mesh is unwrapped with xatlas for the map's size (``objao[unwrap]``;
the atlas is kept in ``bench-cache``, since xatlas takes a minute on the
bunny) and rasterized into texel receivers once
(:func:`objao.texels.texel_receivers`). Every method then computes AO at those
same receivers: Embree with ``N`` rays per texel (``raytrace:N``) and the
hierarchy (``hierarchy:EPS``), each timed alone. The score is the issue's: at
``points`` random surface points (a random triangle, random barycentrics),
the map sampled bilinearly at their UVs, against ``reference_rays`` cosine
rays at the same points and normals. The time ratio at matched MAE reads
Embree's time off the log-log line through its ray counts, as ``bench
study`` does. ``hierarchy-adaptive:EPS`` and ``raytrace-adaptive:N`` bake as
``bake_ao_map(adaptive=True)`` does (a quarter of the texels solved first, the
rest interpolated where their neighbours agree, else solved); their
``solved`` column is the share of texels solved.

Times are CPU seconds of the process (``time.process_time``) so that other
load on a shared machine counts less; run with ``NUMBA_NUM_THREADS=1`` (and
``--workers 1``, Embree's threads) for a one-core comparison.
"""
import os
import sys
import time

import numpy as np

from ..aomap import ADAPTIVE_TOLERANCE, assemble_map, solve_texels, solve_texels_adaptive
from ..api import ambient_occlusion_at, warm_up
from ..texels import (corner_normals, sample_bilinear, texel_receivers, texel_stencils,
                      uv_to_pixels)
from .common import Column, Table, add_output_arguments, load_case_mesh, write_outputs, write_rows
from .study import RATIO_COLUMNS, matched_ratios

__all__ = ["DEFAULT_MESHES", "DEFAULT_METHODS", "unwrapped_case", "random_surface_points",
           "aomap_study", "add_arguments", "run"]

COMMAND = "aomap"
HELP = ("AO maps: the hierarchy against Embree at the same texels; MAE at random surface "
        "points through the bilinear map, time at matched MAE")

DEFAULT_MESHES = ("stanford-bunny",)
DEFAULT_METHODS = ("raytrace:16", "raytrace:64", "raytrace:256", "hierarchy:2", "hierarchy:8")

COLUMNS = (Column("mesh", width=20), Column("method", width=14), Column("size"),
           Column("texels"), Column("mae"), Column("p95"), Column("bias", fmt="+.4f"),
           Column("seconds", fmt=".2f"), Column("us_per_texel", "us/texel", fmt=".2f"),
           Column("solved", fmt=".3f"), Column("rasterize_s", fmt=".2f"))


def unwrapped_case(name, size, padding=4, cache="bench-cache"):
    """(label, vertices, faces, uv) of a mesh unwrapped by xatlas for a map of
    ``size``, from ``cache`` when it was made before."""
    from ..uv_layout import unwrap_mesh

    label, mesh, _ = load_case_mesh(name)
    path = os.path.join(cache, f"{label}.xatlas{size}p{padding}.npz")
    if not os.path.exists(path):
        out = unwrap_mesh(mesh, size=size, padding=padding)
        os.makedirs(cache, exist_ok=True)
        np.savez(path, vertices=out.vertices, faces=out.faces, uv=out.visual.uv)
    with np.load(path) as data:
        return label, data["vertices"], data["faces"], data["uv"]


def random_surface_points(vertices, faces, uv, normals, count, seed):
    """Points in random triangles (uniform over the triangles) at random
    barycentrics (uniform over each), their interpolated unit normals
    (per-corner ``normals``) and UVs."""
    rng = np.random.default_rng(seed)
    tri = rng.integers(0, len(faces), count)
    r1, r2 = rng.random((2, count))
    s = np.sqrt(r1)
    w = np.column_stack([1 - s, s * (1 - r2), s * r2])
    corners = faces[tri]
    points = np.einsum("tk,tkd->td", w, vertices[corners])
    n = np.einsum("tk,tkd->td", w, normals[tri])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return points, n, np.einsum("tk,tkd->td", w, uv[corners])


def _options(method, workers):
    name, _, knob = method.partition(":")
    name = name.removesuffix("-adaptive")
    if name == "raytrace":
        return {"method": "raytrace", "rays": int(knob or 64), "seed": 1, "workers": workers}
    if name == "hierarchy":
        return {"method": "hierarchy", "opening_eps": float(knob or 8)}
    raise ValueError(f"unknown method {method!r}: raytrace:N or hierarchy:EPS")


def aomap_study(meshes=DEFAULT_MESHES, methods=DEFAULT_METHODS, size=1024, padding=4,
                points=20000, reference_rays=256, workers=None, seed=0, cache="bench-cache",
                out=sys.stdout):
    """Per mesh and method: MAE at random surface points and CPU seconds of
    the AO at the texels; rows, then the matched-MAE ratios."""
    table = Table(COLUMNS, out)
    rows = []
    for name in meshes:
        label, v, f, uv = unwrapped_case(name, size, padding, cache)
        t0 = time.process_time()
        normals = corner_normals(v, f)
        rec = texel_receivers(v, f, uv, normals, (size, size))
        rasterize_s = time.process_time() - t0
        pts, pts_n, pts_uv = random_surface_points(v, f, uv, normals, points, seed)
        reference = ambient_occlusion_at(v, pts, pts_n, f, method="raytrace",
                                         rays=reference_rays, seed=12345, workers=workers)
        for method in methods:
            options = _options(method, workers)
            warm_up(options["method"])
            t0 = time.process_time()
            if method.partition(":")[0].endswith("-adaptive"):
                stencils = texel_stencils(rec, v, f, uv_to_pixels(uv, (size, size)))
                values, solved = solve_texels_adaptive(v, f, rec, stencils,
                                                       tolerance=ADAPTIVE_TOLERANCE, **options)
                solved = float(solved.mean())
            else:
                values = solve_texels(v, f, rec.points, rec.normals, **options)
                solved = 1.0
            seconds = time.process_time() - t0
            image = assemble_map(rec, values, padding)
            err = sample_bilinear(image, pts_uv) - reference
            hit = np.isfinite(err)
            err = err[hit]
            row = {"mesh": label, "method": method, "size": size, "texels": len(rec.rows),
                   "mae": float(np.abs(err).mean()), "p95": float(np.percentile(np.abs(err), 95)),
                   "bias": float(err.mean()), "seconds": seconds,
                   "us_per_texel": 1e6 * seconds / len(rec.rows), "solved": solved,
                   "rasterize_s": rasterize_s,
                   "points": int(hit.sum()), "reference_rays": reference_rays,
                   "overlaps": rec.overlaps}
            rows.append(row)
            table.add(row)
    ratios = matched_ratios(rows)
    if out is not None and ratios:
        print(file=out)
        Table(RATIO_COLUMNS, out).print(ratios)
    return rows, ratios


def add_arguments(parser):
    parser.add_argument("--mesh", nargs="+", default=list(DEFAULT_MESHES),
                        help=f"shared mesh names or files (default: {' '.join(DEFAULT_MESHES)})")
    parser.add_argument("--method", nargs="+", default=list(DEFAULT_METHODS),
                        help="raytrace:N (Embree, N rays per texel) and hierarchy:EPS (default: "
                             f"{' '.join(DEFAULT_METHODS)})")
    parser.add_argument("--size", type=int, default=1024, help="map side (default 1024)")
    parser.add_argument("--padding", type=int, default=4, help="edge padding (default 4)")
    parser.add_argument("--points", type=int, default=20000,
                        help="random surface points scored (default 20000)")
    parser.add_argument("--reference-rays", type=int, default=256,
                        help="cosine rays of the reference at each point (default 256)")
    parser.add_argument("--workers", type=int, default=None,
                        help="Embree threads (default all; 1 with NUMBA_NUM_THREADS=1 for a "
                             "one-core comparison)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the points (default 0)")
    parser.add_argument("--cache", default="bench-cache",
                        help="folder for the xatlas layouts (default bench-cache)")
    add_output_arguments(parser, "aomap.csv")


def run(args):
    rows, ratios = aomap_study(args.mesh, args.method, size=args.size, padding=args.padding,
                               points=args.points, reference_rays=args.reference_rays,
                               workers=args.workers, seed=args.seed, cache=args.cache,
                               out=sys.stdout)
    also = []
    if ratios and args.csv:
        stem, ext = os.path.splitext(args.csv)
        also.append(f"{stem}_matched{ext or '.csv'}")
        write_rows(ratios, also[0])
    write_outputs(rows, args, also=also)
    return rows
