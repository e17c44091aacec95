"""Procedural scenes, among them the hard cases where occluders stack.

Each function returns ``(vertices, faces)`` numpy arrays and is deterministic.
They need nothing of objao beyond trimesh and numpy, and serve the tests, the
benchmarks and the notebooks alike.
"""
import numpy as np

__all__ = ["assembly", "nested_shells", "stacked_plates", "box_of_balls", "gearbox", "HARD_SCENES",
           "concatenate", "lowpoly_yard"]


def concatenate(parts):
    """Join ``(vertices, faces)`` parts into one mesh, in order."""
    vs, fs, base = [], [], 0
    for v, f in parts:
        vs.append(np.asarray(v, dtype=np.float64))
        fs.append(np.asarray(f, dtype=np.int64) + base)
        base += len(v)
    return np.vstack(vs), np.vstack(fs)


def _box(extents, centre, max_edge=None):
    import trimesh
    from trimesh.remesh import subdivide_to_size

    m = trimesh.creation.box(extents=extents)
    v, f = np.asarray(m.vertices), np.asarray(m.faces)
    if max_edge is not None:
        v, f = subdivide_to_size(v, f, max_edge=max_edge)
    return v + np.asarray(centre, float), f


def assembly(parts=60, seed=0):
    """A gearbox-like pile of boxes and cylinders that touch and interpenetrate."""
    import trimesh

    rng = np.random.default_rng(seed)
    out = []
    for k in range(parts):
        centre = rng.uniform(-1, 1, 3) * np.array([1.0, 1.0, 0.6])
        if k % 2 == 0:
            v, f = _box(rng.uniform(0.15, 0.6, 3), centre, max_edge=0.12)
        else:
            m = trimesh.creation.cylinder(radius=rng.uniform(0.08, 0.3),
                                          height=rng.uniform(0.2, 0.9), sections=24)
            axis = rng.normal(size=3)
            m.apply_transform(trimesh.geometry.align_vectors([0, 0, 1], axis))
            v, f = np.asarray(m.vertices) + centre, np.asarray(m.faces)
        out.append((v, f))
    return concatenate(out)


def _sphere_cap(radius, subdivisions, keep_below, inward):
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    v, f = np.asarray(m.vertices), np.asarray(m.faces)
    keep = v[f].mean(axis=1)[:, 2] < keep_below * radius
    f = f[keep]
    if inward:
        f = f[:, ::-1]
    used = np.unique(f)
    remap = np.full(len(v), -1)
    remap[used] = np.arange(len(used))
    return v[used], remap[f]


def nested_shells(shells=4, thickness=0.06, subdivisions=4):
    """Concentric thick spherical shells, each with an opening, alternately up and down.

    Looking out through one shell's opening a receiver sees the next shell;
    through the solid part it would see that shell again behind the first,
    which a plain sum counts twice.
    """
    parts = []
    for k in range(shells):
        r = 0.4 + 0.3 * k
        flip = 1.0 if k % 2 == 0 else -1.0
        for radius, inward in ((r, False), (r - thickness, True)):
            v, f = _sphere_cap(radius, subdivisions, 0.55, inward)
            v = v * np.array([1.0, 1.0, flip])
            if flip < 0:
                f = f[:, ::-1]  # mirroring flips the winding; restore it
            parts.append((v, f))
    return concatenate(parts)


def stacked_plates(plates=8, gap=0.12, size=1.6, thickness=0.03):
    """Parallel square plates with small gaps, a little shifted from each other."""
    parts = []
    for k in range(plates):
        shift = 0.15 * np.array([np.sin(k), np.cos(k), 0.0])
        parts.append(_box([size, size, thickness], shift + [0, 0, k * (gap + thickness)],
                          max_edge=0.1))
    return concatenate(parts)


def box_of_balls(balls=30, seed=1):
    """An open box (floor and four walls, thick) holding a heap of balls."""
    import trimesh

    rng = np.random.default_rng(seed)
    parts = [_box([2.0, 2.0, 0.05], [0, 0, -0.025], max_edge=0.1)]
    for sx, sy, ex in ((1, 0, [0.05, 2.0, 0.8]), (-1, 0, [0.05, 2.0, 0.8]),
                       (0, 1, [2.0, 0.05, 0.8]), (0, -1, [2.0, 0.05, 0.8])):
        parts.append(_box(ex, [sx * 1.025, sy * 1.025, 0.4], max_edge=0.1))
    for _ in range(balls):
        r = rng.uniform(0.12, 0.25)
        c = np.array([rng.uniform(-0.95 + r, 0.95 - r), rng.uniform(-0.95 + r, 0.95 - r),
                      rng.uniform(r, 0.7)])
        m = trimesh.creation.icosphere(subdivisions=2, radius=r)
        parts.append((np.asarray(m.vertices) + c, np.asarray(m.faces)))
    return concatenate(parts)


