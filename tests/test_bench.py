import csv
import json
import os
import time

import numpy as np
import pytest

import objao
from objao.bench import run_benchmark, write_rows
from objao.solver.packets import LANES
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
    t0 = time.perf_counter()
    rows = run_benchmark([knight], ["raytrace:16", "raytrace:256", "embree-plain:16", "exact",
                                    "hierarchy:4"], repeats=1, reference=str(ref), out=None)
    wall = time.perf_counter() - t0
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
    # the timings against what was measured around them: every call (the first
    # and the repeats) ran inside the study's wall time, and the hierarchy's
    # build and walk inside its call
    assert all(r["seconds"] > 0 and r["first_call_s"] > 0 for r in rows)
    assert sum(r["first_call_s"] + r["repeats"] * r["seconds"] for r in rows) <= wall
    hierarchy = by["hierarchy:4"]
    assert 0 < hierarchy["build_s"] and 0 < hierarchy["solve_s"]
    assert hierarchy["build_s"] + hierarchy["solve_s"] <= hierarchy["seconds"]
    assert hierarchy["compile_s"] == max(0.0, hierarchy["first_call_s"] - hierarchy["seconds"])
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
    from objao.solver import (SKIP_DEPOSITS, SKIP_EXACT_DEPOSITS, SKIP_EXACT_TRIANGLES,
                              SKIP_NODES, SKIP_POINT_TRIANGLES, VIS_SUM, hierarchy_occlusion)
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
    # the plain sum splits into its parts: the exact triangles alone and the
    # rest add up to it, and the far nodes and point-kernel triangles each add
    # something of their own. Only the masks that the cost study below times
    # (each mask a kernel compiled in CI: about 20 s each on 2 cores)
    def plain_sum(skip=0):
        return hierarchy_occlusion(h, d, points, n, opening_eps=4.0, visibility=VIS_SUM,
                                   _skip=skip)[0]

    plain = plain_sum()
    exact_only = plain_sum(SKIP_NODES | SKIP_POINT_TRIANGLES)
    without_exact = plain_sum(SKIP_EXACT_TRIANGLES)
    without_nodes = plain_sum(SKIP_NODES)
    np.testing.assert_allclose(exact_only + without_exact, plain, rtol=1e-12, atol=1e-12)
    for part in (without_nodes - exact_only, plain - without_nodes):  # points, nodes
        assert part.min() >= -1e-12 and part.max() > 1e-3
    # deposits off: cells get nothing from far nodes, so less cover, never more
    fewer, _ = hierarchy_occlusion(h, d, points, n, opening_eps=4.0, _skip=SKIP_DEPOSITS)
    assert np.all(fewer <= full + 1e-12) and fewer.mean() < full.mean()
    # exact polygons' deposits off: the same for the sum, less cover in the cells
    plain_no_exact, _ = hierarchy_occlusion(h, d, points, n, opening_eps=4.0, visibility=VIS_SUM,
                                            _skip=SKIP_EXACT_DEPOSITS)
    np.testing.assert_array_equal(plain_no_exact, plain)
    no_exact, _ = hierarchy_occlusion(h, d, points, n, opening_eps=4.0, _skip=SKIP_EXACT_DEPOSITS)
    assert np.all(no_exact <= full + 1e-12) and no_exact.mean() < full.mean()
    t0 = time.perf_counter()
    rows = cost_floor_study([os.path.join(DATA, "knight.off")], eps_values=(2.0,), repeats=1,
                            out=None)
    wall = time.perf_counter() - t0
    assert [r["part"] for r in rows][0] == "whole walk" and len(rows) == 7
    # every part makes the same decisions: the same lane visits and packet steps
    whole = rows[0]
    assert all(r["seconds"] > 0 and r["visits_per_receiver"] == whole["visits_per_receiver"]
               and r["packet_steps_per_receiver"] == whole["packet_steps_per_receiver"]
               for r in rows)
    # the walk's statistics, as a walk of the study's receivers here counts them
    from objao.api import RECEIVER_OFFSET
    from objao.raytrace import clamped_offsets
    offset = clamped_offsets(v[f], v, n, RECEIVER_OFFSET * objao.geometry.bounding_diagonal(v))
    stats = {}
    _, visits = hierarchy_occlusion(h, refit(h, v), v + offset[:, None] * n, n, opening_eps=2.0,
                                    stats=stats)
    assert whole["visits_per_receiver"] == visits.mean()
    assert whole["exact_per_receiver"] == stats["walk"].exact.mean() > 0
    assert whole["packet_steps_per_receiver"] == stats["walk"].packet_visits.sum() / len(v)
    assert whole["packets"] == len(stats["walk"].packet_visits) == -(-len(v) // LANES)
    assert 0 < whole["lane_occupancy"] <= 1
    # a packet steps at most once per node or triangle its busiest lane visits,
    # and at least once for every visit of a lane (16 lanes share a step)
    steps = whole["packet_steps_per_receiver"] * len(v)
    assert whole["visits_per_receiver"] * len(v) <= steps * LANES
    assert whole["lane_occupancy"] == pytest.approx(
        whole["visits_per_receiver"] * len(v) / (steps * LANES), rel=1e-12)
    assert whole["visits_per_s"] == pytest.approx(
        whole["visits_per_receiver"] * len(v) / whole["seconds"], rel=1e-12)
    import numba
    assert all(r["threads"] == numba.get_num_threads() for r in rows)
    # every timed walk and solve ran inside the study's wall time
    assert sum(r["seconds"] for r in rows) + whole["solve_s"] <= wall


def test_cost_floor_solve_is_the_solvers():
    """The cost study's whole solve, built from the solver's public parts, gives
    HierarchicalAO's AO bit for bit (so its time is the solver's)."""
    from objao.bench.cost_floor import solve_cells
    from objao.hierarchy import build_hierarchy
    mesh = objao.load_mesh(os.path.join(DATA, "knight.off"))
    v, f = np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces)
    n = objao.geometry.vertex_normals(v, f)
    h = build_hierarchy(v, f)
    ao, data = solve_cells(h, None, v, f, n, 4.0)
    again, _ = solve_cells(h, data, v, f, n, 4.0)  # the refit reuses its arrays
    expected = objao.HierarchicalAO(v, f, opening_eps=4.0).solve(normals=n)
    assert ao.dtype == np.float32
    np.testing.assert_array_equal(ao, expected)
    np.testing.assert_array_equal(again, expected)


