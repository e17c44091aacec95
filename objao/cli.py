"""Command line: ``objao bake | demo | animate | batch | bench <study>``.

Errors end the program with one readable line on stderr and exit status 2,
never a traceback; outputs are written atomically, so a failed run leaves no
half-written file. ``objao batch`` goes on past files that fail: it writes
every other one, prints one line per failed file and a summary on stderr,
and exits with status 1 (2 stays for a command that could not run at all).
"""
import argparse
import contextlib
import os
import sys
import time

from . import __version__
from .api import DEFAULT_METHOD, DEFAULT_OPENING_EPS, METHODS, VISIBILITY, ambient_occlusion
from .errors import ObjaoError
from .assets import FAMILIES
from .bake import BAKE_FORMATS, _bake
from .io import bundled_file, load_mesh, save_ao
from .io.formats import animation_format, animation_formats, ao_format, keeping_formats, one_of
from .rigid_motion import RIGID_TOLERANCE
from .validation import cell_layout_argument

__all__ = ["main"]

DEFAULT_SCENE = "default_scene.ply"


class _CliError(Exception):
    pass


def _default_scene_path():
    return bundled_file(DEFAULT_SCENE)


def _progress_bar(total, enabled, desc):
    if not enabled:
        return None, None
    from tqdm import tqdm

    bar = tqdm(total=total, desc=desc, unit="vtx", unit_scale=True, leave=False,
               disable=None if enabled == "auto" else False)
    return bar, bar.update


def _positive_int(text):
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return v


def _add_cells_option(p):
    p.add_argument("--cells", type=cell_layout_argument, default=None, metavar="RINGSxSECTORS",
                   help="hierarchy: the hemisphere cells of each vertex, say 4x12 (default "
                        "auto: 6x12 for one part, 4x12 for several; fewer is faster, "
                        "README \"Which to pick\")")


def _add_ao_options(p, file_normals=False):
    p.add_argument("--method", choices=METHODS, default=DEFAULT_METHOD,
                   help=f"how AO is computed (default {DEFAULT_METHOD})")
    p.add_argument("--eps", type=float, default=DEFAULT_OPENING_EPS,
                   help=f"hierarchy accuracy knob opening_eps (default {DEFAULT_OPENING_EPS:g}; "
                        "larger is more accurate and slower)")
    _add_cells_option(p)
    p.add_argument("--visibility", choices=VISIBILITY, default=None,
                   help="how occluders combine: cells (default for hierarchy), sum (default "
                        "for exact), bunnell")
    p.add_argument("--rays", type=_positive_int, default=64, help="rays per vertex for raytrace")
    p.add_argument("--seed", type=int, default=0, help="seed of the ray directions")
    p.add_argument("--max-distance", type=float, default=None,
                   help="ignore occluders farther than this (mesh units)")
    p.add_argument("--falloff", choices=("step", "quadratic"), default="step",
                   help="weighting inside --max-distance")
    p.add_argument("--no-hole-caps", action="store_true",
                   help="hierarchy and exact: do not cap the mesh's holes (by default a hole "
                        "of a closed surface, such as a scan's missing base, is capped so that "
                        "what looks into it meets the inside, as a ray does)")
    if file_normals:
        p.add_argument("--normals", choices=("auto", "angle", "area"), default="auto",
                       help="receiver normals: the file's own where it has them and they "
                            "face the faces' side, else angle-weighted (auto, default); or "
                            "from the faces alone, angle- or area-weighted")
    else:
        p.add_argument("--normals", choices=("angle", "area"), default="angle",
                       help="vertex normal weighting")


_COLORS = {"auto": "auto", "always": True, "never": False}


def _add_bake_outputs(p):
    p.add_argument("--colors", choices=tuple(_COLORS), default=None,
                   help="grey AO as vertex colours: auto (default) writes them only where "
                        "the file has neither colours nor a material or texture (glTF "
                        "multiplies a material by COLOR_0; OBJ gets them unless its vertices "
                        "have colours already); always; never. The AO itself is always "
                        "written (glTF _AO, PLY ao and quality)")
    p.add_argument("--no-colors", action="store_true", help="the same as --colors never")
    p.add_argument("--bent-normals", action="store_true",
                   help="also write bent normals (PLY bent_x/y/z, glTF _BENT_NORMAL)")


