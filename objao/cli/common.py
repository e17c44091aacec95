"""What the commands share: errors, options, the warm-up and the AO of one mesh."""
import argparse
import os
import sys
import time

from ..api import DEFAULT_METHOD, DEFAULT_OPENING_EPS, METHODS, VISIBILITY, ambient_occlusion
from ..assets import FAMILIES
from ..io import bundled_file
from ..io.formats import ao_format, keeping_formats
from ..validation import cell_layout_argument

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
    from ..api import warm_up

    options = _ao_options(args) if hasattr(args, "rays") else {}
    seconds, compiled = warm_up(**options)
    if compiled and not getattr(args, "quiet", False):
        print(f"objao: compiled the kernels in {seconds:.1f} s (once per installation: later "
              "runs load them from numba's cache)", file=sys.stderr)


def _compute(mesh, args, progress, bent_normals=False):
    """AO (and, when asked, bent normals: then a tuple) and the seconds it took."""
    from ..geometry import as_vertices_faces, vertex_normals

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
    from ..render import Camera, render_image, save_picture, shade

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