def test_bench_subcommands_and_their_defaults():
    """One subcommand per study, each with its own defaults, which can also be
    given by hand; two studies at once cannot be asked for."""
    from objao.bench import cost_floor, hierarchy_error, study
    from objao.cli import build_parser
    parser = build_parser()
    args = parser.parse_args(["bench", "cost-floor"])
    assert args.mesh == list(cost_floor.DEFAULT_MESHES) and args.eps == list(cost_floor.DEFAULT_EPS)
    assert args.bench_run is cost_floor.run and args.csv == "cost_floor.csv"
    explicit = parser.parse_args(["bench", "hierarchy-error", "--mesh",
                                  *hierarchy_error.DEFAULT_MESHES])
    assert explicit.mesh == parser.parse_args(["bench", "hierarchy-error"]).mesh
    args = parser.parse_args(["bench", "study"])
    assert args.mesh == list(study.STUDY_MESHES) and args.method == list(study.STUDY_METHODS)
    assert args.plot == "accuracy_vs_time.png"
    assert parser.parse_args(["bench", "hbao"]).plot == "hbao_comparison.png"
    for argv in (["bench"], ["bench", "scene", "animation"], ["bench", "scene", "--animation"],
                 ["bench", "--study"]):
        with pytest.raises(SystemExit):
            parser.parse_args(argv)



def test_interleaved_rounds_time_every_method_alike(tmp_path, capsys):
    # --interleave: each method's first call, then rounds of one call each,
    # the order reversed every other round; the scores are those of the plain
    # bench (both methods are deterministic), the times measured inside the
    # bench's wall time
    from objao.bench.compare import round_order
    from objao.cli import main
    assert round_order(["a", "b", "c"], 0) == ["a", "b", "c"]
    assert round_order(["a", "b", "c"], 1) == ["c", "b", "a"]
    assert round_order(("a", "b"), 2) == ["a", "b"]
    knight = os.path.join(DATA, "knight.off")
    ref = tmp_path / "ref.npy"
    np.save(ref, objao.ambient_occlusion(objao.load_mesh(knight), method="exact"))
    methods = ["raytrace:16", "hierarchy:4"]
    t0 = time.perf_counter()
    mixed = run_benchmark([knight], methods, repeats=3, reference=str(ref), out=None,
                          interleave=True)
    wall = time.perf_counter() - t0
    plain = run_benchmark([knight], methods, repeats=1, reference=str(ref), out=None)
    assert [r["method"] for r in mixed] == methods
    for a, b in zip(mixed, plain):
        assert a["mae"] == b["mae"] and a["bias"] == b["bias"]
        assert a["repeats"] == 3 and a["seconds"] > 0 and a["first_call_s"] > 0
    # (a median of three times three may exceed their sum: each call once)
    assert sum(r["first_call_s"] + r["seconds"] for r in mixed) <= wall
    assert mixed[1]["visits_per_receiver"] == plain[1]["visits_per_receiver"]
    assert main(["bench", "compare", "--mesh", knight, "--method", "exact", "--repeats", "1",
                 "--interleave", "--reference", str(ref), "--csv", str(tmp_path / "i.csv")]) == 0
    assert "exact" in capsys.readouterr().out

