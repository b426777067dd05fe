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
        _, large, _, _ = index._sizes()[1]
        assert (len(large) > 0) == (tail and split)
    scalar = index.candidates(points, 0.05)  # one reach for all
    within = _brute(points, np.full(400, 0.05), centres, radii)
    assert len(scalar[1]) == within.sum()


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
