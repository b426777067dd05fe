"""numba kernels of the splat renderer: crease reach, splat setup, tile binning, two-pass
visibility splatting, deferred Phong shading with shadow maps and bump noise, downsampling.

Arrays and scalars in, ``out=`` arrays written; launchers live in :mod:`phyxel.render.splat`
and :mod:`phyxel.render.creases`.

Conventions. A *view* is a camera frame ``basis`` (3, 3) whose rows are right, up, forward
(camera space: x right, y up, z forward) at ``origin`` (3,), with ``pixel`` the size of a
pixel at unit depth (perspective, ``perspective = 1``) or in metres (orthographic, 0). Pixel
(px, py), row py counted from the top, looks along the ray

    x_img = (px + ½ − W/2)·pixel,  y_img = (H/2 − py − ½)·pixel
    origin (1 − P)(x_img, y_img, 0),  direction (P x_img, P y_img, 1)

so the ray parameter t of a hit is its camera-space depth z.

A splat is the ellipse ``{c + a U + b V : a² + b² ≤ 1}`` in the plane through c with normal n,
clipped by up to two crease lines ``α a + β b ≤ γ``. Per pixel the ray is intersected with the
splat's plane exactly (ray-cast splats, as Botsch et al. 2005 "High-quality surface splatting
on today's GPUs" do per fragment), so perspective never distorts the ellipse.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from phyxel._jit import njit, njit_parallel, prange
from phyxel.geometry._kernels import perlin

# columns of the per-splat setup table
S_C = 0        # centre, camera space (3)
S_N = 3        # normal, camera space (3)
S_UD = 6       # dual axis: a = (p − c)·U* (3)
S_VD = 9       # dual axis: b = (p − c)·V* (3)
S_LINES = 12   # two crease lines (α, β, γ) (6)
S_EPS = 18     # depth tolerance of the blending pass [m]
S_COLS = 19

_MAX_POLYGON = 48


# ---------------------------------------------------------------------------------------------
# creases


@njit
def _clip_polygon(px, py, count, nx, ny, c, qx, qy):
    """Sutherland–Hodgman: the convex polygon (px, py)[:count] cut to nx x + ny y ≤ c, into
    (qx, qy); returns the new vertex count."""
    out = 0
    if count == 0:
        return 0
    sx = px[count - 1]
    sy = py[count - 1]
    s_in = nx * sx + ny * sy <= c
    for v in range(count):
        ex = px[v]
        ey = py[v]
        e_in = nx * ex + ny * ey <= c
        if e_in != s_in:
            ds = nx * sx + ny * sy - c
            de = nx * ex + ny * ey - c
            f = ds / (ds - de)
            if out < _MAX_POLYGON:
                qx[out] = sx + f * (ex - sx)
                qy[out] = sy + f * (ey - sy)
                out += 1
        if e_in and out < _MAX_POLYGON:
            qx[out] = ex
            qy[out] = ey
            out += 1
        sx = ex
        sy = ey
        s_in = e_in
    return out


@njit_parallel
def crease_reach(surfels, neighbors, P, e1, e2, r, sheet, lines, half_size, out_reach):
    """Reach [m] of the Voronoi cell of each surfel i = surfels[m] among the surfels of its own
    sheet, on its tangent plane, cut by its crease lines (creases module docstring).

    In disc units (x = P_i + r_i (a e1 + b e2)) the cell starts as the square
    [−half_size, half_size]², is cut by the bisector of every same-sheet neighbour j,
    q·x ≤ |q|²/2 with q the projected offset (P_j − P_i)/r_i, and by each line of ``lines[i]``;
    the reach is r_i × its farthest vertex. Neighbours beyond one of the lines (the same sheet
    across a crack) do not bound the cell: the disc must reach the line.

    surfels : (m,) int64; neighbors : (m, q) int64, nearest other surfels of surfels[m]
    P, e1, e2 : (k, 3) float64; r : (k,) float64; sheet : (k,) int32; lines : (k, 2, 3)
    out_reach : (m,) float64
    """
    for m in prange(surfels.shape[0]):
        i = surfels[m]
        px = np.empty(_MAX_POLYGON)
        py = np.empty(_MAX_POLYGON)
        qx = np.empty(_MAX_POLYGON)
        qy = np.empty(_MAX_POLYGON)
        h = half_size
        px[0] = -h
        py[0] = -h
        px[1] = h
        py[1] = -h
        px[2] = h
        py[2] = h
        px[3] = -h
        py[3] = h
        count = 4
        for l in range(lines.shape[1]):
            a = lines[i, l, 0]
            b = lines[i, l, 1]
            if a != 0.0 or b != 0.0:
                count = _clip_polygon(px, py, count, a, b, lines[i, l, 2], qx, qy)
                px, qx = qx, px
                py, qy = qy, py
        for n in range(neighbors.shape[1]):
            j = neighbors[m, n]
            if j < 0 or sheet[j] != sheet[i]:
                continue
            d0 = (P[j, 0] - P[i, 0]) / r[i]
            d1 = (P[j, 1] - P[i, 1]) / r[i]
            d2 = (P[j, 2] - P[i, 2]) / r[i]
            ox = d0 * e1[i, 0] + d1 * e1[i, 1] + d2 * e1[i, 2]
            oy = d0 * e2[i, 0] + d1 * e2[i, 1] + d2 * e2[i, 2]
            beyond = False
            for l in range(lines.shape[1]):
                a = lines[i, l, 0]
                b = lines[i, l, 1]
                if (a != 0.0 or b != 0.0) and a * ox + b * oy > lines[i, l, 2]:
                    beyond = True
            if beyond:  # across a crease (e.g. a crack through the sheet): not a rival
                continue
            count = _clip_polygon(px, py, count, ox, oy, 0.5 * (ox * ox + oy * oy), qx, qy)
            px, qx = qx, px
            py, qy = qy, py
        far = 0.0
        for v in range(count):
            far = max(far, px[v] * px[v] + py[v] * py[v])
        out_reach[m] = r[i] * math.sqrt(far)


# ---------------------------------------------------------------------------------------------
# splat setup and binning


BOX_GROWTH = 1e-6
"""Splat boxes bound the ellipse grown by this relative amount (in its axes): a superset of
the pixels that hit it, whatever the rounding (far below this)."""


@njit(inline="always")
def _image_extent(c, u, v, xmin, xmax, ymin, ymax):
    """The image-plane extent (z = 1) of the ellipse {c + a u + b v : a² + b² ≤ 1} (camera
    space, in front of the eye), within the given one (that of its 3D bounding box).

    The ellipse is the image of the unit circle under H = [u v c], so its image is the conic
    with dual M* = H diag(1, 1, −1) Hᵀ = u uᵀ + v vᵀ − c cᵀ, and the lines x = X tangent to
    it solve (1, 0, −X) M* (1, 0, −X)ᵀ = 0: M*₂₂ X² − 2 M*₀₂ X + M*₀₀ = 0 (y likewise). The
    axes are grown by BOX_GROWTH. Tighter than the projected 3D box for tilted splats (about
    a quarter fewer box pixels on a sphere)."""
    g = (1.0 + BOX_GROWTH) * (1.0 + BOX_GROWTH)
    m22 = g * (u[2] * u[2] + v[2] * v[2]) - c[2] * c[2]
    if not m22 < 0.0:  # the ellipse reaches the eye's plane
        return xmin, xmax, ymin, ymax
    m00 = g * (u[0] * u[0] + v[0] * v[0]) - c[0] * c[0]
    m02 = g * (u[0] * u[2] + v[0] * v[2]) - c[0] * c[2]
    m11 = g * (u[1] * u[1] + v[1] * v[1]) - c[1] * c[1]
    m12 = g * (u[1] * u[2] + v[1] * v[2]) - c[1] * c[2]
    dx = m02 * m02 - m00 * m22
    dy = m12 * m12 - m11 * m22
    if not (dx >= 0.0 and dy >= 0.0):
        return xmin, xmax, ymin, ymax
    rx = math.sqrt(dx)
    ry = math.sqrt(dy)
    # m22 < 0: (m02 + r) / m22 is the smaller root
    return (max(xmin, (m02 + rx) / m22), min(xmax, (m02 - rx) / m22),
            max(ymin, (m12 + ry) / m22), min(ymax, (m12 - ry) / m22))


@njit(inline="always")
def _rotate(basis, a, b, c):
    """basis @ (a, b, c) as a tuple."""
    return (basis[0, 0] * a + basis[0, 1] * b + basis[0, 2] * c,
            basis[1, 0] * a + basis[1, 1] * b + basis[1, 2] * c,
            basis[2, 0] * a + basis[2, 1] * b + basis[2, 2] * c)


@njit
def max_norm(a):
    """max_k |a_k| of rows (k, 3) (0 when k = 0)."""
    top = 0.0
    for k in range(a.shape[0]):
        top = max(top, a[k, 0] * a[k, 0] + a[k, 1] * a[k, 1] + a[k, 2] * a[k, 2])
    return math.sqrt(top)


@njit_parallel
def setup_splats(x, n, U, V, lines, basis, origin, pixel, perspective, width, height, near,
                 depth_tolerance, cull, out_s, out_box):
    """Camera-space splat table and pixel bounding boxes.

    x, n, U, V : (k, 3) float64 world centres, normals, axes; lines : (k, 2, 3) float64
    basis (3, 3), origin (3,): the view; pixel: see module docstring; perspective: 1 or 0
    near : splats reaching closer than this depth are dropped [m]
    depth_tolerance : blending tolerance as a fraction of the splat's larger axis
    cull : 1 keeps splats facing the view, −1 those facing away, 0 all
    out_s : (k, S_COLS) float64; out_box : (k, 4) int64 px0, px1, py0, py1 (px0 > px1: none)
    """
    k = x.shape[0]
    for i in prange(k):
        out_box[i, 0] = 1
        out_box[i, 1] = 0
        out_box[i, 2] = 1
        out_box[i, 3] = 0
        # camera space, as tuples (no arrays allocated per splat)
        c = _rotate(basis, x[i, 0] - origin[0], x[i, 1] - origin[1], x[i, 2] - origin[2])
        nn = _rotate(basis, n[i, 0], n[i, 1], n[i, 2])
        u = _rotate(basis, U[i, 0], U[i, 1], U[i, 2])
        v = _rotate(basis, V[i, 0], V[i, 1], V[i, 2])
        # facing: the view direction towards the splat against its normal
        if perspective:
            facing = nn[0] * c[0] + nn[1] * c[1] + nn[2] * c[2]
        else:
            facing = nn[2]
        if (cull > 0 and facing >= 0.0) or (cull < 0 and facing <= 0.0):
            continue
        uu = u[0] * u[0] + u[1] * u[1] + u[2] * u[2]
        vv = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
        uv = u[0] * v[0] + u[1] * v[1] + u[2] * v[2]
        det = uu * vv - uv * uv
        if not det > 1e-30 * uu * vv:
            continue
        ex = math.sqrt(u[0] * u[0] + v[0] * v[0])
        ey = math.sqrt(u[1] * u[1] + v[1] * v[1])
        ez = math.sqrt(u[2] * u[2] + v[2] * v[2])
        zlo = c[2] - ez
        zhi = c[2] + ez
        xlo = c[0] - ex
        xhi = c[0] + ex
        ylo = c[1] - ey
        yhi = c[1] + ey
        if perspective:
            if zlo < near:
                continue
            xmin = xlo / zhi if xlo >= 0.0 else xlo / zlo
            xmax = xhi / zlo if xhi >= 0.0 else xhi / zhi
            ymin = ylo / zhi if ylo >= 0.0 else ylo / zlo
            ymax = yhi / zlo if yhi >= 0.0 else yhi / zhi
            xmin, xmax, ymin, ymax = _image_extent(c, u, v, xmin, xmax, ymin, ymax)
        else:
            xmin = xlo
            xmax = xhi
            ymin = ylo
            ymax = yhi
        px0 = max(0, int(math.ceil(xmin / pixel + 0.5 * width - 0.5)))
        px1 = min(width - 1, int(math.floor(xmax / pixel + 0.5 * width - 0.5)))
        py0 = max(0, int(math.ceil(0.5 * height - 0.5 - ymax / pixel)))
        py1 = min(height - 1, int(math.floor(0.5 * height - 0.5 - ymin / pixel)))
        if px0 > px1 or py0 > py1:
            continue
        for r in range(3):
            out_s[i, S_C + r] = c[r]
            out_s[i, S_N + r] = nn[r]
            out_s[i, S_UD + r] = (vv * u[r] - uv * v[r]) / det
            out_s[i, S_VD + r] = (uu * v[r] - uv * u[r]) / det
        for l in range(2):
            for r in range(3):
                out_s[i, S_LINES + 3 * l + r] = lines[i, l, r]
        out_s[i, S_EPS] = depth_tolerance * math.sqrt(max(uu, vv))
        out_box[i, 0] = px0
        out_box[i, 1] = px1
        out_box[i, 2] = py0
        out_box[i, 3] = py1


@njit
def count_tiles(box, tile, tiles_x, out_count, out_cost):
    """out_count[t] = number of splats whose box touches tile t (tiles of tile × tile px);
    out_cost[t] = an estimate of the work there: per splat, the pixels of its box in the tile
    and a fixed part per row and per splat."""
    out_count[:] = 0
    out_cost[:] = 0
    for i in range(box.shape[0]):
        if box[i, 0] > box[i, 1]:
            continue
        for ty in range(box[i, 2] // tile, box[i, 3] // tile + 1):
            rows = min(box[i, 3], ty * tile + tile - 1) - max(box[i, 2], ty * tile) + 1
            for tx in range(box[i, 0] // tile, box[i, 1] // tile + 1):
                cols = min(box[i, 1], tx * tile + tile - 1) - max(box[i, 0], tx * tile) + 1
                out_count[ty * tiles_x + tx] += 1
                out_cost[ty * tiles_x + tx] += rows * (cols + 4) + 16


@njit
def fill_tiles(box, tile, tiles_x, offsets, out_items):
    """CSR lists of splat indices per tile, in increasing splat order (so results do not
    depend on threads)."""
    cursor = offsets[:-1].copy()
    for i in range(box.shape[0]):
        if box[i, 0] > box[i, 1]:
            continue
        for ty in range(box[i, 2] // tile, box[i, 3] // tile + 1):
            for tx in range(box[i, 0] // tile, box[i, 1] // tile + 1):
                t = ty * tiles_x + tx
                out_items[cursor[t]] = i
                cursor[t] += 1


@njit
def fill_depth(tiles, tile, tiles_x, width, height, out_depth):
    """out_depth = inf in the tiles t with tiles[t] (nothing drawn there). Serial: it is
    memory-bound, mostly has little to do, and a parallel region more per pass costs its
    threads a meeting each, which on a busy machine is the expensive part."""
    for t in range(tiles.shape[0]):
        if not tiles[t]:
            continue
        tx0 = (t % tiles_x) * tile
        ty0 = (t // tiles_x) * tile
        for py in range(ty0, min(ty0 + tile, height)):
            for px in range(tx0, min(tx0 + tile, width)):
                out_depth[py, px] = np.inf


# ---------------------------------------------------------------------------------------------
# splatting


def _fetch_add_python(array, index, value):
    """:func:`_fetch_add` for NUMBA_DISABLE_JIT=1 (prange is range then: no threads)."""
    before = array[index]
    array[index] += value
    return before


@intrinsic
def _fetch_add(typingctx, array, index, value):
    """array[index] += value atomically (int64 array); returns the value before."""
    if not (isinstance(array, types.Array) and array.dtype == types.int64
            and isinstance(index, types.Integer) and isinstance(value, types.Integer)):
        return None

    def codegen(context, builder, signature, args):
        array_type, index_type, value_type = signature.args
        target = context.make_array(array_type)(context, builder, args[0])
        at = context.cast(builder, args[1], index_type, types.intp)
        pointer = cgutils.get_item_pointer(context, builder, array_type, target, [at])
        amount = context.cast(builder, args[2], value_type, types.int64)
        return builder.atomic_rmw("add", pointer, amount, "monotonic")

    return types.int64(array, index, value), codegen


if numba.config.DISABLE_JIT:
    _fetch_add = _fetch_add_python  # noqa: F811


@njit(inline="always")
def _hit(g, ox, oy, dx, dy):
    """Ray (ox, oy, 0) + t (dx, dy, 1) against the splat whose setup row is the tuple ``g``
    (:func:`_splat_row`): (t, a, b) if the ray meets the clipped ellipse in front of the
    origin, else t = −1."""
    nx, ny, nz, cx, cy, cz, u0, u1, u2, v0, v1, v2, l0, l1, l2, l3, l4, l5 = g
    denom = nx * dx + ny * dy + nz
    if denom == 0.0:
        return -1.0, 0.0, 0.0
    t = (nx * (cx - ox) + ny * (cy - oy) + nz * cz) / denom
    if t <= 0.0:
        return -1.0, 0.0, 0.0
    rx = ox + t * dx - cx
    ry = oy + t * dy - cy
    rz = t - cz
    a = rx * u0 + ry * u1 + rz * u2
    b = rx * v0 + ry * v1 + rz * v2
    if a * a + b * b > 1.0:
        return -1.0, 0.0, 0.0
    if l0 * a + l1 * b > l2:
        return -1.0, 0.0, 0.0
    if l3 * a + l4 * b > l5:
        return -1.0, 0.0, 0.0
    return t, a, b


@njit(inline="always")
def _hit_test(g, ox, oy, dx, dy):
    """:func:`_hit` without branches, for loops the compiler can vectorise: (t, a, b, hit),
    computed as there, hit whether :func:`_hit` returns them (t > 0) rather than a miss."""
    nx, ny, nz, cx, cy, cz, u0, u1, u2, v0, v1, v2, l0, l1, l2, l3, l4, l5 = g
    denom = nx * dx + ny * dy + nz
    t = (nx * (cx - ox) + ny * (cy - oy) + nz * cz) / denom
    rx = ox + t * dx - cx
    ry = oy + t * dy - cy
    rz = t - cz
    a = rx * u0 + ry * u1 + rz * u2
    b = rx * v0 + ry * v1 + rz * v2
    hit = ((denom != 0.0) & (t > 0.0) & (not a * a + b * b > 1.0)
           & (not l0 * a + l1 * b > l2) & (not l3 * a + l4 * b > l5))
    return t, a, b, hit


@njit(inline="always")
def _splat_row(S, i):
    """Splat i's setup row as a tuple of scalars (held in registers across its pixels)."""
    return (S[i, S_N], S[i, S_N + 1], S[i, S_N + 2], S[i, S_C], S[i, S_C + 1], S[i, S_C + 2],
            S[i, S_UD], S[i, S_UD + 1], S[i, S_UD + 2], S[i, S_VD], S[i, S_VD + 1],
            S[i, S_VD + 2], S[i, S_LINES], S[i, S_LINES + 1], S[i, S_LINES + 2],
            S[i, S_LINES + 3], S[i, S_LINES + 4], S[i, S_LINES + 5])


