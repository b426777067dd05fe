"""Numba kernels of the contact surfel grid (``phyxel.contact.surfel_grid``): cell keys of
points and the surfels of a node's body within its reach."""

from __future__ import annotations

import numpy as np

from phyxel._jit import njit, njit_parallel, prange

CELL_OFFSET = 1 << 19
"""Added to cell coordinates so that they are non-negative in the 20-bit fields of a key."""


@njit(inline="always")
def cell_key(ix, iy, iz):
    """One int64 key per grid cell (20 bits a coordinate, offset by CELL_OFFSET)."""
    return ((ix + CELL_OFFSET) << 40) | ((iy + CELL_OFFSET) << 20) | (iz + CELL_OFFSET)


@njit
def cell_keys(points, cell, out):
    """The key (``cell_key``) of the grid cell of edge ``cell`` holding each point."""
    for k in range(points.shape[0]):
        out[k] = cell_key(np.int64(np.floor(points[k, 0] / cell)),
                          np.int64(np.floor(points[k, 1] / cell)),
                          np.int64(np.floor(points[k, 2] / cell)))


@njit_parallel
def points_near(X, nodes, reach, node_body, cell, keys, starts, order, position, body, fill,
                offsets, out):
    """For each node i = nodes[s], the points (surfels) of its own body within reach[s] of
    X[i], from a grid of cells of edge ``cell`` (only the cells the ball meets are
    scanned): the sorted unique cell ``keys``, their entries order[starts[c]:starts[c+1]].
    With fill = False counts them into offsets[s + 1]; with fill = True writes them to
    out[offsets[s]:offsets[s + 1]] in increasing order."""
    for s in prange(nodes.shape[0]):
        i = nodes[s]
        r2 = reach[s] * reach[s]
        # only the cells the ball of reach overlaps: 2 a side mostly (cell ≥ reach), not 3
        x0 = np.int64(np.floor((X[i, 0] - reach[s]) / cell))
        y0 = np.int64(np.floor((X[i, 1] - reach[s]) / cell))
        z0 = np.int64(np.floor((X[i, 2] - reach[s]) / cell))
        x1 = np.int64(np.floor((X[i, 0] + reach[s]) / cell))
        y1 = np.int64(np.floor((X[i, 1] + reach[s]) / cell))
        z1 = np.int64(np.floor((X[i, 2] + reach[s]) / cell))
        found = 0
        base = offsets[s] if fill else 0
        for ix in range(x0, x1 + 1):
            for iy in range(y0, y1 + 1):
                for iz in range(z0, z1 + 1):
                    key = cell_key(ix, iy, iz)
                    c = np.searchsorted(keys, key)
                    if c >= keys.shape[0] or keys[c] != key:
                        continue
                    for q in range(starts[c], starts[c + 1]):
                        k = order[q]
                        if body[k] != node_body[s]:
                            continue
                        d2 = ((position[k, 0] - X[i, 0]) ** 2 + (position[k, 1] - X[i, 1]) ** 2
                              + (position[k, 2] - X[i, 2]) ** 2)
                        if d2 <= r2:
                            if fill:
                                out[base + found] = k
                            found += 1
        if fill:
            out[base:base + found] = np.sort(out[base:base + found])
        else:
            offsets[s + 1] = found
