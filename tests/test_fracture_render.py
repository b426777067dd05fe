"""Fracture faces as the renderer sees them (Pauly et al. 2005, §3.1 and Fig. 9): a crack's
faces point out of the piece they move with, meet the outer surface at a crisp crease, and
never reach outside the solid; the outer surface ends where a face begins. Checked against
the exact geometry of a notched box at rest and of a box cut through and pulled apart."""

from __future__ import annotations

import numpy as np
import pytest

from phyxel import Simulation
from phyxel.render import View, splat_buffers
from phyxel.render.splat_frame import splat_frame
from phyxel.scene import Scene

SIZE = np.array([0.3, 0.08, 0.2])
GAP = 0.01
"""Each piece of the cut box moves this far [m] away from the cut."""


def _box(notch_center, notch_normal, notch_radius) -> Simulation:
    return Simulation(Scene.from_dict({
        "name": "notched_box",
        "simulation": {"frames": 1, "gravity": [0, 0, 0], "crack_samples": 0},
        "materials": {"stone": {"density": 1000.0, "young": 1.0e5, "poisson": 0.3,
                                "fracture_threshold": 6000.0}},
        "bodies": [{"name": "box", "material": "stone",
                    "shape": {"kind": "box", "size": SIZE.tolist()},
                    "resolution": 4, "surfels": 4000}],
        "notches": [{"body": "box", "center": list(notch_center),
                     "normal": list(notch_normal), "radius": notch_radius}],
    }))


NOTCH_CENTER = np.array([0.0, 0.5 * SIZE[1], 0.0])
NOTCH_NORMAL = np.array([1.0, 0.0, 0.3]) / np.linalg.norm([1.0, 0.0, 0.3])
NOTCH_RADIUS = 0.05


@pytest.fixture(scope="module")
def notched():
    """A box with an oblique notch cut into its top face (a half disc), at rest."""
    sim = _box(NOTCH_CENTER, NOTCH_NORMAL, NOTCH_RADIUS)
    return sim, splat_frame(sim)


@pytest.fixture(scope="module")
def cut():
    """A box cut through at x = 0, its two halves moved GAP apart."""
    sim = _box((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), 1.0)
    assert sim.fragments().max() == 1
    side = np.sign(sim.nodes.rest_position[:, 0])
    sim.nodes.displacement[:] = GAP * side[:, None] * np.array([1.0, 0.0, 0.0])
    return sim, splat_frame(sim)


def _disc_points(frame, rows, rings=10, spokes=48):
    """Rest points (len(rows), m, 3) of the crease-clipped discs of ``rows`` and whether each
    is kept by the clip lines (len(rows), m)."""
    angle = np.linspace(0.0, 2.0 * np.pi, spokes, endpoint=False)
    ring = np.linspace(0.05, 1.0, rings)
    a = (ring[:, None] * np.cos(angle)).ravel()
    b = (ring[:, None] * np.sin(angle)).ravel()
    kept = np.ones((len(rows), len(a)), bool)
    for line in range(frame.clip.shape[1]):
        c = frame.clip[rows, line]
        kept &= c[:, 0:1] * a + c[:, 1:2] * b <= c[:, 2:3]
    points = (frame.rest_position[rows, None] + a[:, None] * frame.rest_axis_u[rows, None]
              + b[:, None] * frame.rest_axis_v[rows, None])
    return points, kept


def test_fracture_faces_do_not_reach_outside_the_solid(notched):
    """Every kept point of a fracture splat lies inside the box (to 1% of its radius): the
    face is clipped by the top face's plane, on the solid's side, wherever its surfels are."""
    sim, frame = notched
    rows = np.flatnonzero(frame.kind == 1)
    assert len(rows) > 100
    points, kept = _disc_points(frame, rows)
    distance = sim.model.bodies[0].signed_distance(points.reshape(-1, 3)).reshape(kept.shape)
    outside = np.where(kept, distance, -np.inf).max(axis=1) / frame.radius[rows]
    assert np.all(outside <= 0.01), (
        f"{np.sum(outside > 0.01)} fracture splats reach up to {outside.max():.2f} radii "
        "outside the solid")


