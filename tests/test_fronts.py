"""Crack-front operations as pure functions (Pauly et al. 2005, §3.2; VALIDATION.md B10, B14)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from phyxel.fracture.front import (
    CrackFront,
    principal_stress,
    propagation_vectors,
    resample_front,
    sweep_triangles,
    tangents,
)


def _circle(k=12, radius=0.1):
    a = np.linspace(0, 2 * np.pi, k, endpoint=False)
    return np.stack([radius * np.cos(a), radius * np.sin(a), np.zeros(k)], axis=1)


def test_tangents_of_a_circle_are_perpendicular_to_the_radius():
    nodes = _circle()
    t = tangents(nodes, closed=True)
    np.testing.assert_allclose(np.linalg.norm(t, axis=1), 1.0)
    np.testing.assert_allclose(np.einsum("ij,ij->i", t, nodes), 0.0, atol=1e-12)
    open_t = tangents(np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]]), closed=False)
    np.testing.assert_allclose(open_t, [[1, 0, 0]] * 3)


def test_principal_stress_of_a_rotated_tensor():
    Q = Rotation.random(random_state=1).as_matrix()
    S = Q @ np.diag([3.0, -1.0, 0.5]) @ Q.T
    voigt = np.array([[S[0, 0], S[1, 1], S[2, 2], S[1, 2], S[0, 2], S[0, 1]]])
    value, vector = principal_stress(voigt)
    assert abs(value[0] - 3.0) < 1e-12
    assert abs(abs(vector[0] @ Q[:, 0]) - 1.0) < 1e-12


def _williams(K_I, r, theta, T):
    """Plane mode-I near-tip stress (VALIDATION.md B10) plus the T-stress along x."""
    c, s = np.cos(theta / 2), np.sin(theta / 2)
    c3, s3 = np.cos(3 * theta / 2), np.sin(3 * theta / 2)
    f = K_I / np.sqrt(2 * np.pi * r)
    return f * c * (1 - s * s3) + T, f * c * (1 + s * s3), f * s * c * c3


def test_mode_one_crack_propagates_straight_ahead():
    """Crack faces on y = 0 for x < 0, front along z at x = 0, remote tension along y (so
    T = −σ). The stress averaged over a ring of visible points around the tip has its largest
    principal direction along y, so d ∝ v × t points straight ahead (+x) within 2°."""
    sigma, a = 1e6, 0.05
    K_I = sigma * np.sqrt(np.pi * a)
    theta = np.linspace(-np.pi + 0.05, np.pi - 0.05, 181)
    for ring in (0.005, 0.01, 0.02):
        sxx, syy, sxy = _williams(K_I, ring, theta, -sigma)
        mean = np.array([[sxx.mean(), syy.mean(), 0.0, 0.0, 0.0, sxy.mean()]])
        value, vector = principal_stress(mean)
        nodes = np.array([[0.0, 0.0, -0.05], [0.0, 0.0, 0.0], [0.0, 0.0, 0.05]])
        d = propagation_vectors(nodes, False, np.repeat(value, 3), np.repeat(vector, 3, axis=0),
                                np.tile([1.0, 0.0, 0.0], (3, 1)), 1e-9, 0.0, np.zeros((3, 3)))
        angle = np.degrees(np.arccos(d[1] @ [1, 0, 0] / np.linalg.norm(d[1])))
        assert angle < 2.0, (ring, angle)
        assert np.linalg.norm(d[1]) == 1e-9 * value[0]


def test_propagation_history_blends_with_the_previous_direction():
    nodes = np.array([[0.0, 0.0, -0.05], [0.0, 0.0, 0.0], [0.0, 0.0, 0.05]])
    v = np.tile([0.0, 1.0, 0.0], (3, 1))  # stress says: go along +x
    previous = np.tile([0.0, 1.0, 0.0], (3, 1))  # the crack used to go along +y
    away = np.tile([1.0, 0.0, 0.0], (3, 1))
    lam = np.ones(3)
    pure_stress = propagation_vectors(nodes, False, lam, v, away, 1.0, 0.0, previous)
    pure_geometry = propagation_vectors(nodes, False, lam, v, away, 1.0, 1.0, previous)
    half = propagation_vectors(nodes, False, lam, v, away, 1.0, 0.5, previous)
    np.testing.assert_allclose(pure_stress, np.tile([1.0, 0, 0], (3, 1)))
    np.testing.assert_allclose(pure_geometry, previous)
    np.testing.assert_allclose(half, 0.5 * (pure_stress + previous))


def test_sweep_covers_the_area_between_old_and_new_front():
    old = np.stack([np.zeros(5), np.zeros(5), np.linspace(0, 0.4, 5)], axis=1)
    new = old + [0.03, 0.0, 0.0]
    tris = sweep_triangles(old, new, closed=False)
    assert tris.shape == (8, 3, 3)
    area = 0.5 * np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]),
                                axis=1).sum()
    assert abs(area - 0.4 * 0.03) < 1e-12
    assert len(sweep_triangles(old, old, closed=False)) == 0


def test_resampling_refines_a_growing_circle_and_keeps_its_length():
    """B14: resampling keeps the front length within one segment length."""
    radius, spacing = 0.1, 0.02
    front = CrackFront(_circle(6, radius), closed=True, crack=0)
    refined = resample_front(front, spacing)
    gaps = np.linalg.norm(np.roll(refined.nodes, -1, axis=0) - refined.nodes, axis=1)
    assert gaps.max() <= spacing + 1e-12 and refined.count > 6
    np.testing.assert_allclose(np.linalg.norm(refined.nodes, axis=1), radius, rtol=0.03)
    length_before = 2 * np.pi * radius
    assert abs(gaps.sum() - length_before) < spacing
    crowded = CrackFront(_circle(200, radius), closed=True, crack=0)
    thinned = resample_front(crowded, spacing)
    assert thinned.count < 200
    gaps = np.linalg.norm(np.roll(thinned.nodes, -1, axis=0) - thinned.nodes, axis=1)
    assert gaps.max() <= spacing and abs(gaps.sum() - length_before) < spacing


def test_resampling_keeps_the_end_nodes_of_an_open_front():
    nodes = np.array([[0.0, 0, 0], [0.05, 0, 0], [0.1, 0, 0]])
    out = resample_front(CrackFront(nodes, closed=False, crack=0), 0.01)
    np.testing.assert_allclose(out.nodes[0], nodes[0])
    np.testing.assert_allclose(out.nodes[-1], nodes[-1])
    assert out.count == 11


def test_an_interior_front_crossing_the_surface_splits_into_an_open_front():
    """§3.3 splitting: a circle half out of the solid y < 0.05 becomes one open front whose
    end nodes lie on the surface y = 0.05; a front wholly outside terminates."""
    from phyxel.fracture.front import split_at_surface

    nodes = _circle(24, 0.1)
    front = CrackFront(nodes, closed=True, crack=0)
    inside = nodes[:, 1] < 0.05

    def crossing(i, o):
        a, b = nodes[i], nodes[o]
        t = (0.05 - a[1]) / (b[1] - a[1])
        return a + t * (b - a), -1

    pieces = split_at_surface(front, inside, crossing)
    assert len(pieces) == 1 and not pieces[0].closed
    ends = pieces[0].nodes[[0, -1]]
    np.testing.assert_allclose(ends[:, 1], 0.05, atol=1e-12)
    assert np.all(pieces[0].nodes[1:-1, 1] < 0.05)
    assert list(pieces[0].ends) == [-1, -1]
    assert split_at_surface(front, np.zeros(24, bool), crossing) == []
    two = split_at_surface(front, np.abs(nodes[:, 1]) > 0.03, crossing)
    assert len(two) == 2  # a band through the middle cuts the loop into two open fronts


def _area(triangles):
    t = np.asarray(triangles).reshape(-1, 3, 3)
    return 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum()


def _polygon_area(nodes):
    x, y = nodes[:, 0], nodes[:, 1]
    return 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def test_resampling_patches_the_surface_between_the_old_and_the_new_front():
    """Spline insertion moves the front off its old chords: the patches cover exactly the
    area between the two polylines (the swept surface ended at the old one), and removing
    a crowded node patches the corner the new chord cuts off."""
    square = np.array([[1.0, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0]])
    patches: list = []
    out = resample_front(CrackFront(square, closed=True, crack=0), spacing=0.2, patches=patches)
    assert out.count > 20 and len(patches) > 0
    np.testing.assert_allclose(_polygon_area(square) + _area(patches), _polygon_area(out.nodes),
                               rtol=1e-12)
    crowded = np.array([[0.0, 0, 0], [0.05, 0.02, 0], [0.1, 0, 0], [0.3, 0, 0], [0.3, 0.3, 0]])
    patches = []
    out = resample_front(CrackFront(crowded, closed=False, crack=0), spacing=0.3, patches=patches)
    assert out.count == 4
    np.testing.assert_allclose(_area(patches), 0.5 * 0.1 * 0.02, rtol=1e-12)


def test_a_segment_through_the_shared_edge_of_two_triangles_hits_one_of_them():
    """Crack surfaces are triangle fans and strips: a node pair whose segment passes exactly
    through a shared edge (which happens on regular node grids) must still be cut."""
    from phyxel.fracture.queries import crack_crossings
    from phyxel.fracture.surface import CrackSet, CrackSurface

    a, b, c, d = (np.array(p, float) for p in ([0, 0.06, 0], [0, 0.01, 0], [0, 0.03, 0.04],
                                                [0, 0.03, -0.04]))
    cracks = CrackSet([CrackSurface(np.array([[a, b, c], [a, d, b]]))])
    rng = np.random.default_rng(3)
    points = a + rng.random((200, 1)) * (b - a)  # on the shared edge a–b
    offsets = rng.normal(size=(200, 3)) * 0.02
    offsets[:, 0] = np.abs(offsets[:, 0]) + 1e-3
    t, hit, _ = crack_crossings(cracks, points - offsets, points + offsets,
                                np.full(200, -1))
    assert (hit == 0).all()
    symmetric = np.array([[-0.019, 0.0172, 0.0172], [0.019, 0.0172, -0.0172]])
    assert crack_crossings(cracks, symmetric[:1], symmetric[1:], np.array([-1]))[1][0] == 0


def test_resampling_changes_says_exactly_which_fronts_resampling_would_change():
    """The batched check against ``resample_front`` itself, on random open and closed
    fronts whose gaps straddle the insertion (> spacing) and removal (< spacing/3) bounds."""
    from phyxel.fracture.front import CrackFront, resample_front, resampling_changes

    rng = np.random.default_rng(5)
    fronts, spacing = [], []
    for _ in range(300):
        k = int(rng.integers(1, 9))
        steps = rng.choice([0.2, 0.3, 0.5, 0.9, 1.0, 1.2], size=(k, 1)) * rng.normal(0, 1, (k, 3))
        closed = bool(rng.integers(0, 2)) and k > 2
        fronts.append(CrackFront(np.cumsum(steps, axis=0), closed=closed, crack=0))
        spacing.append(float(rng.choice([0.5, 1.0, 1.5])))
    changes = resampling_changes(fronts, np.array(spacing))
    for front, s, change in zip(fronts, spacing, changes, strict=True):
        out = resample_front(front, s)
        same = out.count == front.count and np.array_equal(out.nodes, front.nodes)
        assert change == (not same)
    assert 0 < changes.sum() < len(fronts)


def test_a_node_moving_along_its_front_does_not_move():
    """A node advances the crack only across its front: γ = 1 keeps a node's direction for
    good, and where the front has come to lie along that direction (two fronts of Fig. 12
    that met at a corner of the painted zig-zag), the node would slide along the front,
    cutting nothing. It stops; a node at angle θ to the front moves by the step times
    sin θ, along its direction."""
    from phyxel.fracture.propagation import STEP_CAP, propagate

    z = np.linspace(-0.05, 0.05, 11)
    nodes = np.column_stack([np.zeros(11), np.zeros(11), z])  # a straight front along z
    stress = np.tile([0.0, 1e6, 0.0, 0.0, 0.0, 0.0], (11, 1))  # v along y: v × t along x
    spacing = np.full(11, 0.01)
    for theta in (0.0, 30.0, 90.0):
        front = CrackFront(nodes.copy(), closed=False, crack=0)
        a = np.radians(theta)
        front.direction[:] = [np.sin(a), 0.0, np.cos(a)]  # θ from the tangent +z
        old = propagate(front, stress, np.zeros(11), 1.0, 1.0, 1.0, spacing, 0.01)
        step = front.nodes - old
        expected = STEP_CAP * 0.01 * np.sin(a) * np.array([np.sin(a), 0.0, np.cos(a)])
        np.testing.assert_allclose(step, np.tile(expected, (11, 1)), atol=1e-15)


def _inside(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Even–odd test of points (m, 2) against a closed polygon (p, 2)."""
    x, y = points[:, 0:1], points[:, 1:2]
    a, b = polygon, np.roll(polygon, -1, axis=0)
    crosses = (a[:, 1] > y) != (b[:, 1] > y)
    t = (y - a[:, 1]) / np.where(b[:, 1] == a[:, 1], 1e-300, b[:, 1] - a[:, 1])
    return (crosses & (x < a[:, 0] + t * (b[:, 0] - a[:, 0]))).sum(axis=1) % 2 == 1


