"""Simulation nodes from a balanced octree (Pauly et al. 2005, §4).

The volume of a shape is sampled adaptively: dense near the boundary, coarse inside.

1. **Octree.** The bounding cube of the shape (its longest extent, enlarged by a quarter of the
   finest cell on each side) is refined recursively wherever a cell meets the surface
   (|signed distance at the centre| ≤ half the cell diagonal, exact because the signed
   distance is 1-Lipschitz) down to ``level``: the finest cells have edge ``cube / 2^level``.
   The tree is then 2:1 balanced: face-adjacent leaves differ by at most one level.
2. **Nodes.** One node per leaf whose centre is inside the solid (§4: "a sample point at each
   octree cell center that lies within V"). A leaf cut by the surface also gets a node when
   more than half of it is inside even though its centre is not, placed at its deepest inside
   sub-sample; this keeps walls thinner than a cell sampled.
3. **Repulsion.** A few iterations push nodes apart from their nearest neighbours, each node
   clamped inside its own cell; a move that would leave the solid is undone (§4).
4. **Volume.** Each node gets its leaf-cell volume times the fraction of the cell inside the
   solid (``SUBSAMPLES``³ stratified sub-samples per cut cell); cut cells without a node give
   their inside volume to the nearest node. The volumes are finally scaled so their sum is the
   exact volume of the shape (DESIGN.md "Mass": mass = density × volume, not 4/3 π h³ ρ).
5. **Support radius.** h_i = 2 × the largest distance from node i to the nodes of its
   face-adjacent leaves, across level jumps too (§4, "twice the maximum distance to the
   samples in all adjacent cells", read as face-adjacent: about 30 neighbours inside).
   Nodes whose moment matrix A_i = Σ_j ω(|X_ij|/h_i) X_ij X_ijᵀ, ω(r) = 1 - 6r² + 8r³ - 3r⁴,
   has fewer than ``MIN_NEIGHBORS`` neighbours or a condition number ≥ ``MAX_CONDITION``
   get h_i enlarged by ``SUPPORT_GROWTH`` until it is well conditioned (§2: the moment matrix
   must be invertible).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from phyxel.geometry.shapes import Shape

__all__ = [
    "VolumeSamples",
    "build_octree",
    "moment_condition",
    "neighbor_count",
    "sample_volume",
]

SUBSAMPLES = 3
"""Sub-samples per axis used to estimate the inside fraction of a cell cut by the surface."""

MIN_NEIGHBORS = 12
"""Fewest neighbours within h_i a node may have."""

MAX_NEIGHBORS = 40
"""Most neighbours a node's support may hold: h_i is capped at the distance to its
MAX_NEIGHBORS-th nearest node. The face-adjacency rule alone gives ~30 in uniform regions but
70 to 1,800 at 2:1 level jumps, where a coarse support spans the dense fine band."""

MAX_CONDITION = 1.0e3
"""Largest condition number of a node's moment matrix."""

SUPPORT_GROWTH = 1.25
"""Factor by which a badly conditioned node's support radius grows per round."""

REPULSION_NEIGHBORS = 12
"""Nearest nodes that push a node during repulsion."""

REPULSION_REACH = 1.5
"""Nodes repel within this × their (mean) cell size."""

_CHILD = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], np.int64)
_FACE = np.array(
    [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], np.int64
)
_MAX_LEVEL = 16


@dataclass(frozen=True)
class VolumeSamples:
    """Simulation nodes of a solid, in the body frame.

    position : (n, 3) float64, node rest positions [m]
    volume : (n,) float64, node volumes [m³]; they sum to the shape's volume
    support_radius : (n,) float64, h_i [m]
    cell_size : (n,) float64, edge length of the octree leaf holding the node [m]
    """

    position: np.ndarray
    volume: np.ndarray
    support_radius: np.ndarray
    cell_size: np.ndarray

    @property
    def count(self) -> int:
        """Number of nodes n."""
        return int(self.position.shape[0])


@dataclass(frozen=True)
class _Leaves:
    """Leaves of a balanced octree over the cube [origin, origin + side]³.

    origin : (3,) float64, lowest corner of the cube [m]; side : its edge length [m]
    level : (m,) int64, level of each leaf (edge ``side / 2^level``)
    ijk : (m, 3) int64, integer position of each leaf on its level's grid
    """

    origin: np.ndarray
    side: float
    level: np.ndarray
    ijk: np.ndarray

    @property
    def size(self) -> np.ndarray:
        """(m,) float64, leaf edge lengths [m]."""
        return self.side / (2.0 ** self.level)

    @property
    def centre(self) -> np.ndarray:
        """(m, 3) float64, leaf centres [m]."""
        return self.origin + (self.ijk + 0.5) * self.size[:, None]