def _colors(args):
    if args.no_colors and args.colors not in (None, "never"):
        raise _CliError("--no-colors and --colors " + args.colors + " say different things")
    return False if args.no_colors else _COLORS[args.colors or "auto"]


def _ao_options(args):
    return dict(method=args.method, rays=args.rays, seed=args.seed,
                max_distance=args.max_distance, falloff=args.falloff, opening_eps=args.eps,
                visibility=args.visibility, hole_caps=not args.no_hole_caps,
                cell_layout=args.cells)


def _warm_up(args):
    """Compile (or load) the kernels before the timed work, so that a first
    run's compile time is not reported as the bake's, and say so when it was a
    compilation (once per installation; later runs load the kernels from
    numba's disk cache in well under a second)."""
    from .api import warm_up

    options = _ao_options(args) if hasattr(args, "rays") else {}
    seconds, compiled = warm_up(**options)
    if compiled and not getattr(args, "quiet", False):
        print(f"objao: compiled the kernels in {seconds:.1f} s (once per installation: later "
              "runs load them from numba's cache)", file=sys.stderr)


def _compute(mesh, args, progress, bent_normals=False):
    """AO (and, when asked, bent normals: then a tuple) and the seconds it took."""
    from .geometry import as_vertices_faces, vertex_normals

    v, f = as_vertices_faces(mesh)
    bar, update = _progress_bar(len(v), progress, f"AO ({args.method})")
    t0 = time.perf_counter()
    try:
        ao = ambient_occlusion(mesh, method=args.method, rays=args.rays, seed=args.seed,
                               max_distance=args.max_distance, falloff=args.falloff,
                               opening_eps=args.eps, visibility=args.visibility,
                               normals=vertex_normals(v, f, args.normals), progress=update,
                               bent_normals=bent_normals, hole_caps=not args.no_hole_caps,
                               cell_layout=args.cells)
    finally:
        if bar is not None:
            bar.close()
    return ao, time.perf_counter() - t0


def _picture(path, mesh, ao):
    from .render import Camera, render_image, save_picture, shade

    cam = Camera(azimuth=30, elevation=30)
    plain = render_image(mesh.vertices, mesh.faces, shade(mesh.vertices, mesh.faces, ao, cam,
                                                          "diffuse"), cam)
    aoimg = render_image(mesh.vertices, mesh.faces, ao, cam)
    tmp = path + ".tmp.png"
    try:
        save_picture(tmp, [plain, aoimg], ["plain shading", "ambient occlusion (objao)"])
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def _cmd_bake(args):
    if args.map is not None:
        return _cmd_bake_map(args)
    for flag, value in (("--padding", args.padding), ("--bits", args.bits),
                        ("--unwrap", args.unwrap or None), ("--uv-set", args.uv_set),
                        ("--crease-angle", args.crease_angle),
                        ("--adaptive", args.adaptive or None)):
        if value is not None:
            raise _CliError(f"{flag} is an option of map bakes: add --map SIZE")
    bar = None
    if not args.quiet:
        from tqdm import tqdm

        bar = tqdm(desc=f"AO ({args.method})", unit="vtx", unit_scale=True, leave=False,
                   disable=None)
    try:
        record, (vertices, faces, ao) = _bake(
            args.input, args.output, colors=_colors(args), normals=args.normals,
            bent_normals=args.bent_normals, progress=None if bar is None else bar.update,
            before_ao=lambda: _warm_up(args), **_ao_options(args))
    finally:
        if bar is not None:
            bar.close()
    if args.picture:
        import trimesh

        _picture(args.picture, trimesh.Trimesh(vertices, faces, process=False), ao)
    if not args.quiet:
        parts = record["parts"]
        print(f"{args.input}: {record['vertices']} vertices"
              + (f" in {parts} meshes" if parts > 1 else "")
              + f", {args.method}, {record['seconds']:.2f} s, mean AO {record['mean_ao']:.3f} "
              f"-> {args.output}" + (f", {args.picture}" if args.picture else "")
              + _kept_note(args.input, args.output, record))
    return 0