def test_bench_compare_cli_writes_csv_and_json(tmp_path, capsys):
    from objao.cli import main
    knight = os.path.join(DATA, "knight.off")
    ref = tmp_path / "ref.npy"
    np.save(ref, objao.ambient_occlusion(objao.load_mesh(knight), method="exact"))
    assert main(["bench", "compare", "--mesh", knight, "--method", "exact", "hierarchy:4",
                 "--repeats", "0", "--reference", str(ref), "--csv", str(tmp_path / "c.csv"),
                 "--json", str(tmp_path / "c.json")]) == 0
    printed = capsys.readouterr().out.splitlines()
    assert printed[0].split()[:3] == ["method", "mesh", "vertices"] and len(printed) == 4
    with open(tmp_path / "c.csv") as fh:
        back = list(csv.DictReader(fh))
    rows = json.loads((tmp_path / "c.json").read_text())
    assert [r["method"] for r in back] == [r["method"] for r in rows] == ["exact", "hierarchy:4"]
    # the reference is exact's own AO: its error is zero, the hierarchy's is not
    assert rows[0]["mae"] == 0.0 and 0 < rows[1]["mae"] < 0.05
    assert float(back[1]["mae"]) == rows[1]["mae"]


def test_bench_scene_cli(tmp_path, capsys):
    from objao.cli import main
    assert main(["bench", "scene", "--objects", "3", "--moving", "1", "--frames", "1",
                 "--csv", str(tmp_path / "s.csv")]) == 0
    out = capsys.readouterr().out
    assert "max_abs_difference" in out and "wrote" in out
    with open(tmp_path / "s.csv") as fh:
        row, = csv.DictReader(fh)
    # a cached frame is the full recompute's, bit for bit
    assert int(row["objects"]) == 4 and float(row["max_abs_difference"]) == 0.0
    assert float(row["kept_mb"]) > 0


def test_bench_scene_wide_slab_grows_with_the_objects():
    from objao.bench.rigid_scene import make_scene
    narrow, _ = make_scene(300)
    wide, objs = make_scene(300, wide=True)
    span = np.ptp(np.array([o.centre for o in objs]), axis=0)
    # 1.2 sqrt(300) = 20.8 on a side, the objects within 1 of its edges
    assert 17.0 < span[0] < 18.8 and 17.0 < span[1] < 18.8
    assert np.ptp(wide.objects[0].vertices, axis=0)[0] == pytest.approx(1.2 * np.sqrt(300))
    assert np.ptp(narrow.objects[0].vertices, axis=0)[0] == pytest.approx(12.0)
    # the slab keeps its vertex count, 24 edges a side
    assert len(wide.objects[0].rest) == len(narrow.objects[0].rest)


def test_split_parts_gives_the_mesh_back():
    from objao.bench.rigid_scene import split_parts
    from objao.procedural import assembly
    v, f = assembly(parts=6, seed=3)
    parts = split_parts(v, f)
    assert len(parts) == 6
    # every vertex in exactly one part, in order; each part's faces are the
    # mesh's faces of it, in order
    used = np.concatenate([idx for _, _, idx in parts])
    np.testing.assert_array_equal(np.sort(used), np.arange(len(v)))
    for pv, pf, idx in parts:
        np.testing.assert_array_equal(pv, v[idx])
        assert (np.diff(idx) > 0).all()
    np.testing.assert_array_equal(
        np.sort(np.concatenate([idx[pf] for _, pf, idx in parts]), axis=0),
        np.sort(f, axis=0))


