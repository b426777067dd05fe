"""Candidate searches over bounding spheres (``fracture.sphere_index``): every path (the
block scan of few spheres, one hash grid, a second grid for a long tail of large radii)
finds exactly the spheres within reach, in increasing order, as a brute force does."""

import numpy as np
import pytest

from phyxel.fracture import sphere_index
from phyxel.fracture.sphere_index import SphereIndex
from phyxel.fracture.surface import CrackSet, CrackSurface


def _brute(points, reach, centres, radii):
    gap = np.linalg.norm(points[:, None] - centres[None], axis=2)
    return gap <= reach[:, None] + radii[None]


@pytest.mark.parametrize("count, tail, split", [(300, False, True), (5000, False, True),
                                               (5000, True, True), (5000, True, False)])
def test_candidates_are_the_spheres_within_reach(count, tail, split):
    rng = np.random.default_rng(count + tail)
    centres = rng.uniform(-1, 1, (count, 3))
    radii = rng.uniform(0.0, 0.03, count)
    if tail:  # a few large ones (a new crack's first fan)
        radii[rng.choice(count, 40, replace=False)] = rng.uniform(0.2, 0.4, 40)
    points = rng.uniform(-1.1, 1.1, (400, 3))
    reach = rng.uniform(0.0, 0.2, 400)
    index = SphereIndex(centres, radii, split_tail=split)
    offsets, found, has = index.candidates(points, reach)
    within = _brute(points, reach, centres, radii)
    for p in range(len(points)):
        np.testing.assert_array_equal(found[offsets[p]:offsets[p + 1]], np.flatnonzero(within[p]))
    np.testing.assert_array_equal(has, within.any(axis=1))
    if count > sphere_index.BLOCK_SCAN:  # the path taken
        large, *_ = index._sizes()[1]
        assert (len(large) > 0) == (tail and split)
    offsets, found, _ = index.candidates(points, 0.05)  # one reach for all
    within = _brute(points, np.full(400, 0.05), centres, radii)
    for p in range(len(points)):
        np.testing.assert_array_equal(found[offsets[p]:offsets[p + 1]], np.flatnonzero(within[p]))


def test_run_candidates_of_a_crack_set_are_its_runs_within_reach():
    rng = np.random.default_rng(4)
    corners = rng.uniform(-1, 1, (1900, 1, 3)) + rng.normal(0, 0.03, (1900, 3, 3))
    cracks = CrackSet([CrackSurface(corners)])
    sphere = cracks.groups().sphere
    points = rng.uniform(-1, 1, (200, 3))
    reach = rng.uniform(0.0, 0.3, 200)
    offsets, found, _ = cracks.group_candidates(points, reach)
    within = _brute(points, reach, sphere[:, :3], sphere[:, 3])
    for p in range(len(points)):
        np.testing.assert_array_equal(found[offsets[p]:offsets[p + 1]], np.flatnonzero(within[p]))


def test_no_spheres_or_no_points_give_empty_candidates():
    offsets, found, has = SphereIndex(np.zeros((0, 3)), np.zeros(0)).candidates(np.ones((3, 3)),
                                                                                0.1)
    assert offsets.tolist() == [0, 0, 0, 0] and len(found) == 0 and not has.any()
    offsets, found, has = SphereIndex(np.ones((4, 3)), np.ones(4)).candidates(np.zeros((0, 3)),
                                                                              0.1)
    assert offsets.tolist() == [0] and len(found) == 0 and len(has) == 0


@pytest.mark.parametrize("count", [300, 5000])
def test_closest_triangle_within_reach_is_the_nearest_of_the_candidates(count):
    from phyxel.fracture.crack_index import CrackIndex
    from phyxel.geometry._kernels import closest_point_triangle

    def closest_point_triangles(p, triangles):  # the closest-point kernel, one by one
        return np.array([closest_point_triangle(*p, *t.ravel())[:3] for t in triangles])

    rng = np.random.default_rng(count)
    corners = rng.uniform(-1, 1, (count, 1, 3)) + rng.normal(0, 0.05, (count, 3, 3))
    points = rng.uniform(-1.1, 1.1, (300, 3))
    reach = rng.uniform(0.0, 0.3, 300)
    cracks = CrackSet([CrackSurface(corners)])
    index = CrackIndex().sync([CrackSurface(corners[: count // 2])])
    index.sync([CrackSurface(corners)])  # two parts: the rebuilt base and the recent appends
    for answer, (triangles, search) in ((cracks.closest(points, reach), (corners, cracks)),
                                        (index.closest(points, reach),
                                         (index.triangles, index))):
        offsets, cand, _ = search.candidates(points, reach)
        best, point, distance = answer
        for p in range(len(points)):
            rows = cand[offsets[p]:offsets[p + 1]]
            if len(rows) == 0:
                assert best[p] == -1 and distance[p] == np.inf
                continue
            q = closest_point_triangles(points[p], triangles[rows])
            gap = np.linalg.norm(q - points[p], axis=1)
            k = int(np.argmin(gap))  # the first of equal distances: the smaller index
            assert best[p] == rows[k]
            np.testing.assert_allclose(point[p], q[k], rtol=0, atol=1e-12)
            assert distance[p] == pytest.approx(gap[k], rel=1e-12)
