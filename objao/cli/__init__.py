"""Command line: ``objao bake | demo | animate | batch | bench <study>``.

Errors end the program with one readable line on stderr and exit status 2,
never a traceback; outputs are written atomically, so a failed run leaves no
half-written file. ``objao batch`` goes on past files that fail: it writes
every other one, prints one line per failed file and a summary on stderr,
and exits with status 1 (2 stays for a command that could not run at all).
"""
import argparse
import sys

from .. import __version__
from ..api import DEFAULT_OPENING_EPS
from ..errors import ObjaoError
from ..bake import BAKE_FORMATS
from ..rigid_motion import RIGID_TOLERANCE
from .bake import _cmd_bake, _cmd_demo
from .common import _CliError, _add_ao_options, _add_bake_outputs, _add_cells_option, _positive_int
from .frames import _add_cluster_options, _cmd_animate, _cmd_batch

__all__ = ["main", "build_parser"]


def _cmd_bench(args):
    from ..bench import run_from_args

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

    from ..bench import add_arguments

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