def _covered(points: np.ndarray, triangles: np.ndarray, tolerance=1e-9) -> np.ndarray:
    """Whether each point (m, 2) lies in one of the triangles (t, 3, ≥2) (their x, y)."""
    a, b, c = (triangles[None, :, k, :2] for k in range(3))
    p = points[:, None, :]

    def cross(o, u, v):
        return (u[..., 0] - o[..., 0]) * (v[..., 1] - o[..., 1]) \
            - (u[..., 1] - o[..., 1]) * (v[..., 0] - o[..., 0])
    d1, d2, d3 = cross(a, b, p), cross(b, c, p), cross(c, a, p)
    negative = (d1 < -tolerance) | (d2 < -tolerance) | (d3 < -tolerance)
    positive = (d1 > tolerance) | (d2 > tolerance) | (d3 > tolerance)
    return (~(negative & positive)).any(axis=1)


def test_resampling_a_lagging_front_leaves_no_gap_between_its_surface_and_its_nodes():
    """A front whose surface ends behind it (``CrackFront.base``, the sweep lag of
    ``fracture.stage``) is resampled: the patches and the next sweep, from the new front's
    bases to its nodes, must cover the whole strip between where the surface ended and the
    new front, for insertions (a square whose surface ends on a smaller square) and removals
    (a crowded open front whose surface ends a little behind it, the removed node's base
    behind the chord of its neighbours')."""
    rng = np.random.default_rng(4)
    square = np.array([[1.0, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0]])
    cases = [(CrackFront(square, True, 0, base=0.8 * square), 0.2),
             (CrackFront(np.array([[0.0, 0, 0], [0.05, 0.02, 0], [0.1, 0, 0], [0.3, 0, 0],
                                   [0.3, 0.3, 0]]), False, 0,
                         base=np.array([[0.0, -0.05, 0], [0.06, -0.07, 0], [0.11, -0.05, 0],
                                        [0.35, -0.05, 0], [0.35, 0.3, 0]])), 0.3)]
    for front, spacing in cases:
        patches: list = []
        out = resample_front(front, spacing, patches=patches)
        assert out.count != front.count and len(out.base) == out.count
        surface = np.concatenate([np.asarray(patches, float).reshape(-1, 3, 3),
                                  sweep_triangles(out.base, out.nodes, out.closed)])
        points = rng.uniform(-1.1, 1.1, (20000, 2)) if front.closed else \
            rng.uniform(-0.1, 0.4, (20000, 2))
        if front.closed:  # the strip: inside the new front, outside the old surface
            strip = _inside(points, out.nodes[:, :2]) & ~_inside(points, front.base[:, :2])
        else:  # between the old surface's end and the old front, then the new front
            strip = _inside(points, np.concatenate([front.nodes, front.base[::-1]])[:, :2])
        assert strip.sum() > 100
        missed = ~_covered(points[strip], surface)
        assert not missed.any(), points[strip][missed][:5]