def test_bench_scene_of_an_assembly_cli(tmp_path, capsys):
    from objao.cli import main
    from objao.procedural import assembly
    v, f = assembly(parts=6, seed=3)
    path = tmp_path / "parts.ply"
    import trimesh
    trimesh.Trimesh(v, f, process=False).export(str(path))
    assert main(["bench", "scene", "--assembly", str(path), "--moving", "2", "--frames", "2",
                 "--csv", str(tmp_path / "s.csv")]) == 0
    out = capsys.readouterr().out
    assert "joined_ms_median" in out and "buried_share" in out
    with open(tmp_path / "s.csv") as fh:
        row, = csv.DictReader(fh)
    assert int(row["objects"]) == 6 and int(row["vertices"]) == len(v)
    assert int(row["pairs"]) == 36
    # a cached frame is the full recompute's, bit for bit; the parts interpenetrate
    assert float(row["max_abs_difference"]) == 0.0
    assert 0.0 < float(row["buried_share"]) < 0.5
    assert 0 < float(row["pairs_computed_median"]) < 36


def test_instruction_counts_of_assembly():
    from objao.bench.simd import instruction_counts
    asm = """
_kernel:
	.p2align 4
	vmulpd	%ymm1, %ymm2, %ymm3
	vaddpd	(%rax), %zmm0, %zmm0
	vmovupd	%ymm0, 32(%rdi)
	vxorps	%xmm0, %xmm0, %xmm0
	vxorps	%ymm4, %ymm4, %ymm4
	vaddsd	%xmm1, %xmm2, %xmm3
	vbroadcastsd	%xmm0, %ymm1
LBB0_2:
	retq
"""
    assert instruction_counts(asm) == {"instructions": 8, "packed_double_ymm": 2,
                                       "packed_double_zmm": 1, "packed_single": 1,
                                       "scalar_double": 1}


@pytest.mark.skipif(os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0"),
                    reason="counts compiled code")
def test_lane_loops_are_simd():
    """The occlusion walk's decision and far-field loops over a packet's lanes
    compile to packed double instructions (ymm or zmm), as lanes.py intends."""
    from objao.bench.simd import simd_study
    rows = {r["kernel"]: r for r in simd_study("lanes", out=None)}
    for kernel in ("decide_node", "decide_triangle", "far_terms"):
        assert kernel in rows, sorted(rows)
        assert rows[kernel]["packed_double_ymm"] + rows[kernel]["packed_double_zmm"] >= 16, \
            rows[kernel]


def test_animation_study_summarises_the_clip(tmp_path):
    # the study's numbers are what it says they are: its MAE against the
    # shared reference frames recomputed from a solve of its own, and the kept
    # rigid-piece terms near the full walk (measured 0.0003 from it)
    from conftest import SHARED_MESHES
    from objao.bench.animation import animation_study, load_clip
    if not os.path.exists(os.path.join(SHARED_MESHES, "elephant-anim.npz")):
        pytest.skip("../shared/meshes/elephant-anim.npz is not available")
    import io
    [row] = animation_study(first=0, count=2, out=io.StringIO())
    rest, faces, weights, bones, gt = load_clip()
    assert row["frames_timed"] == len(gt) == 9
    solver = objao.HierarchicalAO(rest, faces)
    maes = [np.abs(solver.solve(objao.skin(rest, weights, bones[int(k.split("_")[1])]))
                   - gt[k]).mean() for k in gt]
    assert row["objao_mae_mean"] == pytest.approx(np.mean(maes), abs=1e-6)
    assert row["objao_mae_max"] == pytest.approx(np.max(maes), abs=1e-6)
    assert 0 < row["kept_vs_full_mean"] < 0.002
    assert 0 < row["kept_reuse_share"] < 1
    # the frames as positions with the rigid pieces found in them (measured:
    # 45 % of the receivers reuse, 0.0004 from the full walk)
    assert 0 < row["fitted_vs_full_mean"] < 0.002
    assert 0.3 < row["fitted_reuse_share"] < 0.6
    assert row["fitted_mae_mean"] <= 0.008 and row["flicker_objao-fitted"] > 0
    assert row["objao_ms_median"] > 0 and row["embree64_ms_median"] > 0
    assert row["flicker_objao"] > 0 and row["flicker_rays16-per-frame"] > row["flicker_objao"]


