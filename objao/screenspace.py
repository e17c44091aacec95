"""Screen-space horizon-based ambient occlusion (HBAO) on depth and normal buffers.

What renderers do per pixel as a post-process, next to objao's object-space AO:

* :class:`PinholeCamera` and :func:`render_buffers`: a depth buffer (distance
  along the view axis), a normal buffer and per-pixel positions, from one
  Embree primary ray per pixel; no OpenGL needed. Users may pass their own
  depth (and normal) buffers from any renderer instead;
  :func:`normals_from_depth` derives normals when none are given.
* :func:`hbao`: per pixel, a world-space radius projected to a screen-space
  radius; ``directions`` directions, randomly rotated per pixel, each marched
  in ``steps`` jittered steps through the height field; in each direction the
  horizon rises from the tangent angle, and every rise adds
  ``f_a(d) (sin(h_new) - sin(h_old))`` with ``f_a(d) = 1 - (d / r)^2``. Angles
  are measured exactly in the slice through the view ray and the marching
  direction (in the limit of many directions this estimates the solid-angle
  occlusion without depending on the view), and a sample counts only if it
  rises above the pixel's own tangent plane, so that a plane is open
  wherever it is seen, whatever the rounding of samples to pixels.
  Optional half resolution with depth-aware upsampling and a depth-aware
  (cross-bilateral) separable Gaussian blur.
* References on the same buffers: :func:`raytraced_pixel_ao` (cosine-weighted
  rays from each pixel's surface point, same radius and falloff) and
  :func:`object_space_pixel_ao` (objao's per-vertex AO interpolated).

AO is 1 for open and 0 for occluded, 1 on background pixels.
"""
import math

import numpy as np

from ._numba import jit_parallel, jit_serial, prange
from .errors import InvalidMeshError, InvalidOptionError

__all__ = ["PinholeCamera", "Buffers", "render_buffers", "normals_from_depth", "hbao",
           "raytraced_pixel_ao", "object_space_pixel_ao"]


class PinholeCamera:
    """A pinhole camera.

    Parameters
    ----------
    position, target, up : (3,) array_like
        Eye, the point looked at, and the approximate up direction.
    fov : float
        Vertical field of view in degrees.
    width, height : int
        Image size in pixels.

    View space: x right, y down, z forward (depth = view-space z > 0).
    """

    def __init__(self, position, target, up=(0.0, 1.0, 0.0), fov=45.0, width=640, height=480):
        self.position = np.asarray(position, dtype=np.float64)
        self.target = np.asarray(target, dtype=np.float64)
        up = np.asarray(up, dtype=np.float64)
        if self.position.shape != (3,) or self.target.shape != (3,) or up.shape != (3,):
            raise InvalidOptionError("position, target and up must be 3-vectors")
        if not (0.0 < float(fov) < 180.0):
            raise InvalidOptionError(f"fov must be between 0 and 180 degrees, got {fov!r}")
        if int(width) < 2 or int(height) < 2:
            raise InvalidOptionError(f"image size must be at least 2 x 2, got {width} x {height}")
        forward = self.target - self.position
        if np.linalg.norm(forward) == 0:
            raise InvalidOptionError("camera position and target coincide")
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, up)
        if np.linalg.norm(right) < 1e-12:
            raise InvalidOptionError("camera up is parallel to the viewing direction")
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        self.forward, self.right, self.down = forward, right, down
        self.fov = float(fov)
        self.width, self.height = int(width), int(height)
        self.focal = 0.5 * self.height / math.tan(math.radians(self.fov) / 2)

    @property
    def rotation(self):
        """World-to-view rotation (rows: right, down, forward)."""
        return np.stack([self.right, self.down, self.forward])

    def scaled(self, factor):
        """The same view at another resolution."""
        return PinholeCamera(self.position, self.target, -self.down, self.fov,
                             max(2, int(round(self.width * factor))),
                             max(2, int(round(self.height * factor))))

    def pixel_rays(self):
        """Unit world-space directions of the rays through pixel centres, (H*W, 3)."""
        j, i = np.meshgrid(np.arange(self.width) + 0.5, np.arange(self.height) + 0.5)
        x = (j - 0.5 * self.width) / self.focal
        y = (i - 0.5 * self.height) / self.focal
        d = (x[..., None] * self.right + y[..., None] * self.down + self.forward)
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        return d.reshape(-1, 3)