SPAN_MIN_WIDTH = 12
"""Rows of a splat's box narrower than this many pixels are tested whole: below it the span
costs about what it saves."""

SPAN_GROWTH = 1e-4
"""Row spans are those of the ellipse grown by this relative amount (in a² + b²): a superset
of the pixels that hit it, whatever the rounding (far below this)."""


@njit
def _row_span(S, i, yi, perspective, pixel, width, lo, hi):
    """Columns (first, last) of image row ``yi`` (camera units) whose rays can meet splat
    i's ellipse, within [lo, hi]; first > last when none.

    Along the row the ray is d = (x, yi, 1) (perspective) or starts at (x, yi, 0)
    (orthographic), x = x_c + s about the splat centre's column x_c. With D = n·d the hit
    parameters are a = L_a/D, b = L_b/D, each L and D affine in s, so a² + b² ≤ 1 is the
    quadratic A s² + B s + C ≤ 0 of L_a² + L_b² − (1 + SPAN_GROWTH) D². Near-parabolic
    sections (A small: a splat seen almost edge-on from its own plane) keep [lo, hi]."""
    nx = S[i, S_N]
    ny = S[i, S_N + 1]
    nz = S[i, S_N + 2]
    cx = S[i, S_C]
    cy = S[i, S_C + 1]
    cz = S[i, S_C + 2]
    u0 = S[i, S_UD]
    u1 = S[i, S_UD + 1]
    u2 = S[i, S_UD + 2]
    v0 = S[i, S_VD]
    v1 = S[i, S_VD + 1]
    v2 = S[i, S_VD + 2]
    if perspective:
        xc = cx / cz
        num = nx * cx + ny * cy + nz * cz
        cu = cx * u0 + cy * u1 + cz * u2
        cv = cx * v0 + cy * v1 + cz * v2
        # L_w(x) = num (d·w) − (c·w) D, D = nx x + ny yi + nz
        q1 = num * u0 - cu * nx
        q2 = num * v0 - cv * nx
        q3 = nx
        p1 = num * (u0 * xc + u1 * yi + u2) - cu * (nx * xc + ny * yi + nz)
        p2 = num * (v0 * xc + v1 * yi + v2) - cv * (nx * xc + ny * yi + nz)
        p3 = nx * xc + ny * yi + nz
    else:
        xc = cx
        # D = nz; L_w(x) = nz (x − cx) w0 + nz (yi − cy) w1 − (nx (x − cx) + ny (yi − cy)) w2
        q1 = nz * u0 - nx * u2
        q2 = nz * v0 - nx * v2
        q3 = 0.0
        p1 = (nz * u1 - ny * u2) * (yi - cy)
        p2 = (nz * v1 - ny * v2) * (yi - cy)
        p3 = nz
    g = 1.0 + SPAN_GROWTH
    a2 = q1 * q1 + q2 * q2 - g * q3 * q3
    if not a2 > 1e-6 * (q1 * q1 + q2 * q2 + q3 * q3):
        return lo, hi
    b2 = 2.0 * (p1 * q1 + p2 * q2 - g * p3 * q3)
    c2 = p1 * p1 + p2 * p2 - g * p3 * p3
    disc = b2 * b2 - 4.0 * a2 * c2
    if disc < 0.0:
        return 1, 0
    root = math.sqrt(disc)
    s0 = (-b2 - root) / (2.0 * a2)
    s1 = (-b2 + root) / (2.0 * a2)
    col0 = (xc + s0) / pixel + 0.5 * width - 0.5
    col1 = (xc + s1) / pixel + 0.5 * width - 0.5
    if not (col0 > lo - 2.0):
        col0 = lo - 2.0
    if not (col1 < hi + 2.0):
        col1 = hi + 2.0
    return max(lo, int(math.ceil(col0))), min(hi, int(math.floor(col1)))


