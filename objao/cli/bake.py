"""``objao bake`` (per vertex or as an AO map) and ``objao demo``."""
import os
import sys

from ..bake import _bake
from ..io import load_mesh, save_ao
from .common import (_CliError, _ao_options, _colors, _compute, _default_scene_path, _kept_note,
                     _picture, _warm_up)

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
    from ..aomap import DEFAULT_CREASE_ANGLE, DEFAULT_PADDING
    from ..map_bake import bake_map_file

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


def _cmd_demo(args):
    if args.map:
        from ..map_demo import lowpoly_map_demo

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