class Buffers:
    """Per-pixel buffers of one view (``mask`` False on background pixels).

    Attributes: ``depth`` (H, W) view-space z (inf on background), ``normal``
    (H, W, 3) world-space unit normals facing the camera, ``position``
    (H, W, 3) world-space surface points, ``prim`` (H, W) triangle index (-1),
    ``bary`` (H, W, 2) barycentric weights of the triangle's 2nd and 3rd
    corners, ``camera``.
    """

    def __init__(self, depth, normal, position, prim, bary, camera):
        self.depth, self.normal, self.position = depth, normal, position
        self.prim, self.bary, self.camera = prim, bary, camera

    @property
    def mask(self):
        return np.isfinite(self.depth)


def render_buffers(mesh, faces=None, camera=None, *, normals=None, smooth=True):
    """Depth, normal and position buffers by one Embree primary ray per pixel.

    Parameters
    ----------
    mesh : trimesh.Trimesh or (V, 3) array_like
    faces : (F, 3) array_like, optional
    camera : PinholeCamera
    normals : (V, 3) array_like, optional
        Vertex normals to interpolate (default: angle-weighted normals).
    smooth : bool
        Interpolate vertex normals (True) or use face normals.
    """
    from .geometry import as_vertices_faces, face_normals_areas, vertex_normals
    from .raytrace import EmbreeOccluder

    if camera is None:
        raise InvalidOptionError("render_buffers needs a camera")
    vertices, faces = as_vertices_faces(mesh, faces)
    occ = EmbreeOccluder(vertices[faces])
    dirs = camera.pixel_rays()
    orig = np.broadcast_to(camera.position, dirs.shape)
    hit = occ._scene.run(occ.local(orig), np.ascontiguousarray(dirs, dtype=np.float32), output=1)
    prim = hit["primID"].astype(np.int64)
    ok = prim >= 0
    t = hit["tfar"].astype(np.float64)
    position = camera.position + dirs * t[:, None]
    depth = np.where(ok, (position - camera.position) @ camera.forward, np.inf)
    bary = np.column_stack([hit["u"], hit["v"]]).astype(np.float64)
    if smooth:
        vn = vertex_normals(vertices, faces) if normals is None else np.asarray(normals, float)
        f = faces[np.where(ok, prim, 0)]
        w1, w2 = bary[:, :1], bary[:, 1:]
        n = (1 - w1 - w2) * vn[f[:, 0]] + w1 * vn[f[:, 1]] + w2 * vn[f[:, 2]]
    else:
        fn, _ = face_normals_areas(vertices, faces)
        n = fn[np.where(ok, prim, 0)]
    length = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.where(length > 0, n / np.where(length > 0, length, 1), 0.0)
    # face the camera: a buffer shows the side that is seen
    flip = np.einsum("ij,ij->i", n, dirs) > 0
    n[flip] *= -1
    n[~ok] = 0.0
    position[~ok] = np.nan
    shape = (camera.height, camera.width)
    return Buffers(depth.reshape(shape), n.reshape(shape + (3,)), position.reshape(shape + (3,)),
                   np.where(ok, prim, -1).reshape(shape), bary.reshape(shape + (2,)), camera)


@jit_serial
def _view_position(i, j, z, cx, cy, focal):
    return (j + 0.5 - cx) / focal * z, (i + 0.5 - cy) / focal * z, z