def sample_volume(
    shape: Shape,
    level: int,
    rng: np.random.Generator,
    repulsion_iterations: int = 4,
) -> VolumeSamples:
    """Sample the volume of ``shape`` with simulation nodes (Pauly et al. 2005, §4).

    shape : the solid, in its body frame
    level : finest octree level L; the finest cell is cube / 2^L. A fractional L refines to
        ⌈L⌉ levels in a cube enlarged by 2^(⌈L⌉ - L), so the finest cell is still cube / 2^L
    rng : the only source of randomness (sub-sample jitter); same seed, same nodes
    repulsion_iterations : rounds of point repulsion
    """
    level = float(level)
    if not 0 <= level <= _MAX_LEVEL:
        raise ValueError(f"octree level must be in 0..{_MAX_LEVEL}, got {level}")
    leaves = build_octree(shape, level)
    node_leaf, position, raw_volume = _place_nodes(shape, leaves, rng)
    cell_size = leaves.size[node_leaf]
    cell_lo = leaves.origin + leaves.ijk[node_leaf] * cell_size[:, None]
    if repulsion_iterations > 0:
        distance = shape.signed_distance(position)
        inward = _inward_normal(shape, position, distance, cell_size)
        for _ in range(int(repulsion_iterations)):
            position, distance = _repel(shape, position, distance, inward, cell_lo, cell_size)
    volume = raw_volume * (shape.volume / raw_volume.sum())
    support_radius = _adjacent_support(leaves, node_leaf, position)
    support_radius = _cap_support(position, support_radius)
    support_radius = _condition_support(position, support_radius, cell_size)
    return VolumeSamples(position, volume, support_radius, cell_size)


# ---------------------------------------------------------------------------------------------
# octree


def _key(ijk: np.ndarray, level: int) -> np.ndarray:
    return (ijk[..., 0] << (2 * level)) | (ijk[..., 1] << level) | ijk[..., 2]


def _decode(key: np.ndarray, level: int) -> np.ndarray:
    mask = (1 << level) - 1
    return np.stack([key >> (2 * level), (key >> level) & mask, key & mask], axis=-1)


def _children(ijk: np.ndarray) -> np.ndarray:
    return (2 * ijk[:, None, :] + _CHILD[None]).reshape(-1, 3)


def build_octree(shape: Shape, level: float) -> _Leaves:
    """Leaves of the 2:1-balanced octree refined where cells meet the surface of ``shape``.

    The finest cells have edge ``cube / 2^level``; a fractional ``level`` refines to
    ⌈level⌉ levels in a root cube enlarged by 2^(⌈level⌉ - level).
    """
    bounds = np.asarray(shape.bounds, dtype=np.float64)
    extent = float(np.max(bounds[1] - bounds[0]))
    depth = int(np.ceil(level - 1e-9))
    side = extent * (1.0 + 2.0 ** -(level + 1)) * 2.0 ** (depth - level)
    level = depth
    origin = 0.5 * (bounds[0] + bounds[1]) - 0.5 * side
    # refinement: split every cell that meets the surface
    keys = [np.zeros(1, np.int64)]
    ijk = np.zeros((1, 3), np.int64)
    for current in range(level):
        size = side / 2.0**current
        distance = shape.signed_distance(origin + (ijk + 0.5) * size)
        split = np.abs(distance) <= 0.5 * np.sqrt(3.0) * size * (1.0 + 1e-9)
        ijk = _children(ijk[split])
        keys.append(np.sort(_key(ijk, current + 1)))
    _balance(keys, level)
    # leaves: nodes whose children do not exist
    leaf_level, leaf_ijk = [], []
    for current in range(level + 1):
        ijk = _decode(keys[current], current)
        if current < level:
            first_child = _key(2 * ijk, current + 1)
            ijk = ijk[~_member(first_child, keys[current + 1])]
        leaf_ijk.append(ijk)
        leaf_level.append(np.full(len(ijk), current, np.int64))
    return _Leaves(origin, side, np.concatenate(leaf_level), np.concatenate(leaf_ijk))


