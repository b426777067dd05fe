"""Crack surfaces cut the node coupling by the transparency method (Pauly et al. 2005, §2.1;
VALIDATION.md B14): a through-cut makes exactly two fragments, pairs across it are cut, pairs
near a front are partly weighted and the weight is continuous at the front."""

from __future__ import annotations

import numpy as np

from phyxel import Simulation
from phyxel.fracture.surface import CrackSurface, planar_cut
from phyxel.mls import _kernels, _transparency_kernels
from tests.physics_scenes import box_scene, material


def _bar():
    return Simulation(box_scene((0.6, 0.1, 0.1), 5, mat=material(young=1e5), surfels=3000))


def _crossing(sim, x_plane=0.0):
    nbr = sim.neighborhood
    X = sim.nodes.rest_position
    src = nbr.sources()
    return (X[src, 0] - x_plane) * (X[nbr.indices, 0] - x_plane) < 0


def test_segment_triangle_intersection_matches_numpy():
    rng = np.random.default_rng(0)
    tri = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    hit = np.empty(3)
    for _ in range(200):
        p0, p1 = rng.uniform(-0.5, 1.2, 3), rng.uniform(-0.5, 1.2, 3)
        p0[2], p1[2] = abs(p0[2]) + 0.01, -abs(p1[2]) - 0.01
        t = p0[2] / (p0[2] - p1[2])
        x = p0 + t * (p1 - p0)
        inside = x[0] >= 0 and x[1] >= 0 and x[0] + x[1] <= 1
        got = _transparency_kernels.segment_triangle(p0, p1, tri[0], tri[1], tri[2], hit)
        assert (got >= 0) == inside
        if inside:
            np.testing.assert_allclose(hit, x, atol=1e-12)


def test_a_through_cut_makes_exactly_two_fragments():
    sim = _bar()
    assert sim.fragments().max() == 0
    sim.add_crack_surface(planar_cut([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 0.2))
    labels = sim.fragments()
    X = sim.nodes.rest_position
    assert labels.max() == 1
    assert len(np.unique(labels[X[:, 0] < 0])) == 1 and len(np.unique(labels[X[:, 0] > 0])) == 1
    assert labels[X[:, 0] < 0][0] != labels[X[:, 0] > 0][0]
    crossing = _crossing(sim)
    assert crossing.sum() > 100
    assert np.all(sim.neighborhood.transparency_weight[crossing] == 0.0)
    untouched = ~crossing
    np.testing.assert_array_equal(sim.neighborhood.transparency_weight[untouched],
                                  sim.neighborhood.weight[untouched])
    assert np.all(sim.neighborhood.rank >= 2)


def test_halves_of_a_cut_bar_separate_and_keep_momentum():
    sim = _bar()
    sim.add_crack_surface(planar_cut([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 0.2))
    X = sim.nodes.rest_position
    sim.nodes.velocity[:, 0] = np.where(X[:, 0] > 0, 0.5, -0.5)
    mass = sim.nodes.mass[:, None]
    p0 = (mass * sim.nodes.velocity).sum(0)
    sim.advance(0.1)
    gap = sim.nodes.position[X[:, 0] > 0, 0].min() - sim.nodes.position[X[:, 0] < 0, 0].max()
    assert gap > 0.09  # free flight apart: 2 × 0.5 m/s × 0.1 s, minus the initial spacing
    p1 = (mass * sim.nodes.velocity).sum(0)
    assert np.linalg.norm(p1 - p0) < 1e-12 * float((mass[:, 0] * 0.5).sum())
    # the surfels of each half follow their own half (their embedding was cut too)
    surfels = sim.surfels.position()
    left = sim.surfels.rest_position[:, 0] < -0.02
    right = sim.surfels.rest_position[:, 0] > 0.02
    assert surfels[left, 0].max() < surfels[right, 0].min()


def test_pairs_near_a_front_are_partly_weighted_and_continuous_at_the_front():
    """A half-cut: the plane x = 0 cut for y < 0, front along z at y = 0."""
    sim = _bar()
    front = np.array([[0.0, 0.0, -0.2], [0.0, 0.0, 0.2]])
    half = CrackSurface(planar_cut([0.0, -0.1, 0.0], [1.0, 0.0, 0.0], 0.1).triangles, front)
    sim.add_crack_surface(half)
    nbr = sim.neighborhood
    X = sim.nodes.rest_position
    src = nbr.sources()
    crossing = _crossing(sim)
    t = -X[src, 0] / (X[nbr.indices, 0] - X[src, 0])
    y_cross = X[src, 1] + t * (X[nbr.indices, 1] - X[src, 1])
    cut = crossing & (y_cross < 0)
    ratio = nbr.transparency_weight[cut] / nbr.weight[cut]
    assert np.any((ratio > 0.05) & (ratio < 0.95))  # partly weighted near the front
    h = sim.nodes.support_radius[src[cut]]
    far = -y_cross[cut] > 0.5 * h
    assert np.all(ratio[far] == 0.0)  # cut for good behind the front
    # ahead of the front nothing is cut: the material is still whole there
    ahead = crossing & (y_cross > 1e-9)
    np.testing.assert_array_equal(nbr.transparency_weight[ahead], nbr.weight[ahead])
    assert sim.fragments().max() == 0
    # continuity: the weight of a crossing tends to ω(r) as d_s → 0
    r = 0.4
    for d_s in (1e-3, 1e-5):
        assert abs(_kernels.weight(r + (2 * d_s / 0.1) ** 2) - _kernels.weight(r)) < 50 * d_s