@jit_parallel
def _normals_from_depth_kernel(depth, cx, cy, focal, out):
    h, w = depth.shape
    for i in prange(h):
        for j in range(w):
            z = depth[i, j]
            out[i, j, 0] = 0.0
            out[i, j, 1] = 0.0
            out[i, j, 2] = 0.0
            if not math.isfinite(z):
                continue
            px, py, pz = _view_position(i, j, z, cx, cy, focal)
            # the smaller of the two one-sided differences, so that edges stay sharp
            dxs = (0.0, 0.0, 0.0)
            dys = (0.0, 0.0, 0.0)
            found_x = False
            found_y = False
            bx = 1e300
            for s in (-1, 1):
                jj = j + s
                if 0 <= jj < w and math.isfinite(depth[i, jj]):
                    qx, qy, qz = _view_position(i, jj, depth[i, jj], cx, cy, focal)
                    if abs(depth[i, jj] - z) < bx:
                        bx = abs(depth[i, jj] - z)
                        dxs = ((qx - px) * s, (qy - py) * s, (qz - pz) * s)
                        found_x = True
            by = 1e300
            for s in (-1, 1):
                ii = i + s
                if 0 <= ii < h and math.isfinite(depth[ii, j]):
                    qx, qy, qz = _view_position(ii, j, depth[ii, j], cx, cy, focal)
                    if abs(depth[ii, j] - z) < by:
                        by = abs(depth[ii, j] - z)
                        dys = ((qx - px) * s, (qy - py) * s, (qz - pz) * s)
                        found_y = True
            if not (found_x and found_y):
                continue
            nx = dys[1] * dxs[2] - dys[2] * dxs[1]
            ny = dys[2] * dxs[0] - dys[0] * dxs[2]
            nz = dys[0] * dxs[1] - dys[1] * dxs[0]
            ln = math.sqrt(nx * nx + ny * ny + nz * nz)
            if ln <= 0.0:
                continue
            nx, ny, nz = nx / ln, ny / ln, nz / ln
            if nx * px + ny * py + nz * pz > 0.0:
                nx, ny, nz = -nx, -ny, -nz
            out[i, j, 0] = nx
            out[i, j, 1] = ny
            out[i, j, 2] = nz


def normals_from_depth(depth, camera):
    """View-space unit normals (facing the camera) from a depth buffer.

    Finite differences of the reconstructed positions, taking on each axis the
    neighbour nearer in depth, so that silhouettes do not smear the normals.
    """
    depth = _check_depth(depth, camera)
    out = np.zeros(depth.shape + (3,))
    _normals_from_depth_kernel(depth, 0.5 * camera.width, 0.5 * camera.height, camera.focal, out)
    return out


def _check_depth(depth, camera):
    d = np.asarray(depth, dtype=np.float64)
    if d.shape != (camera.height, camera.width):
        raise InvalidMeshError(
            f"depth must have the camera's shape ({camera.height}, {camera.width}), got {d.shape}")
    if np.isnan(d).any():
        raise InvalidMeshError("depth holds NaN: mark background pixels with inf")
    if (d <= 0).any():
        raise InvalidMeshError("depth must be positive (distance along the view axis)")
    return np.ascontiguousarray(d)


@jit_serial
def _hash01(i, j, k):
    h = (i * 73856093) ^ (j * 19349663) ^ (k * 83492791)
    h = (h ^ (h >> 13)) * 1274126177
    h = h ^ (h >> 16)
    return (h & 0xFFFFFF) / 16777216.0


