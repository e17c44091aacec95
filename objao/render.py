"""Pictures of AO-shaded meshes without a GPU or a display.

A small z-buffer rasterizer (numba) interpolates a per-vertex value across each
triangle; matplotlib turns the image into a PNG. Lighting is by AO alone unless
asked otherwise, so what a picture shows is the AO itself.
"""
import math

import numpy as np

from ._numba import jit_serial

__all__ = ["Camera", "rasterize", "shade", "render_image", "render_texture", "save_picture"]


class Camera:
    """A pinhole camera that frames a mesh.

    Parameters
    ----------
    azimuth, elevation : float
        Viewing direction in degrees (azimuth about the up axis, elevation above
        the horizon); the camera looks at the bounding-box centre.
    fov : float
        Vertical field of view in degrees.
    up : {"y", "z"}
        Which axis points up in the mesh.
    fill : float
        Fraction of the frame that the mesh's projection spans.
    """

    def __init__(self, azimuth=35.0, elevation=25.0, fov=30.0, up="y", fill=0.92):
        self.fill = float(fill)
        self.azimuth = float(azimuth)
        self.elevation = float(elevation)
        self.fov = float(fov)
        if up not in ("y", "z"):
            raise ValueError(f"up must be 'y' or 'z', got {up!r}")
        self.up = up

    def basis(self):
        az, el = math.radians(self.azimuth), math.radians(self.elevation)
        # direction from the target to the eye, in a y-up frame
        d = np.array([math.cos(el) * math.sin(az), math.sin(el), math.cos(el) * math.cos(az)])
        up = np.array([0.0, 1.0, 0.0])
        if self.up == "z":
            d = np.array([d[0], -d[2], d[1]])
            up = np.array([0.0, 0.0, 1.0])
        right = np.cross(up, d)
        right /= np.linalg.norm(right)
        true_up = np.cross(d, right)
        return d, right, true_up

    def project(self, vertices, width, height):
        """Screen x, y (pixels) and depth of each vertex."""
        vertices = np.asarray(vertices, dtype=np.float64)
        lo, hi = vertices.min(axis=0), vertices.max(axis=0)
        centre = 0.5 * (lo + hi)
        radius = 0.5 * max(np.linalg.norm(hi - lo), 1e-12)
        d, right, up = self.basis()
        half = math.radians(self.fov) / 2
        aspect = width / height
        fit = radius / math.sin(min(half, math.atan(math.tan(half) * aspect)))
        eye = centre + d * fit * 1.05
        rel = vertices - eye
        z = -(rel @ d)
        z = np.maximum(z, 1e-9 * fit)
        px = (rel @ right) / z
        py = (rel @ up) / z
        # zoom and centre so that the projected mesh fills the frame with a margin
        cx, cy = 0.5 * (px.min() + px.max()), 0.5 * (py.min() + py.max())
        span = max((px.max() - px.min()) / width, (py.max() - py.min()) / height, 1e-300)
        f = self.fill / span
        sx = 0.5 * width + f * (px - cx)
        sy = 0.5 * height - f * (py - cy)
        return sx, sy, z


@jit_serial
def _rasterize(sx, sy, depth, faces, values, width, height, image, zbuf):
    for t in range(faces.shape[0]):
        a, b, c = faces[t, 0], faces[t, 1], faces[t, 2]
        x0, y0, x1, y1, x2, y2 = sx[a], sy[a], sx[b], sy[b], sx[c], sy[c]
        area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        if area == 0.0:
            continue
        xmin = max(int(math.floor(min(x0, x1, x2))), 0)
        xmax = min(int(math.ceil(max(x0, x1, x2))), width - 1)
        ymin = max(int(math.floor(min(y0, y1, y2))), 0)
        ymax = min(int(math.ceil(max(y0, y1, y2))), height - 1)
        inv = 1.0 / area
        # perspective-correct interpolation: interpolate 1/z and value/z
        iz0, iz1, iz2 = 1.0 / depth[a], 1.0 / depth[b], 1.0 / depth[c]
        for py in range(ymin, ymax + 1):
            cy = py + 0.5
            for px in range(xmin, xmax + 1):
                cx = px + 0.5
                w0 = ((x1 - cx) * (y2 - cy) - (x2 - cx) * (y1 - cy)) * inv
                w1 = ((x2 - cx) * (y0 - cy) - (x0 - cx) * (y2 - cy)) * inv
                w2 = 1.0 - w0 - w1
                if w0 < 0.0 or w1 < 0.0 or w2 < 0.0:
                    continue
                iz = w0 * iz0 + w1 * iz1 + w2 * iz2
                z = 1.0 / iz
                if z < zbuf[py, px]:
                    zbuf[py, px] = z
                    image[py, px] = (w0 * values[a] * iz0 + w1 * values[b] * iz1
                                     + w2 * values[c] * iz2) * z