def _cmd_bake_map(args):
    from .aomap import DEFAULT_CREASE_ANGLE, DEFAULT_PADDING
    from .map_bake import bake_map_file

    for flag, given in (("--bent-normals", args.bent_normals), ("--picture", args.picture),
                        ("--colors", args.colors is not None or args.no_colors)):
        if given:
            raise _CliError(f"{flag} is an option of per-vertex bakes, not of --map")
    if args.normals == "area":
        raise _CliError("--normals area is not offered for maps (auto or angle)")
    options = _ao_options(args)
    if options["visibility"] is None:
        options["visibility"] = "cells"
    bar = None

    def start(texels):
        nonlocal bar
        _warm_up(args)
        if not args.quiet:
            from tqdm import tqdm

            bar = tqdm(total=texels, desc=f"AO map ({args.method})", unit="texel",
                       unit_scale=True, leave=False, disable=None)

    def update(count):
        if bar is not None:
            bar.update(count)
    try:
        record = bake_map_file(
            args.input, args.output, args.map,
            padding=DEFAULT_PADDING if args.padding is None else args.padding,
            bits=args.bits, unwrap=args.unwrap, texcoord=args.uv_set, normals=args.normals,
            crease_angle=DEFAULT_CREASE_ANGLE if args.crease_angle is None
            else args.crease_angle, progress=update, before_ao=start, adaptive=args.adaptive,
            **options)
    finally:
        if bar is not None:
            bar.close()
    if not args.quiet:
        h, w = record["size"]
        maps = record["maps"]
        print(f"{args.input}: {record['texels']} texels"
              + (f" in {maps} maps" if maps > 1 else "")
              + f" of {w} x {h}, {args.method}, {record['seconds']:.2f} s"
              + (f" ({record['solved']:.0%} solved, the rest interpolated)"
                 if "solved" in record else "")
              + f", mean AO {record['mean_ao']:.3f} -> {args.output}"
              + (" (the asset kept, the map as occlusionTexture)" if record["kept"] else ""))
        if record["overlaps"]:
            print(f"objao: note: {record['overlaps']} texels lie in more than one triangle "
                  "(overlapping UVs, or a mesh drawn twice): each got the first one's AO",
                  file=sys.stderr)
        if record["without_uv"]:
            print(f"objao: note: {record['without_uv']} primitives have no UVs and got no "
                  "map", file=sys.stderr)
    return 0


def _kept_note(input_path, output_path, record):
    """What the output holds of the input, when it is not plain."""
    if record["kept"]:
        return " (the asset kept, AO added)"
    family = FAMILIES.get(os.path.splitext(input_path)[1].lower())
    out = ao_format(output_path)
    if family and out is not None and out.mesh:
        keep = " or ".join(keeping_formats(family))
        return f" (a new mesh: positions, faces and AO; write {keep} to keep the asset)"
    return ""


def _cmd_demo(args):
    if args.map:
        from .map_demo import lowpoly_map_demo

        _warm_up(args)
        r = lowpoly_map_demo(args.output_dir)
        print(f"baked a low-poly asset ({r['vertices']} vertices, {r['triangles']} triangles) "
              f"per vertex in {r['vertex_seconds']:.2f} s and as a 512 x 512 AO map "
              f"({r['texels']} texels with padding) in {r['map_seconds']:.2f} s")
        print(f"wrote {r['picture']} (per vertex beside the map), {r['map']} (the map), "
              f"{r['glb']} (the mesh with the map as its occlusionTexture)")
        return 0
    os.makedirs(args.output_dir, exist_ok=True)
    scene = _default_scene_path()
    mesh = load_mesh(scene)
    _warm_up(args)
    ao, seconds = _compute(mesh, args, "auto")
    ply = os.path.join(args.output_dir, "default_scene_ao.ply")
    png = os.path.join(args.output_dir, "default_scene_ao.png")
    save_ao(ply, mesh, ao)
    _picture(png, mesh, ao)
    print(f"baked the bundled scene ({len(mesh.vertices)} vertices, {len(mesh.faces)} triangles) "
          f"with {args.method} in {seconds:.2f} s; mean AO {float(ao.mean()):.3f}")
    print(f"wrote {ply} (AO as 'quality' and 'ao' vertex properties, grey vertex colours)")
    print(f"wrote {png} (plain shading beside AO shading)")
    return 0


