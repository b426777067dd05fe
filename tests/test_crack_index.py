"""The kept index of every crack's triangles (``fracture.crack_index``) answers candidate
searches as a ``CrackSet`` built afresh from the surfaces does, as the cracks grow by
appends, across its rebuilds, and after a merge moves one crack's triangles to another."""

import numpy as np
import pytest

from phyxel.fracture import crack_index
from phyxel.fracture.crack_index import CrackIndex
from phyxel.fracture.surface import CrackSet, CrackSurface


def _keyed(triangles, crack, offsets, indices, row):
    """The candidates of one row as a sorted list of (crack, triangle coordinates)."""
    rows = indices[offsets[row]:offsets[row + 1]]
    return sorted((int(crack[k]), tuple(np.round(triangles[k].ravel(), 12))) for k in rows)


def _check(index: CrackIndex, surfaces, rng):
    reference = CrackSet(surfaces)
    assert len(index) == len(reference)
    points = rng.uniform(-0.1, 1.1, (40, 3))
    radius = rng.uniform(0.01, 0.2, 40)
    offsets, indices, has = index.candidates(points, radius)
    ref_offsets, ref_indices, ref_has = reference.candidates(points, radius)
    np.testing.assert_array_equal(has, ref_has)
    for row in range(len(points)):
        rows = indices[offsets[row]:offsets[row + 1]]
        assert np.all(np.diff(rows) > 0)  # increasing, as the kernels expect
        assert _keyed(index.triangles, index.crack, offsets, indices, row) == \
            _keyed(reference.triangles, reference.crack, ref_offsets, ref_indices, row)


def _patch(rng, count):
    """count small triangles about a random centre."""
    centre = rng.uniform(0.0, 1.0, 3)
    return centre + rng.normal(0.0, 0.02, (count, 3, 3))


@pytest.mark.parametrize("block_scan", [64, 2048])
def test_index_matches_a_fresh_crack_set_through_growth_rebuilds_and_merges(monkeypatch,
                                                                           block_scan):
    monkeypatch.setattr(crack_index, "BLOCK_SCAN", block_scan)
    rng = np.random.default_rng(3)
    surfaces = [CrackSurface(np.zeros((0, 3, 3))) for _ in range(3)]
    index = CrackIndex()
    for update in range(30):
        if update % 7 == 3:  # a new crack
            surfaces.append(CrackSurface(np.zeros((0, 3, 3))))
        for s in rng.choice(len(surfaces), size=2, replace=False):
            surfaces[s].extend(_patch(rng, int(rng.integers(1, 40))))
        if update == 17:  # a merge (stage._join): crack 1's triangles become crack 0's
            surfaces[0].extend(surfaces[1].triangles)
            surfaces[1].triangles = np.zeros((0, 3, 3))
        index.sync(surfaces)
        _check(index, surfaces, rng)
    assert len(index) > block_scan or block_scan == 2048


def test_a_surface_grows_in_place_and_earlier_views_keep_their_rows():
    rng = np.random.default_rng(5)
    surface = CrackSurface(_patch(rng, 3))
    added = [surface.triangles.copy()]
    views = []
    for count in (1, 70, 5, 200, 2):
        views.append(surface.triangles)
        added.append(_patch(rng, count))
        surface.extend(added[-1])
    np.testing.assert_array_equal(surface.triangles, np.concatenate(added))
    for view in views:  # what a reader took before an append is unchanged
        np.testing.assert_array_equal(view, np.concatenate(added)[:len(view)])
    surface.triangles = np.zeros((0, 3, 3))  # reassigned (a merge's dropped crack)
    surface.extend(added[1])
    np.testing.assert_array_equal(surface.triangles, added[1])


def test_empty_index_has_no_candidates():
    index = CrackIndex().sync([])
    offsets, indices, has = index.candidates(np.zeros((3, 3)), 1.0)
    assert len(index) == 0 and offsets.tolist() == [0, 0, 0, 0] and len(indices) == 0
    assert not has.any()


def test_every_crack_takes_the_segments_of_its_own_fronts_in_order():
    from phyxel.fracture.front import CrackFront
    from phyxel.fracture.surface import set_crack_fronts

    rng = np.random.default_rng(2)
    fronts = [CrackFront(rng.normal(size=(k, 3)), closed=closed, crack=crack)
              for k, closed, crack in [(5, True, 2), (1, False, 0), (4, False, 2), (2, True, 0),
                                       (1, True, 3), (7, False, 2), (3, True, 0)]]
    surfaces = [CrackSurface(np.zeros((0, 3, 3))) for _ in range(5)]
    set_crack_fronts(surfaces, fronts)
    for crack, surface in enumerate(surfaces):
        mine = [f for f in fronts if f.crack == crack]
        expected = [np.stack([f.nodes, np.roll(f.nodes, -1, axis=0)], axis=1) if f.closed
                    and len(f.nodes) > 1 else np.stack([f.nodes[:-1], f.nodes[1:]], axis=1)
                    if len(f.nodes) > 1 else np.stack([f.nodes, f.nodes], axis=1) for f in mine]
        expected = np.concatenate(expected) if expected else np.zeros((0, 2, 3))
        np.testing.assert_array_equal(surface.front_segments(), expected)
        for f in mine:  # each front's polyline as a surface's own front gives it
            own = CrackSurface(np.zeros((0, 3, 3)), f.nodes, f.closed).front_segments()
            assert any(np.array_equal(own, expected[i:i + len(own)])
                       for i in range(len(expected) - len(own) + 1))
    assert len(surfaces[1].front_segments()) == 0 and len(surfaces[3].front_segments()) == 1
    set_crack_fronts(surfaces, [])  # every front gone: no segments anywhere
    assert all(s.front_segments().shape == (0, 2, 3) for s in surfaces)