@jit_parallel(image=True)
def _hbao_kernel(depth, normal, rotation, cx, cy, focal, radius, directions, steps, seed,
                 angle_bias, out):
    h, w = depth.shape
    hf = float(h)
    wf = float(w)
    inv_f = 1.0 / focal
    r2 = radius * radius
    inv_r2 = 1.0 / r2
    # rotating by a fixed step replaces the trigonometry of each direction
    cstep = math.cos(2.0 * math.pi / directions)
    sstep = math.sin(2.0 * math.pi / directions)
    cos_bias = math.cos(angle_bias)
    sin_bias = math.sin(angle_bias)
    half_rows = (h + 1) // 2
    # a 4 x 4 tile of random rotations and jitters, repeated over the image as
    # in renderers (the blur's 15 x 15 window removes the tiling); tabulated,
    # as a sine and cosine per pixel cost a tenth of the march
    tile_cos = np.empty((4, 4))
    tile_sin = np.empty((4, 4))
    tile_jitter = np.empty((4, 4))
    for a in range(4):
        for b in range(4):
            rot = _hash01(a, b, seed) * (2.0 * math.pi / directions)
            tile_cos[a, b] = math.cos(rot)
            tile_sin[a, b] = math.sin(rot)
            tile_jitter[a, b] = _hash01(b, a, seed + 7)
    for row in prange(h):
        # prange hands each thread a contiguous range; taking even rows in the
        # first half and odd rows in the second gives each thread the same
        # mix of sky and ground
        i = 2 * row if row < half_rows else 2 * (row - half_rows) + 1
        for j in range(w):
            z = depth[i, j]
            if not (z < 1e300):
                out[i, j] = 1.0
                continue
            px = (j + 0.5 - cx) * inv_f * z
            py = (i + 0.5 - cy) * inv_f * z
            pz = z
            # world-space normals are turned into view space here, not by a
            # separate pass over the whole buffer
            wx, wy, wz = normal[i, j, 0], normal[i, j, 1], normal[i, j, 2]
            if not (abs(wx) + abs(wy) + abs(wz) < 1e300):
                out[i, j] = 1.0  # no usable normal (NaN or inf)
                continue
            nx = rotation[0, 0] * wx + rotation[0, 1] * wy + rotation[0, 2] * wz
            ny = rotation[1, 0] * wx + rotation[1, 1] * wy + rotation[1, 2] * wz
            nz = rotation[2, 0] * wx + rotation[2, 1] * wy + rotation[2, 2] * wz
            inv_pl = 1.0 / math.sqrt(px * px + py * py + pz * pz)
            vx, vy, vz = -px * inv_pl, -py * inv_pl, -pz * inv_pl  # towards the eye
            nv = nx * vx + ny * vy + nz * vz
            if nv < 0.0:
                nx, ny, nz, nv = -nx, -ny, -nz, -nv
            r_px = radius * focal / z
            if r_px < 1.0 or (nx == 0.0 and ny == 0.0 and nz == 0.0):
                out[i, j] = 1.0
                continue
            step = r_px / (steps + 1)
            jitter = tile_jitter[i & 3, j & 3]
            sx = tile_cos[i & 3, j & 3]
            sy = tile_sin[i & 3, j & 3]
            occlusion = 0.0
            for k in range(directions):
                if k > 0:
                    sx, sy = sx * cstep - sy * sstep, sx * sstep + sy * cstep
                # the slice: the plane through the eye that holds this pixel's
                # ray and the marching direction. D: the direction in it
                # orthogonal to V (|S - (S.V) V|^2 = 1 - (S.V)^2 for unit S, V).
                # Angles are elevations from D towards V.
                wd = sx * vx + sy * vy
                dl2 = 1.0 - wd * wd
                if dl2 <= 1e-24:
                    continue
                inv_dl = 1.0 / math.sqrt(dl2)
                dx, dy, dz = (sx - wd * vx) * inv_dl, (sy - wd * vy) * inv_dl, -wd * vz * inv_dl
                # tangent angle t: the surface's line in the slice (signed)
                nd = nx * dx + ny * dy + nz * dz
                tl2 = nv * nv + nd * nd
                if tl2 <= 0.0:
                    continue
                inv_tl = 1.0 / math.sqrt(tl2)
                # the horizon starts at t plus the bias
                sin_h = (nv * sin_bias - nd * cos_bias) * inv_tl
                acc = 0.0
                fi = i + 0.5 + sy * (jitter + 1.0) * step
                fj = j + 0.5 + sx * (jitter + 1.0) * step
                di = sy * step
                dj = sx * step
                for s in range(steps):
                    if fi < 0.0 or fj < 0.0 or fi >= hf or fj >= wf:
                        break  # off screen: what lies there is unknown
                    # the nearest pixel, at its own centre: a true surface point
                    ni = int(fi)
                    nj = int(fj)
                    zs = depth[ni, nj]
                    qx = (nj + 0.5 - cx) * inv_f * zs
                    qy = (ni + 0.5 - cy) * inv_f * zs
                    fi += di
                    fj += dj
                    if not (zs < 1e300):
                        continue  # background
                    if ni == i and nj == j:
                        # a step shorter than a pixel lands on the pixel itself:
                        # its rebuilt offset is rounding noise, and the angle
                        # of noise is anything (found at half resolution)
                        continue
                    hx, hy, hz = qx - px, qy - py, zs - pz
                    d2 = hx * hx + hy * hy + hz * hz
                    if d2 >= r2 or d2 <= 0.0:
                        continue
                    dist = math.sqrt(d2)
                    # only what rises above the pixel's own tangent plane (by
                    # the bias angle) occludes: a plane never does, whatever
                    # a sample's offset from the marching line
                    if hx * nx + hy * ny + hz * nz <= sin_bias * dist:
                        continue
                    hv = hx * vx + hy * vy + hz * vz
                    # sin of the sample's elevation in the slice
                    if hv <= sin_h * dist:
                        continue
                    hd = hx * dx + hy * dy + hz * dz
                    sin_s = hv / math.sqrt(hv * hv + hd * hd)
                    if sin_s > sin_h:
                        acc += (1.0 - d2 * inv_r2) * (sin_s - sin_h)
                        sin_h = sin_s
                occlusion += acc
            ao = 1.0 - occlusion / directions
            out[i, j] = 0.0 if ao < 0.0 else (1.0 if ao > 1.0 else ao)


