"""Against the shared ray-traced references (skipped where ../shared is absent).

The references: 2 x 2048 stratified rays per vertex, noise about 0.0005 mean.
"""
import numpy as np
import pytest

import objao
from objao.bench import error_stats
from conftest import shared_mesh


def load(name):
    path, ref = shared_mesh(name)
    return objao.load_mesh(path), np.load(ref)


@pytest.mark.parametrize("name", ["fandisk.obj", "rocker-arm.obj",
                                  pytest.param("stanford-bunny.obj", marks=pytest.mark.slow)])
def test_raytrace_256_rays_within_0006(name):
    # 256 stratified rays: expected MAE about 0.002-0.0035 here (issue 2 bound: 0.006)
    mesh, ref = load(name)
    mae, p95, bias = error_stats(objao.ambient_occlusion(mesh, method="raytrace", rays=256), ref)
    assert mae <= 0.006
    assert abs(bias) < 0.002  # same estimator, same normals: no bias beyond noise


def test_normals_and_order_match_reference_conventions():
    mesh, ref = load("fandisk.obj")
    assert len(ref) == len(mesh.vertices)
    np.testing.assert_allclose(objao.vertex_normals(mesh.vertices, mesh.faces),
                               mesh.vertex_normals, atol=1e-4)


@pytest.mark.parametrize("name,mae_max", [("fandisk.obj", 0.009), ("decimated-knight.off", 0.03)])
def test_exact_single_pass_bias_floor(name, mae_max):
    # The single-pass sum counts every layer a ray would cross, so it is biased
    # dark: DESIGN.md measured MAE 0.007 on fandisk. It must be dark on average,
    # and close.
    mesh, ref = load(name)
    mae, p95, bias = error_stats(objao.ambient_occlusion(mesh, method="exact"), ref)
    assert mae <= mae_max
    assert bias < 0


def test_hierarchy_alone_against_exact_with_the_same_visibility():
    # the hierarchy's own error (issue 3: <= 0.004), every vertex of fandisk:
    # measured 0.0026; `objao bench --hierarchy-error` gives all four meshes
    # (rocker-arm 0.0040, bunny 0.0033, igea 0.0039)
    shared_mesh("fandisk.obj")
    from objao.bench import hierarchy_error_study
    row, = hierarchy_error_study(["fandisk"], out=None)
    assert row["receivers"] == 2877 and row["mae"] <= 0.004