def lowpoly_yard():
    """A low-polygon asset of about 200 triangles, z up: a floor slab, a wall,
    two stacked crates (the lower one turned), an octagonal column and a
    plank on two trestles. Large faces with contact shadows inside them, the
    case where a per-vertex bake has nothing to show and a map does."""
    import trimesh

    def box(extents, centre, turn=0.0):
        m = trimesh.creation.box(extents=extents)
        m.apply_transform(trimesh.transformations.rotation_matrix(np.radians(turn), [0, 0, 1]))
        m.apply_translation(centre)
        return np.asarray(m.vertices), np.asarray(m.faces)

    column = trimesh.creation.cylinder(radius=0.35, height=2.0, sections=8)
    column.apply_translation((1.6, 0.9, 1.0))
    return concatenate([
        box((6.0, 5.0, 0.2), (0.0, 0.0, -0.1)),                 # floor slab
        box((5.0, 0.3, 1.6), (-0.2, 2.0, 0.8)),                 # wall at the back
        box((1.0, 1.0, 1.0), (-1.4, 0.6, 0.5), turn=20.0),      # crate
        box((0.55, 0.55, 0.55), (-1.35, 0.55, 1.275), turn=-10.0),  # crate on the crate
        (np.asarray(column.vertices), np.asarray(column.faces)),
        box((2.2, 0.5, 0.08), (0.6, -1.2, 0.54)),               # plank
        box((0.12, 0.45, 0.5), (-0.3, -1.2, 0.25)),             # trestles
        box((0.12, 0.45, 0.5), (1.5, -1.2, 0.25)),
    ])


HARD_SCENES = {
    "assembly-60": assembly,
    "nested-shells": nested_shells,
    "stacked-plates": stacked_plates,
    "box-of-balls": box_of_balls,
}


# --- a gearbox tessellated as CAD exporters do -------------------------------
#
# Planar faces are triangulated the way exporters triangulate a trimmed face:
# the region between an outer loop and a hole loop is zipped into fans and
# strips (one loop point joined to many on the other loop), straight walls are
# one strip of two long triangles per boundary edge, and circles get as many
# segments as a chord tolerance asks for. That gives what real CAD exports are
# made of: long fan and strip triangles, slivers, few interior vertices.

def _zip_loops(outer, inner):
    """Triangles between two loops around the origin, each (n, 2), CCW, starting
    near angle 0; indices into ``outer`` then ``inner`` (offset by len(outer))."""
    n, m = len(outer), len(inner)
    a = np.unwrap(np.arctan2(outer[:, 1], outer[:, 0]))
    b = np.unwrap(np.arctan2(inner[:, 1], inner[:, 0]))
    a = np.append(a, a[0] + 2 * np.pi)
    b = np.append(b, b[0] + 2 * np.pi)
    tris, i, j = [], 0, 0
    while i < n or j < m:
        if j == m or (i < n and a[i + 1] <= b[j + 1]):
            tris.append((i, (i + 1) % n, n + j % m))
            i += 1
        else:
            tris.append((i % n, n + (j + 1) % m, n + j))
            j += 1
    return np.array(tris, dtype=np.int64)


def _circle(radius, segments, phase=0.0):
    t = phase + np.arange(segments) * (2 * np.pi / segments)
    return radius * np.column_stack([np.cos(t), np.sin(t)])


def _segments(radius, tolerance=0.0015, least=8):
    """Segments of a circle whose chords stay within ``tolerance`` of it."""
    return max(least, int(np.ceil(np.pi / np.arccos(max(1.0 - tolerance / radius, -1.0)))))


def _extrude(points, tris, loops, thickness):
    """A closed prism: a 2D region (``points``, CCW ``tris``) between z = 0 and
    z = thickness; ``loops`` are its boundary loops, outer CCW and holes CW.
    Side walls are one quad (two long triangles) per boundary edge."""
    n = len(points)
    v = np.vstack([np.column_stack([points, np.zeros(n)]),
                   np.column_stack([points, np.full(n, float(thickness))])])
    faces = [tris[:, ::-1], tris + n]
    for loop in loops:
        a, b = np.asarray(loop), np.roll(loop, -1)
        faces += [np.column_stack([a, b, b + n]), np.column_stack([a, b + n, a + n])]
    return v, np.vstack(faces)


