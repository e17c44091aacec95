"""Far-field node terms: a node's projected area from its flat part and the
SH of the rest (filled by :mod:`objao.hierarchy.refit`, read by the walks)."""
import math

from .._numba import jit_serial

__all__ = ["sh_basis", "add_clamped_cosine_sh", "sh_projected_area", "node_projected_area",
           "flat_share", "node_term_coefficients", "projected_area_from",
           "SH_CLAMPED_COSINE", "SH_COEFFICIENTS", "FLAT_SHARE_SCALE"]

# ---------------------------------------------------------------------------
# Far-field node terms. A node's projected area seen along unit w is
# P(w) = sum_i A_i max(0, -n_i . w). Nine real SH coefficients (bands 0-2) of P
# ring where P has a kink: a flat cluster's P = |N| max(0, t) (N = sum A_i n_i,
# t = -N.w / |N|) comes out 0.094 |N| at grazing and 0.0625 |N| behind instead
# of 0, a false occlusion that every far node seen at a grazing angle adds
# (issue 15: igea +0.0035 at eps 8). So refit takes a flat part F = s N out of
# P exactly, max(0, -F . w), and keeps the SH of the rest. The share s is 1 for
# a flat cluster and falls as its normals spread (flat_share): a curved
# cluster's P is smooth, and a kink taken out of it would ring instead (a
# hemisphere's mean error: 0.0002 A with s = 0, 0.015 A with s = 1).
# ---------------------------------------------------------------------------

# zonal coefficients of the clamped cosine max(0, cos) in real SH bands 0, 1, 2
# (Ramamoorthi and Hanrahan): pi, 2 pi / 3, pi / 4, one per coefficient
SH_CLAMPED_COSINE = (math.pi, 2.0 * math.pi / 3.0, 2.0 * math.pi / 3.0, 2.0 * math.pi / 3.0,
                     0.25 * math.pi, 0.25 * math.pi, 0.25 * math.pi, 0.25 * math.pi,
                     0.25 * math.pi)
SH_COEFFICIENTS = 9


@jit_serial
def sh_basis(x, y, z, out):
    """Real spherical harmonics of bands 0-2 at unit direction (x, y, z)."""
    out[0] = 0.28209479177387814
    out[1] = 0.4886025119029199 * y
    out[2] = 0.4886025119029199 * z
    out[3] = 0.4886025119029199 * x
    out[4] = 1.0925484305920792 * x * y
    out[5] = 1.0925484305920792 * y * z
    out[6] = 0.31539156525252005 * (3.0 * z * z - 1.0)
    out[7] = 1.0925484305920792 * x * z
    out[8] = 0.5462742152960396 * (x * x - y * y)


@jit_serial
def add_clamped_cosine_sh(out, row, nx, ny, nz, weight, basis):
    """Add the SH coefficients of ``weight * max(0, -n . w)`` (an element of
    area ``weight`` and unit normal n, seen along w) to ``out[row]``;
    ``basis`` is 9 floats of scratch."""
    sh_basis(-nx, -ny, -nz, basis)
    for j in range(SH_COEFFICIENTS):
        out[row, j] += weight * SH_CLAMPED_COSINE[j] * basis[j]


@jit_serial
def sh_projected_area(sh, node, x, y, z, two_sided=False):
    """The function whose SH coefficients are ``sh[node]``, seen along unit
    direction (x, y, z), clamped at 0 (nine terms of P itself ring slightly
    negative).

    Two-sided, the area is ``sum A_i |n_i . w|``: twice the even part of the
    one-sided function, i.e. band 1 dropped and bands 0 and 2 doubled.
    """
    v = _sh_value(sh, node, x, y, z, two_sided)
    return v if v > 0.0 else 0.0


@jit_serial
def _sh_value(sh, node, x, y, z, two_sided):
    even = (sh[node, 0] * 0.28209479177387814
            + 1.0925484305920792 * (sh[node, 4] * x * y + sh[node, 5] * y * z
                                    + sh[node, 7] * x * z)
            + 0.31539156525252005 * sh[node, 6] * (3.0 * z * z - 1.0)
            + 0.5462742152960396 * sh[node, 8] * (x * x - y * y))
    if two_sided:
        return 2.0 * even
    return even + 0.4886025119029199 * (sh[node, 1] * y + sh[node, 2] * z + sh[node, 3] * x)


# the flatness 1 - |N| / A over which the flat share falls by 1/e: the least
# squares share on 300 nodes each of the bunny, rocker-arm and fandisk
# (medians 0.94, 0.80, 0.61, 0.31 at flatness 0.995, 0.98, 0.95, 0.89)
FLAT_SHARE_SCALE = 0.1


@jit_serial
def flat_share(normal_length, area):
    """Share of a node's vector area taken out of its SH as a flat disc:
    ``exp(-(1 - |N| / A) / FLAT_SHARE_SCALE)``, 1 for a flat cluster."""
    if area <= 0.0 or normal_length <= 0.0:
        return 0.0
    return math.exp(-(1.0 - normal_length / area) / FLAT_SHARE_SCALE)


@jit_serial
def node_term_coefficients(sh_residual, flat_normal, node):
    """A node's far-field data as one tuple (nine SH coefficients of the
    residual, then the flat part), loaded once and used for many receivers."""
    return (sh_residual[node, 0], sh_residual[node, 1], sh_residual[node, 2],
            sh_residual[node, 3], sh_residual[node, 4], sh_residual[node, 5],
            sh_residual[node, 6], sh_residual[node, 7], sh_residual[node, 8],
            flat_normal[node, 0], flat_normal[node, 1], flat_normal[node, 2])


@jit_serial(inline=True)
def projected_area_from(c, x, y, z, two_sided):
    """:func:`node_projected_area` from :func:`node_term_coefficients`, without
    branches (selects only), so that a loop over receivers becomes SIMD code."""
    t = -(c[9] * x + c[10] * y + c[11] * z)
    even = (c[0] * 0.28209479177387814
            + 1.0925484305920792 * (c[4] * x * y + c[5] * y * z + c[7] * x * z)
            + 0.31539156525252005 * c[6] * (3.0 * z * z - 1.0)
            + 0.5462742152960396 * c[8] * (x * x - y * y))
    odd = 0.4886025119029199 * (c[1] * y + c[2] * z + c[3] * x)
    v = abs(t) + 2.0 * even if two_sided else max(t, 0.0) + even + odd
    return max(v, 0.0)


@jit_serial
def node_projected_area(sh_residual, flat_normal, node, x, y, z, two_sided=False):
    """Projected area of a far-field node seen along unit direction (x, y, z):
    the exact term of its flat part F, ``max(0, -F . w)`` (two-sided
    ``|F . w|``), plus the SH of the residual (see above); never negative."""
    return projected_area_from(node_term_coefficients(sh_residual, flat_normal, node),
                               x, y, z, two_sided)