def test_merging_lagging_fronts_settles_their_surfaces_first():
    """Two open fronts whose end nodes meet are joined into one, which starts its surface at
    its nodes: each must be settled (its surface swept up to its nodes) before; a merge of a
    lagging front without ``settle`` is refused rather than losing the strip."""
    import pytest

    from phyxel.fracture.topology import merge_ends

    def fronts():
        a = CrackFront(np.array([[0.0, 0, 0], [0.1, 0, 0], [0.2, 0, 0]]), False, 0,
                       direction=np.array([[0.0, 1, 0], [0, 1, 0], [1, 0, 0]]),
                       base=np.array([[0.0, -0.01, 0], [0.1, -0.01, 0], [0.19, -0.01, 0]]))
        b = CrackFront(np.array([[0.201, 0, 0], [0.3, 0, 0], [0.4, 0, 0]]), False, 1,
                       direction=np.array([[-1.0, 0, 0], [0, 1, 0], [0, 1, 0]]))
        return [a, b]

    settled = []

    def settle(front):
        settled.append(front.crack)
        front.base = front.nodes.copy()

    merged, count = merge_ends(fronts(), 0.01, lambda keep, drop: None, [], settle)
    assert count == 1 and sorted(settled) == [0, 1]
    assert len(merged) == 1 and np.array_equal(merged[0].base, merged[0].nodes)
    with pytest.raises(ValueError):
        merge_ends(fronts(), 0.01, lambda keep, drop: None, [])