def rasterize(vertices, faces, values, camera=None, width=640, height=480):
    """Rasterize a per-vertex scalar.

    Returns
    -------
    image : (height, width) float64
        Interpolated value, NaN where no triangle covers the pixel.
    depth : (height, width) float64
        Camera depth, inf where empty.
    """
    camera = camera or Camera()
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    values = np.ascontiguousarray(values, dtype=np.float64)
    sx, sy, z = camera.project(vertices, width, height)
    image = np.full((height, width), np.nan)
    zbuf = np.full((height, width), np.inf)
    _rasterize(sx, sy, z, faces, values, int(width), int(height), image, zbuf)
    return image, zbuf


def _area_weighted_normals(vertices, faces):
    # a picture needs only plausible normals; render stays free of objao's stages
    tri = vertices[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(n, faces[:, k], cross)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.where(length > 0, n / np.where(length > 0, length, 1), 0.0)


def shade(vertices, faces, ao=None, camera=None, mode="ao"):
    """Per-vertex brightness for a picture.

    ``mode``: ``"ao"`` (AO alone), ``"diffuse"`` (a head light, no AO) or
    ``"diffuse*ao"`` (both).
    """
    if mode == "ao":
        return np.asarray(ao, dtype=np.float64)
    camera = camera or Camera()
    d, right, up = camera.basis()
    light = d + 0.6 * up + 0.3 * right
    light /= np.linalg.norm(light)
    n = _area_weighted_normals(np.asarray(vertices, float), np.asarray(faces))
    diffuse = 0.25 + 0.75 * np.abs(n @ light)
    if mode == "diffuse":
        return diffuse
    if mode == "diffuse*ao":
        return diffuse * np.asarray(ao, dtype=np.float64)
    raise ValueError(f"unknown shading mode {mode!r}: use 'ao', 'diffuse' or 'diffuse*ao'")


def render_image(vertices, faces, values, camera=None, width=640, height=480,
                 cmap="gray", vmin=0.0, vmax=1.0, background=(0.86, 0.89, 0.93)):
    """An RGB image ``(height, width, 3)`` in [0, 1] of a per-vertex value."""
    from matplotlib import colormaps

    image, _ = rasterize(vertices, faces, values, camera, width, height)
    covered = np.isfinite(image)
    norm = np.clip((np.nan_to_num(image) - vmin) / max(vmax - vmin, 1e-12), 0, 1)
    rgb = colormaps[cmap](norm)[..., :3]
    rgb[~covered] = background
    return rgb


def save_picture(path, panels, titles=None, dpi=100, colorbar=None):
    """Save one or more RGB images side by side as a PNG (matplotlib, no display).

    Parameters
    ----------
    panels : list of (H, W, 3) arrays
    titles : list of str, optional
    colorbar : (cmap, vmin, vmax, label), optional
        A colour bar for the last panel (for error maps).
    """
    import matplotlib
    matplotlib.use("Agg", force=False)
    from matplotlib import pyplot as plt
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    h, w = panels[0].shape[:2]
    fig, axes = plt.subplots(1, len(panels), figsize=(w * len(panels) / dpi, h / dpi + 0.4),
                             dpi=dpi, squeeze=False)
    for i, (ax, img) in enumerate(zip(axes[0], panels)):
        ax.imshow(img, interpolation="lanczos")
        ax.set_axis_off()
        if titles:
            ax.set_title(titles[i], fontsize=11)
    if colorbar is not None:
        cmap, vmin, vmax, label = colorbar
        fig.colorbar(ScalarMappable(Normalize(vmin, vmax), cmap), ax=axes[0, -1],
                     fraction=0.046, pad=0.02, label=label)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def render_texture(vertices, faces, uv, texture, camera=None, width=640, height=480,
                   background=(0.86, 0.89, 0.93)):
    """An RGB image ``(height, width, 3)`` of a mesh textured with a greyscale
    ``texture`` (``(H, W)``, row 0 at the top, ``v = 1`` there as in trimesh):
    the UVs interpolated per pixel (perspective-correct), the texture read
    bilinearly, as a renderer shows an AO map."""
    from matplotlib import colormaps

    u, _ = rasterize(vertices, faces, np.asarray(uv)[:, 0], camera, width, height)
    v, _ = rasterize(vertices, faces, np.asarray(uv)[:, 1], camera, width, height)
    covered = np.isfinite(u)
    tex = np.nan_to_num(np.asarray(texture, dtype=np.float64), nan=1.0)
    th, tw = tex.shape
    x = np.clip(np.nan_to_num(u) * tw - 0.5, 0, tw - 1)
    y = np.clip((1.0 - np.nan_to_num(v)) * th - 0.5, 0, th - 1)
    j0, i0 = np.floor(x).astype(int), np.floor(y).astype(int)
    j1, i1 = np.minimum(j0 + 1, tw - 1), np.minimum(i0 + 1, th - 1)
    fx, fy = x - j0, y - i0
    value = ((tex[i0, j0] * (1 - fx) + tex[i0, j1] * fx) * (1 - fy)
             + (tex[i1, j0] * (1 - fx) + tex[i1, j1] * fx) * fy)
    rgb = colormaps["gray"](np.clip(value, 0, 1))[..., :3]
    rgb[~covered] = background
    return rgb