def test_animation_sweep_gives_a_row_per_knob_with_the_rays_traced_once():
    # --eps / --cells with several values: a row per setting, named by the
    # solver's own layout; each row's MAE is its own knob's (recomputed
    # here); the rays' flicker, traced once, is the same in every row
    from conftest import SHARED_MESHES
    from objao.bench.animation import animation_sweep, load_clip
    from objao.cli import build_parser
    if not os.path.exists(os.path.join(SHARED_MESHES, "elephant-anim.npz")):
        pytest.skip("../shared/meshes/elephant-anim.npz is not available")
    import io
    rows = animation_sweep([4.0], [None, (4, 12)], first=0, count=2, out=io.StringIO())
    assert [(r["opening_eps"], r["cells"]) for r in rows] == [(4.0, "6x12"), (4.0, "4x12")]
    rest, faces, weights, bones, gt = load_clip()
    solver = objao.HierarchicalAO(rest, faces, opening_eps=4, cell_layout=(4, 12))
    maes = [np.abs(solver.solve(objao.skin(rest, weights, bones[int(k.split("_")[1])]))
                   - gt[k]).mean() for k in gt]
    assert rows[1]["objao_mae_mean"] == pytest.approx(np.mean(maes), abs=1e-6)
    assert rows[0]["objao_mae_mean"] != pytest.approx(rows[1]["objao_mae_mean"], abs=1e-5)
    for key in ("flicker_rays16-fixed", "flicker_rays64-per-frame"):
        assert rows[0][key] == rows[1][key] > 0
    parser = build_parser()
    args = parser.parse_args(["bench", "animation", "--eps", "8", "4", "--cells", "4x12", "auto"])
    assert args.eps == [8.0, 4.0] and args.cells == [(4, 12), None]
    assert parser.parse_args(["bench", "animation"]).cells == [None]
    with pytest.raises(SystemExit):
        parser.parse_args(["bench", "animation", "--cells", "4by12"])


def test_matched_ratios_read_embree_off_its_plain_ray_curve():
    from objao.bench.study import matched_ratios

    rows = [{"mesh": "m", "method": "raytrace:16", "mae": 0.02, "seconds": 1.0},
            {"mesh": "m", "method": "raytrace:64", "mae": 0.01, "seconds": 4.0},
            # an adaptive bake's rays are not on Embree's per-receiver curve
            {"mesh": "m", "method": "raytrace-adaptive:64", "mae": 0.01, "seconds": 0.5},
            {"mesh": "m", "method": "hierarchy:8", "mae": 0.01, "seconds": 2.0},
            {"mesh": "m", "method": "hierarchy-adaptive:8", "mae": 0.02, "seconds": 0.5}]
    ratios = {r["method"]: r for r in matched_ratios(rows)}
    assert set(ratios) == {"hierarchy:8", "hierarchy-adaptive:8"}
    assert abs(ratios["hierarchy:8"]["embree_seconds_at_mae"] - 4.0) < 1e-9
    assert abs(ratios["hierarchy:8"]["ratio"] - 0.5) < 1e-9
    assert abs(ratios["hierarchy-adaptive:8"]["ratio"] - 0.5) < 1e-9


def test_frame_time_split_finds_every_part():
    # each part's function is found by name in the profile (a renamed kernel
    # would drop to 0 here), the walk is most of a frame, only the skinned
    # path skins, only the point cache's path fits pieces, and both reuse
    from conftest import SHARED_MESHES
    from objao.bench.animation import SPLIT_PARTS, frame_time_split
    if not os.path.exists(os.path.join(SHARED_MESHES, "elephant-anim.npz")):
        pytest.skip("../shared/meshes/elephant-anim.npz is not available")
    positions, skinned, fitted = frame_time_split(first=10, count=2, eps=4, cells=(4, 12))
    for row in (positions, skinned, fitted):
        assert row["frames"] == 2 and row["opening_eps"] == 4 and row["cells"] == "4x12"
        for name, _, _ in SPLIT_PARTS:
            if name not in ("skinning", "rigid_fit"):
                assert row[f"{name}_ms"] > 0, name
        assert row["walk_ms"] > 0.5 * row["frame_ms"]
        assert row["rest_ms"] >= 0
    assert positions["skinning_ms"] == 0 and skinned["skinning_ms"] > 0
    assert fitted["skinning_ms"] == 0 and fitted["rigid_fit_ms"] > 0
    assert positions["rigid_fit_ms"] == 0 and skinned["rigid_fit_ms"] == 0
    assert positions["reuse_share"] == 0 and 0 < skinned["reuse_share"] < 1
    assert 0 < fitted["reuse_share"] < 1


