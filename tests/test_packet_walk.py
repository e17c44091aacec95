"""The packet walk against the per-receiver walk it replaced, and the
invariants of sharing one traversal among the receivers of a packet.

The per-receiver walk (tests/reference_walk.py) makes each receiver's opening
decisions alone, in scalar float64; the packet walk must make exactly the same
decisions per lane, so occlusion agrees to rounding and visits are equal.
"""
import numba
import numpy as np
import pytest

import objao
from objao.geometry import vertex_tangents
from objao.hierarchy import build_hierarchy, refit
from objao.kernels import FALLOFF_QUADRATIC, FALLOFF_STEP
from objao.procedural import assembly
from objao.solver import VIS_CELLS, VIS_SUM, hierarchy_occlusion
from objao.solver.packets import LANES, lowest_lane, morton_order

from conftest import DATA
from reference_walk import per_receiver_walk

# the two walks evaluate the same terms in a different order of operations
# (products by 1/d instead of divisions, a polynomial arctangent): occlusion
# sums of a few hundred terms agree to ~1e-15, so 1e-12 leaves room
ROUNDING = 1e-12


def _case(name):
    if name == "knight":
        m = objao.load_mesh(f"{DATA}/knight.off")
        v, f = np.asarray(m.vertices), np.asarray(m.faces)
    else:
        v, f = assembly(parts=12, seed=3)
    n = objao.vertex_normals(v, f)
    t = vertex_tangents(v, f, n)
    p = v + 1e-4 * np.linalg.norm(np.ptp(v, axis=0)) * n
    h = build_hierarchy(v, f)
    return h, refit(h, v), p, n, t


@pytest.fixture(scope="module", params=["knight", "assembly"])
def case(request):
    return _case(request.param)


SETTINGS = [
    dict(opening_eps=8.0, visibility=VIS_CELLS),
    dict(opening_eps=2.0, visibility=VIS_SUM),
    dict(opening_eps=4.0, visibility=VIS_CELLS, zone=0.0),
    dict(opening_eps=4.0, visibility=VIS_CELLS, two_sided=True),
    dict(opening_eps=3.0, visibility=VIS_CELLS, falloff_mode=FALLOFF_QUADRATIC,
         max_distance=0.3),
    dict(opening_eps=3.0, visibility=VIS_SUM, falloff_mode=FALLOFF_STEP, max_distance=0.2),
    dict(opening_eps=4.0, visibility=VIS_CELLS, cull_hidden=True),
    # far nodes up to 0.96 rad wide: deposits of two to four rings of points
    dict(opening_eps=1.2, visibility=VIS_CELLS),
]


@pytest.mark.parametrize("settings", SETTINGS, ids=lambda s: ",".join(f"{k}={v}" for k, v in
                                                                       s.items()))
def test_equals_the_per_receiver_walk(case, settings):
    h, d, p, n, t = case
    scale = np.linalg.norm(np.ptp(p, axis=0))
    kw = dict(settings)
    if "max_distance" in kw:
        kw["max_distance"] *= scale
    ours, visits = hierarchy_occlusion(h, d, p, n, tangents=t, **kw)
    ref, ref_visits = per_receiver_walk(h, d, p, n, tangents=t, **kw)
    assert ours.max() > 0.05  # something is occluded, so the comparison means something
    np.testing.assert_allclose(ours, ref, rtol=0, atol=ROUNDING)
    np.testing.assert_array_equal(visits, ref_visits)


def test_splatted_receivers_equal_the_per_receiver_walk():
    # a fat torus (one part): the eighth of its receivers inside the hole have
    # a plain sum past SPLAT_FROM, so their far-field deposits are splatted, and
    # the packet walk (splatting in its log replays, a full log by the sum so
    # far) must still agree with the per-receiver walk (splatting one deposit
    # at a time, by its plain sum found first)
    import trimesh
    from objao.kernels import SPLAT_FROM
    torus = trimesh.creation.torus(major_radius=1.0, minor_radius=0.85, major_sections=48,
                                   minor_sections=24)
    v, f = np.asarray(torus.vertices), np.asarray(torus.faces)
    n = objao.vertex_normals(v, f)
    t = vertex_tangents(v, f, n)
    p = v + 1e-4 * np.linalg.norm(np.ptp(v, axis=0)) * n
    h = build_hierarchy(v, f)
    d = refit(h, v)
    assert h.part_count == 1
    plain, _ = hierarchy_occlusion(h, d, p, n, opening_eps=8.0, visibility=VIS_SUM, tangents=t)
    assert (plain >= SPLAT_FROM).mean() > 0.05
    for eps in (8.0, 1.2):
        got, visits = hierarchy_occlusion(h, d, p, n, opening_eps=eps, visibility=VIS_CELLS,
                                          tangents=t)
        ref, ref_visits = per_receiver_walk(h, d, p, n, opening_eps=eps, visibility=VIS_CELLS,
                                            tangents=t)
        np.testing.assert_allclose(got, ref, rtol=0, atol=ROUNDING)
        np.testing.assert_array_equal(visits, ref_visits)


