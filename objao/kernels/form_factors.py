"""Form factors of triangles and small elements at a receiver: numba functions
on scalars and arrays.

A form factor here is the cosine-weighted fraction of a receiver's hemisphere
that an element covers, so ``AO = 1 - sum of form factors`` (clamped) in the
single-pass approximation. Points are given relative to the receiver.

These functions hold no objects and allocate nothing; callers pass small
scratch arrays (``poly`` of shape ``(4, 3)``) so that the hot loops stay free
of heap allocation.
"""
import math

from .._numba import jit_serial

__all__ = ["clip_triangle_to_hemisphere", "polygon_form_factor", "polygon_vertex_sum",
           "triangle_form_factor",
           "point_form_factor", "disc_form_factor", "falloff_weight", "orthonormal_basis",
           "triangle_solid_angle", "solid_angle_terms", "atan2_nonnegative", "atan2_branchless", "FALLOFF_NONE", "FALLOFF_STEP", "FALLOFF_QUADRATIC"]

INV_TWO_PI = 0.5 / math.pi

# Falloff codes shared with the solvers (numba cannot take strings cheaply).
FALLOFF_NONE = 0      # no distance limit
FALLOFF_STEP = 1      # occluders beyond max_distance ignored
FALLOFF_QUADRATIC = 2  # weight 1 - (d / max_distance)^2 inside max_distance


@jit_serial
def orthonormal_basis(nx, ny, nz):
    """Two unit tangents completing the unit normal n to a right-handed frame.

    Duff et al. 2017: branch-light and continuous except across nz = 0.
    """
    sign = 1.0 if nz >= 0.0 else -1.0
    a = -1.0 / (sign + nz)
    b = nx * ny * a
    return (1.0 + sign * nx * nx * a, sign * b, -sign * nx,
            b, sign + ny * ny * a, -ny)


@jit_serial(inline=True)
def falloff_weight(distance, max_distance, mode):
    """Weight of an occluder at ``distance`` for a falloff mode code."""
    if mode == FALLOFF_NONE:
        return 1.0
    if distance >= max_distance:
        return 0.0
    if mode == FALLOFF_STEP:
        return 1.0
    q = distance / max_distance
    return 1.0 - q * q


@jit_serial
def clip_triangle_to_hemisphere(tri, nx, ny, nz, poly):
    """Clip a triangle to the open half-space above the receiver's tangent plane.

    Parameters
    ----------
    tri : (3, 3) float64
        Triangle corners relative to the receiver.
    nx, ny, nz : float
        Unit receiver normal.
    poly : (4, 3) float64
        Output: the clipped polygon's corners (a plane cuts a triangle into a
        triangle or a quadrilateral).

    Returns
    -------
    int
        Number of corners written to ``poly`` (0 when nothing is above).
    """
    h0 = tri[0, 0] * nx + tri[0, 1] * ny + tri[0, 2] * nz
    h1 = tri[1, 0] * nx + tri[1, 1] * ny + tri[1, 2] * nz
    h2 = tri[2, 0] * nx + tri[2, 1] * ny + tri[2, 2] * nz
    if h0 <= 0.0 and h1 <= 0.0 and h2 <= 0.0:
        return 0
    if h0 > 0.0 and h1 > 0.0 and h2 > 0.0:
        for i in range(3):
            for k in range(3):
                poly[i, k] = tri[i, k]
        return 3
    count = 0
    for i in range(3):
        j = (i + 1) % 3
        hi = h0 if i == 0 else (h1 if i == 1 else h2)
        hj = h0 if j == 0 else (h1 if j == 1 else h2)
        if hi > 0.0:
            for k in range(3):
                poly[count, k] = tri[i, k]
            count += 1
        if (hi > 0.0) != (hj > 0.0):
            t = hi / (hi - hj)
            for k in range(3):
                poly[count, k] = tri[i, k] + t * (tri[j, k] - tri[i, k])
            count += 1
    return count


@jit_serial(inline=True)
def polygon_vertex_sum(poly, count):
    """The sum of a clipped polygon's ``count`` corners (``count`` times their
    mean: the direction of the polygon's middle as the receiver sees it)."""
    mx = 0.0
    my = 0.0
    mz = 0.0
    for i in range(count):
        mx += poly[i, 0]
        my += poly[i, 1]
        mz += poly[i, 2]
    return mx, my, mz