def _frames_for(mesh, source, every, limit):
    """Frames from a point cache, an npz of frames, a pattern of meshes, or
    skinning data; and the skinning data itself, (rest, weights, bone matrices)
    or None, so that a solver can keep its rigid pieces' terms."""
    import numpy as np

    from .io import load_frames
    from .skinning import skin

    n = len(mesh.vertices)
    if str(source).lower().endswith(".npz") and os.path.exists(source):
        with np.load(source, allow_pickle=False) as data:
            if {"weights", "bone_matrices"} <= set(data.files):
                rest = data["rest_vertices"] if "rest_vertices" in data.files else mesh.vertices
                weights = data["weights"]
                bones = data["bone_matrices"][::every]
                if limit:
                    bones = bones[:limit]
                if len(rest) != n:
                    raise _CliError(f"{source}: skinning data has {len(rest)} vertices, the "
                                    f"mesh {n}")
                return ((skin(rest, weights, b) for b in bones), len(bones),
                        (rest, weights, bones))
    frames = load_frames(source, vertex_count=n)[::every]
    if limit:
        frames = frames[:limit]
    return frames, len(frames), None


def _cmd_animate(args):
    import numpy as np

    from .api import HierarchicalAO
    from .rigid_motion import find_rigid_pieces

    out_format = animation_format(args.output)
    if out_format is None:
        raise _CliError(f"output {args.output!r} must end in "
                        f"{one_of(animation_formats())}")
    # checked before hours of frames, not after them
    if out_format.missing() is not None:
        raise _CliError(out_format.missing())
    if args.every < 1 or (args.limit is not None and args.limit < 1):
        raise _CliError("--every and --limit must be positive")
    if args.rigid_tolerance is not None and (args.workers or args.scheduler):
        raise _CliError("--rigid-pieces keeps terms between the frames of one solver: it "
                        "solves here, not with --workers or --scheduler")
    if args.rigid_tolerance is not None and not args.rigid_tolerance >= 0.0:
        raise _CliError("--rigid-pieces takes a tolerance >= 0")
    mesh = load_mesh(args.mesh)
    frames, count, skinning = _frames_for(mesh, args.frames, args.every, args.limit)
    from tqdm import tqdm

    bar = tqdm(total=count, desc="frames", unit="frame", leave=False,
               disable=None if not args.quiet else True)
    with bar:
        if args.workers or args.scheduler:
            out, bent, positions, times, build = _animate_on_cluster(mesh, frames, args,
                                                                     bar.update)
        else:
            _warm_up(args)
            t0 = time.perf_counter()
            if skinning is not None:
                # skinning data: the rigid pieces keep their own terms between frames
                rest, weights, bone_frames = skinning
                solver = HierarchicalAO(rest, mesh.faces, opening_eps=args.eps, weights=weights,
                                        cell_layout=args.cells)
                frames = zip(frames, bone_frames)
            else:
                # frames as positions: rigid pieces found from the frames, if asked
                pieces = (None if args.rigid_tolerance is None
                          else find_rigid_pieces(mesh.vertices, frames,
                                                 tolerance=args.rigid_tolerance))
                solver = HierarchicalAO(mesh.vertices, mesh.faces, opening_eps=args.eps,
                                        cell_layout=args.cells, pieces=pieces,
                                        rigid_tolerance=args.rigid_tolerance or 0.0)
                frames = ((frame, None) for frame in frames)
            build = time.perf_counter() - t0
            out, times, positions, bent, reuse = [], [], [], [], []
            for frame, bones in frames:
                t0 = time.perf_counter()
                if bones is not None:
                    result = solver.solve(bone_matrices=bones, bent_normals=args.bent_normals)
                else:
                    result = solver.solve(frame, bent_normals=args.bent_normals)
                times.append(time.perf_counter() - t0)
                if solver.last_reuse is not None:
                    reuse.append(solver.last_reuse)
                if args.bent_normals:
                    result, b = result
                    bent.append(b)
                out.append(result)
                if out_format.positions:
                    positions.append(np.asarray(frame, dtype=np.float32))
                bar.update(1)
    out_format.write(args.output, mesh.faces,
                     np.stack(positions) if out_format.positions else None, np.stack(out),
                     args.fps, np.arange(count) * args.every, np.stack(bent) if bent else None)
    if not args.quiet:
        if args.workers or args.scheduler:
            first, rest = times
            where = (f"on {args.workers} local workers" if args.workers
                     else f"on {args.scheduler}")
            print(f"{count} frames of {len(mesh.vertices)} vertices -> {args.output}, {where}; "
                  f"{len(build)} tasks, build {np.median(build):.2f} s each; first frames of "
                  f"tasks median {np.median(first) * 1e3:.0f} ms (loading kernels included); "
                  f"then median {np.median(rest) * 1e3:.1f} ms, min {np.min(rest) * 1e3:.1f} ms, "
                  f"max {np.max(rest) * 1e3:.1f} ms per frame (refit + walk, where it ran)")
            return 0
        rest = times[1:] or times
        print(f"{count} frames of {len(mesh.vertices)} vertices -> {args.output}; build "
              f"{build:.2f} s once; first frame {times[0] * 1e3:.0f} ms (numba compilation "
              f"included); then median {np.median(rest) * 1e3:.1f} ms, min "
              f"{np.min(rest) * 1e3:.1f} ms, max {np.max(rest) * 1e3:.1f} ms per frame "
              "(refit + walk)" + (f"; kept rigid-piece terms for {np.mean(reuse):.0%} of the "
                                  "receivers" if reuse else ""))
    return 0