@njit_parallel
def splat_tiles(S, box, offsets, items, order, tile, tiles_x, width, height, pixel,
                perspective, depth_only, normal, albedo, fracture, rest, rest_u, rest_v, sheet,
                out_depth, out_accum, record_index, record_hit, spans=True):
    """Two-pass visibility splatting per tile (Pfister et al. 2000; Zwicker et al. 2001).

    Each splat is tested in the pixels of its box, in rows at least SPAN_MIN_WIDTH wide only
    in those :func:`_row_span` leaves (in all if not ``spans``; the images are the same).
    Pass 1 keeps the nearest hit depth z_min of each pixel and the sheet of that splat. Pass 2
    accumulates, over the splats of that sheet hit within z_min + ε_i, the weight
    w = exp(−2 (a² + b²)) and w × (world normal,
    albedo, fracture flag, rest-space point R + a R_u + b R_v); the shading pass divides by
    Σw (weight normalisation), so overlapping splats blend into a continuous surface. Sheets
    do not blend into each other: they meet at sharp creases (§3.1), and a fracture face just
    under the outer surface, of a crack not yet open, must not show through it.

    Pass 1 records its hits (splat, pixel, t, a, b) and pass 2 replays them in the same order,
    instead of intersecting every ray again; a tile with more hits than a worker's record
    holds intersects again (the sums are the same either way). Pass 2 sums into a tile of its
    own and writes it out whole.

    order : (n,) int64, the tiles to splat, dearest first (by the cost of
    :func:`count_tiles`); only those are written. Each worker takes the next tile left when it
    is done with one (an atomic counter), so on a busy machine, where a thread may wait for a
    core for milliseconds, the others do its share. Largest first, that is Graham's LPT rule
    (within 4/3 of the best split when the costs are right).
    out_depth : (H, W) float64, z_min (inf where no splat hits); out_accum : (H, W, 11)
    float64, [Σw, Σw n (3), Σw albedo (3), Σw fracture, Σw R (3)], zero where nothing is hit
    (not touched if depth_only)
    record_index, record_hit : (workers, m, 2) int64 and (workers, m, 3) float64, scratch of
    each worker (one per thread)
    """
    rows = out_accum.reshape((out_accum.shape[0], out_accum.shape[1] * out_accum.shape[2]))
    taken = np.zeros(1, np.int64)
    for w in prange(record_index.shape[0]):
        zbuf = np.empty(tile * tile)
        front = np.empty(tile * tile, np.int64)
        local = np.empty(0 if depth_only else tile * tile * 11)
        line = np.empty((3, tile))
        line_hit = np.empty(tile, np.bool_)
        while True:
            s = _fetch_add(taken, 0, 1)
            if s >= order.shape[0]:
                break
            t = order[s]
            _splat_tile(S, box, offsets, items, t, tile, tiles_x, width, height, pixel,
                        perspective, depth_only, normal, albedo, fracture, rest, rest_u, rest_v,
                        sheet, out_depth, rows, record_index[w], record_hit[w], zbuf, front,
                        local, line[0], line[1], line[2], line_hit, spans)