def test_no_splat_of_a_cut_box_reaches_outside_it(cut):
    """Where the cut meets the box's edges an outer surfel needs the lines of both faces and
    of the cut: it keeps the faces' (it would stick out of the box), every kept point of
    every splat stays inside the box to 1% of its radius."""
    sim, frame = cut
    rows = np.arange(frame.count)
    points, kept = _disc_points(frame, rows)
    distance = sim.model.bodies[0].signed_distance(points.reshape(-1, 3)).reshape(kept.shape)
    outside = np.where(kept, distance, -np.inf).max(axis=1) / frame.radius
    assert np.all(outside <= 0.01), (
        f"{np.sum(outside > 0.01)} splats (of kinds {np.unique(frame.kind[outside > 0.01])}) "
        f"reach up to {outside.max():.2f} radii outside the box")


def test_outer_surfels_stop_at_the_face_of_a_crack(notched):
    """No kept point of an outer splat lies across the notch from the splat's centre, where
    the notch is (its plane within the half disc): the face begins there."""
    _, frame = notched
    rows = np.flatnonzero(frame.kind == 0)
    points, kept = _disc_points(frame, rows)
    centre_side = np.sign((frame.rest_position[rows] - NOTCH_CENTER) @ NOTCH_NORMAL)
    depth = (points - NOTCH_CENTER) @ NOTCH_NORMAL * centre_side[:, None]
    in_plane = points - NOTCH_CENTER - ((points - NOTCH_CENTER) @ NOTCH_NORMAL)[..., None] \
        * NOTCH_NORMAL
    within = np.linalg.norm(in_plane, axis=-1) < NOTCH_RADIUS - 2.0 * frame.radius[rows, None]
    across = kept & within & (depth < -0.01 * frame.radius[rows, None])
    near = np.abs((frame.rest_position[rows] - NOTCH_CENTER) @ NOTCH_NORMAL) \
        < frame.radius[rows]
    assert near.sum() > 20  # outer splats that straddle the notch ...
    assert not across.any(), f"{across.any(axis=1).sum()} outer splats overhang the notch"


def test_fracture_faces_point_out_of_the_piece_they_move_with(cut):
    sim, frame = cut
    fracture = frame.kind == 1
    piece = np.sign(frame.position[fracture, 0])       # the half it moved with
    assert np.all(np.abs(frame.position[fracture, 0]) > 0.5 * GAP)
    assert np.all(piece * frame.normal[fracture, 0] < -0.99)


def _pixel_centres(view):
    """World points (H, W, 3) of an orthographic view's pixel centres on its image plane."""
    col, row = np.meshgrid(np.arange(view.width), np.arange(view.height))
    x = (col + 0.5 - 0.5 * view.width) * view.pixel
    y = (0.5 * view.height - row - 0.5) * view.pixel
    return view.origin + x[..., None] * view.basis[0] + y[..., None] * view.basis[1]


def test_the_face_of_a_cut_is_drawn_whole_and_the_top_ends_at_it(cut):
    """Seen along −x, the left half shows its whole cut face (every pixel inside the face's
    rectangle, 2 pixels in, is covered by fracture splats); seen from above, both halves'
    tops cover their rectangles and nothing covers the gap between them (2 pixels margin)."""
    _, frame = cut
    albedo = np.ones((frame.count, 3))
    half = 0.5 * SIZE
    left = frame.position[:, 0] < 0.0
    from phyxel.render.splat_frame import SplatFrame
    left_frame = SplatFrame(**{k: getattr(frame, k)[left] for k in (
        "position", "normal", "axis_u", "axis_v", "rest_position", "rest_axis_u",
        "rest_axis_v", "clip", "radius", "sheet", "kind")})
    side = View.orthographic([-1.0, 0.0, 0.0], np.zeros(3), 0.2, 200)
    depth, accum = splat_buffers(left_frame, albedo[left], side)
    p = _pixel_centres(side)
    margin = 2.0 * side.pixel
    face = (np.abs(p[..., 1]) < half[1] - margin) & (np.abs(p[..., 2]) < half[2] - margin)
    assert face.sum() > 2000
    hit = np.isfinite(depth)
    weight = np.maximum(accum[..., 0], 1e-300)
    assert hit[face].all(), f"{np.sum(face & ~hit)} pixels of the cut face are holes"
    assert np.all(accum[..., 7][face] / weight[face] > 0.99)   # fracture splats only

    top = View.orthographic([0.0, -1.0, 0.0], np.zeros(3), 0.2, 200)
    depth, _ = splat_buffers(frame, albedo, top)
    p = _pixel_centres(top)
    margin = 2.0 * top.pixel
    x, z = np.abs(p[..., 0]), np.abs(p[..., 2])
    tops = (x > GAP + margin) & (x < half[0] + GAP - margin) & (z < half[2] - margin)
    gap = (x < GAP - margin) & (z < half[2] - margin)
    assert gap.sum() > 500
    hit = np.isfinite(depth)
    assert hit[tops].all(), f"{np.sum(tops & ~hit)} pixels of the tops are holes"
    assert not hit[gap].any(), f"{np.sum(gap & hit)} pixels of the gap are covered"