@jit_parallel(image=True)
def _bilateral_pass(src, depth, out, taps, depth_sigma, vertical):
    h, w = src.shape
    half = (taps.shape[0] - 1) // 2
    for i in prange(h):
        # the tap loop is outside the loop over the row, so that the inner
        # loop runs over contiguous pixels and vectorises
        total = np.zeros(w)
        weight = np.zeros(w)
        inv_scale = np.empty(w)
        for j in range(w):
            inv_scale[j] = 0.5 / (depth_sigma * depth[i, j])
        for o in range(-half, half + 1):
            t = taps[o + half]
            if vertical:
                ii = i + o
                if ii < 0 or ii >= h:
                    continue
                for j in range(w):
                    rel = (depth[ii, j] - depth[i, j]) * inv_scale[j]
                    # a biweight in relative depth: zero beyond two depth_sigma,
                    # so edges are kept, and no exp or division per tap;
                    # background (inf) gives weight 0
                    q = max(1.0 - rel * rel, 0.0)
                    total[j] += t * q * q * src[ii, j]
                    weight[j] += t * q * q
            else:
                for j in range(max(0, -o), min(w, w - o)):
                    rel = (depth[i, j + o] - depth[i, j]) * inv_scale[j]
                    q = max(1.0 - rel * rel, 0.0)
                    total[j] += t * q * q * src[i, j + o]
                    weight[j] += t * q * q
        for j in range(w):
            v = src[i, j]
            # background receivers keep their value (their sums may be NaN)
            if depth[i, j] < 1e300 and weight[j] > 0.0:
                v = total[j] / weight[j]
            out[i, j] = 0.0 if v < 0.0 else (1.0 if v > 1.0 else v)


@jit_parallel
def _upsample(low, low_depth, depth, out):
    h, w = depth.shape
    lh, lw = low.shape
    for i in prange(h):
        for j in range(w):
            z = depth[i, j]
            if not math.isfinite(z):
                out[i, j] = 1.0
                continue
            # the four low-resolution neighbours, bilinear weights times depth likeness
            # low-resolution pixel (a, b) is full-resolution pixel (2a, 2b)
            fy = 0.5 * i
            fx = 0.5 * j
            y0 = int(math.floor(fy))
            x0 = int(math.floor(fx))
            total = 0.0
            weight = 0.0
            for a in range(2):
                for b in range(2):
                    yy = min(max(y0 + a, 0), lh - 1)
                    xx = min(max(x0 + b, 0), lw - 1)
                    zz = low_depth[yy, xx]
                    if not math.isfinite(zz):
                        continue
                    wy = 1.0 - abs(fy - (y0 + a))
                    wx = 1.0 - abs(fx - (x0 + b))
                    rel = (zz - z) / (0.02 * z)
                    wt = max(wy, 0.0) * max(wx, 0.0) * math.exp(-0.5 * rel * rel) + 1e-12
                    total += wt * low[yy, xx]
                    weight += wt
            out[i, j] = total / weight if weight > 0.0 else 1.0


