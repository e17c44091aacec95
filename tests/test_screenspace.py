"""HBAO on buffers made by Embree primary rays, against analytic cases and references."""
import numpy as np
import pytest

import objao
from objao.screenspace import (PinholeCamera, hbao, normals_from_depth, object_space_pixel_ao,
                               raytraced_pixel_ao, render_buffers)

import scenes


def corner(size=4.0, cells=40):
    floor = scenes.grid(size=size, cells=cells)                     # z = 0, normal +z
    wv, wf = scenes.grid(size=size, cells=cells)
    wall = (np.column_stack([np.zeros(len(wv)), wv[:, 0], wv[:, 1] + size / 2]), wf)
    # the wall stands in the plane x = 0 facing +x; floor at x > 0
    wall_v = wall[0]
    fv = floor[0] + [size / 2, 0, 0]
    v, f = scenes.combine((fv, floor[1]), (wall_v, wall[1]))
    # orient the wall towards +x
    tri = v[f[len(floor[1]):]]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    if n[:, 0].mean() < 0:
        f[len(floor[1]):] = f[len(floor[1]):, ::-1]
    return v, f


def test_plane_alone_is_open_everywhere():
    v, f = scenes.grid(size=20, cells=20)
    cam = PinholeCamera([0, -6, 4], [0, 0, 0], up=[0, 0, 1], fov=50, width=160, height=120)
    b = render_buffers(v, f, cam)
    assert b.mask.mean() > 0.5
    # radius 0.15 makes the steps shorter than a pixel (r is 1-3 pixels), so
    # samples land on the pixel itself: that must not occlude it
    for radius in (1.0, 0.15):
        for kw in ({}, {"blur": False}, {"half_resolution": True},
                   {"half_resolution": True, "blur": False}):
            ao = hbao(b.depth, cam, b.normal, radius=radius, **kw)
            assert np.all(ao == 1.0), (radius, kw)
    # normals derived from depth give the same on a plane
    assert np.all(hbao(b.depth, cam, radius=1.0, blur=False) == 1.0)


def wall_occlusion(x, r, n=600):
    """Cosine-weighted occlusion, falloff 1 - (d/r)^2, of an infinite wall at
    distance x from a point on the floor: a plain quadrature over the disc."""
    u = (np.arange(n) + 0.5) / n
    u1, u2 = np.meshgrid(u, u)
    rad, phi = np.sqrt(u1), 2 * np.pi * u2
    wx = rad * np.cos(phi)             # cosine-weighted directions (Malley)
    with np.errstate(divide="ignore"):
        d = np.where(wx < 0, x / -wx, np.inf)
    return float(np.mean(np.where(d < r, 1 - (d / r) ** 2, 0.0)))


def test_right_angle_corner():
    # At the foot of a wall half the hemisphere is covered: AO -> 1/2 as the
    # distance x to the wall goes to 0 (every weighting agrees there, and the
    # falloff 1 - (d/r)^2 tends to 1). Beyond x = r nothing is within reach:
    # AO = 1 exactly. Checked on the floor pixels without blur. In between,
    # against the quadrature of the same quantity (wall_occlusion): measured
    # MAE 0.010 and summed occlusion 0.99 of the integral's at 16 x 16; asked
    # 0.02 and 0.93-1.07 (occlusion scaled by 0.85 or 1.15 lands outside).
    v, f = corner()
    r = 0.5
    cam = PinholeCamera([3.0, -2.5, 2.5], [0.6, 0.0, 0.2], up=[0, 0, 1], fov=45, width=320,
                        height=240)
    b = render_buffers(v, f, cam)
    ao = hbao(b.depth, cam, b.normal, radius=r, blur=False, directions=16, steps=16)
    x = b.position[..., 0]
    floor = b.mask & (np.abs(b.position[..., 2]) < 1e-6) & (np.abs(b.position[..., 1]) < 1.0)
    near = floor & (x < 0.03 * r)
    far = floor & (x > 1.05 * r)
    assert near.sum() > 20 and far.sum() > 100
    assert np.median(ao[near]) == pytest.approx(0.5, abs=0.06)
    assert np.all(ao[far] == 1.0)
    # and AO rises with the distance from the wall
    bands = [np.median(ao[floor & (x > a * r) & (x < (a + 0.2) * r)]) for a in (0.1, 0.4, 0.7)]
    assert bands[0] < bands[1] < bands[2]
    between = floor & (x > 0.02 * r) & (x < r)
    grid = np.linspace(0.0, r, 201)
    occlusion = np.interp(x[between], grid, [wall_occlusion(max(g, 1e-9), r, n=300) for g in grid])
    got = 1.0 - ao[between].astype(float)
    assert np.abs(got - occlusion).mean() < 0.02
    assert 0.93 <= got.sum() / occlusion.sum() <= 1.07