def _add_cluster_options(parser, what):
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=_positive_int, default=None,
                       help=f"{what}, on a Dask cluster of this many worker processes started "
                            "on this machine (needs objao[dask])")
    where.add_argument("--scheduler", default=None,
                       help=f"{what}, on the Dask cluster at this scheduler address, e.g. "
                            "tcp://10.0.0.5:8786 (needs objao[dask])")


@contextlib.contextmanager
def _cluster(args):
    """(client, numba threads per task) for ``--workers`` (a local cluster, closed
    afterwards) or ``--scheduler`` (an address the batch functions connect to)."""
    if not args.workers:
        yield args.scheduler, None
        return
    import logging

    try:
        import distributed
    except ImportError:
        raise _CliError("--workers and --scheduler need dask.distributed: "
                        "pip install 'objao[dask]'") from None
    cluster = distributed.LocalCluster(n_workers=args.workers, threads_per_worker=1,
                                       processes=True, dashboard_address=":0",
                                       silence_logs=logging.ERROR)
    client = distributed.Client(cluster)
    try:
        # the workers share this machine's cores
        yield client, max(1, (os.cpu_count() or 1) // args.workers)
    finally:
        client.close()
        cluster.close()


def _animate_on_cluster(mesh, frames, args, update):
    """The frames in chunks on Dask workers: a local cluster or a scheduler's."""
    import numpy as np

    from .batch import solve_frames

    arr = np.stack([np.asarray(f, dtype=np.float64) for f in frames])
    with _cluster(args) as (client, threads):
        result = solve_frames(mesh.vertices, mesh.faces, arr, client=client,
                              bent_normals=args.bent_normals, threads_per_task=threads,
                              progress=update, opening_eps=args.eps, cell_layout=args.cells)
    secs = result.frame_seconds
    rest = secs[~result.first_frames]
    times = (secs[result.first_frames], rest if len(rest) else secs)
    bent = list(result.bent_normals) if args.bent_normals else []
    return list(result.ao), bent, arr.astype(np.float32), times, result.build_seconds


def _cmd_batch(args):
    from tqdm import tqdm

    from .batch import bake_files

    t0 = time.perf_counter()
    with _cluster(args) as (client, threads), \
            tqdm(total=len(args.inputs), desc="files", unit="file", leave=False,
                 disable=None if not args.quiet else True) as bar:
        records = bake_files(args.inputs, args.output_dir, format=args.format, client=client,
                             errors="collect", colors=_colors(args), normals=args.normals,
                             bent_normals=args.bent_normals, threads_per_task=threads,
                             progress=bar.update, **_ao_options(args))
    failed = [r for r in records if r["error"]]
    if not args.quiet:
        for r in records:
            if not r["error"]:
                print(f"{r['input']}: {r['vertices']} vertices, {r['seconds']:.2f} s, mean AO "
                      f"{r['mean_ao']:.3f} -> {r['output']}"
                      + _kept_note(r["input"], r["output"], r))
    # the failures, and the summary when there are any, always (-q too), on stderr
    for r in failed:
        print(f"objao: error: {r['input']}: {r['error']}", file=sys.stderr)
    n, seconds = len(records), time.perf_counter() - t0
    if failed:
        print(f"objao: {n - len(failed)} of {n} file{'' if n == 1 else 's'} baked, "
              f"{len(failed)} failed, in {seconds:.1f} s", file=sys.stderr)
        return 1
    if not args.quiet:
        print(f"{n} file{'' if n == 1 else 's'} in {seconds:.1f} s")
    return 0


def _cmd_bench(args):
    from .bench import run_from_args

    return run_from_args(args)


def build_parser():
    parser = argparse.ArgumentParser(
        prog="objao", description="Per-vertex ambient occlusion for triangle meshes.")
    parser.add_argument("--version", action="version", version=f"objao {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    bake = sub.add_parser("bake", help="compute AO for a mesh file and write it out")
    bake.add_argument("input", help="mesh file (any format trimesh reads)")
    bake.add_argument("-o", "--output", required=True,
                      help="output: the input's own format keeps its asset with AO added "
                           "(.glb/.gltf from glTF: every mesh of the scene, _AO; .ply: ao and "
                           "quality properties; .obj: vertex colours); else .ply or .glb, a new "
                           "mesh of positions, faces and AO; or .npy, the AO alone")
    _add_ao_options(bake, file_normals=True)
    bake.add_argument("--picture", help="also write a PNG of the mesh shaded by AO")
    _add_bake_outputs(bake)
    maps = bake.add_argument_group(
        "AO maps", "--map SIZE bakes a texture of the mesh's UV layout instead of per-vertex AO: "
                   "-o part_ao.png (8 or 16 bit), .exr or .npy writes the map; -o part.glb from "
                   "a glTF input keeps the asset with the map as each material's "
                   "occlusionTexture (from another mesh file: a new GLB of the mesh, its UVs "
                   "and the map)")
    maps.add_argument("--map", type=_positive_int, default=None, metavar="SIZE",
                      help="bake a SIZE x SIZE AO map (texels of the UV triangles)")
    maps.add_argument("--padding", type=int, default=None,
                      help="texels of edge padding around the charts (default 4)")
    maps.add_argument("--bits", type=int, choices=(8, 16, 32), default=None,
                      help="PNG 8 (default) or 16; EXR 32 (default) or 16")
    maps.add_argument("--unwrap", action="store_true",
                      help="make UVs with xatlas first (needs objao[unwrap]); output .glb")
    maps.add_argument("--uv-set", type=int, default=None, metavar="N",
                      help="glTF: bake into TEXCOORD_N (default: the set a material's "
                           "occlusionTexture uses, else 0)")
    maps.add_argument("--crease-angle", type=float, default=None, metavar="DEG",
                      help="faces share normals across edges turning by less than this "
                           "(default 60)")
    maps.add_argument("--adaptive", action="store_true",
                      help="solve a quarter of the texels, interpolate the others where their "
                           "solved neighbours agree within 0.02 AO, solve the rest "
                           "(1.15-1.4x faster at the same MAE on the bunny's 1024 map)")
    bake.add_argument("-q", "--quiet", action="store_true", help="no progress bar or summary")
    bake.set_defaults(run=_cmd_bake)

    demo = sub.add_parser("demo", help="bake the bundled default scene, write PLY and PNG")
    demo.add_argument("-o", "--output-dir", default="objao-demo", help="folder for the results")
    demo.add_argument("--map", action="store_true",
                      help="instead: a low-poly asset baked per vertex and as an AO map "
                           "(lowpoly_vertex_vs_map.png, lowpoly_yard_ao.png, lowpoly_yard.glb)")
    _add_ao_options(demo)
    demo.set_defaults(run=_cmd_demo)

    animate = sub.add_parser("animate", help="per-frame AO of an animated mesh, (F, V) npz")
    animate.add_argument("mesh", help="the mesh (its faces are every frame's)")
    animate.add_argument("frames", help="frames: .pc2, .mdd, .npz of (F, V, 3) 'frames', a "
                                        "quoted pattern of mesh files, or an .npz of skinning "
                                        "data (rest_vertices, weights, bone_matrices)")
    animate.add_argument("-o", "--output", required=True,
                         help="output .npz (arrays ao, frame) or .usda/.usdc/.usd (time-sampled "
                              "points and primvars:ao; needs usd-core)")
    animate.add_argument("--bent-normals", action="store_true",
                         help="also write per-frame bent normals (npz array 'bent_normals', "
                              "USD primvars:bentNormal)")
    animate.add_argument("--fps", type=float, default=24.0,
                         help="frames per second written to USD (default 24)")
    animate.add_argument("--eps", type=float, default=DEFAULT_OPENING_EPS,
                         help="hierarchy accuracy knob opening_eps")
    _add_cells_option(animate)
    animate.add_argument("--rigid-pieces", dest="rigid_tolerance", type=float, nargs="?",
                         const=RIGID_TOLERANCE, default=None, metavar="TOLERANCE",
                         help="frames as positions: find the parts that move rigidly and keep "
                              "their own terms between frames (tolerance over the mesh's "
                              f"diagonal, default {RIGID_TOLERANCE:g}); skinning data keeps "
                              "its bones' pieces without it")
    animate.add_argument("--every", type=int, default=1, help="take every N-th frame")
    animate.add_argument("--limit", type=int, default=None, help="at most this many frames")
    _add_cluster_options(animate, "solve the frames in chunks")
    animate.add_argument("-q", "--quiet", action="store_true", help="no progress or summary")
    animate.set_defaults(run=_cmd_animate)

    batch = sub.add_parser("batch", help="bake many mesh files into a folder, here or on a "
                                         "Dask cluster",
                           description="Bake many mesh files into a folder, here or on a Dask "
                                       "cluster. A file that fails stops nothing else: every "
                                       "other file is written, each failed one gets a line on "
                                       "stderr, and the exit status is then 1.")
    batch.add_argument("inputs", nargs="+", help="mesh files")
    batch.add_argument("-o", "--output-dir", required=True,
                       help="folder for NAME_ao.FORMAT per input NAME.ext")
    batch.add_argument("--format", choices=BAKE_FORMATS + ("same",), default=".ply",
                       help="output format (default .ply); the input's own keeps its asset, as "
                            "for bake; 'same': each input's own (.ply for OFF, STL...)")
    _add_ao_options(batch, file_normals=True)
    _add_bake_outputs(batch)
    _add_cluster_options(batch, "one task per file (the workers must see the same paths)")
    batch.add_argument("-q", "--quiet", action="store_true", help="no progress or summary")
    batch.set_defaults(run=_cmd_batch)

    from .bench import add_arguments

    bench = sub.add_parser("bench", help="the studies: accuracy against time, costs, "
                                         "animation, scenes, HBAO, SIMD; tables and CSV",
                           description="objao's studies, one subcommand each: every speed or "
                                       "accuracy claim, reproducible in one command.")
    add_arguments(bench)
    bench.set_defaults(run=_cmd_bench)
    return parser


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except KeyboardInterrupt:
        print("objao: interrupted", file=sys.stderr)
        return 130
    except (_CliError, ObjaoError, ValueError, TypeError, OSError, ImportError) as exc:
        print(f"objao: error: {exc}", file=sys.stderr)
        return 2