def test_weights_and_bent_moments_follow_the_per_receiver_walk(case):
    h, d, p, n, t = case
    rng = np.random.default_rng(1)
    node_w = rng.uniform(0.2, 1.0, h.node_count)
    tri_w = rng.uniform(0.2, 1.0, len(h.tri_order))
    bent = np.zeros((len(p), 3))
    ours, _ = hierarchy_occlusion(h, d, p, n, tangents=t, opening_eps=6.0, node_weight=node_w,
                                  tri_weight=tri_w, bent=bent)
    ref, _, ref_bent = per_receiver_walk(h, d, p, n, tangents=t, opening_eps=6.0,
                                         node_weight=node_w, tri_weight=tri_w, bent=True)
    np.testing.assert_allclose(ours, ref, atol=ROUNDING)
    np.testing.assert_allclose(bent, ref_bent, atol=ROUNDING)


def test_a_receiver_does_not_depend_on_its_packet(case):
    # every lane makes its own decisions, and the packet's shortcuts (all far,
    # all near) are conservative: the receivers a lane shares its packet with
    # change nothing, bit for bit
    h, d, p, n, t = case
    base, base_visits = hierarchy_occlusion(h, d, p, n, tangents=t, opening_eps=6.0)
    order = np.random.default_rng(7).permutation(len(p))
    shuffled, visits = hierarchy_occlusion(h, d, p, n, tangents=t, opening_eps=6.0, order=order)
    assert np.array_equal(shuffled, base)
    assert np.array_equal(visits, base_visits)
    # a receiver alone in its packet, too
    one, _ = hierarchy_occlusion(h, d, p[5:6], n[5:6], tangents=t[5:6], opening_eps=6.0)
    assert one[0] == base[5]


def test_results_do_not_depend_on_the_thread_count(case):
    h, d, p, n, t = case
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        single, _ = hierarchy_occlusion(h, d, p, n, tangents=t, opening_eps=8.0)
        numba.set_num_threads(before)
        many, _ = hierarchy_occlusion(h, d, p, n, tangents=t, opening_eps=8.0)
    finally:
        numba.set_num_threads(before)
    assert np.array_equal(single, many)


