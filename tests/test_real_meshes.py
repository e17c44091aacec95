"""Against the shared ray-traced references (skipped where ../shared is absent).

The references: 2 x 2048 stratified rays per vertex, noise about 0.0005 mean.
"""
import functools

import numpy as np
import pytest

import objao
from objao.bench import error_stats
from conftest import shared_mesh


def load(name):
    path, ref = shared_mesh(name)
    return _load(path, ref)


@functools.lru_cache(maxsize=2)
def _load(path, ref):
    # igea (134k vertices) takes a second or two to read: read once per module
    return objao.load_mesh(path), np.load(ref)


ALL = ["featuretype.ply", "fandisk.obj", "rocker-arm.obj", "stanford-bunny.obj", "igea.ply"]


@pytest.mark.parametrize("name", ALL)
def test_raytrace_256_rays_within_0006(name):
    # 256 stratified rays: measured MAE 0.0022-0.0047 here (issue 2 bound:
    # 0.006), bias within 1e-4; occlusion scaled by 0.85 or 1.15 moves the
    # bias by 0.005 (igea, mean occlusion 0.03) to 0.06 (featuretype)
    mesh, ref = load(name)
    mae, p95, bias = error_stats(objao.ambient_occlusion(mesh, method="raytrace", rays=256), ref)
    assert mae <= 0.006
    assert abs(bias) < 0.002  # same estimator, same normals: no bias beyond noise


def test_normals_and_order_match_reference_conventions():
    mesh, ref = load("fandisk.obj")
    assert len(ref) == len(mesh.vertices)
    np.testing.assert_allclose(objao.vertex_normals(mesh.vertices, mesh.faces),
                               mesh.vertex_normals, atol=1e-4)


# the hierarchy at its default knob against the references: measured MAE /
# summed occlusion over the reference's (2026-12-15, the far field with its
# flat part exact; before it igea was 19 % dark, now 7 %: the SH nodes still
# over-occlude a little at grazing angles; the bunny 2026-12-21, with caps over
# its holes: 0.0053 / 1.01 without). Occlusion scaled by 0.85 or 1.15
# breaks the MAE bound and the band of 0.05 (the bunny: MAE 0.0113 / 0.0175, ratio 0.88 / 1.19).
HIERARCHY = {"featuretype.ply": (0.0110, 1.002), "fandisk.obj": (0.0029, 1.010),
             "rocker-arm.obj": (0.0048, 1.012), "stanford-bunny.obj": (0.0038, 1.035),
             "igea.ply": (0.0024, 1.070)}


@pytest.mark.parametrize("name", ALL)
def test_hierarchy_against_the_references(name):
    mesh, ref = load(name)
    ao = objao.ambient_occlusion(mesh)
    mae, p95, bias = error_stats(ao, ref)
    measured_mae, measured_ratio = HIERARCHY[name]
    # a margin of a third of the measured MAE, at least 0.002, for the lead's
    # rewrites of the walk; the scaled mutants are 0.0053 (bunny) or more beyond
    assert mae <= measured_mae + max(measured_mae / 3, 0.002)
    ratio = (1 - ao.astype(float)).sum() / (1 - ref).sum()
    assert measured_ratio - 0.05 <= ratio <= measured_ratio + 0.05


@pytest.mark.parametrize("name,mae_max", [("fandisk.obj", 0.009), ("decimated-knight.off", 0.03),
                                          ("featuretype.ply", 0.11)])
def test_exact_single_pass_bias_floor(name, mae_max):
    # The single-pass sum counts every layer a ray would cross, so it is biased
    # dark: DESIGN.md measured MAE 0.007 on fandisk (here 0.0071; knight
    # 0.0273; featuretype, thin walls and slots, 0.093). It is never lighter
    # than the rays: from outside a closed mesh every blocked ray first meets a
    # front face above the tangent plane, whose form factor the sum holds
    # (measured: no vertex more than 0.0023 lighter; 0.01 allowed for the
    # reference's noise). Occlusion scaled by 0.85 leaves 19-24 % of the
    # vertices lighter by more; by 1.15 it doubles the MAE.
    mesh, ref = load(name)
    ao = objao.ambient_occlusion(mesh, method="exact")
    mae, p95, bias = error_stats(ao, ref)
    assert mae <= mae_max
    assert bias < -0.9 * mae  # the error is the darkening
    lighter = (1 - ref) - (1 - ao.astype(float))
    assert lighter.max() < 0.01


def test_hierarchy_alone_against_exact_with_the_same_visibility():
    # the hierarchy's own error (issue 3: <= 0.004), every vertex of fandisk:
    # measured 0.0026; `objao bench --hierarchy-error` gives all four meshes
    # (rocker-arm 0.0040, bunny 0.0033, igea 0.0039)
    shared_mesh("fandisk.obj")
    from objao.bench import hierarchy_error_study
    row, = hierarchy_error_study(["fandisk"], out=None)
    assert row["receivers"] == 2877 and row["mae"] <= 0.004
