"""The fast paths of the crack bookkeeping against their definitions, computed by brute force
in numpy: transparency weights (Pauly et al. 2005, §2.1: ω' = ω(|X_ij|/h + (2 d_s/(κh))²)
for a pair crossing a crack at distance d_s from its front, the most opaque crossing
counting), the refresh of partly cut pairs after the fronts moved, stress samples (the mean
over the nodes a point sees through its nearest node), candidate triangles, the amortised
growth of the embedding and cut arrays, and the propagation of several fronts at once."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from phyxel.fracture import sphere_index
from phyxel.fracture.front import CrackFront
from phyxel.fracture.propagation import propagate, propagate_all
from phyxel.fracture.stress import sample_stress
from phyxel.fracture.surface import CrackSet, CrackSurface
from phyxel.mls import _kernels as mls_kernels
from phyxel.mls.embedding import Embedding, append_embedding, build_embedding
from phyxel.mls.transparency import KAPPA, PairCuts, _refresh_partial, cut_pairs
from tests.reference import weight


def _distance_to_segments(x, segments):
    a, b = segments[:, 0], segments[:, 1]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", x - a, ab) / np.einsum("ij,ij->i", ab, ab), 0, 1)
    return float(np.linalg.norm(a + t[:, None] * ab - x, axis=1).min())


def _wavy_crack(rng, centre, normal, size, count):
    """A crack: a bumpy strip of triangles about a plane, its front along one edge."""
    normal = np.asarray(normal, float) / np.linalg.norm(normal)
    a = np.cross(normal, [1.0, 0, 0] if abs(normal[0]) < 0.9 else [0, 1.0, 0])
    a /= np.linalg.norm(a)
    b = np.cross(normal, a)
    s = np.linspace(-size, size, count + 1)
    rows = [centre + si * a + bj * b + rng.normal(0, 0.02 * size) * normal
            for bj in (-size, -0.3 * size, 0.0) for si in s]
    grid = np.array(rows).reshape(3, count + 1, 3)
    triangles = []
    for r in range(2):
        for i in range(count):
            triangles.append([grid[r, i], grid[r, i + 1], grid[r + 1, i + 1]])
            triangles.append([grid[r, i], grid[r + 1, i + 1], grid[r + 1, i]])
    return CrackSurface(np.array(triangles), front=grid[2].copy())


def _scene(seed=0):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-0.5, 0.5, (500, 3))
    h = np.full(len(X), 0.22)
    surfaces = [_wavy_crack(rng, [0.0, 0.0, 0.0], [1.0, 0.1, 0.0], 0.35, 12),
                _wavy_crack(rng, [0.05, 0.1, 0.0], [0.1, 1.0, 0.2], 0.3, 9),
                _wavy_crack(rng, [-0.2, -0.1, 0.1], [0.0, 0.3, 1.0], 0.25, 7)]
    tree = cKDTree(X)
    rows = [np.sort([j for j in tree.query_ball_point(X[i], h[i]) if j != i])
            for i in range(len(X))]
    offsets = np.zeros(len(X) + 1, np.int64)
    np.cumsum([len(r) for r in rows], out=offsets[1:])
    indices = np.concatenate(rows).astype(np.int32)
    return rng, X, h, surfaces, offsets, indices


def _hits(p, q, tri):
    """Möller–Trumbore in numpy over many segments p→q (m, 3) and one triangle: the
    crossing points (m, 3) and whether there is one (m,)."""
    e1, e2, d = tri[1] - tri[0], tri[2] - tri[0], q - p
    h = np.cross(d, e2)
    det = h @ e1
    ok = np.abs(det) > 1e-300
    det = np.where(ok, det, 1.0)
    s = p - tri[0]
    u = np.einsum("ij,ij->i", s, h) / det
    w = np.cross(s, e1)
    v = np.einsum("ij,ij->i", d, w) / det
    t = (w @ e2) / det
    ok &= (u >= 0) & (v >= 0) & (u + v <= 1) & (t >= 0) & (t <= 1)
    return p + t[:, None] * d, ok


def _brute_weights(X, h, surfaces, offsets, indices, base):
    source = np.repeat(np.arange(len(X)), np.diff(offsets))
    p, q = X[source], X[indices]
    r = np.linalg.norm(q - p, axis=1) / h[source]
    out = base.copy()
    for surface in surfaces:
        for tri in surface.triangles:
            x, ok = _hits(p, q, tri)
            for k in np.flatnonzero(ok):
                d_s = _distance_to_segments(x[k], surface.front_segments())
                out[k] = min(out[k], weight(r[k] + (2 * d_s / (KAPPA * h[source[k]])) ** 2))
    return out


def test_transparency_weights_match_the_definition_by_brute_force():
    _, X, h, surfaces, offsets, indices = _scene()
    source = np.repeat(np.arange(len(X)), np.diff(offsets))
    base = weight(np.linalg.norm(X[indices] - X[source], axis=1) / h[source])
    got = base.copy()
    cuts = PairCuts.empty(len(indices))
    cut_pairs(CrackSet(surfaces), offsets, indices, X, X, h[source], h, got, cuts)
    expected = _brute_weights(X, h, surfaces, offsets, indices, base)
    lowered = expected < base
    assert lowered.sum() > 200 and ((expected > 0) & lowered).sum() > 50
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
    # partly cut pairs carry their crossing; fully cut ones are not recorded
    partial = (got > 0) & (got < base)
    assert np.all(cuts.crack[partial] >= 0) and np.all(cuts.crack[got == 0] == -1)


def test_partial_cuts_follow_moved_fronts_as_the_definition_says():
    rng, X, h, surfaces, offsets, indices = _scene(1)
    source = np.repeat(np.arange(len(X)), np.diff(offsets))
    base = weight(np.linalg.norm(X[indices] - X[source], axis=1) / h[source])
    weights = base.copy()
    cuts = PairCuts.empty(len(indices))
    cut_pairs(CrackSet(surfaces), offsets, indices, X, X, h[source], h, weights, cuts)
    pairs = cuts.partial()
    assert len(pairs) > 30
    for surface in surfaces:  # the fronts move on (the surfaces stay as they were)
        surface.front = surface.front + rng.normal(0, 0.03, surface.front.shape)
    moved = CrackSet(surfaces)
    before, crack = weights.copy(), cuts.crack[pairs].copy()
    _refresh_partial(cuts, moved, pairs, source[pairs], indices, X, X, h[source[pairs]],
                     weights)
    lowered = 0
    for k, c in zip(pairs, crack, strict=True):
        i, j = source[k], indices[k]
        r = np.linalg.norm(X[j] - X[i]) / h[i]
        d_s = _distance_to_segments(cuts.point[k], surfaces[c].front_segments())
        expected = min(before[k], weight(r + (2 * d_s / (KAPPA * h[i])) ** 2))
        assert abs(weights[k] - expected) < 1e-12
        lowered += expected < before[k]
    assert lowered > 10


def test_stress_samples_are_the_mean_over_what_the_nearest_node_sees():
    rng, X, h, surfaces, offsets, indices = _scene(2)
    source = np.repeat(np.arange(len(X)), np.diff(offsets))

    class Nbr:  # the neighbourhood's CSR, with the pairs the cracks cut fully
        pass

    nbr = Nbr()
    nbr.offsets, nbr.indices = offsets, indices
    nbr.transparency_weight = weight(np.linalg.norm(X[indices] - X[source], axis=1) / h[source])
    cut_pairs(CrackSet(surfaces), offsets, indices, X, X, h[source], h,
              nbr.transparency_weight)
    stress = rng.normal(0, 1e4, (len(X), 6))
    points = rng.uniform(-0.45, 0.45, (300, 3))
    tree = cKDTree(X)
    got, anchor = sample_stress(tree, nbr, X, h, stress, points)
    for p, x in enumerate(points):
        a = int(tree.query(x)[1])
        row = slice(offsets[a], offsets[a + 1])
        seen = np.concatenate([[a], indices[row][nbr.transparency_weight[row] > 0]])
        w = weight(np.linalg.norm(X[seen] - x, axis=1) / h[seen])
        if w.sum() == 0:
            assert anchor[p] == -1
            continue
        assert anchor[p] == a
        np.testing.assert_allclose(got[p], w @ stress[seen] / w.sum(), rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("fan", [False, True])
def test_block_scan_and_hash_grid_find_the_same_candidates(monkeypatch, fan):
    rng = np.random.default_rng(3)
    surfaces = [_wavy_crack(rng, rng.uniform(-0.3, 0.3, 3), rng.normal(size=3), 0.2, 10)
                for _ in range(4)]
    if fan:  # a few large triangles (a new crack's first fan): their own grid
        big = rng.uniform(-0.4, 0.4, (2, 1, 3)) + rng.normal(size=(2, 3, 3)) * 0.15
        surfaces.append(CrackSurface(big))
    cracks = CrackSet(surfaces)
    assert len(cracks) <= sphere_index.BLOCK_SCAN
    points = rng.uniform(-0.5, 0.5, (400, 3))
    reach = rng.uniform(0.01, 0.2, len(points))
    offsets, cand, has = cracks.candidates(points, reach)  # few triangles: the block scan
    monkeypatch.setattr(sphere_index, "BLOCK_SCAN", 0)
    grid = CrackSet(surfaces)  # the same triangles through the hash grid(s)
    grid_offsets, grid_cand, grid_has = grid.candidates(points, reach)
    assert (len(grid._spheres._sizes()[1][0]) > 0) == fan  # the large apart only with a fan
    np.testing.assert_array_equal(offsets, grid_offsets)
    np.testing.assert_array_equal(cand, grid_cand)
    np.testing.assert_array_equal(has, grid_has)
    for p in range(len(points)):  # and both are the bounding-sphere test
        near = np.linalg.norm(cracks.centres - points[p], axis=1) <= reach[p] + cracks.radii
        np.testing.assert_array_equal(cand[offsets[p]:offsets[p + 1]], np.flatnonzero(near))
    assert has.sum() > 50


def _embedding(rng, m):
    counts = rng.integers(1, 5, m)
    offsets = np.zeros(m + 1, np.int64)
    np.cumsum(counts, out=offsets[1:])
    nnz = int(offsets[-1])
    return Embedding(offsets, rng.integers(0, 50, nnz).astype(np.int32), rng.random(nnz),
                     rng.random(nnz))


def test_appended_embeddings_and_cuts_grow_in_place_and_equal_concatenation():
    rng = np.random.default_rng(4)
    embedding = _embedding(rng, 5)
    cuts = PairCuts.empty(len(embedding.indices))
    offsets, indices = embedding.offsets.copy(), embedding.indices.copy()
    weights, raw = embedding.weight.copy(), embedding.raw.copy()
    buffers = []
    for _ in range(12):
        more = _embedding(rng, int(rng.integers(1, 6)))
        offsets = np.concatenate([offsets, more.offsets[1:] + offsets[-1]])
        indices = np.concatenate([indices, more.indices])
        weights, raw = np.concatenate([weights, more.weight]), np.concatenate([raw, more.raw])
        embedding = append_embedding(embedding, more)
        cuts.crack[:] = 7  # earlier pairs keep their values through a growth
        cuts.extend(len(more.indices))
        assert np.all(cuts.crack[-len(more.indices):] == -1)
        assert np.all(cuts.crack[:-len(more.indices)] == 7)
        buffers.append(embedding.indices.base is not None)
        np.testing.assert_array_equal(embedding.offsets, offsets)
        np.testing.assert_array_equal(embedding.indices, indices)
        np.testing.assert_array_equal(embedding.weight, weights)
        np.testing.assert_array_equal(embedding.raw, raw)
        np.testing.assert_array_equal(embedding.source(),
                                      np.repeat(np.arange(len(offsets) - 1), np.diff(offsets)))
    assert len(cuts.crack) == len(cuts.point) == len(indices)
    assert all(buffers)  # views of capacity buffers, not fresh copies every time


def test_fronts_propagated_together_move_as_each_alone():
    rng = np.random.default_rng(5)
    fronts, stresses, thresholds, spacings = [], [], [], []
    for closed, k in ((True, 9), (False, 6), (False, 1), (True, 14)):
        angle = np.linspace(0, 2 * np.pi, k, endpoint=not closed)
        nodes = np.stack([0.1 * np.cos(angle), 0.1 * np.sin(angle), np.zeros(k)], axis=1)
        front = CrackFront(nodes + rng.normal(0, 0.003, nodes.shape), closed, len(fronts))
        front.direction[::2] = rng.normal(0, 1, (len(front.direction[::2]), 3))
        fronts.append(front)
        stresses.append(np.tile([1e4, 2e4, 0, 0, 0, 3e3], (k, 1)) + rng.normal(0, 2e3, (k, 6)))
        thresholds.append(np.full(k, 5e3))
        spacings.append(np.full(k, 0.02))
    speeds, history, smoothing = [1e-6, 2e-6, 1e-6, 3e-6], [0.0, 0.5, 0.2, 1.0], \
        [0.02, 0.01, 0.02, 0.03]
    alone = [CrackFront(f.nodes.copy(), f.closed, f.crack, f.direction.copy()) for f in fronts]
    olds = propagate_all(fronts, np.concatenate(stresses), np.concatenate(thresholds), 1e-3,
                         speeds, history, np.concatenate(spacings), smoothing)
    for i, front in enumerate(alone):
        old = propagate(front, stresses[i], thresholds[i], 1e-3, speeds[i], history[i],
                        spacings[i], smoothing[i])
        np.testing.assert_array_equal(olds[i], old)
        np.testing.assert_array_equal(fronts[i].nodes, front.nodes)
        np.testing.assert_array_equal(fronts[i].direction, front.direction)
        np.testing.assert_array_equal(fronts[i].active, front.active)
        np.testing.assert_array_equal(fronts[i].travel, front.travel)
    assert any(np.abs(f.nodes - o).max() > 0 for f, o in zip(fronts, olds, strict=True))


def test_embedding_takes_every_covering_node_of_its_body_else_the_nearest():
    """The grid search of ``build_embedding`` against the definition, by brute force: a
    point's nodes are those of its body with |P − X_j| < h_j, in increasing order; a point
    no support reaches takes its body's nearest node."""
    rng = np.random.default_rng(6)
    X = rng.uniform(-0.5, 0.5, (300, 3))
    h = rng.uniform(0.1, 0.2, len(X))
    h[7] = 0.45  # one large support: the grid's cells are sized by it
    node_body = (X[:, 0] > 0).astype(np.int64)
    points = rng.uniform(-0.8, 0.8, (200, 3))  # some beyond every support: nearest node
    point_body = rng.integers(0, 2, len(points))
    got = build_embedding(points, point_body, X, h, node_body)
    distance = np.linalg.norm(points[:, None, :] - X[None, :, :], axis=2)
    same = node_body[None, :] == point_body[:, None]
    for p in range(len(points)):
        want = np.flatnonzero(same[p] & (distance[p] < h))
        if len(want) == 0:
            want = [np.flatnonzero(same[p])[np.argmin(distance[p][same[p]])]]
        np.testing.assert_array_equal(got.indices[got.offsets[p]:got.offsets[p + 1]], want)
    r = distance[got.source(), got.indices] / h[got.indices]
    assert np.any(np.diff(got.offsets) == 1)
    several = np.repeat(np.diff(got.offsets) > 1, np.diff(got.offsets))
    np.testing.assert_allclose(got.raw[several],
                               (1 - 6 * r**2 + 8 * r**3 - 3 * r**4)[several], atol=1e-12)
    total = np.bincount(got.source(), weights=got.weight)
    np.testing.assert_allclose(total, 1.0, rtol=1e-12)