def test_packets_share_their_traversal():
    # the point of packets: far fewer traversal steps than lane visits, on a
    # real closed mesh (measured on the knight: about 40 steps per receiver
    # for about 330 lane visits); and the statistics add up
    h, d, p, n, t = _case("knight")
    stats = {}
    _, visits = hierarchy_occlusion(h, d, p, n, tangents=t, opening_eps=8.0, stats=stats)
    walk = stats["walk"]
    assert len(walk.packet_visits) == -(-len(p) // LANES)
    steps = walk.packet_visits.sum()
    assert steps * LANES >= visits.sum()  # a lane is active only where its packet walks
    assert visits.sum() >= 4 * steps
    assert 0.2 < walk.lane_occupancy <= 1.0


def test_morton_order_keeps_neighbours_together():
    rng = np.random.default_rng(0)
    pts = rng.uniform(size=(4096, 3))
    order = morton_order(pts)
    assert sorted(order.tolist()) == list(range(len(pts)))
    # consecutive receivers are close: the mean step along the curve is a
    # small fraction of the mean distance between random points (about 0.66)
    step = np.linalg.norm(np.diff(pts[order], axis=0), axis=1).mean()
    assert step < 0.1


def _slow_morton_order(points):
    """The Z-order curve by its definition: bit b of each axis's 10-bit cell
    index becomes bit 3 b + axis of the code; a stable sort of the codes."""
    points = np.asarray(points, dtype=np.float64)
    lo = points.min(axis=0)
    extent = float((points.max(axis=0) - lo).max()) or 1.0
    codes = []
    for p in points:
        code = 0
        for axis in range(3):
            cell = min(max(int((p[axis] - lo[axis]) / extent * 1023.0), 0), 1023)
            for bit in range(10):
                code |= ((cell >> bit) & 1) << (3 * bit + axis)
        codes.append(code)
    return sorted(range(len(points)), key=lambda i: codes[i])


@pytest.mark.parametrize("count", [1, 2, 15, 16, 17, 500])
def test_morton_order_equals_the_definition(count):
    rng = np.random.default_rng(count)
    pts = rng.normal(size=(count, 3)) * [1.0, 30.0, 0.01]
    pts[count // 2:] = pts[: count - count // 2]   # repeated points: ties keep their order
    assert morton_order(pts).tolist() == _slow_morton_order(pts)
    assert morton_order(np.zeros((3, 3))).tolist() == [0, 1, 2]


@numba.njit(cache=False)
def _lanes_of_mask(mask):
    out = np.empty(LANES, dtype=np.int64)
    n = 0
    while mask != 0:
        out[n] = lowest_lane(mask)
        mask &= mask - 1
        n += 1
    return out[:n]


def test_lanes_taken_from_a_mask_are_its_set_bits_in_order():
    # the lane loops take their active lanes one lowest bit at a time; the
    # compiled form (a count of trailing zeros) and the plain one must give
    # every set bit of every 16-lane mask, lowest first
    rng = np.random.default_rng(5)
    masks = [0, 1, 1 << (LANES - 1), (1 << LANES) - 1] + list(rng.integers(1, 1 << LANES, 300))
    for mask in masks:
        expected = [l for l in range(LANES) if (int(mask) >> l) & 1]
        assert list(_lanes_of_mask(np.int64(mask))) == expected
        plain, left = [], int(mask)
        while left:
            plain.append(lowest_lane(left))
            left &= left - 1
        assert plain == expected


def test_a_node_whose_box_lies_below_the_tangent_plane_is_not_opened():
    # receivers just above a stack of flat plates, facing up: every node's
    # bounding sphere reaches above them, but its box does not, so the walk
    # stops at the root (one visit) and the AO is exactly open
    import scenes
    v, f = scenes.box_stack()
    h = build_hierarchy(v, f)
    d = refit(h, v)
    rng = np.random.default_rng(0)
    p = np.column_stack([rng.uniform(-4.9, 4.9, (64, 2)), np.full(64, 1.6 + 1e-4)])
    n = np.tile([0.0, 0.0, 1.0], (64, 1))
    centre_to_top = 1.6 + 1e-4 - d.centre[0, 2]
    assert d.radius[0] > centre_to_top  # the root's sphere alone would be opened
    occ, visits = hierarchy_occlusion(h, d, p, n)
    np.testing.assert_array_equal(occ, 0.0)
    np.testing.assert_array_equal(visits, 1)
    # one plate lower, the plate above is seen, and the plates below are not opened
    p[:, 2] = 1.1 + 1e-4
    occ, visits = hierarchy_occlusion(h, d, p, n)
    ref, ref_visits = per_receiver_walk(h, d, p, n)
    np.testing.assert_allclose(occ, ref, rtol=0, atol=ROUNDING)
    np.testing.assert_array_equal(visits, ref_visits)
    assert occ.min() > 0.5


def test_winding_numbers_equal_the_per_receiver_walk():
    from objao.solver import winding_numbers
    from reference_walk import per_receiver_winding
    v, f = assembly(parts=30, seed=1)
    n = objao.vertex_normals(v, f)
    p = v + 1e-4 * np.linalg.norm(np.ptp(v, axis=0)) * n
    h = build_hierarchy(v, f)
    d = refit(h, v)
    for eps in (2.0, 8.0):
        ours = winding_numbers(h, d, p, opening_eps=eps)
        ref = per_receiver_winding(h, d, p, eps)
        assert (ours > 0.5).sum() > 100  # interpenetrating parts bury many vertices
        np.testing.assert_allclose(ours, ref, atol=ROUNDING)


def test_buried_receivers_are_not_walked_and_the_ao_stays(monkeypatch):
    # HierarchicalAO leaves out the cells' walk of a receiver inside another
    # closed part (inside factor 0: AO 0 whatever its cells hold, nothing
    # open). Against the walk of every receiver (the skip turned off): the AO
    # the same to the last bit, the receivers left out counting no visits
    # (and they would have counted some), the others the same visits and
    # bent normals (a receiver does not depend on its packet), and a left-out
    # receiver's bent normal its normal
    import objao.hierarchical as hierarchical
    v, f = assembly(parts=30, seed=1)
    solver = objao.HierarchicalAO(v, f)
    ao, bent = solver.solve(bent_normals=True)
    visits = solver.last_visits.copy()
    assert np.array_equal(solver.solve(), ao)
    monkeypatch.setattr(hierarchical, "buried", lambda w: np.zeros(len(w), dtype=bool))
    walked_all = objao.HierarchicalAO(v, f)
    ao_all, bent_all = walked_all.solve(bent_normals=True)
    visits_all = walked_all.last_visits
    assert visits.shape == visits_all.shape == (len(v),)
    np.testing.assert_array_equal(ao, ao_all)
    left_out = visits == 0
    assert left_out.sum() > 100
    assert np.all(ao[left_out] == 0) and np.all(visits_all[left_out] > 0)
    np.testing.assert_array_equal(visits[~left_out], visits_all[~left_out])
    np.testing.assert_array_equal(bent[~left_out], bent_all[~left_out])
    normals = objao.vertex_normals(v, f)
    np.testing.assert_allclose(bent[left_out], normals[left_out], atol=1e-6)
    # most left-out receivers' cells held some open direction
    lean = (bent_all[left_out] * normals[left_out]).sum(axis=1)
    assert np.mean(lean < 0.999) > 0.5


def test_surface_above_equals_the_per_receiver_walk():
    from objao.procedural import stacked_plates
    from objao.solver import surface_above
    from reference_walk import per_receiver_surface_above
    v, f = stacked_plates()
    n = objao.vertex_normals(v, f)
    h = build_hierarchy(v, f)
    d = refit(h, v)
    diagonal = np.linalg.norm(np.ptp(v, axis=0))
    for length in (2e-4 * diagonal, 0.05 * diagonal):
        ours = surface_above(h, d, v, n, 1e-7 * diagonal, length)
        ref = per_receiver_surface_above(h, d, v, n, 1e-7 * diagonal, length)
        assert np.array_equal(ours, ref)  # the same tests in the same arithmetic
    assert np.isfinite(ours).sum() > 1000  # the plates see each other within 5 %


def test_exact_terms_of_a_few_lanes_equal_all_lanes():
    # exact_terms computes lane by lane when few lanes take the triangle
    # exactly, else all sixteen in one loop: the same terms to the last bit,
    # each lane's the exact form factor times its weights (triangle_form_factor)
    from objao.kernels import triangle_form_factor
    from objao.solver.exact_lanes import FEW_EXACT_LANES, exact_terms
    from objao.solver.lanes import FAR, N_X, P_X, TOTAL, TRI_W, VALUE, lane_block
    rng = np.random.default_rng(11)
    poly = np.empty((4, 3))
    for trial in range(40):
        corners = rng.normal(size=(1, 3, 3))
        ln = lane_block()
        L = LANES
        for l in range(L):
            n = rng.normal(size=3)
            ln[[N_X * L + l, (N_X + 1) * L + l, (N_X + 2) * L + l]] = n / np.linalg.norm(n)
            ln[[P_X * L + l, (P_X + 1) * L + l, (P_X + 2) * L + l]] = rng.normal(size=3) * 0.5
        takes = rng.random(L) < (0.15 if trial % 2 else 0.8)
        ln[TRI_W * L:TRI_W * L + L] = np.where(takes, rng.uniform(0.2, 1.0, L), 0.0)
        ln[FAR * L:FAR * L + L] = np.where(rng.random(L) < 0.3, rng.uniform(0.0, 0.9, L), 0.0)
        ln[TOTAL * L:TOTAL * L + L] = 0.25
        few, every = ln.copy(), ln.copy()
        n_few = exact_terms(few, corners, 0, 0.7, False, 0.0, 0, 1)
        n_all = exact_terms(every, corners, 0, 0.7, False, 0.0, 0, L)
        assert n_few == n_all
        np.testing.assert_array_equal(few, every)
        for l in range(L):
            p = ln[[P_X * L + l, (P_X + 1) * L + l, (P_X + 2) * L + l]]
            nrm = ln[[N_X * L + l, (N_X + 1) * L + l, (N_X + 2) * L + l]]
            ff = triangle_form_factor(corners[0] - p, *nrm, poly)[0]
            weight = ln[TRI_W * L + l] * 0.7 * (1.0 - ln[FAR * L + l])
            assert every[VALUE * L + l] == pytest.approx(ff * weight, rel=1e-9, abs=1e-15)
    assert FEW_EXACT_LANES < LANES



def test_a_triangle_seen_from_behind_is_left_out():
    # decide_triangle and fan_lanes leave out a lane that sees a one-sided
    # triangle from behind (by the definition: the receiver below the
    # triangle's plane, beyond a cosine of 1e-6), and only those; there the
    # exact form factor and the point kernel are 0, so nothing is lost. Two
    # sided, every lane keeps it.
    from objao.kernels import triangle_form_factor
    from objao.solver.lanes import (ALL_PIECES, D2, FAR, MIXED, N_X, NEAR, P_X, TRI_W, V_X,
                                    VALUE, decide_triangle, fan_lanes, lane_block, point_terms)
    rng = np.random.default_rng(5)
    poly = np.empty((4, 3))
    L = LANES
    rows = lambda row: slice(row * L, row * L + L)  # noqa: E731
    left_out = 0
    for trial in range(30):
        corners = rng.normal(size=(1, 3, 3))
        g = np.cross(corners[0, 1] - corners[0, 0], corners[0, 2] - corners[0, 0])
        unit = g / np.linalg.norm(g)
        centre = corners[0].mean(axis=0)
        ln = lane_block()
        points = centre + rng.normal(size=(L, 3))
        points[0] = centre + np.cross(unit, rng.normal(size=3))  # in the plane: kept
        normals = rng.normal(size=(L, 3))
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        for k in range(3):
            ln[rows(P_X + k)] = points[:, k]
            ln[rows(N_X + k)] = normals[:, k]
        ln[rows(NEAR)] = rng.uniform(0.2, 1.0, L)
        t2 = float(((corners[0] - centre) ** 2).sum(axis=1).max())
        for two_sided in (False, True):
            by_triangle, by_fan = ln.copy(), ln.copy()
            count = np.zeros(L, dtype=np.int64)
            n_point, n_exact = decide_triangle(by_triangle, count, *centre, t2, 4 * t2, 0.0,
                                               MIXED, -1, ALL_PIECES, *unit, two_sided)
            n_fan = fan_lanes(by_fan, corners, 0, two_sided)
            v = centre - points
            behind = (v @ unit > 1e-6 * np.linalg.norm(v, axis=1)) & (not two_sided)
            expected = np.where(behind, 0.0, ln[rows(NEAR)])
            np.testing.assert_array_equal(by_triangle[rows(TRI_W)], expected)
            np.testing.assert_array_equal(by_fan[rows(TRI_W)], expected)
            assert n_fan == (~behind).sum() and n_point + n_exact >= (~behind).sum()
            left_out += behind.sum()
            for l in np.flatnonzero(behind):
                assert triangle_form_factor(corners[0] - points[l], *normals[l], poly)[0] == 0.0
            # the point kernel gives the lanes left out nothing either
            every = by_triangle.copy()
            every[rows(TRI_W)] = ln[rows(NEAR)]
            for block in (every, by_triangle):
                block[rows(FAR)] = 1.0
                point_terms(block, 0.3, *unit, t2, 1.0, two_sided, 0.0, 0)
            np.testing.assert_array_equal(every[rows(VALUE)], by_triangle[rows(VALUE)])
            assert (every[rows(V_X)] == v[:, 0]).all() and (every[rows(D2)] > 0).all()
    assert left_out > 50


def test_winding_numbers_and_surface_above_do_not_depend_on_the_other_points():
    # a scene walks the inside test and the offset search only at the
    # receivers that can meet the occluder, and must get their numbers as if
    # every receiver had been walked: a point's result, bit for bit, is the
    # same alone, among a shuffled subset, and among all
    from objao.solver import surface_above, winding_numbers
    v, f = assembly(parts=30, seed=1)
    n = objao.vertex_normals(v, f)
    diagonal = np.linalg.norm(np.ptp(v, axis=0))
    p = v + 1e-4 * diagonal * n
    h = build_hierarchy(v, f)
    d = refit(h, v)
    some = np.random.default_rng(3).permutation(len(p))[: len(p) // 5]
    every = winding_numbers(h, d, p, opening_eps=4.0)
    assert (every[some] > 0.5).sum() > 10 and (every[some] < 0.5).sum() > 10
    np.testing.assert_array_equal(winding_numbers(h, d, p[some], opening_eps=4.0,
                                                  order=np.arange(len(some))), every[some])
    assert winding_numbers(h, d, p[some[:1]], opening_eps=4.0)[0] == every[some[0]]
    every = surface_above(h, d, v, n, 1e-7 * diagonal, 0.05 * diagonal)
    assert np.isfinite(every[some]).sum() > 10
    np.testing.assert_array_equal(surface_above(h, d, v[some], n[some], 1e-7 * diagonal,
                                                0.05 * diagonal), every[some])