@jit_serial
def polygon_form_factor(poly, count, nx, ny, nz):
    """Point-to-polygon form factor (Lambert's edge formula).

    ``F = 1/(2 pi) |sum_i gamma_i n . unit(R_i x R_i+1)|`` with
    ``gamma_i = atan2(|R_i x R_i+1|, R_i . R_i+1)``. The polygon must lie on or
    above the receiver's tangent plane (see ``clip_triangle_to_hemisphere``).
    """
    total = 0.0
    for i in range(count):
        j = i + 1 if i + 1 < count else 0
        ax, ay, az = poly[i, 0], poly[i, 1], poly[i, 2]
        bx, by, bz = poly[j, 0], poly[j, 1], poly[j, 2]
        cx = ay * bz - az * by
        cy = az * bx - ax * bz
        cz = ax * by - ay * bx
        cl = math.sqrt(cx * cx + cy * cy + cz * cz)
        if cl <= 0.0:
            # the edge points straight at the receiver: it subtends no angle
            continue
        gamma = math.atan2(cl, ax * bx + ay * by + az * bz)
        total += gamma * (nx * cx + ny * cy + nz * cz) / cl
    return abs(total) * INV_TWO_PI


# arctangent on [0, 0.66] as x + x z P(z) / Q(z), z = x^2 (Cephes' atan
# coefficients; relative error below 1e-16 there)
_ATAN_P = (-8.750608600031904122785e-1, -1.615753718733365076637e1,
           -7.500855792314704667340e1, -1.228866684490136173410e2,
           -6.485021904942025371773e1)
_ATAN_Q = (2.485846490142306297962e1, 1.650270098316988542046e2,
           4.328810604912902668951e2, 4.853903996359136964868e2,
           1.945506571482613964425e2)


@jit_serial(inline=True)
def atan2_nonnegative(y, x):
    """``atan2(y, x)`` for ``y >= 0``, with selects instead of branches, so that
    a loop over receivers calling it becomes SIMD code (libm's atan2 keeps such
    a loop scalar). Within 2e-16 of ``math.atan2``; 0 for (0, 0)."""
    ax = abs(x)
    big = max(ax, y)
    small = min(ax, y)
    # r = small / big in [0, 1]; above 0.66, atan(r) = pi/4 + atan((r - 1) / (r + 1)),
    # whose argument is (small - big) / (small + big): one division either way
    # (the exact triangles' edge terms were bound by divisions: 619 -> 523 ns a packet)
    high = small > 0.66 * big
    num = small - big if high else small
    den = small + big if high else big
    u = num / den if big > 0.0 else 0.0
    z = u * u
    p = ((((_ATAN_P[0] * z + _ATAN_P[1]) * z + _ATAN_P[2]) * z + _ATAN_P[3]) * z + _ATAN_P[4])
    q = (((((z + _ATAN_Q[0]) * z + _ATAN_Q[1]) * z + _ATAN_Q[2]) * z + _ATAN_Q[3]) * z
         + _ATAN_Q[4])
    a = u + u * z * p / q
    a = a + 0.7853981633974483 if high else a
    a = 1.5707963267948966 - a if y > ax else a
    return 3.141592653589793 - a if x < 0.0 else a


@jit_serial(inline=True)
def atan2_branchless(y, x):
    """``atan2(y, x)`` for any signs, without branches (see
    :func:`atan2_nonnegative`)."""
    return math.copysign(atan2_nonnegative(abs(y), x), y)


@jit_serial
def triangle_form_factor(tri, nx, ny, nz, poly, two_sided=False):
    """Exact form factor of one front-facing triangle, clipped to the hemisphere.

    Parameters
    ----------
    tri : (3, 3) float64
        Corners relative to the receiver, in the mesh's winding order.
    nx, ny, nz : float
        Unit receiver normal.
    poly : (4, 3) float64
        Scratch space.
    two_sided : bool
        Count the triangle whichever side faces the receiver.

    Returns
    -------
    factor : float
        0 for a triangle that faces away from the receiver, is degenerate, or
        lies in a plane through the receiver (it is then seen edge-on).
    centroid_distance : float
        Distance from the receiver to the clipped polygon's vertex mean, for
        distance falloff; 0 when ``factor`` is 0.
    """
    e1x = tri[1, 0] - tri[0, 0]
    e1y = tri[1, 1] - tri[0, 1]
    e1z = tri[1, 2] - tri[0, 2]
    e2x = tri[2, 0] - tri[0, 0]
    e2y = tri[2, 1] - tri[0, 1]
    e2z = tri[2, 2] - tri[0, 2]
    gx = e1y * e2z - e1z * e2y
    gy = e1z * e2x - e1x * e2z
    gz = e1x * e2y - e1y * e2x
    glen = math.sqrt(gx * gx + gy * gy + gz * gz)
    if glen <= 0.0:
        return 0.0, 0.0
    # signed distance of the receiver (the origin) above the triangle's plane
    height = -(tri[0, 0] * gx + tri[0, 1] * gy + tri[0, 2] * gz) / glen
    if two_sided:
        height = abs(height)
    scale = (abs(tri[0, 0]) + abs(tri[0, 1]) + abs(tri[0, 2])
             + abs(e1x) + abs(e1y) + abs(e1z) + abs(e2x) + abs(e2y) + abs(e2z))
    if height <= 1e-12 * scale:
        return 0.0, 0.0
    count = clip_triangle_to_hemisphere(tri, nx, ny, nz, poly)
    if count < 3:
        return 0.0, 0.0
    f = polygon_form_factor(poly, count, nx, ny, nz)
    mx, my, mz = polygon_vertex_sum(poly, count)
    return f, math.sqrt(mx * mx + my * my + mz * mz) / count