def test_heaviest_part_of_each_point_by_brute_force():
    """``heaviest_parts`` (``fracture.surfel_parts``) against its definition: per point,
    the parts among its pairs of positive raw weight, and the one with the largest sum
    (the smallest label among equal sums)."""
    rng = np.random.default_rng(3)
    counts = rng.integers(0, 12, 500)
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    indices = rng.integers(0, 60, offsets[-1]).astype(np.int32)
    raw = np.round(rng.uniform(-0.3, 1.0, offsets[-1]) * 4) / 4  # zeros, negatives, ties
    labels = rng.integers(0, 4, 60).astype(np.int64)
    best, parts = np.empty(500, np.int64), np.empty(500, np.int64)
    mls_kernels.heaviest_parts(offsets, indices, raw, labels, best, parts)
    for p in range(500):
        k = np.arange(offsets[p], offsets[p + 1])
        k = k[raw[k] > 0]
        sums = {}
        for q in k:
            sums[labels[indices[q]]] = sums.get(labels[indices[q]], 0.0) + raw[q]
        assert parts[p] == len(sums)
        want = min(sums, key=lambda part: (-sums[part], part)) if sums else -1
        assert best[p] == want
    assert (parts > 1).sum() > 50 and (parts == 0).sum() > 5


def test_parted_pairs_by_brute_force():
    """``parted_pairs`` (``fracture.surfel_parts.follow_parted_nodes``) against its
    definition: each node's expansion X_j + u_j + (I + G_j)(P − X_j) places the point; the
    group of node g is the nodes placing it within the larger reach of the two; the heaviest
    group is kept (the first among equals), the rest of a point's weighted pairs dropped,
    and nothing where every place agrees with the heaviest node's."""
    rng = np.random.default_rng(7)
    n, m = 80, 400
    X = rng.uniform(-1, 1, (n, 3))
    G = rng.normal(size=(n, 3, 3)) * 0.3  # a smooth field would place every point alike
    u = rng.normal(size=(n, 3)) * 0.2
    u[rng.random(n) < 0.3] += 5.0  # nodes that flew off
    reach = rng.uniform(0.5, 1.0, n)
    counts = rng.integers(0, 8, m)
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    indices = rng.integers(0, n, offsets[-1]).astype(np.int32)
    weight = np.round(rng.uniform(-0.2, 1.0, offsets[-1]) * 4) / 4  # zeros, ties
    P = rng.uniform(-1, 1, (m, 3))
    drop = np.ones(offsets[-1], np.bool_)
    mls_kernels.parted_pairs(np.arange(m), offsets, indices, weight, P, X, u, G, reach, drop)
    parted = 0
    for p in range(m):
        k = np.arange(offsets[p], offsets[p + 1])
        j = indices[k]
        place = X[j] + u[j] + P[p] - X[j] + np.einsum("kab,kb->ka", G[j], P[p] - X[j])
        live = weight[k] > 0
        agree = (np.linalg.norm(place[:, None] - place[None], axis=2)
                 <= np.maximum(reach[j][:, None], reach[j][None]))
        want = np.zeros(len(k), bool)
        if live.any():
            heavy = int(np.flatnonzero(weight[k] == weight[k][live].max())[0])
            if not agree[heavy, live].all():
                mass = np.where(live, (agree & live[None]) @ weight[k], -1.0)
                best = int(np.argmax(mass))
                want = live & ~agree[best]
                parted += 1
        np.testing.assert_array_equal(drop[k], want)
    assert parted > 50
    some = np.arange(0, m, 2)  # only the points asked for
    again = np.ones(offsets[-1], np.bool_)
    mls_kernels.parted_pairs(some, offsets, indices, weight, P, X, u, G, reach, again)
    asked = np.isin(np.repeat(np.arange(m), counts), some)
    np.testing.assert_array_equal(again[asked], drop[asked])
    assert again[~asked].all()