def test_reference_matches_the_wall_integral():
    # the per-pixel ray-traced reference (512 rays: noise about 0.02) against
    # the quadrature of the same quantity, for floor pixels in front of the wall
    v, f = corner()
    r = 0.5
    cam = PinholeCamera([3.0, -2.5, 2.5], [0.6, 0.0, 0.2], up=[0, 0, 1], fov=45, width=80,
                        height=60)
    b = render_buffers(v, f, cam)
    ref = raytraced_pixel_ao(b, v, f, radius=r, rays=512)
    x = b.position[..., 0]
    floor = b.mask & (np.abs(b.position[..., 2]) < 1e-6) & (x < 0.6) & (np.abs(b.position[..., 1]) < 1)
    assert floor.sum() > 10
    assert np.all(ref[~b.mask] == 1.0)
    expected = np.array([1 - wall_occlusion(xx, r) for xx in x[floor]])
    assert np.abs(ref[floor] - expected).mean() < 0.02
    assert wall_occlusion(1e-6, r) == pytest.approx(0.5, abs=2e-3)


def test_corner_against_per_pixel_rays():
    # the corner's wall and floor pixels (both lie in the other's reach), at
    # the default 8 x 8, against 256 rays per pixel: every occluder is in the
    # depth buffer here, so HBAO sees what the rays see. Measured: summed
    # occlusion 0.97-0.98 of the rays' (blurred, plain, half resolution), MAE
    # 0.0015-0.0048; asked: 0.92-1.08 and 0.01.
    v, f = corner()
    cam = PinholeCamera([3.0, -2.5, 2.5], [0.6, 0.0, 0.2], up=[0, 0, 1], fov=45, width=160,
                        height=120)
    b = render_buffers(v, f, cam)
    ref = raytraced_pixel_ao(b, v, f, radius=0.5, rays=256).astype(float)
    pick = b.mask & (np.abs(b.position[..., 1]) < 1.0)
    assert pick.sum() > 5000 and (1 - ref[pick]).sum() > 100
    for kw in ({}, {"blur": False}, {"half_resolution": True, "blur": False}):
        ao = hbao(b.depth, cam, b.normal, radius=0.5, **kw).astype(float)
        assert np.abs(ao - ref)[pick].mean() < 0.01, kw
        ratio = (1 - ao[pick]).sum() / (1 - ref[pick]).sum()
        assert 0.92 <= ratio <= 1.08, (kw, ratio)


