"""``objao bench hbao``: screen space against object space and rays, same pictures.

Per scene (a mesh on a ground plane, the elephant on one where the shared
clip is here, the box of balls): HBAO at several settings timed and scored
against per-pixel rays with the same radius and falloff, and objao's
object-space AO interpolated over the same pixels. The parts are apart:
:func:`measure_scene` renders and times, :func:`score_scene` scores,
:func:`plot_hbao` draws the images and error maps, the table prints.
"""
import os
import statistics
import sys

import numpy as np

from ..api import ambient_occlusion
from ..io import bundled_file, load_mesh
from .common import Column, Table, add_output_arguments, positive_int, shared_meshes_dir, \
    timed, write_outputs

__all__ = ["HBAO_CONFIGS", "hbao_scenes", "measure_scene", "score_scene", "plot_hbao",
           "hbao_study", "add_arguments", "run"]

COMMAND = "hbao"
HELP = ("screen space against object space and rays on the same pictures: table, CSV and a "
        "PNG of images and error maps")

# (directions, steps, blur, half resolution)
HBAO_CONFIGS = ((4, 4, True, False), (8, 8, False, False), (8, 8, True, False),
                (8, 8, True, True), (16, 16, True, False), (16, 16, True, True))
# the setting shown in the picture (one of HBAO_CONFIGS)
PICTURED = (8, 8, True, False)

COLUMNS = (Column("scene", width=28), Column("method", width=42), Column("ms", fmt=".1f"),
           Column("mae", "MAE", fmt=".4f"))


def _join(v1, f1, v2, f2):
    return np.vstack([v1, v2]), np.vstack([np.asarray(f1), np.asarray(f2) + len(v1)])


def hbao_scenes():
    """(name, vertices, faces) of the comparison scenes that exist here."""
    import trimesh
    from trimesh.remesh import subdivide_to_size

    from ..procedural import box_of_balls
    from ..skinning import skin

    out = []
    m = load_mesh(bundled_file("default_scene.ply"))
    out.append(("mesh on a ground plane", np.asarray(m.vertices), np.asarray(m.faces)))
    folder = shared_meshes_dir()
    clip = os.path.join(folder, "elephant-anim.npz") if folder else None
    if clip and os.path.exists(clip):
        c = np.load(clip)
        v = skin(c["rest_vertices"], c["weights"], c["bone_matrices"][200])
        lo, hi = v.min(axis=0), v.max(axis=0)
        size = 1.6 * (hi - lo).max()
        g = trimesh.creation.box(extents=[size, size, 0.01 * size])
        gv, gf = subdivide_to_size(g.vertices, g.faces, max_edge=size / 30)
        # the clip is y-up: lay the slab flat (swapping two axes mirrors it,
        # so the winding is reversed to keep its normals outward)
        gv = gv[:, [0, 2, 1]] + [0.5 * (lo[0] + hi[0]), lo[1] - 0.005 * size, 0.5 * (lo[2] + hi[2])]
        out.append(("elephant on a ground plane", *_join(v, c["faces"], gv, gf[:, ::-1])))
    v, f = box_of_balls()
    out.append(("box of balls", v[:, [0, 2, 1]], f[:, ::-1]))
    return out


def _scene_camera(vertices, width, height):
    from ..screenspace import PinholeCamera

    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    centre = 0.5 * (lo + hi)
    size = np.linalg.norm(hi - lo)
    eye = centre + size * np.array([0.55, 0.45, 0.75])
    return PinholeCamera(eye, centre, up=(0, 1, 0), fov=40, width=width, height=height)


def _label(dirs, steps, blur, half):
    return (f"HBAO {dirs} dirs x {steps} steps" + (", blur" if blur else "")
            + (", half res" if half else ""))


def measure_scene(vertices, faces, width=640, height=480, repeats=3, rays=256,
                  radius_fraction=0.08, configs=HBAO_CONFIGS):
    """One scene rendered and timed: the ray-traced reference, objao's
    object-space AO (per vertex, interpolated to the pixels) and HBAO per
    setting (median of ``repeats`` after a first call).

    Returns
    -------
    dict
        ``mask``, ``radius``, ``reference`` (image, seconds), ``object`` (image,
        seconds) and ``hbao``: ``{config: (image, median seconds)}``.
    """
    from ..screenspace import hbao, object_space_pixel_ao, raytraced_pixel_ao, render_buffers

    v, f = vertices, faces
    cam = _scene_camera(v, width, height)
    buf = render_buffers(v, f, cam)
    r = radius_fraction * float(np.linalg.norm(np.ptp(v, axis=0)))
    ref, ref_s = timed(raytraced_pixel_ao, buf, v, f, radius=r, rays=rays)
    ambient_occlusion(v[:3], np.array([[0, 1, 2]]), max_distance=r)  # compile first
    vao, obj_s = timed(ambient_occlusion, v, f, max_distance=r, falloff="quadratic")
    obj = object_space_pixel_ao(buf, f, vao)
    images = {}
    for dirs, steps, blur, half in configs:
        def run_hbao():
            return hbao(buf.depth, cam, buf.normal, radius=r, directions=dirs, steps=steps,
                        blur=blur, half_resolution=half)

        run_hbao()
        times = []
        for _ in range(repeats):
            img, seconds = timed(run_hbao)
            times.append(seconds)
        images[(dirs, steps, blur, half)] = (img, statistics.median(times))
    return {"mask": buf.mask, "radius": r, "reference": (ref, ref_s), "object": (obj, obj_s),
            "hbao": images}