def _member(query: np.ndarray, sorted_keys: np.ndarray) -> np.ndarray:
    """(q,) bool: which of ``query`` occur in the sorted array ``sorted_keys``."""
    if len(sorted_keys) == 0:
        return np.zeros(len(query), np.bool_)
    at = np.minimum(np.searchsorted(sorted_keys, query), len(sorted_keys) - 1)
    return sorted_keys[at] == query


def _balance(keys: list[np.ndarray], level: int) -> None:
    """Make the tree 2:1 balanced in place (``keys[l]``: sorted keys of existing nodes).

    From the finest level up: every node's face neighbours must have an existing parent, so
    no leaf borders one more than a level coarser. Missing cells are created by splitting
    their ancestors (all eight children at a time).
    """
    for current in range(level, 1, -1):
        n = 1 << current
        neighbor = (_decode(keys[current], current)[:, None, :] + _FACE[None]).reshape(-1, 3)
        neighbor = neighbor[np.all((neighbor >= 0) & (neighbor < n), axis=1)]
        required = np.unique(_key(neighbor // 2, current - 1))
        missing = required[~_member(required, keys[current - 1])]
        depth = current - 1
        while len(missing) and depth > 0:
            parent = np.unique(_decode(missing, depth) // 2, axis=0)
            keys[depth] = np.union1d(keys[depth], _key(_children(parent), depth))
            parent_key = _key(parent, depth - 1)
            missing = parent_key[~_member(parent_key, keys[depth - 1])]
            depth -= 1


# ---------------------------------------------------------------------------------------------
# nodes and volumes


def _place_nodes(shape: Shape, leaves: _Leaves, rng: np.random.Generator):
    """Nodes of the leaves: (leaf index (n,) int64, position (n, 3) [m], raw volume (n,) [m³])."""
    centre = leaves.centre
    size = leaves.size
    distance = shape.signed_distance(centre)
    half_diagonal = 0.5 * np.sqrt(3.0) * size
    fraction = (distance < -half_diagonal).astype(np.float64)
    cut = np.flatnonzero(np.abs(distance) <= half_diagonal)
    position = centre.copy()
    has_node = distance < 0.0
    orphan_point = np.empty((0, 3))
    orphan_volume = np.empty(0)
    if len(cut):
        s = SUBSAMPLES
        grid = np.stack(np.meshgrid(*(np.arange(s),) * 3, indexing="ij"), -1).reshape(-1, 3)
        offset = (grid[None] + rng.random((len(cut), s**3, 3))) / s - 0.5
        sub = centre[cut, None, :] + offset * size[cut, None, None]
        sub_distance = shape.signed_distance(sub.reshape(-1, 3)).reshape(len(cut), s**3)
        inside = sub_distance < 0.0
        cut_fraction = inside.mean(axis=1)
        centre_in = distance[cut] < 0.0
        # a node at the centre owns at least a sliver of its cell
        fraction[cut] = np.where(centre_in, np.maximum(cut_fraction, 0.5 / s**3), cut_fraction)
        mostly_in = ~centre_in & (cut_fraction > 0.5)
        deepest = np.argmin(sub_distance, axis=1)
        chosen = cut[mostly_in]
        position[chosen] = sub[mostly_in, deepest[mostly_in]]
        has_node[chosen] = True
        orphan = ~centre_in & ~mostly_in & (cut_fraction > 0.0)
        orphan_point = sub[orphan, deepest[orphan]]
        orphan_volume = cut_fraction[orphan] * size[cut[orphan]] ** 3
    node_leaf = np.flatnonzero(has_node)
    if len(node_leaf) == 0:
        raise ValueError(
            f"no octree cell of {shape!r} has its centre inside the solid at this level; "
            "raise the body's resolution (octree level) or enlarge its thinnest part"
        )
    position = position[node_leaf]
    volume = fraction[node_leaf] * size[node_leaf] ** 3
    if len(orphan_volume):
        _, nearest = cKDTree(position).query(orphan_point)
        volume += np.bincount(nearest, weights=orphan_volume, minlength=len(volume))
    return node_leaf, position, volume


def _inward_normal(shape: Shape, position, distance, cell_size) -> np.ndarray:
    """(n, 3) float64, unit inward normals (-∇ signed distance, central differences) for
    nodes within reach of the boundary; zero elsewhere."""
    inward = np.zeros_like(position)
    near = np.flatnonzero(-distance < 0.75 * REPULSION_REACH * cell_size)
    if len(near) == 0:
        return inward
    step = 1e-3 * cell_size[near, None, None] * np.eye(3)[None]
    p = position[near, None, :]
    sample = np.concatenate([p + step, p - step], axis=1).reshape(-1, 3)
    value = shape.signed_distance(sample).reshape(len(near), 2, 3)
    gradient = value[:, 0] - value[:, 1]
    length = np.linalg.norm(gradient, axis=1, keepdims=True)
    inward[near] = np.where(length > 0.0, -gradient / np.maximum(length, 1e-300), 0.0)
    return inward


def _repel(shape: Shape, position, distance, inward, cell_lo, cell_size):
    """One round of point repulsion, clamped to each node's cell and undone outside the solid.

    Node i is pushed by its nearest nodes j closer than ρ_ij = REPULSION_REACH (s_i + s_j) / 2
    (s: cell sizes) with strength (1 - d_ij/ρ_ij)², and by its mirror image across the
    boundary (at 2 |signed distance| along the inward normal) so that nodes near the surface
    keep the interior spacing instead of drifting outward. The step is at most a quarter of
    the node's cell. Returns the new positions and their signed distances.
    """
    n = len(position)
    if n < 2:
        return position, distance
    k = min(REPULSION_NEIGHBORS, n - 1)
    gap, index = cKDTree(position).query(position, k=k + 1)
    gap, index = gap[:, 1:], index[:, 1:]
    reach = 0.5 * REPULSION_REACH * (cell_size[:, None] + cell_size[index])
    strength = np.clip(1.0 - gap / reach, 0.0, None) ** 2
    away = (position[:, None, :] - position[index]) / np.maximum(gap, 1e-300)[..., None]
    push = np.einsum("nk,nkj->nj", strength, away)
    mirror = np.clip(1.0 - 2.0 * np.abs(distance) / (REPULSION_REACH * cell_size), 0.0, None)
    push += mirror[:, None] ** 2 * inward
    step = 0.5 * cell_size[:, None] * push
    length = np.linalg.norm(step, axis=1)
    limit = 0.25 * cell_size
    step *= np.minimum(1.0, limit / np.maximum(length, 1e-300))[:, None]
    margin = 0.05 * cell_size[:, None]
    target = np.clip(position + step, cell_lo + margin, cell_lo + cell_size[:, None] - margin)
    moved = np.flatnonzero(np.any(target != position, axis=1))
    position = position.copy()
    distance = distance.copy()
    if len(moved):
        moved_distance = shape.signed_distance(target[moved])
        ok = moved_distance < 0.0
        position[moved[ok]] = target[moved[ok]]
        distance[moved[ok]] = moved_distance[ok]
    return position, distance


# ---------------------------------------------------------------------------------------------
# support radius


def _adjacent_support(leaves: _Leaves, node_leaf: np.ndarray, position: np.ndarray):
    """(n,) float64, h_i = 2 × the largest distance to nodes of face-adjacent leaves [m]."""
    level_offset = np.array([((8**lv) - 1) // 7 for lv in range(_MAX_LEVEL + 2)], np.int64)

    def global_key(ijk, lv):
        # unique over all levels: key within the level plus the count of coarser cells
        key = np.empty(len(lv), np.int64)
        for value in np.unique(lv):
            at = lv == value
            key[at] = _key(ijk[at], int(value)) + level_offset[value]
        return key

    leaf_key = global_key(leaves.ijk, leaves.level)
    order = np.argsort(leaf_key)
    sorted_key = leaf_key[order]
    node_of_leaf = np.full(len(leaves.level), -1, np.int64)
    node_of_leaf[node_leaf] = np.arange(len(node_leaf))

    def lookup(ijk, lv):
        key = global_key(ijk, lv)
        at = np.minimum(np.searchsorted(sorted_key, key), len(sorted_key) - 1)
        return np.where(sorted_key[at] == key, order[at], -1)

    node_level = leaves.level[node_leaf]
    node_ijk = leaves.ijk[node_leaf]
    first, second = [], []
    for direction in _FACE:
        ijk = node_ijk + direction
        valid = np.all((ijk >= 0) & (ijk < (1 << node_level)[:, None]), axis=1)
        source = np.flatnonzero(valid)
        ijk, lv = ijk[valid], node_level[valid]
        leaf = lookup(ijk, lv)
        coarser = (leaf < 0) & (lv > 0)
        leaf[coarser] = lookup(ijk[coarser] // 2, lv[coarser] - 1)
        neighbor = np.where(leaf >= 0, node_of_leaf[np.maximum(leaf, 0)], -1)
        keep = neighbor >= 0
        first.append(source[keep])
        second.append(neighbor[keep])
    first, second = np.concatenate(first), np.concatenate(second)
    distance = np.linalg.norm(position[first] - position[second], axis=1)
    largest = np.zeros(len(position))
    np.maximum.at(largest, first, distance)
    np.maximum.at(largest, second, distance)
    return 2.0 * largest


def _weight(r: np.ndarray) -> np.ndarray:
    """ω(r) = 1 - 6r² + 8r³ - 3r⁴ for r ≤ 1, else 0 (Müller et al. 2004; DESIGN.md)."""
    r = np.minimum(r, 1.0)
    return 1.0 - 6.0 * r**2 + 8.0 * r**3 - 3.0 * r**4


def _moment_statistics(position, support_radius, rows=None, tree=None):
    """Neighbour count within h_i and condition number of A_i for the nodes ``rows``."""
    position = np.asarray(position, dtype=np.float64)
    support_radius = np.asarray(support_radius, dtype=np.float64)
    n = len(position)
    rows = np.arange(n) if rows is None else np.asarray(rows)
    tree = cKDTree(position) if tree is None else tree
    count = np.zeros(len(rows), np.int64)
    condition = np.full(len(rows), np.inf)
    pending = np.arange(len(rows))
    k = min(48, n)
    while len(pending):
        query = rows[pending]
        distance, index = tree.query(position[query], k=k)
        distance = distance.reshape(len(query), k)
        index = index.reshape(len(query), k)
        h = support_radius[query][:, None]
        inside = (distance < h) & (index != query[:, None])
        saturated = (distance[:, -1] < h[:, 0]) & (k < n)
        done = ~saturated
        rows_done = pending[done]
        X = position[np.minimum(index[done], n - 1)] - position[query[done]][:, None, :]
        w = np.where(inside[done], _weight(distance[done] / h[done]), 0.0)
        moment = np.einsum("nk,nka,nkb->nab", w, X, X)
        eigen = np.linalg.eigvalsh(moment)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(eigen[:, 0] > 0.0, eigen[:, 2] / eigen[:, 0], np.inf)
        count[rows_done] = inside[done].sum(axis=1)
        condition[rows_done] = ratio
        pending = pending[saturated]
        k = min(2 * k, n)
    return count, condition


def moment_condition(position, support_radius) -> np.ndarray:
    """(n,) float64, condition number of each node's moment matrix (inf if singular).

    position : (n, 3) float64 [m]; support_radius : (n,) float64 [m].
    A_i = Σ_{j≠i, |X_ij|<h_i} ω(|X_ij|/h_i) X_ij X_ijᵀ (Pauly et al. 2005, §2).
    """
    return _moment_statistics(position, support_radius)[1]


def neighbor_count(position, support_radius) -> np.ndarray:
    """(n,) int64, number of other nodes j with |X_ij| < h_i."""
    return _moment_statistics(position, support_radius)[0]


def _cap_support(position, support_radius) -> np.ndarray:
    """h_i ← min(h_i, distance to the MAX_NEIGHBORS-th nearest node)."""
    if len(position) <= MAX_NEIGHBORS:
        return support_radius
    distance, _ = cKDTree(position).query(position, k=MAX_NEIGHBORS + 1)
    return np.minimum(support_radius, distance[:, -1])


def _condition_support(position, support_radius, cell_size) -> np.ndarray:
    """Enlarge h_i until every node has MIN_NEIGHBORS neighbours and cond(A_i) < MAX_CONDITION."""
    h = np.where(support_radius > 0.0, support_radius, 2.0 * cell_size)
    tree = cKDTree(position)
    rows = np.arange(len(position))
    for _ in range(64):
        count, condition = _moment_statistics(position, h, rows, tree)
        bad = (count < MIN_NEIGHBORS) | ~(condition < MAX_CONDITION)
        if not np.any(bad) or len(position) <= MIN_NEIGHBORS:
            break
        rows = rows[bad]
        h[rows] *= SUPPORT_GROWTH
    return h