@jit_serial
def point_form_factor(vx, vy, vz, area, ex, ey, ez, nx, ny, nz, two_sided=False):
    """Far-field form factor of a small element of ``area`` and unit normal ``e``.

    ``v`` is the element centre relative to the receiver:
    ``A max(e . -v, 0) max(n . v, 0) / (pi d^2)`` with unit ``v``.
    Accurate when the element is small against its distance (about -3 % at
    4 radii, -0.1 % at 16); unbounded as ``d -> 0``.
    """
    d2 = vx * vx + vy * vy + vz * vz
    if d2 <= 0.0:
        return 0.0
    d = math.sqrt(d2)
    cos_e = -(ex * vx + ey * vy + ez * vz) / d
    if two_sided:
        cos_e = abs(cos_e)
    cos_r = (nx * vx + ny * vy + nz * vz) / d
    if cos_e <= 0.0 or cos_r <= 0.0:
        return 0.0
    return area * cos_e * cos_r / (math.pi * d2)


@jit_serial
def disc_form_factor(vx, vy, vz, area, ex, ey, ez, nx, ny, nz, two_sided=False):
    """Regularised disc form factor ``(A/pi) cos_E cos_R / (d^2 + A/pi)``.

    Exact on the axis of a facing disc and never above 1, so it is the kernel
    for proxies that a receiver may approach closely.
    """
    d2 = vx * vx + vy * vy + vz * vz
    if d2 <= 0.0:
        return 0.0
    d = math.sqrt(d2)
    cos_e = -(ex * vx + ey * vy + ez * vz) / d
    if two_sided:
        cos_e = abs(cos_e)
    cos_r = (nx * vx + ny * vy + nz * vz) / d
    if cos_e <= 0.0 or cos_r <= 0.0:
        return 0.0
    a = area / math.pi
    return a * cos_e * cos_r / (d2 + a)


@jit_serial(inline=True)
def solid_angle_terms(ax, ay, az, bx, by, bz, cx, cy, cz):
    """``(det, den)`` of Van Oosterom and Strackee's formula for the triangle of
    corners a, b, c seen from the origin: its signed solid angle is
    ``2 atan2(det, den)``, and 0 where both vanish (the origin on its plane
    and outside it, or a degenerate triangle)."""
    la = math.sqrt(ax * ax + ay * ay + az * az)
    lb = math.sqrt(bx * bx + by * by + bz * bz)
    lc = math.sqrt(cx * cx + cy * cy + cz * cz)
    det = (ax * (by * cz - bz * cy) - ay * (bx * cz - bz * cx) + az * (bx * cy - by * cx))
    den = (la * lb * lc + (ax * bx + ay * by + az * bz) * lc
           + (ax * cx + ay * cy + az * cz) * lb + (bx * cx + by * cy + bz * cz) * la)
    return det, den


@jit_serial
def triangle_solid_angle(tri):
    """Signed solid angle of a triangle at the origin (Van Oosterom and Strackee).

    Positive when the origin lies behind the triangle (on the side its
    normal points away from), so that a closed mesh with outward normals
    has a total of 4 pi at points inside it and 0 outside.
    """
    det, den = solid_angle_terms(tri[0, 0], tri[0, 1], tri[0, 2], tri[1, 0], tri[1, 1],
                                 tri[1, 2], tri[2, 0], tri[2, 1], tri[2, 2])
    if det == 0.0 and den == 0.0:
        return 0.0
    return 2.0 * math.atan2(det, den)