def score_scene(name, measured, width, height, rays):
    """The rows of one measured scene: milliseconds and MAE against the rays."""
    mask = measured["mask"]
    ref, ref_s = measured["reference"]
    obj, obj_s = measured["object"]
    base = {"scene": name, "width": width, "height": height, "radius": measured["radius"],
            "pixels": int(mask.sum())}
    rows = [{**base, "method": "object space (hierarchy, per vertex)", "ms": 1e3 * obj_s,
             "mae": float(np.abs(obj - ref)[mask].mean())},
            {**base, "method": f"ray traced reference ({rays} rays)", "ms": 1e3 * ref_s,
             "mae": 0.0}]
    for config, (img, seconds) in measured["hbao"].items():
        rows.append({**base, "method": _label(*config), "ms": 1e3 * seconds,
                     "mae": float(np.abs(img - ref)[mask].mean())})
    return rows


def _panels(measured):
    from matplotlib import colormaps

    mask = measured["mask"]
    ref = measured["reference"][0]

    def grey(a):
        return np.repeat(np.where(mask, a, 1.0)[..., None], 3, axis=2)

    def errmap(a):
        return colormaps["magma"](np.clip(np.abs(a - ref) / 0.3, 0, 1))[..., :3] * \
            mask[..., None] + (~mask[..., None]) * 1.0

    best, obj = measured["hbao"][PICTURED][0], measured["object"][0]
    return [grey(ref), grey(best), grey(obj), errmap(best), errmap(obj)]


def plot_hbao(panels, titles, path):
    """Per scene a row: the rays, HBAO 8 x 8 with blur, object space, and the
    two error maps."""
    import matplotlib
    matplotlib.use("Agg", force=False)
    from matplotlib import pyplot as plt

    cols = ["rays (reference)", "HBAO 8x8 + blur", "object space", "|HBAO - rays|",
            "|object - rays|"]
    fig, axes = plt.subplots(len(panels), 5, figsize=(20, 3.2 * len(panels)), squeeze=False)
    for r_i, row in enumerate(panels):
        for c_i, img in enumerate(row):
            ax = axes[r_i, c_i]
            ax.imshow(img)
            ax.set_axis_off()
            ax.set_title(f"{titles[r_i]}: {cols[c_i]}" if c_i == 0 else cols[c_i], fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def hbao_study(width=640, height=480, repeats=3, rays=256, radius_fraction=0.08, out=sys.stdout,
               picture=None):
    """Per scene: HBAO settings timed and scored against per-pixel rays with the
    same radius and falloff, and objao's object-space AO interpolated; with
    ``picture``, a PNG of the images and error maps."""
    table = Table(COLUMNS, out)
    rows, panels, titles = [], [], []
    for name, v, f in hbao_scenes():
        measured = measure_scene(v, f, width, height, repeats, rays, radius_fraction)
        scene_rows = score_scene(name, measured, width, height, rays)
        table.print(scene_rows)
        rows += scene_rows
        if picture is not None:
            panels.append(_panels(measured))
            titles.append(name)
    if picture is not None and panels:
        plot_hbao(panels, titles, picture)
    return rows


def add_arguments(parser):
    parser.add_argument("--width", type=positive_int, default=640, help="pixels (default 640)")
    parser.add_argument("--height", type=positive_int, default=480, help="pixels (default 480)")
    parser.add_argument("--repeats", type=positive_int, default=3,
                        help="timed repeats after the first call, median (default 3)")
    parser.add_argument("--rays", type=positive_int, default=256,
                        help="rays per pixel of the reference (default 256)")
    parser.add_argument("--radius-fraction", type=float, default=0.08,
                        help="AO radius as a fraction of the scene's diagonal (default 0.08)")
    parser.add_argument("--plot", default="hbao_comparison.png",
                        help="PNG of the images and error maps (default hbao_comparison.png)")
    add_output_arguments(parser, "hbao.csv")


def run(args):
    rows = hbao_study(args.width, args.height, args.repeats, args.rays, args.radius_fraction,
                      out=sys.stdout, picture=args.plot)
    write_outputs(rows, args, also=[args.plot])
    return rows
