import csv
import os

import numpy as np
import pytest

import objao
from objao.bench import run_benchmark, write_rows
from conftest import DATA


def test_bench_rows_and_csv(tmp_path):
    # the reference: 1024 stratified rays (noise MAE about 0.003), so that the
    # bench's errors of fewer rays are the rays' own noise: 256 rays well under
    # 0.01 (a hierarchy reference would add its own error to every row)
    knight = os.path.join(DATA, "knight.off")
    mesh = objao.load_mesh(knight)
    ref = tmp_path / "ref.npy"
    reference = objao.ambient_occlusion(mesh, method="raytrace", rays=1024, seed=99)
    np.save(ref, reference)
    rows = run_benchmark([knight], ["raytrace:16", "raytrace:256", "embree-plain:16", "exact"],
                         repeats=1, reference=str(ref), out=None)
    by = {r["method"]: r for r in rows}
    assert by["raytrace:256"]["mae"] < 0.01
    assert by["raytrace:256"]["mae"] < by["raytrace:16"]["mae"]
    assert by["embree-plain:16"]["mae"] > by["raytrace:16"]["mae"]  # random vs stratified
    # the scores are what they say: the method's AO against the reference
    again = objao.ambient_occlusion(mesh, method="raytrace", rays=256).astype(float)
    err = again - reference
    assert by["raytrace:256"]["mae"] == pytest.approx(np.abs(err).mean(), abs=1e-7)
    assert by["raytrace:256"]["bias"] == pytest.approx(err.mean(), abs=1e-7)
    # the single-pass sum counts every layer: dark, by a little on the knight
    assert by["exact"]["bias"] < 0 and by["exact"]["mae"] < 0.04
    assert all(r["seconds"] > 0 and r["compile_s"] >= 0 for r in rows)
    write_rows(rows, tmp_path / "b.csv", tmp_path / "b.json")
    with open(tmp_path / "b.csv") as fh:
        back = list(csv.DictReader(fh))
    assert [r["method"] for r in back] == [r["method"] for r in rows]
    assert float(back[0]["mae"]) == rows[0]["mae"]


def test_cost_floor_parts_switch_off():
    """The cost study's masks really leave parts out, and leave the walk's
    decisions alone: the same visits, less occlusion, none when all are off."""
    from objao.bench import cost_floor_study
    from objao.hierarchy import build_hierarchy, refit
    from objao.solver import (SKIP_DEPOSITS, SKIP_EXACT_TRIANGLES, SKIP_NODES,
                              SKIP_POINT_TRIANGLES, VIS_SUM, hierarchy_occlusion)
    mesh = objao.load_mesh(os.path.join(DATA, "knight.off"))
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    n = objao.geometry.vertex_normals(v, f)
    h = build_hierarchy(v, f)
    d = refit(h, v)
    points = v + 1e-3 * n
    full, visits = hierarchy_occlusion(h, d, points, n, opening_eps=4.0)
    everything = SKIP_NODES | SKIP_EXACT_TRIANGLES | SKIP_POINT_TRIANGLES
    none, visits_none = hierarchy_occlusion(h, d, points, n, opening_eps=4.0, _skip=everything)
    assert np.array_equal(visits, visits_none)
    assert np.all(none == 0.0) and full.max() > 0.1
    # without exact triangles the sum loses exactly the exact part: the rest adds up
    plain, _ = hierarchy_occlusion(h, d, points, n, opening_eps=4.0, visibility=VIS_SUM)
    parts = [hierarchy_occlusion(h, d, points, n, opening_eps=4.0, visibility=VIS_SUM,
                                 _skip=everything & ~keep)[0]
             for keep in (SKIP_NODES, SKIP_EXACT_TRIANGLES, SKIP_POINT_TRIANGLES)]
    np.testing.assert_allclose(sum(parts), plain, rtol=1e-12, atol=1e-12)
    # deposits off: cells get nothing from far nodes, so less cover, never more
    fewer, _ = hierarchy_occlusion(h, d, points, n, opening_eps=4.0, _skip=SKIP_DEPOSITS)
    assert np.all(fewer <= full + 1e-12) and fewer.mean() < full.mean()
    rows = cost_floor_study([os.path.join(DATA, "knight.off")], eps_values=(2.0,), repeats=1,
                            out=None)
    assert [r["part"] for r in rows][0] == "whole walk" and len(rows) == 6
    assert all(r["seconds"] > 0 and r["visits_per_receiver"] == rows[0]["visits_per_receiver"]
               for r in rows)
