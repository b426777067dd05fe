"""A rest-space grid of the surfels, for the contact surface planes of nodes.

The contact stage asks, for the nodes near each crack update, for the planes of the surfels of
their body within SURFEL_SEARCH node spacings (``topology._surface_planes``). Building search trees
over the surfels at every call cost 0.19 s with the paper's 250k surfels, a hundred times
per frame while cracks run; the surfels' rest positions change only at a re-reference, and
new fracture surfels only add to them. So the grid (surfels sorted by the key of their cell)
is kept: new surfels are merged into it, and it is rebuilt when the surfels are
re-referenced.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from phyxel.contact import _grid_kernels as _kernels

__all__ = ["SurfelGrid", "surfel_planes"]


@dataclass
class SurfelGrid:
    """Surfels by grid cell of edge ``cell``: ``order`` the surfels sorted by cell key
    (``sorted_keys``), the unique cell keys and their starts into ``order``; built for
    ``count`` surfels at re-reference number ``version``."""

    cell: float
    count: int
    version: int
    sorted_keys: np.ndarray
    keys: np.ndarray
    starts: np.ndarray
    order: np.ndarray

    @classmethod
    def build(cls, positions: np.ndarray, cell: float, version: int,
              old: SurfelGrid | None = None) -> SurfelGrid:
        """The grid of ``positions``; when only new surfels were appended since ``old`` (same
        cells and re-reference), theirs are merged into its sorted order."""
        count = len(positions)
        if old is not None and old.cell == cell and old.version == version \
                and old.count <= count:
            keys = np.empty(count - old.count, np.int64)
            _kernels.cell_keys(positions[old.count:], cell, keys)
            new = np.argsort(keys, kind="stable")
            # after the old entries of an equal key: each cell lists its surfels in order
            at = np.searchsorted(old.sorted_keys, keys[new], side="right")
            sorted_keys = np.insert(old.sorted_keys, at, keys[new])
            order = np.insert(old.order, at, new + old.count)
        else:
            keys = np.empty(count, np.int64)
            _kernels.cell_keys(positions, cell, keys)
            order = np.argsort(keys, kind="stable")
            sorted_keys = keys[order]
        first = np.flatnonzero(np.diff(sorted_keys, prepend=sorted_keys[:1] - 1))
        return cls(cell, count, version, sorted_keys, sorted_keys[first],
                   np.append(first, count).astype(np.int64), order.astype(np.int64))


def surfel_planes(world, nodes: np.ndarray, reach: np.ndarray, planes: int, cosine: float,
                  out_normal: np.ndarray, out_depth: np.ndarray) -> None:
    """The surface planes of the nodes ``nodes`` (``_kernels.surfel_planes``: up to
    ``planes`` of them, distinct above ``cosine``) from the surfels of each node's body
    within reach[s] of node nodes[s] (rest space), into rows ``nodes`` of out_normal
    (n, planes, 3) and out_depth (n, planes)."""
    surfels = world.surfels
    cell = float(max(reach.max(initial=0.0), 1e-12))
    grid = world.contact_grid
    version = world.rereferences
    if grid is None or grid.cell < cell or grid.version != version \
            or grid.count != surfels.count:
        if grid is not None and grid.cell >= cell and grid.version == version:
            cell = grid.cell  # the same cells: only the new surfels get keys
        grid = world.contact_grid = SurfelGrid.build(surfels.rest_position, cell, version,
                                                     grid)
    _kernels.surfel_planes(world.nodes.rest_position, nodes.astype(np.int64),
                           np.ascontiguousarray(reach, float),
                           world.nodes.body[nodes].astype(np.int64), grid.cell, grid.keys,
                           grid.starts, grid.order, surfels.rest_position,
                           surfels.rest_normal, surfels.body.astype(np.int64),
                           world.nodes.spacing, planes, cosine, out_normal, out_depth)