def hbao(depth, camera, normals=None, *, radius, directions=8, steps=8, seed=0, blur=True,
         blur_size=15, half_resolution=False, angle_bias=0.1, view_space_normals=None):
    """Horizon-based AO of a depth buffer.

    Parameters
    ----------
    depth : (H, W) float
        Distance along the camera's view axis (view-space z), inf on background.
    camera : PinholeCamera
    normals : (H, W, 3) float, optional
        World-space unit normals (as :func:`render_buffers` gives them);
        derived from the depth when not given.
    radius : float
        World-space radius of the occlusion search; ``f_a(d) = 1 - (d / r)^2``.
    directions, steps : int
        Marching directions per pixel (randomly rotated) and jittered steps in each.
    seed : int
        Seed of the per-pixel rotations and jitter.
    blur : bool
        Apply a depth-aware separable Gaussian of ``blur_size`` x ``blur_size`` taps.
    half_resolution : bool
        March at half resolution and upsample with depth-aware weights.
    angle_bias : float
        Radians above the tangent plane below which nothing counts; hides the
        facets of tessellated surfaces.
    view_space_normals : bool, optional
        Whether ``normals`` are in view space already (default: world space).

    Returns
    -------
    (H, W) float32
        AO in [0, 1], 1 = open (and on background pixels).
    """
    depth = _check_depth(depth, camera)
    for name, value in (("directions", directions), ("steps", steps), ("blur_size", blur_size)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
            raise InvalidOptionError(f"{name} must be a positive integer, got {value!r}")
    if not (isinstance(radius, (int, float, np.floating)) and math.isfinite(radius)
            and radius > 0):
        raise InvalidOptionError(f"radius must be a positive number, got {radius!r}")
    rotation = np.eye(3)
    if normals is None:
        vn = normals_from_depth(depth, camera)
    else:
        vn = np.asarray(normals, dtype=np.float64)
        if vn.shape != depth.shape + (3,):
            raise InvalidMeshError(
                f"normals must have shape {depth.shape + (3,)} to match depth, got {vn.shape}")
        if not view_space_normals:
            rotation = np.ascontiguousarray(camera.rotation, dtype=np.float64)
    vn = np.ascontiguousarray(vn)

    def march(d, nrm, cx, cy, focal):
        out = np.empty(d.shape)
        _hbao_kernel(d, nrm, rotation, cx, cy, focal, float(radius), int(directions),
                     int(steps), int(seed), float(angle_bias), out)
        return out

    if half_resolution:
        # every other pixel of every other row, at its own ray: positions
        # rebuilt from the low-resolution depth are then true surface points
        # (a coarser camera's pixel centres would sit half a pixel off, and
        # tilt a plane against its own normals)
        low_depth = np.ascontiguousarray(depth[::2, ::2])
        low_n = np.ascontiguousarray(vn[::2, ::2])
        low = march(low_depth, low_n, 0.5 * (0.5 * camera.width) + 0.25,
                    0.5 * (0.5 * camera.height) + 0.25, 0.5 * camera.focal)
        ao = np.empty(depth.shape)
        _upsample(low, low_depth, depth, ao)
    else:
        ao = march(depth, vn, 0.5 * camera.width, 0.5 * camera.height, camera.focal)
    if blur:
        half = int(blur_size) // 2
        tmp = np.empty_like(ao)
        out = np.empty(ao.shape, dtype=np.float32)
        sigma = max(half / 2.0, 0.5)
        taps = np.exp(-0.5 * (np.arange(-half, half + 1) / sigma) ** 2)
        _bilateral_pass(ao, depth, tmp, taps, 0.02, False)
        _bilateral_pass(tmp, depth, out, taps, 0.02, True)  # clamps to [0, 1] as it writes
        return out
    return np.clip(ao, 0.0, 1.0).astype(np.float32)


def raytraced_pixel_ao(buffers, mesh, faces=None, *, radius, rays=256, seed=0, offset=None):
    """Cosine-weighted ray-traced AO at every pixel's surface point, same radius
    and the same quadratic falloff as HBAO (the per-pixel reference)."""
    from .geometry import as_vertices_faces, bounding_diagonal
    from .kernels import FALLOFF_QUADRATIC
    from .raytrace import raytraced_accessibility

    vertices, faces = as_vertices_faces(mesh, faces)
    mask = buffers.mask
    out = np.ones(mask.shape, dtype=np.float32)
    if not mask.any():
        return out
    if offset is None:
        offset = 1e-4 * bounding_diagonal(vertices)
    pts = buffers.position[mask]
    nrm = buffers.normal[mask]
    ao = raytraced_accessibility(vertices[faces], pts, nrm, rays=rays, seed=seed, offset=offset,
                                 max_distance=radius, falloff_mode=FALLOFF_QUADRATIC)
    out[mask] = ao
    return out


def object_space_pixel_ao(buffers, faces, vertex_ao):
    """Per-vertex AO interpolated to the pixels with the hit barycentrics."""
    faces = np.asarray(faces)
    vertex_ao = np.asarray(vertex_ao, dtype=np.float64)
    mask = buffers.mask
    out = np.ones(mask.shape, dtype=np.float32)
    f = faces[buffers.prim[mask]]
    w1, w2 = buffers.bary[mask][:, 0], buffers.bary[mask][:, 1]
    out[mask] = (1 - w1 - w2) * vertex_ao[f[:, 0]] + w1 * vertex_ao[f[:, 1]] + w2 * vertex_ao[f[:, 2]]
    return out
