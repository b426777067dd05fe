"""Surfel re-cuts deferred until the surfels are read (``phyxel.fracture.surfel_cuts``), and
the runs of crack triangles the segment tests go through (``CrackSet.groups``).

The surfel weights after a run of fracture updates must be those of the definition (Pauly et
al. 2005, §2.1, Fig. 4) for the cracks as they are now: the uncut embedding cut afresh by
every crack triangle, with d_s from the current fronts."""

from __future__ import annotations

import numpy as np

from phyxel import Simulation
from phyxel.fracture.surface import GROUP, CrackSet, CrackSurface
from phyxel.fracture.surfels import visibility_points
from phyxel.mls.embedding import build_embedding
from phyxel.mls.transparency import transparent_weights
from tests.test_fracture import _bar_scene


def test_deferred_surfel_cuts_equal_the_definition_for_the_current_cracks():
    sim = Simulation(_bar_scene((0.0, 0.0, 0.0), 0.035))
    w = sim._world
    for _ in range(sim.model.frames):  # until the penny crack reaches the surface
        for _ in range(sim.model.substeps):
            sim.step()
        if w.fronts and not w.fronts[0].closed:
            break
    assert sum(len(t) for t in w.pending_cuts.triangles) > 500  # many updates deferred
    sim.advance(0.0)  # a read: settles the cuts
    assert not w.pending_cuts
    surfels, nodes = w.surfels, w.nodes
    count = w.boundary_surfels  # (fracture surfels see their own side by construction)
    base = build_embedding(surfels.rest_position[:count], surfels.body[:count],
                           nodes.rest_position, nodes.support_radius, nodes.body)
    embedding = w.embedding
    pairs = embedding.offsets[count]
    np.testing.assert_array_equal(base.indices, embedding.indices[:pairs])
    expected = transparent_weights(CrackSet(w.crack_surfaces), base.offsets, base.indices,
                                   visibility_points(surfels, np.arange(count)),
                                   nodes.rest_position, nodes.support_radius[base.indices],
                                   float(nodes.support_radius.max()), base.raw)
    lowered = expected < base.raw
    assert lowered.sum() > 1000 and (lowered & (expected > 0)).sum() > 200  # cut and partly
    np.testing.assert_allclose(embedding.raw[:pairs], expected, rtol=0, atol=1e-12)