def test_hbao_against_rays_on_the_bundled_scene():
    # the bundled scene at 160 x 120, radius 0.25; the per-pixel reference:
    # 256 rays from each pixel's surface point, same radius and falloff (noise
    # MAE 0.0014). Measured: HBAO 8 x 8 without blur MAE 0.0235, correlation
    # 0.93 (it misses what a depth buffer does not hold); the object-space AO
    # interpolated to the pixels MAE 0.0098. Background pixels are open.
    m = objao.load_mesh(objao.bundled_file("default_scene.ply"))
    cam = PinholeCamera([1.6, 1.3, 2.0], [0.0, 0.15, -0.1], up=[0, 1, 0], fov=40, width=160,
                        height=120)
    b = render_buffers(m, camera=cam)
    assert 0.2 < b.mask.mean() < 0.95
    ref = raytraced_pixel_ao(b, m, radius=0.25, rays=256)
    assert np.all(ref[~b.mask] == 1.0) and (1 - ref[b.mask]).mean() > 0.03
    ao = hbao(b.depth, cam, b.normal, radius=0.25, blur=False)
    assert ao.dtype == np.float32 and np.all(ao[~b.mask] == 1.0)
    assert np.abs(ao - ref)[b.mask].mean() < 0.03
    assert np.corrcoef(ao[b.mask], ref[b.mask])[0, 1] > 0.85
    for kw in ({}, {"half_resolution": True}):  # blurred, and at half resolution
        img = hbao(b.depth, cam, b.normal, radius=0.25, **kw)
        assert np.all(img[~b.mask] == 1.0) and np.abs(img - ref)[b.mask].mean() < 0.045
    vertex_ao = objao.ambient_occlusion(m, max_distance=0.25, falloff="quadratic")
    obj = object_space_pixel_ao(b, m.faces, vertex_ao)
    assert np.all(obj[~b.mask] == 1.0)
    assert np.abs(obj - ref)[b.mask].mean() < 0.015


def test_object_space_pixels_interpolate_the_vertices():
    # a per-vertex value that is linear in position is interpolated exactly
    # across each triangle: at every pixel it equals the hit point's value
    m = objao.load_mesh(objao.bundled_file("knight.off"))
    cam = PinholeCamera([2.0, 1.0, 2.0], [0.5, 0.5, 0.5], fov=40, width=120, height=90)
    b = render_buffers(m, camera=cam)
    assert 0.05 < b.mask.mean() < 0.9
    w = np.array([0.3, -0.2, 0.5])
    value = np.asarray(m.vertices) @ w
    shift = 0.5 - value.min()          # kept positive
    got = object_space_pixel_ao(b, m.faces, value + shift)
    np.testing.assert_allclose(got[b.mask], b.position[b.mask] @ w + shift, atol=1e-5)
    assert np.all(got[~b.mask] == 1.0)


def test_normals_from_depth_match_rendered_normals():
    m = objao.load_mesh(objao.bundled_file("default_scene.ply"))
    cam = PinholeCamera([2.0, 1.5, 2.0], [0.0, 0.2, 0.0], fov=45, width=160, height=120)
    b = render_buffers(m, camera=cam, smooth=False)
    derived = normals_from_depth(b.depth, cam)
    view = b.normal @ cam.rotation.T
    ok = b.mask & (np.linalg.norm(derived, axis=-1) > 0)
    cos = np.einsum("ijk,ijk->ij", derived, view)[ok]
    assert np.median(cos) > 0.999  # flat facets: finite differences are exact inside them


@pytest.mark.parametrize("kw,words", [
    (dict(radius=-1.0), "radius"), (dict(radius=1.0, directions=0), "directions"),
    (dict(radius=1.0, steps=2.5), "steps"),
])
def test_bad_options(kw, words):
    cam = PinholeCamera([0, 0, -5], [0, 0, 0], width=8, height=6)
    with pytest.raises(ValueError, match=words):
        hbao(np.full((6, 8), 5.0), cam, **kw)


def test_bad_buffers():
    cam = PinholeCamera([0, 0, -5], [0, 0, 0], width=8, height=6)
    with pytest.raises(ValueError, match="shape"):
        hbao(np.ones((5, 8)), cam, radius=1.0)
    with pytest.raises(ValueError, match="NaN"):
        hbao(np.full((6, 8), np.nan), cam, radius=1.0)
    with pytest.raises(ValueError, match="up"):
        PinholeCamera([0, 0, -5], [0, 0, 0], up=[0, 0, 1])
