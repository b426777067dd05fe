"""The remembered nearest-node query of the fracture stage (``fracture.nearest``) answers as
the KD-tree does, however the points change between calls."""

import numpy as np
from scipy.spatial import cKDTree

from phyxel.fracture.nearest import NearestNodes


def test_remembered_nearest_nodes_equal_the_tree_through_moves_new_points_and_new_trees():
    rng = np.random.default_rng(0)
    tree = cKDTree(rng.uniform(0, 1, (500, 3)))
    cache = NearestNodes()
    points = rng.uniform(0, 1, (80, 3))
    asked = []
    query = tree.query

    class Counting:  # the same tree, counting the points it is asked for
        def __getattr__(self, name):
            return getattr(tree, name)

        def query(self, p):
            asked.append(len(p))
            return query(p)

    counting = Counting()
    for step in range(12):
        if step % 4 == 1:
            points[rng.choice(80, 7, replace=False)] += rng.normal(0, 0.05, (7, 3))
        if step == 6:
            points = np.concatenate([points, rng.uniform(0, 1, (5, 3))])  # a front grew
        got = cache.query(counting, points)
        np.testing.assert_array_equal(got, tree.query(points)[1])
    # only the first call, the moves (steps 1, 5, 9: 7 points) and the grown front asked
    assert asked == [80, 7, 7, 85, 7]
    other = cKDTree(rng.uniform(0, 1, (300, 3)))  # resampled nodes: a new tree
    np.testing.assert_array_equal(cache.query(other, points), other.query(points)[1])
    got = cache.query(other, points)
    got[:] = -1  # the caller's copy: the remembered answer stays
    np.testing.assert_array_equal(cache.query(other, points), other.query(points)[1])
