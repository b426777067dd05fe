"""Surfel re-cuts deferred until the surfels are read.

A surfel follows only the nodes it sees (Pauly et al. 2005, Fig. 4), so the crack surfaces
must cut its embedding. But surfels carry no mass and no force: nothing in a time step reads
their embedding. Re-cutting them at every fracture update re-tested each surfel near a front
about twenty times while the front passed it, a quarter node spacing at a time, and was half
of the update's cost. So the fracture stage only records the triangles it swept
(``PendingCuts``), and ``settle_surfel_cuts`` cuts the embeddings against all of them at once
when something reads the surfels: a frame's output, a re-reference, a rebuild after
resampling, a prescribed crack.

The weights are those of the current cracks either way: a surfel pair that crosses the
triangles is weighted with d_s from the fronts as they are now (Organ et al. 1996), and the
pairs cut partly before follow the fronts through their recorded crossings. (Cutting at every
update kept the smallest weight a pair ever had, which differs only where a front came back
towards a crossing.) The node pairs, which carry the forces, are still cut at every update.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from phyxel.fracture.surface import CrackSet
from phyxel.fracture.surfel_parts import follow_one_part, follow_parted_nodes
from phyxel.fracture.surfel_split import split_cut_surfels
from phyxel.fracture.surfels import visibility_points
from phyxel.mls import _kernels as mls_kernels
from phyxel.mls.embedding import nodes_near
from phyxel.mls.transparency import cut_embedding

__all__ = ["PendingCuts", "near_nodes", "settle_surfel_cuts"]


@dataclass
class PendingCuts:
    """The crack triangles swept since the surfels were last cut, with their cracks."""

    triangles: list[np.ndarray] = field(default_factory=list)
    cracks: list[np.ndarray] = field(default_factory=list)
    moved: bool = False
    """The fronts changed since (the partly cut pairs must follow them)."""

    def __bool__(self) -> bool:
        return self.moved

    def add(self, triangles: list[np.ndarray], cracks: list[np.ndarray]) -> None:
        self.triangles.extend(triangles)
        self.cracks.extend(cracks)
        self.moved = True

    def rename(self, drop: int, keep: int) -> None:
        """Crack ``drop`` merged into crack ``keep``: its triangles now follow keep's fronts."""
        for cracks in self.cracks:
            cracks[cracks == drop] = keep

    def take(self) -> tuple[np.ndarray, np.ndarray]:
        """All recorded triangles (t, 3, 3) and cracks (t,), and forget them."""
        triangles = np.concatenate(self.triangles or [np.zeros((0, 3, 3))])
        cracks = np.concatenate(self.cracks or [np.zeros(0, np.int32)]).astype(np.int32)
        self.triangles, self.cracks, self.moved = [], [], False
        return triangles, cracks


def near_nodes(world, centres: list[np.ndarray], swept: CrackSet,
               more: list[np.ndarray] | None = None):
    """(n,) bool the nodes within a support radius and a triangle's reach of the points
    ``centres`` (one query point per cell of half a support radius: the changes are dense
    and local); with ``more`` points, also the mask of the nodes near those or the centres,
    from the same query."""
    nodes = world.nodes
    groups = [np.concatenate(c) if c else np.zeros((0, 3))
              for c in ([c for c in centres if len(c)], [m for m in more or [] if len(m)])]
    masks = [np.zeros(nodes.count, bool), np.zeros(nodes.count, bool)]
    if len(groups[0]) + len(groups[1]):
        cell = 0.5 * float(nodes.support_radius.max())
        keys = np.floor(np.concatenate(groups) / cell).astype(np.int64)
        extra = np.repeat([0, 1], [len(groups[0]), len(groups[1])])
        keys, extra = _unique_cells(keys, extra)  # (cell, from ``more``)
        points = (keys + 0.5) * cell
        radius = float(nodes.support_radius.max()) + swept.reach + 0.87 * cell
        masks[1], masks[0] = nodes_near(nodes.rest_position, points, radius, extra)
    return masks[0] if more is None else (masks[0], masks[1])


def _unique_cells(keys: np.ndarray, extra: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct rows (cell (3,) int64, flag 0/1) in lexicographic order, as
    ``np.unique(axis=0)`` gives them, through one int64 code per row (much faster)."""
    low = keys.min(axis=0)
    local = keys - low
    span = local.max(axis=0) + 1
    code = np.unique(((local[:, 0] * span[1] + local[:, 1]) * span[2] + local[:, 2]) * 2
                     + extra)
    flag, rest = code % 2, code // 2
    cells = np.column_stack([rest // (span[1] * span[2]), (rest // span[2]) % span[1],
                             rest % span[2]]) + low
    return cells, flag


def settle_surfel_cuts(world) -> None:
    """Cut the surfel embeddings by the triangles swept since the last call (nothing to cut
    when the cracks did not change): every surfel embedded in a node within reach of one is tested,
    and the partly cut surfel pairs follow the fronts; the outer surfels among them whose disc
    a crack cuts get a copy across it (``surfel_split``); then every surfel follows one part
    (``surfel_parts``). At every call, the surfels leave the nodes that parted from them
    (``surfel_parts.follow_parted_nodes``)."""
    if world.pending_cuts:
        _settle(world)
    follow_parted_nodes(world)


def _settle(world) -> None:
    world.parted_key = None  # the weights change
    triangles, cracks = world.pending_cuts.take()
    swept = CrackSet(world.crack_surfaces, triangles, cracks)
    nodes, surfels, embedding = world.nodes, world.surfels, world.embedding
    tested = near_nodes(world, [swept.centres], swept)
    seen = np.zeros(surfels.count, bool)
    mls_kernels.rows_with_any(embedding.offsets, embedding.indices, tested, seen)
    copies = split_cut_surfels(world, np.flatnonzero(seen))
    cut_embedding(world.embedding, lambda r: visibility_points(surfels, r), nodes.rest_position,
                  nodes.support_radius, swept, only=np.concatenate([np.flatnonzero(seen), copies]),
                  cuts=world.surfel_cuts)
    follow_one_part(world)