# a symbol as numba mangles it (objao.solver.lanes.exact_terms, from a perf
# report), a prange body's, and two that numba did not compile
_EXACT_TERMS = ("_ZN5objao6solver5lanes11exact_termsB4v236B54c8tJTIeFIjxB2IKSgI4CrvSCKg1MMbCQQPKkL"
                "Tj8gMFYBFGuCQA_3dE5ArrayIdLi1E1C7mutable7alignedE5ArrayIdLi3E1C7mutable7"
                "alignedExdbdx")
_PARFOR = "_ZN13_3cdynamic_3e36__numba_parfor_gufunc_0x7f41221cb110B4v333B114c8tJTC_2fWQ"


def test_profile_names_numba_symbols():
    from objao.bench.profile import function_name
    assert function_name(_EXACT_TERMS) == "solver.lanes.exact_terms"
    assert function_name("_ZN7cpython5objao6solver7packets13_morton_codesB3v12B4c8tJE") == \
        "solver.packets._morton_codes"
    assert function_name("_ZN5objao8raytrace22_radical_inverse_base2B4v359B44c8tJTIeFIjxB2IKS"
                         "gI4CrvQCk0Z4yRYcWsBAK4JIagIAEx") == "raytrace._radical_inverse_base2"
    assert function_name(_PARFOR) == "parallel loop"
    assert function_name("NRT_incref") == function_name("nrt_atomic_add") == \
        "numba refcounts (NRT_incref, decref)"
    assert function_name("DOUBLE_add_X86_V3") is None
    assert function_name("_PyEval_EvalFrameDefault") is None


def test_profile_matches_raw_addresses_to_the_runtime_stubs():
    # perf leaves numba's runtime functions unnamed: a sampled address inside
    # one (NRT_incref at +9 is its atomic add) is matched to it, one past the
    # last stub or a symbol that is no address is not
    from objao.bench.profile import _stub_at
    stubs = {0x7F0000000050: "NRT_incref", 0x7F0000000060: "NRT_decref"}
    assert _stub_at("0x00007f0000000059", stubs) == "NRT_incref"
    assert _stub_at("0x00007f0000000069", stubs) == "NRT_decref"
    assert _stub_at("0x00007f0000000090", stubs) is None
    assert _stub_at("0x00007f000000004f", stubs) is None
    assert _stub_at("_PyEval_EvalFrameDefault", stubs) is None
    assert _stub_at("0xzz", stubs) is None


def test_perf_map_holds_the_compiled_kernels(tmp_path):
    # the map perf reads: ascending, non-overlapping ranges of real code, and
    # among them the kernel just run (whether compiled now or loaded from the
    # cache)
    import numba
    from objao.bench.profile import function_name, write_perf_map
    from objao.solver.packets import morton_order
    if numba.config.DISABLE_JIT:
        pytest.skip("nothing is compiled under NUMBA_DISABLE_JIT")
    morton_order(np.random.default_rng(0).random((40, 3)))
    paths, count = write_perf_map(str(tmp_path / "perf.map"))
    lines = open(paths[0]).read().splitlines()
    assert count == len(lines) > 0
    starts, sizes, names = zip(*(line.split(" ", 2) for line in lines))
    starts = [int(s, 16) for s in starts]
    sizes = [int(s, 16) for s in sizes]
    assert starts == sorted(starts) and all(s > 0 for s in sizes)
    assert all(a + n <= b for a, n, b in zip(starts, sizes, starts[1:]))
    assert "solver.packets._morton_codes" in {function_name(n) for n in names}
    # numba's atomic reference counts are named too (JIT code of its runtime)
    assert "numba refcounts (NRT_incref, decref)" in {function_name(n) for n in names}


@pytest.mark.slow
def test_profile_study_samples_the_walk():
    # needs Linux perf allowed to sample this process (skipped elsewhere); the
    # walk is most of a solve, so its kernels hold most of the samples
    import trimesh
    from objao.bench.profile import perf_available, profile_solve
    if not perf_available():
        pytest.skip("perf is not available here")
    rows = profile_solve(trimesh.creation.icosphere(subdivisions=4), repeats=10, out=None)
    share = {r["function"]: r["share"] for r in rows}
    assert 0.95 <= sum(share.values()) <= 1.05
    walk = sum(v for k, v in share.items() if k == "parallel loop" or k.startswith("solver."))
    assert walk > 0.3 and "solver.exact_lanes.exact_terms" in share