def test_segment_tests_read_the_same_radius_per_node_as_per_pair():
    """A surfel pair's support radius is its node's: read from the node (h_of_neighbour,
    no pair-sized copy) the weights, cuts and lowered rows are the same to the bit."""
    from phyxel.mls.transparency import _segment_tests

    rng, X, h, surfaces, _, _ = _scene(3)
    h = h * rng.uniform(0.8, 1.2, len(X))  # radii differ from node to node
    points = rng.uniform(-0.45, 0.45, (400, 3))
    embedding = build_embedding(points, np.zeros(400, np.int64), X, h, np.zeros(len(X), np.int64))
    cracks = CrackSet(surfaces)
    rows = np.arange(400)
    reach = np.full(400, float(h.max()))
    answers = []
    for h_pair, by_node in ((h[embedding.indices], False), (h, True)):
        raw, cuts = embedding.raw.copy(), PairCuts.empty(len(embedding.indices))
        lowered = _segment_tests(embedding.offsets, embedding.indices, rows, points, X, h_pair,
                                 cracks, reach, raw, cuts.crack, cuts.point, by_node)
        answers.append((raw, cuts.crack, cuts.point, lowered))
    for a, b in zip(*answers, strict=True):
        np.testing.assert_array_equal(a, b)
    assert answers[0][3].sum() > 20  # the cracks cut some surfels' pairs