def _place(part, origin, axes):
    """A part made in its own frame, placed: ``axes`` (3, 3) rows are the world
    directions of its x, y and z (right-handed), ``origin`` its origin."""
    v, f = part
    axes = np.asarray(axes, dtype=np.float64)
    return v @ axes + np.asarray(origin, dtype=np.float64), f


def _ring(outer, inner, thickness):
    """A prism with a hole: outer loop and hole loop (both CCW about the origin)."""
    pts = np.vstack([outer, inner])
    return _extrude(pts, _zip_loops(outer, inner),
                    [np.arange(len(outer)), len(outer) + np.arange(len(inner))[::-1]], thickness)


def _hexagon(across_flats, phase=0.0):
    return _circle(across_flats / np.sqrt(3.0), 6, phase)


def _prism(loop, thickness):
    """A prism over a convex loop, its caps fans from the loop's first point."""
    k = np.arange(1, len(loop) - 1)
    tris = np.column_stack([np.zeros_like(k), k, k + 1])
    return _extrude(loop, tris, [np.arange(len(loop))], thickness)


def _cylinder(radius, length, tolerance=0.0015):
    """A closed cylinder along z from 0 to ``length``: fan caps, one strip of sides."""
    return _prism(_circle(radius, _segments(radius, tolerance)), length)


def _gear(teeth, module, bore, thickness, phase, flank_points=7, tolerance=0.0015):
    """A spur gear with a bore: trapezoidal teeth with straight flanks sampled at
    ``flank_points`` radii; its faces a zipped annulus from the bore to the root
    polygon and a fan per tooth."""
    pitch = 2 * np.pi / teeth
    rp = 0.5 * teeth * module
    ra, rf = rp + module, rp - 1.25 * module
    half_pitch_width = pitch / 4
    slope = 0.55 * half_pitch_width / module  # tips narrower than the pitch line

    def half_width(r):
        return half_pitch_width + (rp - r) * slope

    radii = np.linspace(rf, ra, flank_points)
    outer, root, fans = [], [], []
    for t in range(teeth):
        c = phase + t * pitch
        left = [(r, c - half_width(r)) for r in radii]
        right = [(r, c + half_width(r)) for r in radii[::-1]]
        tooth = []
        for r, ang in left + right:
            tooth.append(len(outer))
            outer.append((r * np.cos(ang), r * np.sin(ang)))
        root += [tooth[0], tooth[-1]]
        fans.append(tooth)
        # the root arc to the next tooth: one point at its middle
        ang = c + 0.5 * pitch
        root.append(len(outer))
        outer.append((rf * np.cos(ang), rf * np.sin(ang)))
    outer = np.array(outer)
    root = np.array(root)
    # start the root polygon at its point of smallest angle in [0, 2 pi)
    ang = np.mod(np.arctan2(outer[root, 1], outer[root, 0]), 2 * np.pi)
    root = np.roll(root, -int(np.argmin(ang)))
    hole = _circle(bore, _segments(bore, tolerance))
    zipped = _zip_loops(outer[root], hole)
    n_root, n_out = len(root), len(outer)
    mapping = np.concatenate([root, n_out + np.arange(len(hole))])
    tris = [mapping[zipped]]
    for tooth in fans:
        k = np.arange(1, len(tooth) - 1)
        tris.append(np.column_stack([np.full(len(k), tooth[0]), np.asarray(tooth)[k],
                                     np.asarray(tooth)[k + 1]]))
    del n_root
    pts = np.vstack([outer, hole])
    return _extrude(pts, np.vstack(tris),
                    [np.arange(n_out), n_out + np.arange(len(hole))[::-1]], thickness)