@njit
def _splat_tile(S, box, offsets, items, t, tile, tiles_x, width, height, pixel, perspective,
                depth_only, normal, albedo, fracture, rest, rest_u, rest_v, sheet, out_depth,
                out_rows, record_index, record_hit, zbuf, front, local, line_t, line_a, line_b,
                line_hit, spans):
    """Tile t of :func:`splat_tiles`, with its worker's scratch arrays (zbuf, front: the
    tile's pixels p = r × tile + c; local: 11 sums per pixel; line_*: the hits along a row);
    out_rows: the accumulation buffer as (H, W × 11)."""
    tx0 = (t % tiles_x) * tile
    ty0 = (t // tiles_x) * tile
    tx1 = min(tx0 + tile, width) - 1
    ty1 = min(ty0 + tile, height) - 1
    zbuf[:] = np.inf
    front[:] = -1
    if depth_only:  # the nearest depth only: a loop without branches
        for q in range(offsets[t], offsets[t + 1]):
            i = items[q]
            g = _splat_row(S, i)
            for py in range(max(box[i, 2], ty0), min(box[i, 3], ty1) + 1):
                yi = (0.5 * height - py - 0.5) * pixel
                x0 = max(box[i, 0], tx0)
                x1 = min(box[i, 1], tx1)
                if spans and x1 - x0 >= SPAN_MIN_WIDTH:
                    x0, x1 = _row_span(S, i, yi, perspective, pixel, width, x0, x1)
                # a slice indexed from 0: no wrap-around of negative indices to vectorise
                row = zbuf[(py - ty0) * tile + x0 - tx0:(py - ty0) * tile + x1 + 1 - tx0]
                for j in range(x1 - x0 + 1):
                    xi = (x0 + j + 0.5 - 0.5 * width) * pixel
                    if perspective:
                        z, _, _, hit = _hit_test(g, 0.0, 0.0, xi, yi)
                    else:
                        z, _, _, hit = _hit_test(g, xi, yi, 0.0, 0.0)
                    near = row[j]
                    row[j] = z if hit & (z < near) else near
        for py in range(ty0, ty1 + 1):
            base = (py - ty0) * tile - tx0
            for px in range(tx0, tx1 + 1):
                out_depth[py, px] = zbuf[base + px]
        return
    replay = True
    capacity = record_index.shape[0]
    n = 0
    for q in range(offsets[t], offsets[t + 1]):
        i = items[q]
        g = _splat_row(S, i)
        for py in range(max(box[i, 2], ty0), min(box[i, 3], ty1) + 1):
            yi = (0.5 * height - py - 0.5) * pixel
            x0 = max(box[i, 0], tx0)
            x1 = min(box[i, 1], tx1)
            if spans and x1 - x0 >= SPAN_MIN_WIDTH:
                x0, x1 = _row_span(S, i, yi, perspective, pixel, width, x0, x1)
            # the row's hits in a loop the compiler vectorises, then the updates
            for j in range(x1 - x0 + 1):
                xi = (x0 + j + 0.5 - 0.5 * width) * pixel
                if perspective:
                    z, a, b, hit = _hit_test(g, 0.0, 0.0, xi, yi)
                else:
                    z, a, b, hit = _hit_test(g, xi, yi, 0.0, 0.0)
                line_t[j] = z
                line_a[j] = a
                line_b[j] = b
                line_hit[j] = hit
            base = (py - ty0) * tile + x0 - tx0
            for j in range(x1 - x0 + 1):
                if not line_hit[j]:
                    continue
                z = line_t[j]
                a = line_a[j]
                b = line_b[j]
                p = base + j
                if z < zbuf[p]:
                    zbuf[p] = z
                    front[p] = sheet[i]
                if replay:
                    if n < capacity:
                        record_index[n, 0] = i
                        record_index[n, 1] = p
                        record_hit[n, 0] = z
                        record_hit[n, 1] = a
                        record_hit[n, 2] = b
                        n += 1
                    else:
                        replay = False
    for py in range(ty0, ty1 + 1):
        base = (py - ty0) * tile - tx0
        for px in range(tx0, tx1 + 1):
            out_depth[py, px] = zbuf[base + px]
    local[:] = 0.0
    if replay:
        for k in range(n):
            i = record_index[k, 0]
            p = record_index[k, 1]
            if record_hit[k, 0] > zbuf[p] + S[i, S_EPS] or sheet[i] != front[p]:
                continue
            _accumulate(local, 11 * p, record_hit[k, 1], record_hit[k, 2], i, normal, albedo,
                        fracture, rest, rest_u, rest_v)
    else:
        for q in range(offsets[t], offsets[t + 1]):
            i = items[q]
            g = _splat_row(S, i)
            eps = S[i, S_EPS]
            for py in range(max(box[i, 2], ty0), min(box[i, 3], ty1) + 1):
                yi = (0.5 * height - py - 0.5) * pixel
                x0 = max(box[i, 0], tx0)
                x1 = min(box[i, 1], tx1)
                if spans and x1 - x0 >= SPAN_MIN_WIDTH:
                    x0, x1 = _row_span(S, i, yi, perspective, pixel, width, x0, x1)
                base = (py - ty0) * tile - tx0
                for px in range(x0, x1 + 1):
                    xi = (px + 0.5 - 0.5 * width) * pixel
                    if perspective:
                        z, a, b = _hit(g, 0.0, 0.0, xi, yi)
                    else:
                        z, a, b = _hit(g, xi, yi, 0.0, 0.0)
                    p = base + px
                    if not z > 0.0 or z > zbuf[p] + eps or sheet[i] != front[p]:
                        continue
                    _accumulate(local, 11 * p, a, b, i, normal, albedo, fracture, rest,
                                rest_u, rest_v)
    span = 11 * (tx1 - tx0 + 1)
    for py in range(ty0, ty1 + 1):  # slices indexed from 0: a vectorised copy
        source = local[11 * tile * (py - ty0):11 * tile * (py - ty0) + span]
        target = out_rows[py, 11 * tx0:11 * tx0 + span]
        for j in range(span):
            target[j] = source[j]


@njit(inline="always")
def _accumulate(local, at, a, b, i, normal, albedo, fracture, rest, rest_u, rest_v):
    """local[at : at + 11] += w × [1, n (3), albedo (3), fracture, R + a R_u + b R_v (3)] of
    splat i at disc point (a, b), w = exp(−2 (a² + b²))."""
    w = math.exp(-2.0 * (a * a + b * b))
    local[at] += w
    for k in range(3):
        local[at + 1 + k] += w * normal[i, k]
        local[at + 4 + k] += w * albedo[i, k]
        local[at + 8 + k] += w * (rest[i, k] + a * rest_u[i, k] + b * rest_v[i, k])
    local[at + 7] += w * fracture[i]


@njit
def clear_tiles(tiles, tile, tiles_x, width, height, accum):
    """Zero the pixels of ``accum`` (H, W, c) in the tiles t with tiles[t] (ones a pass wrote
    and the next one will not); serial like :func:`fill_depth`."""
    for t in range(tiles.shape[0]):
        if not tiles[t]:
            continue
        tx0 = (t % tiles_x) * tile
        ty0 = (t // tiles_x) * tile
        for py in range(ty0, min(ty0 + tile, height)):
            for px in range(tx0, min(tx0 + tile, width)):
                for r in range(accum.shape[2]):
                    accum[py, px, r] = 0.0


# ---------------------------------------------------------------------------------------------
# noise


@njit
def fbm(perm, x, y, z, octaves):
    """Fractal sum of ``octaves`` noise octaves (lacunarity 2, gain ½), about [−1, 1]."""
    total = 0.0
    amplitude = 0.5
    frequency = 1.0
    for _ in range(octaves):
        total += amplitude * perlin(perm, x * frequency, y * frequency, z * frequency)
        amplitude *= 0.5
        frequency *= 2.0
    return total


@njit_parallel
def fbm_gradient(perm, points, octaves, step, out):
    """Central-difference gradient of :func:`fbm` at points (m, 3), into out (m, 3)."""
    for p in prange(points.shape[0]):
        for r in range(3):
            hi = np.empty(3)
            lo = np.empty(3)
            for s in range(3):
                hi[s] = points[p, s]
                lo[s] = points[p, s]
            hi[r] += step
            lo[r] -= step
            out[p, r] = (fbm(perm, hi[0], hi[1], hi[2], octaves)
                         - fbm(perm, lo[0], lo[1], lo[2], octaves)) / (2.0 * step)


# ---------------------------------------------------------------------------------------------
# shading


@njit
def _shadow(maps, m, basis, origin, pixel, x, y, z, bias):
    """Fraction of 3×3 shadow-map taps (map m, orthographic) that see the point lit."""
    size_y = maps.shape[1]
    size_x = maps.shape[2]
    qx = basis[m, 0, 0] * (x - origin[m, 0]) + basis[m, 0, 1] * (y - origin[m, 1]) \
        + basis[m, 0, 2] * (z - origin[m, 2])
    qy = basis[m, 1, 0] * (x - origin[m, 0]) + basis[m, 1, 1] * (y - origin[m, 1]) \
        + basis[m, 1, 2] * (z - origin[m, 2])
    qz = basis[m, 2, 0] * (x - origin[m, 0]) + basis[m, 2, 1] * (y - origin[m, 1]) \
        + basis[m, 2, 2] * (z - origin[m, 2])
    cx = qx / pixel[m] + 0.5 * size_x - 0.5
    cy = 0.5 * size_y - 0.5 - qy / pixel[m]
    ix = int(math.floor(cx + 0.5))
    iy = int(math.floor(cy + 0.5))
    lit = 0.0
    for dy in range(-1, 2):
        for dx in range(-1, 2):
            sx = ix + dx
            sy = iy + dy
            if sx < 0 or sy < 0 or sx >= size_x or sy >= size_y:
                lit += 1.0
            elif qz - bias <= maps[m, sy, sx]:
                lit += 1.0
    return lit / 9.0


@njit_parallel
def shade(depth, accum, basis, eye, pixel, width, height, background, ground,
          ground_color, ground_fade, light_dir, light_color, light_map, maps, map_basis,
          map_origin, map_pixel, map_bias, ambient, surface, out):
    """Deferred shading: Blinn–Phong with hemispherical ambient light, shadow maps, a ground
    plane fading into the background, lighter and rougher fracture faces.

    depth, accum : the splatting buffers (:func:`splat_tiles`), fracture normals already bumped
    basis, eye, pixel : the perspective camera; background : (3,) linear RGB
    ground : (7,) point (3), unit normal (3), enabled flag; ground_color : (3,)
    ground_fade : (6,) centre (3), radius where fading starts, where it ends, checker size [m]
    light_dir : (L, 3) unit, towards the lights; light_color : (L, 3); light_map : (L,) int64
    index into maps or −1; maps : (M, h, w) float64 light depths; map_basis (M, 3, 3),
    map_origin (M, 3), map_pixel (M,), map_bias (M,) [m]
    ambient : (6,) sky colour (3), ground-bounce colour (3)
    surface : (6,) specular, shininess of the boundary, then of fracture faces, fracture
    lightening, checker contrast of the ground
    out : (H, W, 3) float64 linear RGB
    """
    for py in prange(height):
        for px in range(width):
            cx = (px + 0.5 - 0.5 * width) * pixel
            cy = (0.5 * height - py - 0.5) * pixel
            dx = basis[0, 0] * cx + basis[1, 0] * cy + basis[2, 0]
            dy = basis[0, 1] * cx + basis[1, 1] * cy + basis[2, 1]
            dz = basis[0, 2] * cx + basis[1, 2] * cy + basis[2, 2]
            dlen = math.sqrt(dx * dx + dy * dy + dz * dz)
            vx = -dx / dlen
            vy = -dy / dlen
            vz = -dz / dlen
            t_splat = depth[py, px]
            weight = 0.0
            if t_splat < np.inf:  # accum is read where a splat was hit only (see splat_tiles)
                weight = accum[py, px, 0]
                if not weight > 0.0:
                    t_splat = np.inf
            t_ground = np.inf
            if ground[6] > 0.0:
                denom = ground[3] * dx + ground[4] * dy + ground[5] * dz
                above = (ground[3] * (eye[0] - ground[0]) + ground[4] * (eye[1] - ground[1])
                         + ground[5] * (eye[2] - ground[2]))
                if denom < 0.0 and above > 0.0:
                    t_ground = above / -denom
            if t_splat == np.inf and t_ground == np.inf:
                out[py, px, 0] = background[0]
                out[py, px, 1] = background[1]
                out[py, px, 2] = background[2]
                continue
            if t_splat <= t_ground:
                t = t_splat
                nx = accum[py, px, 1]
                ny = accum[py, px, 2]
                nz = accum[py, px, 3]
                nlen = math.sqrt(nx * nx + ny * ny + nz * nz)
                if nlen > 0.0:
                    nx /= nlen
                    ny /= nlen
                    nz /= nlen
                frac = accum[py, px, 7] / weight
                a0 = accum[py, px, 4] / weight
                a1 = accum[py, px, 5] / weight
                a2 = accum[py, px, 6] / weight
                b0 = a0 + frac * surface[4] * (1.0 - a0)
                b1 = a1 + frac * surface[4] * (1.0 - a1)
                b2 = a2 + frac * surface[4] * (1.0 - a2)
                specular = (1.0 - frac) * surface[0] + frac * surface[2]
                shininess = (1.0 - frac) * surface[1] + frac * surface[3]
                fade = 0.0
            else:
                t = t_ground
                nx = ground[3]
                ny = ground[4]
                nz = ground[5]
                gx = eye[0] + t * dx
                gz = eye[2] + t * dz
                cell = math.floor(gx / ground_fade[5]) + math.floor(gz / ground_fade[5])
                check = 1.0 + surface[5] * (1.0 if cell % 2 == 0 else -1.0)
                b0 = ground_color[0] * check
                b1 = ground_color[1] * check
                b2 = ground_color[2] * check
                specular = 0.0
                shininess = 1.0
                rx = eye[0] + t * dx - ground_fade[0]
                ry = eye[1] + t * dy - ground_fade[1]
                rz = eye[2] + t * dz - ground_fade[2]
                dist = math.sqrt(rx * rx + ry * ry + rz * rz)
                s = min(1.0, max(0.0, (dist - ground_fade[3])
                                 / max(ground_fade[4] - ground_fade[3], 1e-12)))
                fade = s * s * (3.0 - 2.0 * s)
                if fade == 1.0:  # faded out: (1 − fade) × colour + fade × background
                    out[py, px, 0] = background[0]
                    out[py, px, 1] = background[1]
                    out[py, px, 2] = background[2]
                    continue
            x = eye[0] + t * dx
            y = eye[1] + t * dy
            z = eye[2] + t * dz
            if nx * vx + ny * vy + nz * vz < 0.0:  # seen from behind (grazing blends)
                nx = -nx
                ny = -ny
                nz = -nz
            up = 0.5 + 0.5 * ny
            c0 = b0 * (ambient[0] * up + ambient[3] * (1.0 - up))
            c1 = b1 * (ambient[1] * up + ambient[4] * (1.0 - up))
            c2 = b2 * (ambient[2] * up + ambient[5] * (1.0 - up))
            for l in range(light_dir.shape[0]):
                lx = light_dir[l, 0]
                ly = light_dir[l, 1]
                lz = light_dir[l, 2]
                ndotl = nx * lx + ny * ly + nz * lz
                if ndotl <= 0.0:
                    continue
                lit = 1.0
                m = light_map[l]
                if m >= 0:
                    off = 2.0 * map_pixel[m]
                    lit = _shadow(maps, m, map_basis, map_origin, map_pixel, x + off * nx,
                                  y + off * ny, z + off * nz, map_bias[m])
                if lit == 0.0:
                    continue
                hx = lx + vx
                hy = ly + vy
                hz = lz + vz
                hlen = math.sqrt(hx * hx + hy * hy + hz * hz)
                spec = 0.0
                if hlen > 0.0 and specular > 0.0:
                    ndoth = max(0.0, (nx * hx + ny * hy + nz * hz) / hlen)
                    spec = specular * ndoth ** shininess
                c0 += lit * light_color[l, 0] * (b0 * ndotl + spec)
                c1 += lit * light_color[l, 1] * (b1 * ndotl + spec)
                c2 += lit * light_color[l, 2] * (b2 * ndotl + spec)
            out[py, px, 0] = (1.0 - fade) * c0 + fade * background[0]
            out[py, px, 1] = (1.0 - fade) * c1 + fade * background[1]
            out[py, px, 2] = (1.0 - fade) * c2 + fade * background[2]


@njit_parallel
def downsample(image, factor, out):
    """Box filter: out (H, W, 3) = means of factor × factor blocks of image."""
    height = out.shape[0]
    width = out.shape[1]
    scale = 1.0 / (factor * factor)
    for py in prange(height):
        for px in range(width):
            for r in range(3):
                total = 0.0
                for sy in range(factor):
                    for sx in range(factor):
                        total += image[py * factor + sy, px * factor + sx, r]
                out[py, px, r] = total * scale