def test_a_node_point_smoothed_from_itself_equals_the_tree_anchor():
    rng, X, h, surfaces, offsets, indices = _scene(4)
    source = np.repeat(np.arange(len(X)), np.diff(offsets))

    class Nbr:
        pass

    nbr = Nbr()
    nbr.offsets, nbr.indices = offsets, indices
    nbr.transparency_weight = weight(np.linalg.norm(X[indices] - X[source], axis=1) / h[source])
    stress = rng.normal(0, 1e4, (len(X), 6))
    rows = rng.choice(len(X), 120, replace=False)
    tree = cKDTree(X)
    by_tree = sample_stress(tree, nbr, X, h, stress, X[rows])
    given = sample_stress(tree, nbr, X, h, stress, X[rows], rows)
    for a, b in zip(by_tree, given, strict=True):
        np.testing.assert_array_equal(a, b)


def test_stress_bounds_and_front_centres_equal_numpy_to_the_bit():
    from phyxel.fracture import _kernels

    rng = np.random.default_rng(5)
    stress = rng.normal(0, 1e4, (300, 6))
    bound = np.empty(300)
    _kernels.stress_bounds(stress, bound)
    np.testing.assert_array_equal(
        bound, np.sqrt((stress[:, :3] ** 2).sum(1) + 2 * (stress[:, 3:] ** 2).sum(1)))
    sizes = np.array([1, 3, 8, 9, 40, 257])  # fronts of one node to more than numpy's blocks
    nodes = rng.normal(size=(int(sizes.sum()), 3)) * 10 ** rng.uniform(-3, 1, (int(sizes.sum()), 1))
    centre = np.empty_like(nodes)
    _kernels.front_centres(nodes, sizes, centre)
    start = np.concatenate([[0], np.cumsum(sizes)])
    for a, b in zip(start[:-1], start[1:], strict=True):
        np.testing.assert_array_equal(centre[a:b], np.broadcast_to(nodes[a:b].mean(axis=0),
                                                                   (b - a, 3)))