def _plate(u_breaks, w_breaks, holes, thickness):
    """A rectangular plate from z = 0 to ``thickness``, tessellated in the cells of
    a grid (``u_breaks`` x ``w_breaks``); ``holes`` maps a cell (i, j) to the
    radius of a round hole at its centre. A cell with a hole is zipped from its
    four corners to the hole's circle (long fans), a cell without one is two
    triangles (long strips where the grid is uneven)."""
    u, w = np.asarray(u_breaks, float), np.asarray(w_breaks, float)
    nu, nw = len(u), len(w)
    grid = np.stack(np.meshgrid(u, w, indexing="ij"), axis=-1).reshape(-1, 2)
    pts = [grid]
    count = len(grid)
    tris, loops = [], []

    def corner(i, j):
        return i * nw + j

    for i in range(nu - 1):
        for j in range(nw - 1):
            quad = [corner(i, j), corner(i + 1, j), corner(i + 1, j + 1), corner(i, j + 1)]
            if (i, j) not in holes:
                tris += [(quad[0], quad[1], quad[2]), (quad[0], quad[2], quad[3])]
                continue
            centre = np.array([0.5 * (u[i] + u[i + 1]), 0.5 * (w[j] + w[j + 1])])
            r = holes[(i, j)]
            circle = _circle(r, _segments(r))
            # the quad as a loop about the hole's centre, starting near angle 0
            order = [1, 2, 3, 0]
            outer = grid[[quad[k] for k in order]] - centre
            local = _zip_loops(outer, circle)
            ids = np.concatenate([[quad[k] for k in order], count + np.arange(len(circle))])
            tris += [tuple(t) for t in ids[local]]
            pts.append(circle + centre)
            loops.append(count + np.arange(len(circle))[::-1])
            count += len(circle)
    border = ([corner(i, 0) for i in range(nu)] + [corner(nu - 1, j) for j in range(1, nw)]
              + [corner(i, nw - 1) for i in range(nu - 2, -1, -1)]
              + [corner(0, j) for j in range(nw - 2, 0, -1)])
    return _extrude(np.vstack(pts), np.array(tris, dtype=np.int64), [np.array(border)] + loops,
                    thickness)


def _bolt(origin, axes, shank_radius, length, head_height, tolerance, phase):
    """A hexagon head (its underside at the origin, pointing along the frame's -z)
    and a shank down the frame's +z; two closed parts that overlap a little."""
    ax = np.asarray(axes, dtype=np.float64)
    head = _place(_prism(_hexagon(3.2 * shank_radius, phase), head_height), 0, ax)
    head = (head[0] - head_height * ax[2] + origin, head[1])
    shank = _place(_cylinder(shank_radius, length + 0.2 * head_height, tolerance), 0, ax)
    shank = (shank[0] - 0.2 * head_height * ax[2] + origin, shank[1])
    return [head, shank]