def test_a_face_just_under_the_outer_surface_does_not_show_through_it():
    """A vertical fracture face whose discs end 5% of a radius under a flat top: seen from
    above at 40°, every pixel is the top's (the face is hidden, though well within the depth
    tolerance of blending: sheets do not blend into each other)."""
    from phyxel.render.splat_frame import SplatFrame

    h = 0.005
    r = 1.5 * h
    g = np.arange(-0.1, 0.1 + 1e-9, h)
    gx, gz = np.meshgrid(g, g)
    top = np.stack([gx.ravel(), np.zeros(gx.size), gz.ravel()], axis=1)
    gy, gz = np.meshgrid(np.arange(-0.05, -1.05 * r + 1e-9, h), g)
    face = np.stack([np.zeros(gy.size), gy.ravel() - 1.05 * r - gy.max(), gz.ravel()], axis=1)
    assert face[:, 1].max() == pytest.approx(-1.05 * r)
    frame = SplatFrame.undeformed(
        np.concatenate([top, face]),
        np.concatenate([np.tile([0.0, 1.0, 0.0], (len(top), 1)),
                        np.tile([1.0, 0.0, 0.0], (len(face), 1))]), r,
        sheet=np.r_[np.zeros(len(top)), np.ones(len(face))],
        kind=np.r_[np.zeros(len(top)), np.ones(len(face))])
    view = View.look_at([0.25, 0.21, 0.0], [0.0, 0.0, 0.0], 30.0, 160, 120)
    depth, accum = splat_buffers(frame, np.ones((frame.count, 3)), view)
    covered = np.isfinite(depth)
    assert covered.sum() > 5000
    assert np.all(accum[..., 7][covered] == 0.0), \
        f"{np.sum(accum[..., 7][covered] > 0)} pixels show the hidden face"


@pytest.mark.parametrize("gap", [2.2, 2.8])
def test_a_face_stopping_short_of_a_side_does_not_stick_out_of_the_corner(gap):
    """A crack face x = 0.02 that reaches the top face of a box and ends ``gap`` radii short
    of its +z side, as faces grown from crack nodes do: its splats by the top are clipped
    there and grow (up to 3 radii) towards +z where no neighbour bounds them, so they must
    be clipped by the side too. Every kept point of every fracture splat lies inside the
    box to 1% of its radius."""
    from phyxel.geometry import BoxShape
    from phyxel.render import SplatFrame
    from phyxel.sampling.surface import sample_surface

    size = np.array([0.3, 0.2, 0.25])
    half = 0.5 * size
    surface = sample_surface(BoxShape(size.tolist()), 4000, np.random.default_rng(1))
    creases = {s.index: tuple(s.creases) for s in surface.sheets}
    spacing, r = 0.008, 0.0075
    y, z = np.meshgrid(np.arange(-half[1] + 0.5 * spacing, half[1], spacing),
                       np.arange(-half[2] + 0.5 * spacing, half[2], spacing))
    short = z.ravel() <= half[2] - gap * r
    face = np.stack([np.full(short.sum(), 0.02), y.ravel()[short], z.ravel()[short]], axis=1)
    crack = len(surface.sheets)
    creases[crack] = tuple(range(crack))
    count = len(surface.position)
    frame = SplatFrame.undeformed(
        np.concatenate([surface.position, face]),
        np.concatenate([surface.normal, np.tile([1.0, 0.0, 0.0], (len(face), 1))]),
        np.concatenate([surface.radius, np.full(len(face), r)]),
        np.concatenate([surface.sheet, np.full(len(face), crack)]),
        np.concatenate([np.zeros(count, np.int8), np.ones(len(face), np.int8)]), creases)
    rows = np.flatnonzero(frame.kind == 1)
    points, kept = _disc_points(frame, rows)
    q = np.abs(points) - half                      # the box's signed distance
    distance = np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(axis=-1), 0.0)
    outside = np.where(kept, distance, -np.inf).max(axis=1) / frame.radius[rows]
    assert np.all(outside <= 0.01), (
        f"{np.sum(outside > 0.01)} fracture splats reach up to {outside.max():.2f} radii "
        "outside the box")
