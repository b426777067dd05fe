"""The splat renderer against exact geometry: sphere silhouettes, crisp cube edges, crease
clipping, splat axes that follow the deformation, determinism, fracture-face shading."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from phyxel.geometry import BoxShape, SphereShape
from phyxel.render import (
    Ground,
    Light,
    Look,
    SplatFrame,
    View,
    _kernels,
    render_splats,
    splat_buffers,
)
from phyxel.render.creases import crease_clip_lines
from phyxel.render.splat_frame import tangent_axes
from phyxel.sampling.surface import sample_surface

FLAT = Look(supersampling=1)


def _sampled(shape, count, seed=0, rotation=None, offset=(0.0, 0.0, 0.0), creases=True):
    surface = sample_surface(shape, count, np.random.default_rng(seed))
    R = np.eye(3) if rotation is None else rotation
    sheets = {s.index: s.creases for s in surface.sheets} if creases else {}
    frame = SplatFrame.undeformed(surface.position @ R.T + np.asarray(offset),
                                  surface.normal @ R.T, surface.radius, surface.sheet,
                                  creases=sheets)
    return frame, surface


def _albedo(frame, rgb=(0.8, 0.4, 0.3)):
    return np.tile(np.asarray(rgb, float), (frame.count, 1))


def _pixel_rays(view):
    """World ray directions (H, W, 3) of the view's pixel centres (z component 1 in camera
    space), as the kernels define them."""
    px, py = np.meshgrid(np.arange(view.width), np.arange(view.height))
    x = (px + 0.5 - 0.5 * view.width) * view.pixel
    y = (0.5 * view.height - py - 0.5) * view.pixel
    d = np.stack([x, y, np.ones_like(x)], axis=-1)
    return d @ view.basis


def _sphere_projected_area(center, radius, view) -> float:
    """Exact area [pixels²] of a sphere's perspective silhouette: an ellipse on the image
    plane z = 1 with area π r² sqrt((l² − r²)/(z² − r²)) / (z² − r²) (l the distance to the
    centre, z its depth; the conic of the tangent cone), in units of pixel²."""
    o = (np.asarray(center) - view.origin) @ view.basis.T
    r2, z2, l2 = radius**2, o[2] ** 2, float(o @ o)
    area = math.pi * r2 * math.sqrt((l2 - r2) / (z2 - r2)) / (z2 - r2)
    return area / view.pixel**2


def test_sphere_silhouette_matches_the_exact_projection():
    radius, center = 0.3, np.array([0.25, 0.1, -0.1])
    frame, _ = _sampled(SphereShape(radius), 5000, offset=center)
    view = View.look_at([0.4, 0.6, 1.6], [0.0, 0.0, 0.0], 40.0, 320, 240)
    _, accum = splat_buffers(frame, _albedo(frame), view)
    covered = accum[:, :, 0] > 0
    exact = _sphere_projected_area(center, radius, view)
    assert abs(covered.sum() - exact) / exact < 0.02
    # every pixel whose ray passes through the sphere (with a pixel to spare) is covered
    d = _pixel_rays(view)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    oc = center - view.origin
    miss = np.linalg.norm(np.cross(d, oc), axis=-1)    # ray–centre distance
    spare = 1.5 * view.pixel * float(np.linalg.norm(oc))
    inside = miss < radius - spare
    assert inside.sum() > 0.9 * exact
    assert not np.any(inside & ~covered), "uncovered pixels inside the silhouette"


def test_the_projected_area_formula_agrees_with_counting_pixels():
    """The analytic area used above, against counting pixel rays that hit the sphere."""
    radius, center = 0.3, np.array([0.25, 0.1, -0.1])
    view = View.look_at([0.4, 0.6, 1.6], [0.0, 0.0, 0.0], 40.0, 640, 480)
    d = _pixel_rays(view)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    miss = np.linalg.norm(np.cross(d, center - view.origin), axis=-1)
    count = int((miss < radius).sum())
    exact = _sphere_projected_area(center, radius, view)
    assert abs(count - exact) / exact < 0.005


def _box_face_ids(view, half, R):
    """Exact face index (sheet order +x −x +y −y +z −z) seen at each pixel, −1 for none, for
    the box [−half, half] rotated by R (slab method)."""
    d = _pixel_rays(view) @ R            # into the box frame
    o = (view.origin @ R) * np.ones_like(d)
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (-half - o) / d
        t2 = (half - o) / d
    near = np.minimum(t1, t2)
    far = np.maximum(t1, t2)
    t_in = near.max(axis=-1)
    t_out = far.min(axis=-1)
    axis = near.argmax(axis=-1)
    sign = np.take_along_axis(np.sign(-d), axis[..., None], axis=-1)[..., 0]
    face = 2 * axis + (sign < 0)
    return np.where((t_in < t_out) & (t_out > 0), face, -1)


def _near_boundary(labels, pixels):
    """Pixels within ``pixels`` (Chebyshev) of a pixel with another label."""
    near = np.zeros(labels.shape, bool)
    height, width = labels.shape
    for dy in range(-pixels, pixels + 1):
        for dx in range(-pixels, pixels + 1):
            shifted = np.full(labels.shape, -2)
            ys = slice(max(dy, 0), height + min(dy, 0))
            yd = slice(max(-dy, 0), height + min(-dy, 0))
            xs = slice(max(dx, 0), width + min(dx, 0))
            xd = slice(max(-dx, 0), width + min(-dx, 0))
            shifted[yd, xd] = labels[ys, xs]
            near |= shifted != labels
    return near


def _rendered_face_ids(frame, view, R):
    _, accum = splat_buffers(frame, _albedo(frame), view)
    weight = accum[:, :, 0]
    normal = accum[:, :, 1:4] / np.maximum(weight, 1e-300)[..., None]
    faces = np.concatenate([R.T, -R.T])[[0, 3, 1, 4, 2, 5]]   # +x −x +y −y +z −z (world)
    ids = np.argmax(normal @ faces.T, axis=-1)
    return np.where(weight > 0, ids, -1)


@pytest.fixture(scope="module")
def cube():
    R = Rotation.from_euler("xyz", [10.0, 15.0, 5.0], degrees=True).as_matrix()
    half = np.array([0.2, 0.2, 0.2])
    view = View.look_at([0.6, 0.7, 0.8], [0.0, 0.0, 0.0], 40.0, 240, 200)
    return R, half, view


def test_cube_edges_are_crisp(cube):
    """Where the rendered face (by blended normal) differs from the exactly ray-cast face, the
    pixel is within 2 pixels of a true edge or silhouette."""
    R, half, view = cube
    frame, _ = _sampled(BoxShape(2 * half), 4000, rotation=R)
    truth = _box_face_ids(view, half, R)
    rendered = _rendered_face_ids(frame, view, R)
    assert (truth >= 0).sum() > 5000 and len(np.unique(truth)) == 4   # three faces + none
    wrong = rendered != truth
    assert not np.any(wrong & ~_near_boundary(truth, 2))


def test_unclipped_cube_edges_are_not_crisp(cube):
    """The same check fails without crease clipping: splats overhang the edges."""
    R, half, view = cube
    frame, _ = _sampled(BoxShape(2 * half), 4000, rotation=R, creases=False)
    truth = _box_face_ids(view, half, R)
    wrong = _rendered_face_ids(frame, view, R) != truth
    assert np.sum(wrong & ~_near_boundary(truth, 2)) > 100


def test_clipped_splats_stay_on_the_box_and_cover_it():
    half = np.array([0.15, 0.1, 0.2])
    frame, _ = _sampled(BoxShape(2 * half), 3000, seed=3)
    rng = np.random.default_rng(7)
    # points of the clipped discs lie on the box (within a hair of its faces)
    a = rng.uniform(-1.0, 1.0, (frame.count, 64))
    b = rng.uniform(-1.0, 1.0, (frame.count, 64))
    keep = a**2 + b**2 <= 1.0
    for line in range(2):
        keep &= (frame.clip[:, line, 0:1] * a + frame.clip[:, line, 1:2] * b
                 <= frame.clip[:, line, 2:3])
    points = (frame.position[:, None] + a[..., None] * frame.axis_u[:, None]
              + b[..., None] * frame.axis_v[:, None])[keep]
    assert np.abs(points).max(axis=0) == pytest.approx(half, abs=1e-9)
    # ... and random points of each face are covered by a clipped disc of that face
    probes, _, sheet = BoxShape(2 * half).surface_samples(0.01, rng)
    covered = np.zeros(len(probes), bool)
    for face in range(6):
        mine = np.flatnonzero(frame.sheet == face)
        at = np.flatnonzero(sheet == face)
        rel = probes[at][:, None] - frame.position[mine][None]
        e_u = frame.axis_u[mine] / np.sum(frame.axis_u[mine] ** 2, axis=1, keepdims=True)
        e_v = frame.axis_v[mine] / np.sum(frame.axis_v[mine] ** 2, axis=1, keepdims=True)
        pa = np.einsum("pka,ka->pk", rel, e_u)
        pb = np.einsum("pka,ka->pk", rel, e_v)
        inside = pa**2 + pb**2 <= 1.0
        for line in range(2):
            c = frame.clip[mine, line]
            inside &= c[:, 0] * pa + c[:, 1] * pb <= c[:, 2] + 1e-9
        covered[at] = inside.any(axis=1)
    assert covered.all(), f"{(~covered).sum()} of {len(probes)} surface points uncovered"


def test_crease_lines_need_creases():
    surface = sample_surface(BoxShape([0.2, 0.2, 0.2]), 800, np.random.default_rng(0))
    scale, lines = crease_clip_lines(surface.position, surface.normal, surface.radius,
                                     surface.sheet, {})
    assert np.all(scale == 1.0) and np.all(lines == [0.0, 0.0, 1.0])
    sheets = {s.index: s.creases for s in surface.sheets}
    scale, lines = crease_clip_lines(surface.position, surface.normal, surface.radius,
                                     surface.sheet, sheets)
    clipped = np.any(lines[:, :, :2] != 0.0, axis=(1, 2))
    assert 0.05 < clipped.mean() < 0.6
    # only surfels near an edge are clipped or grown
    inner = np.sort(0.1 - np.abs(surface.position), axis=1)[:, 1]   # distance to the edges
    far = inner > 4.0 * surface.radius
    assert far.sum() > 100 and np.all(scale[far] == 1.0) and not clipped[far].any()
    assert np.all(scale >= 1.0) and np.mean(scale[clipped] > 1.0) > 0.3
    assert np.allclose(np.hypot(lines[clipped, 0, 0], lines[clipped, 0, 1]), 1.0)


def test_tangent_axes_are_orthonormal():
    n = np.random.default_rng(0).standard_normal((500, 3))
    n[:3] = [[0, 0, 1], [0, 0, -1], [1, 0, 0]]
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    e1, e2 = tangent_axes(n)
    for a, b in [(e1, e2), (e1, n), (e2, n)]:
        assert np.allclose(np.sum(a * b, axis=1), 0.0, atol=1e-12)
    assert np.allclose(np.linalg.norm(e1, axis=1), 1.0)
    assert np.allclose(np.cross(e1, e2), n)


def test_rendering_is_deterministic_and_thread_independent():
    from phyxel._jit import set_threads

    frame, _ = _sampled(BoxShape([0.3, 0.2, 0.25]), 2000, offset=(0.0, 0.2, 0.0))
    frame.kind[::3] = 1
    view = View.look_at([0.5, 0.6, 0.9], [0.0, 0.1, 0.0], 40.0, 96, 72)
    lights = [Light(np.array([-0.36, 0.8, 0.48]), np.array([1.0, 1.0, 1.0]), True)]
    ground = Ground(np.zeros(3), np.array([0.0, 1.0, 0.0]))
    look = Look(supersampling=2, shadow_map_size=256)
    first = render_splats(frame, _albedo(frame), view, lights, ground, look)
    second = render_splats(frame, _albedo(frame), view, lights, ground, look)
    try:
        set_threads(1)
        single = render_splats(frame, _albedo(frame), view, lights, ground, look)
    finally:
        set_threads(None)
    assert np.array_equal(first, second) and np.array_equal(first, single)


def test_shadow_falls_on_the_ground_under_a_ball_without_acne():
    frame, _ = _sampled(SphereShape(0.1), 1500, offset=(0.0, 0.25, 0.0))
    view = View.look_at([0.0, 0.9, 0.9], [0.0, 0.0, 0.0], 50.0, 120, 120)
    ground = Ground(np.zeros(3), np.array([0.0, 1.0, 0.0]))
    up = np.array([0.0, 1.0, 0.0])
    images = [render_splats(frame, _albedo(frame), view, [Light(up, np.ones(3), shadows)],
                            ground, FLAT) for shadows in (True, False)]
    (under, aside), _ = view.project(np.array([[0.0, 0.0, 0.0], [0.3, 0.0, 0.0]]))
    dark = images[0][int(round(under[1])), int(round(under[0]))].mean()
    lit = images[0][int(round(aside[1])), int(round(aside[0]))].mean()
    assert dark < 0.5 * lit
    # no acne: where the ball faces the light, the shadow map changes nothing
    _, accum = splat_buffers(frame, _albedo(frame), view)
    normal = accum[:, :, 1:4] / np.maximum(accum[:, :, :1], 1e-300)
    facing = (accum[:, :, 0] > 0) & (normal @ up > 0.2)
    assert facing.sum() > 300
    assert np.array_equal(images[0][facing], images[1][facing])


def _plane(kind, count=2500, size=0.4, seed=0):
    rng = np.random.default_rng(seed)
    xz = rng.uniform(-size / 2, size / 2, (count, 2))
    position = np.stack([xz[:, 0], np.zeros(count), xz[:, 1]], axis=1)
    normal = np.tile([0.0, 1.0, 0.0], (count, 1))
    radius = 2.2 * size / math.sqrt(math.pi * count)
    return SplatFrame.undeformed(position, normal, radius, kind=np.full(count, kind))


def test_fracture_faces_are_lighter_and_rough():
    """A plane of fracture surfels (kind 1) beside the same plane as boundary (kind 0): the
    fracture face is lighter, its normals are bumped (rougher shading) unless the bump
    amplitude is 0."""
    view = View.look_at([0.0, 0.5, 0.25], [0.0, 0.0, 0.0], 40.0, 120, 120)
    lights = [Light(np.array([0.6, 0.8, 0.0]), np.array([1.0, 1.0, 1.0]), False)]
    look = Look(supersampling=1, bump_amplitude=0.6, bump_scale=0.01)
    crop = (slice(30, 90), slice(30, 90))
    images = {}
    for kind in (0, 1):
        frame = _plane(kind)
        images[kind] = render_splats(frame, _albedo(frame, (0.5, 0.3, 0.2)), view, lights,
                                     None, look)[crop].mean(axis=-1)
    def roughness(image):
        return float(np.abs(np.diff(image, axis=1)).mean())

    assert images[1].mean() > images[0].mean() * 1.1
    assert roughness(images[1]) > 10.0 * roughness(images[0])
    frame = _plane(1)
    smooth = render_splats(frame, _albedo(frame, (0.5, 0.3, 0.2)), view, lights, None,
                           Look(supersampling=1, bump_amplitude=0.0))[crop].mean(axis=-1)
    assert roughness(smooth) < 0.1 * roughness(images[1])


def test_perlin_noise_is_zero_on_the_lattice_and_bounded():
    perm = np.concatenate([np.arange(256), np.arange(256)]).astype(np.int64)
    rng = np.random.default_rng(0)
    for p in rng.integers(-5, 5, (20, 3)):
        assert _kernels.perlin(perm, *map(float, p)) == 0.0
    values = [_kernels.perlin(perm, *p) for p in rng.uniform(-10, 10, (2000, 3))]
    assert max(map(abs, values)) <= 1.05 and np.std(values) > 0.1


def _reference_depth(frame, view):
    """Brute-force numpy: nearest hit depth of each pixel ray with each clipped ellipse."""
    d = _pixel_rays(view).reshape(-1, 3)
    depth = np.full(len(d), np.inf)
    for i in range(frame.count):
        c, n = frame.position[i], frame.normal[i]
        if n @ (c - view.origin) >= 0:      # faces away
            continue
        with np.errstate(divide="ignore", invalid="ignore"):
            t = ((c - view.origin) @ n) / (d @ n)
        p = view.origin + t[:, None] * d - c
        U, V = frame.axis_u[i], frame.axis_v[i]
        ab = p @ np.linalg.pinv(np.stack([U, V], axis=1)).T
        inside = (t > 0) & (np.sum(ab**2, axis=1) <= 1.0)
        for line in frame.clip[i]:
            inside &= ab @ line[:2] <= line[2]
        depth = np.where(inside & (t < depth), t, depth)
    return depth.reshape(view.height, view.width)


def test_splat_depth_matches_a_numpy_reference():
    rng = np.random.default_rng(4)
    k = 40
    position = rng.uniform(-0.3, 0.3, (k, 3))
    normal = rng.standard_normal((k, 3))
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    frame = SplatFrame.undeformed(position, normal, rng.uniform(0.03, 0.12, k))
    stretch = np.diag([1.6, 0.7, 1.0]) + 0.2 * rng.standard_normal((3, 3))
    frame.axis_u[:] = frame.axis_u @ stretch.T      # sheared ellipses, normals kept ⟂
    frame.axis_v[:] = frame.axis_v @ stretch.T
    frame.normal[:] = np.cross(frame.axis_u, frame.axis_v)
    frame.normal[:] /= np.linalg.norm(frame.normal, axis=1, keepdims=True)
    frame.clip[::3, 0] = [0.6, 0.8, 0.3]
    view = View.look_at([0.2, 0.3, 1.2], [0.0, 0.0, 0.0], 50.0, 64, 48)
    depth, _ = splat_buffers(frame, _albedo(frame), view)
    assert np.allclose(depth, _reference_depth(frame, view), rtol=1e-9, atol=0.0)


def _sheared_cloud(seed=4, k=40):
    rng = np.random.default_rng(seed)
    position = rng.uniform(-0.3, 0.3, (k, 3))
    normal = rng.standard_normal((k, 3))
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    frame = SplatFrame.undeformed(position, normal, rng.uniform(0.03, 0.12, k))
    stretch = np.diag([1.6, 0.7, 1.0]) + 0.2 * rng.standard_normal((3, 3))
    frame.axis_u[:] = frame.axis_u @ stretch.T
    frame.axis_v[:] = frame.axis_v @ stretch.T
    frame.normal[:] = np.cross(frame.axis_u, frame.axis_v)
    frame.normal[:] /= np.linalg.norm(frame.normal, axis=1, keepdims=True)
    frame.clip[::3, 0] = [0.6, 0.8, 0.3]
    return frame


@pytest.mark.parametrize("seed", [4, 5, 6])
def test_row_spans_skip_only_pixels_that_miss(seed, monkeypatch):
    """Testing each splat only in its row spans (a quadratic per row) gives the buffers of
    testing every pixel of its box, in perspective and orthographic views, for large sheared
    splats (boxes well above the span width threshold) seen at all angles."""
    import functools

    frame = _sheared_cloud(seed)
    views = [View.look_at([0.2, 0.3, 1.2], [0.0, 0.0, 0.0], 50.0, 160, 120),
             View.orthographic([0.3, -0.5, -1.0], np.zeros(3), 0.6, 160)]
    for view in views:
        with_spans = splat_buffers(frame, _albedo(frame), view)
        box = _kernels.splat_tiles
        monkeypatch.setattr(_kernels, "splat_tiles", functools.partial(box, spans=False))
        everywhere = splat_buffers(frame, _albedo(frame), view)
        monkeypatch.setattr(_kernels, "splat_tiles", box)
        assert np.isfinite(everywhere[0]).sum() > 1000
        assert np.array_equal(with_spans[0], everywhere[0])
        assert np.array_equal(with_spans[1], everywhere[1])


def test_kept_buffers_give_the_images_of_new_ones():
    """Rendering frame after frame into kept buffers (cleared where the last frame wrote)
    gives the images of new buffers."""
    from phyxel.render.splat import RenderBuffers, SplatBuffers

    ball, _ = _sampled(SphereShape(0.12), 1500, offset=(0.05, 0.15, 0.0))
    box, _ = _sampled(BoxShape([0.3, 0.2, 0.25]), 2000, offset=(-0.05, 0.1, 0.0))
    box.kind[::3] = 1
    view = View.look_at([0.5, 0.6, 0.9], [0.0, 0.1, 0.0], 40.0, 96, 72)
    lights = [Light(np.array([-0.36, 0.8, 0.48]), np.array([1.0, 1.0, 1.0]), True)]
    ground = Ground(np.zeros(3), np.array([0.0, 1.0, 0.0]))
    look = Look(supersampling=2, shadow_map_size=256)
    kept, splats = RenderBuffers(), SplatBuffers()
    for frame in (ball, box, ball):
        again = render_splats(frame, _albedo(frame), view, lights, ground, look, kept)
        fresh = render_splats(frame, _albedo(frame), view, lights, ground, look, RenderBuffers())
        assert np.array_equal(again, fresh)
        depth, accum = splat_buffers(frame, _albedo(frame), view, buffers=splats)
        new_depth, new_accum = splat_buffers(frame, _albedo(frame), view)
        assert np.array_equal(depth, new_depth) and np.array_equal(accum, new_accum)


@pytest.mark.parametrize("tilt", [0.0, 0.5, 1.1])
def test_splat_boxes_are_the_extent_of_the_projected_ellipse(tilt):
    """A disc of radius r on the optical axis at depth z, tilted by θ about the vertical,
    projects to x from −r cos θ / (z − r sin θ) to r cos θ / (z + r sin θ) and |y| ≤
    r / sqrt(z² − r² sin² θ) on the image plane (the tangent lines of its image conic): its
    box is exactly the pixels whose centres lie in that range, not the larger projection of
    its 3D bounding box."""
    view = View.look_at([0.1, 0.2, 0.3], [0.5, 0.1, 1.4], 45.0, 400, 300)
    r, z = 0.083, 0.9
    u = r * np.array([math.cos(tilt), 0.0, math.sin(tilt)])     # camera space
    v = r * np.array([0.0, 1.0, 0.0])
    n = np.array([math.sin(tilt), 0.0, -math.cos(tilt)])        # facing the eye
    to_world = view.basis.T
    frame = SplatFrame.undeformed((view.origin + to_world @ [0.0, 0.0, z])[None],
                                  (to_world @ n)[None], r)
    frame.axis_u[0], frame.axis_v[0] = to_world @ u, to_world @ v
    table = np.empty((1, _kernels.S_COLS))
    box = np.empty((1, 4), np.int64)
    _kernels.setup_splats(frame.position, frame.normal, frame.axis_u, frame.axis_v,
                          frame.clip, view.basis, view.origin, view.pixel, 1, view.width,
                          view.height, 1e-9, 1.0, 1, table, box)
    s = r * math.sin(tilt)
    x_lo, x_hi = -r * math.cos(tilt) / (z - s), r * math.cos(tilt) / (z + s)
    y_hi = r / math.sqrt(z * z - s * s)
    column = lambda x: x / view.pixel + 0.5 * view.width - 0.5    # noqa: E731
    row = lambda y: 0.5 * view.height - 0.5 - y / view.pixel      # noqa: E731
    expected = [math.ceil(column(x_lo)), math.floor(column(x_hi)),
                math.ceil(row(y_hi)), math.floor(row(-y_hi))]
    assert box[0].tolist() == expected


def test_hits_beyond_the_record_are_intersected_again(monkeypatch):
    """Pass 2 replays the hits pass 1 recorded; a tile with more hits than a worker records
    intersects its rays again, with the same sums, bit for bit."""
    from phyxel.render import splat

    frame, _ = _sampled(BoxShape([0.3, 0.2, 0.25]), 3000, offset=(0.0, 0.2, 0.0))
    frame.kind[::3] = 1
    view = View.look_at([0.5, 0.6, 0.9], [0.0, 0.1, 0.0], 40.0, 192, 144)
    replayed = splat_buffers(frame, _albedo(frame), view)
    for capacity in (0, 100):
        monkeypatch.setattr(splat, "RECORDS", capacity)
        again = splat_buffers(frame, _albedo(frame), view)
        assert np.array_equal(replayed[0], again[0]) and np.array_equal(replayed[1], again[1])
    assert np.count_nonzero(replayed[1][..., 0]) > 3000   # tiles of far more than 100 hits


@pytest.mark.parametrize("budget", [10**9, 0])
def test_crease_pairs_hold_the_nearest_surfel_of_every_creasing_sheet(monkeypatch, budget):
    """Against brute force: every pair found is between creasing sheets and within reach;
    of each creasing sheet the nearest surfel in reach is found; an outer sheet meeting a
    fracture sheet gets all its pairs (the caller drops faces across the crack). Budget 0
    takes the all-pairs search everywhere, a large one the nearest-surfel queries."""
    import phyxel.render.creases as creases

    monkeypatch.setattr(creases, "NEAREST_QUERIES", budget)
    rng = np.random.default_rng(5)
    k = 600
    position = rng.random((k, 3))
    reach = rng.uniform(0.02, 0.15, k) * np.where(rng.random(k) < 0.1, 3.0, 1.0)
    sheet = rng.integers(0, 4, k)
    pairs = [(0, 1), (1, 0), (0, 2), (2, 0), (3, 3), (1, 3)]
    fracture_sheets = frozenset({2})
    i, j, distance = creases._crease_pairs(position, reach, sheet, pairs, fracture_sheets)
    d = np.linalg.norm(position[:, None] - position[None], axis=2)
    allowed = np.zeros((4, 4), bool)
    for s, t in pairs:
        allowed[s, t] = True
    within = (d < reach[:, None]) & allowed[sheet[:, None], sheet[None]] \
        & ~np.eye(k, dtype=bool)
    assert within[i, j].all()
    np.testing.assert_allclose(distance, d[i, j], rtol=1e-15)
    assert np.all(np.diff(i * k + j) > 0)  # sorted by (i, j), no repeats
    found = set(zip(i.tolist(), j.tolist(), strict=True))
    for p in range(k):
        for t in range(4):
            near = np.flatnonzero(within[p] & (sheet == t))
            if not len(near):
                continue
            if t in fracture_sheets and sheet[p] not in fracture_sheets:
                assert all((p, q) in found for q in near)
            else:
                assert (p, near[np.argmin(d[p, near])]) in found
    assert len(i) > 100


def test_crease_pairs_skip_a_creasing_sheet_with_no_surfels():
    """A crack's face may have no surfels yet (Fig. 1's preview has one): it finds nothing,
    and the other sheets' pairs are as without it."""
    import phyxel.render.creases as creases

    rng = np.random.default_rng(7)
    position = rng.random((300, 3))
    reach = rng.uniform(0.05, 0.15, 300)
    sheet = rng.integers(0, 2, 300)
    pairs = [(0, 1), (1, 0)]
    base = creases._crease_pairs(position, reach, sheet, pairs, frozenset())
    empty = [(0, 1), (1, 0), (0, 5), (5, 0), (5, 1), (1, 5)]
    for out, ref in zip(creases._crease_pairs(position, reach, sheet, empty, frozenset({5})),
                        base, strict=True):
        np.testing.assert_array_equal(out, ref)
    assert len(base[0]) > 0