def gearbox(detail=1.0):
    """A gearbox: 100+ closed parts as a CAD assembly exports them.

    A base plate and two walls (bolted, touching face to face), three shafts in
    bearings through the walls' bores, six spur gears on them whose teeth mesh
    (their flanks touch and slightly interpenetrate), collars beside the gears, a
    pulley on one shaft's end,
    bearing covers held by small bolts that reach into the walls, and bolts
    with washers and nuts through the base plate's holes. Tessellated as CAD
    exporters do (see ``_extrude``): fans, strips and slivers. ``detail``
    scales the chord tolerance of circles (2: about twice the segments).
    Deterministic.
    """
    tol = 0.0015 / max(float(detail), 1e-3)
    y_axes = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # local z -> y
    parts = []
    wall_y, wall_t = 0.55, 0.08
    base_top = -0.5
    # shafts along y at (x, z); gear pairs mesh between neighbouring shafts
    module = 0.025
    shafts = [(-0.62, 0.05), (0.0, 0.05), (0.50, 0.05)]
    shaft_r = 0.06
    bore_r = 0.085
    # base plate with bolt holes near its rim
    bx = [-1.25, -1.15, -1.05, -0.55, -0.45, 0.45, 0.55, 1.05, 1.15, 1.25]
    by = [-0.75, -0.65, -0.55, 0.55, 0.65, 0.75]
    base_holes = {(i, j): 0.028 for i in (1, 4, 6, 8) for j in (1, 4)}
    parts.append(_place(_plate(bx, by, base_holes, 0.1), [0, 0, base_top - 0.1], np.eye(3)))
    # walls: x-z plates with shaft bores, standing on the base plate
    wx = [-1.1]
    for x, _ in shafts:
        wx += [x - 0.13, x + 0.13]
    wx += [1.1]
    wz = [base_top, -0.08, 0.18, 0.6]
    wall_holes = {(1 + 2 * k, 1): bore_r for k in range(len(shafts))}
    # local frame of a wall: x -> x, y -> z, z -> y (thickness along -y): right-handed
    wall_axes = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
    for side in (-1, 1):
        y0 = side * wall_y + 0.5 * wall_t
        parts.append(_place(_plate(wx, wz, wall_holes, wall_t), [0, y0, 0], wall_axes))
    length = 2 * wall_y + 0.45
    for x, z in shafts:
        parts.append(_place(_cylinder(shaft_r, length, tol), [x, -0.5 * length, z], y_axes))
        for side in (-1, 1):
            # bearings fill the bores, touching shaft and wall and a hair into both
            ring = _ring(_circle(bore_r + 0.0005, _segments(bore_r, tol)),
                         _circle(shaft_r - 0.0005, _segments(shaft_r, tol)), wall_t)
            parts.append(_place(ring, [x, side * wall_y - 0.5 * wall_t, z], y_axes))
            # a bearing cover on the wall's outside, held by four small bolts
            cover_t = 0.03
            y_face = side * (wall_y + 0.5 * wall_t)
            cover = _ring(_circle(0.16, _segments(0.16, tol)),
                          _circle(shaft_r + 0.012, _segments(shaft_r, tol)), cover_t)
            y0 = y_face if side > 0 else y_face - cover_t
            parts.append(_place(cover, [x, y0, z], y_axes))
            for k in range(4):
                ang = np.pi / 4 + k * np.pi / 2
                origin = np.array([x + 0.12 * np.cos(ang), y_face + side * cover_t,
                                   z + 0.12 * np.sin(ang)])
                # the frame's z points into the wall
                axes = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, side * 1.0], [0.0, -side, 0.0]])
                parts += _bolt(origin, axes, 0.011, cover_t + 0.05, 0.014, tol, 0.3 * k)
    # gear trains: (driving shaft, driven shaft, teeth, teeth, y of the pair)
    trains = [(0, 1, 62, 38, -0.30), (1, 2, 52, 28, 0.05), (0, 1, 40, 60, 0.33)]
    for a, b, za, zb, y in trains:
        (xa, za_), (xb, zb_) = shafts[a], shafts[b]
        # the centre distance fixes the module of the pair
        m = np.hypot(xb - xa, zb_ - za_) / (0.5 * (za + zb))
        # in the gear's own (u, w) = (z, x) frame the other shaft lies at angle alpha
        alpha = np.arctan2(xb - xa, zb_ - za_)
        pa = 2 * np.pi / za
        pb = 2 * np.pi / zb
        thick = 0.07
        for xs, zs, teeth, phase in ((xa, za_, za, alpha),
                                     (xb, zb_, zb, alpha + np.pi + 0.5 * pb)):
            gear = _gear(teeth, m, shaft_r - 0.0008, thick, phase, tolerance=tol)
            parts.append(_place(gear, [xs, y - 0.5 * thick, zs], y_axes))
            # collars either side of the gear, touching it
            collar = _ring(_circle(shaft_r + 0.03, _segments(shaft_r + 0.03, tol)),
                           _circle(shaft_r, _segments(shaft_r, tol)), 0.03)
            parts.append(_place(collar, [xs, y + 0.5 * thick, zs], y_axes))
            parts.append(_place(collar, [xs, y - 0.5 * thick - 0.03, zs], y_axes))
        del pa
    # a pulley on the first shaft's end, exported finely (720 segments) with
    # each cap one fan from a single rim vertex, as exporters triangulate a
    # convex planar face; the shaft's end reaches into it
    x, z = shafts[0]
    pulley = _prism(_circle(0.3, int(round(720 * min(max(detail, 0.25), 2.0)))), 0.06)
    parts.append(_place(pulley, [x, 0.5 * length - 0.04, z], y_axes))
    # bolts through the base plate's holes: head on top, washer and nut below
    for (i, j) in sorted(base_holes):
        cx, cy = 0.5 * (bx[i] + bx[i + 1]), 0.5 * (by[j] + by[j + 1])
        down = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
        parts += _bolt(np.array([cx, cy, base_top]), down, 0.026, 0.19, 0.03, tol, 0.1 * i)
        washer = _ring(_circle(0.05, _segments(0.05, tol)), _circle(0.0262, _segments(0.026, tol)),
                       0.008)
        parts.append(_place(washer, [cx, cy, base_top - 0.1 - 0.008], np.eye(3)))
        nut = _ring(_hexagon(0.085, 0.2), _circle(0.0262, _segments(0.026, tol)), 0.035)
        parts.append(_place(nut, [cx, cy, base_top - 0.1 - 0.008 - 0.035], np.eye(3)))
    return concatenate(parts)


HARD_SCENES["gearbox"] = gearbox