def test_triangle_runs_hold_each_triangle_once_in_one_crack_and_bound_it():
    rng = np.random.default_rng(3)
    surfaces = []
    for _ in range(3):
        centre = rng.uniform(-1, 1, 3)
        corners = centre + rng.normal(0, 0.05, (int(rng.integers(20, 90)), 3, 3))
        surfaces.append(CrackSurface(corners))
    cracks = CrackSet(surfaces)
    groups = cracks.groups()
    assert len(groups) >= len(cracks) // GROUP
    np.testing.assert_array_equal(np.sort(groups.order), np.arange(len(cracks)))
    np.testing.assert_array_equal(groups.triangles, cracks.triangles[groups.order])
    pad = 1e-12
    for g in range(len(groups)):
        rows = slice(groups.start[g], groups.start[g + 1])
        assert 1 <= rows.stop - rows.start <= GROUP
        assert len(np.unique(groups.crack[rows])) == 1
        vertices = groups.triangles[rows].reshape(-1, 3)
        assert np.all(vertices >= groups.box[g, :3] - pad)
        assert np.all(vertices <= groups.box[g, 3:] + pad)
        centre, radius = groups.sphere[g, :3], groups.sphere[g, 3]
        assert np.all(np.linalg.norm(vertices - centre, axis=1) <= radius + pad)
        if groups.slab[g, 5]:
            along = vertices @ groups.slab[g, :3]
            assert np.all(along >= groups.slab[g, 3] - pad)
            assert np.all(along <= groups.slab[g, 4] + pad)
        t = groups.triangles[rows]
        normal = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        np.testing.assert_allclose(groups.plane[rows, :3], normal, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(groups.plane[rows, 3],
                                   np.einsum("ij,ij->i", normal, t[:, 0]), atol=1e-15)


def test_unique_cells_equal_numpys_unique_rows():
    from phyxel.fracture.surfel_cuts import _unique_cells

    rng = np.random.default_rng(1)
    for _ in range(20):
        cells = rng.integers(-40, 40, (400, 3))
        flags = (rng.random(400) < 0.4).astype(np.int64)
        expected = np.unique(np.column_stack([cells, flags]), axis=0)
        got_cells, got_flags = _unique_cells(cells, flags)
        np.testing.assert_array_equal(got_cells, expected[:, :3])
        np.testing.assert_array_equal(got_flags, expected[:, 3])


def test_near_nodes_are_the_nodes_within_the_radius_of_some_point():
    from phyxel.mls.embedding import node_grid, nodes_near

    rng = np.random.default_rng(5)
    X = rng.uniform(0, 1, (3000, 3)) * [1.0, 0.2, 0.6]
    points = rng.uniform(-0.2, 1.2, (60, 3))
    group = (rng.random(60) < 0.5).astype(np.int64)
    radius = 0.08
    grid = node_grid(X, radius)
    lo, cell, dims, start, members = grid
    key = np.minimum(np.floor((X - lo) / cell).astype(np.int64), dims - 1)
    key = (key[:, 0] * dims[1] + key[:, 1]) * dims[2] + key[:, 2]
    np.testing.assert_array_equal(members, np.argsort(key, kind="stable"))
    np.testing.assert_array_equal(start, np.searchsorted(np.sort(key),
                                                         np.arange(int(np.prod(dims)) + 1)))
    any_, first = nodes_near(X, points, radius, group)
    np.testing.assert_array_equal(nodes_near(X, points, radius, group, grid)[1], first)
    close = np.linalg.norm(points[:, None] - X[None], axis=2) <= radius
    np.testing.assert_array_equal(any_, close.any(axis=0))
    np.testing.assert_array_equal(first, close[group == 0].any(axis=0))
    assert 0 < first.sum() < any_.sum() < 3000


def test_surfels_leave_a_node_that_flew_off(monkeypatch):
    """A node flung ten support radii off the bar (as a node that cracks left without a
    visible neighbour flies off, still in its piece's part): the surfels that weighed it
    follow either it or the bar, whichever holds most of their weight, and none is drawn
    out into the gap between them. With the check off (PARTED = inf), they are."""
    from phyxel.fracture import surfel_parts

    far, check = {}, surfel_parts.PARTED
    for parted in (check, np.inf):
        monkeypatch.setattr(surfel_parts, "PARTED", parted)
        sim = Simulation(_bar_scene((0.0, 0.0, 0.0), 0.035))
        nodes = sim.nodes
        i = int(np.argmin(np.linalg.norm(nodes.rest_position - [0.1, 0.06, 0.0], axis=1)))
        h = float(nodes.support_radius[i])
        nbr = sim._world.neighborhood  # cracks left it no visible neighbour; they see it faintly
        nbr.transparency_weight[nbr.offsets[i]:nbr.offsets[i + 1]] = 0.0
        nbr.transparency_weight[nbr.indices == i] *= 1e-3
        touched = np.zeros(nodes.count, bool)
        touched[nbr.indices[nbr.offsets[i]:nbr.offsets[i + 1]]] = touched[i] = True
        nbr.refresh(nodes.rest_position, touched)
        assert len(np.unique(sim.fragments())) == 1  # still in the bar's part
        nodes.displacement[i] += [0.0, 10.0 * h, 0.0]
        x, _ = sim.surfels.deformed()
        node_x = nodes.rest_position + nodes.displacement
        d = np.linalg.norm(x[:, None] - node_x[None], axis=2).min(axis=1)
        far[parted] = int((d > h).sum())
        total = np.bincount(sim._world.embedding.source(), weights=sim._world.embedding.weight)
        np.testing.assert_allclose(total[total > 0], 1.0, rtol=1e-12)
    assert far[np.inf] > 10
    assert far[check] == 0
